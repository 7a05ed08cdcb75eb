//! The one scalar bound that carries a whole computation: `f64` or a num-dual dual number.
//!
//! [`Scalar`] is `DualNum<Primitive = f64> + Copy` plus access to the derivative parts, which the
//! integrator needs to solve them exactly and to put them in its error norm.
//!
//! ```
//! use neolung::scalar::{DualStruct, Scalar};
//! use num_dual::DualSVec64;
//! let x = DualSVec64::<2>::from_parts(3.0, &[1.0, 0.5]);
//! let y = x * x;
//! assert_eq!(y.re(), 9.0);
//! assert_eq!(y.deriv(1), 3.0); // 2·x·0.5
//! assert_eq!(<f64 as Scalar>::N_DERIV, 0);
//! ```

use nalgebra::SVector;
mod dense;
pub use dense::DenseDual;
/// Re-exported for `re()`, the real part of any [`Scalar`].
pub use num_dual::DualStruct;
use num_dual::{Derivative, DualNum, DualSVec64};

/// A real number, possibly carrying `N_DERIV` first-derivative directions.
///
/// ```
/// use neolung::scalar::{DualStruct, Scalar};
/// use num_dual::DualSVec64;
/// // One generic function, run on f64 and on a dual number in one direction.
/// fn square<D: Scalar>(x: D) -> D {
///     x * x
/// }
/// assert_eq!(square(3.0_f64), 9.0);
/// let d = square(DualSVec64::<1>::from_parts(3.0, &[1.0]));
/// assert_eq!((d.re(), d.deriv(0)), (9.0, 6.0));
/// ```
pub trait Scalar: DualNum<Primitive = f64> + Copy + Send + Sync {
    /// Number of derivative directions (0 for `f64`).
    const N_DERIV: usize;

    /// Derivative part `i` (0 when absent).
    ///
    /// ```
    /// use neolung::scalar::Scalar;
    /// use num_dual::DualSVec64;
    /// let x = DualSVec64::<2>::from_parts(1.0, &[0.0, 2.0]);
    /// assert_eq!((x.deriv(0), x.deriv(1), x.deriv(5)), (0.0, 2.0, 0.0));
    /// assert_eq!(1.0_f64.deriv(0), 0.0);
    /// ```
    fn deriv(&self, i: usize) -> f64;

    /// Builds a scalar from its real part and derivative parts (`d.len()` must be `N_DERIV`;
    /// missing entries are zero, extra ones ignored).
    ///
    /// ```
    /// use neolung::scalar::{DualStruct, Scalar};
    /// use num_dual::DualSVec64;
    /// let x = DualSVec64::<3>::from_parts(2.0, &[1.0]); // missing entries are zero
    /// assert_eq!((x.re(), x.deriv(0), x.deriv(2)), (2.0, 1.0, 0.0));
    /// ```
    fn from_parts(re: f64, d: &[f64]) -> Self;

    /// The derivative parts as a fixed-size array, `[f64; N_DERIV]`: arithmetic on them in
    /// place compiles to loops of known length, without copies.
    type Parts: AsRef<[f64]> + AsMut<[f64]> + Copy + Send + Sync + std::fmt::Debug;

    /// The derivative parts, or `None` where none are stored (all zero).
    ///
    /// ```
    /// use neolung::scalar::Scalar;
    /// use num_dual::DualSVec64;
    /// let x = DualSVec64::<2>::from_parts(1.0, &[3.0, 4.0]);
    /// assert_eq!(x.parts_ref(), Some(&[3.0, 4.0]));
    /// assert_eq!(DualSVec64::<2>::from(1.0).parts_ref(), None);
    /// assert_eq!(2.0_f64.parts_ref(), None);
    /// ```
    fn parts_ref(&self) -> Option<&Self::Parts>;

    /// The derivative parts to write in place (stored as zeros first where none were).
    ///
    /// ```
    /// use neolung::scalar::Scalar;
    /// use num_dual::DualSVec64;
    /// let mut x = DualSVec64::<2>::from(1.0);
    /// x.parts_mut()[1] = 5.0;
    /// assert_eq!((x.deriv(0), x.deriv(1)), (0.0, 5.0));
    /// ```
    fn parts_mut(&mut self) -> &mut Self::Parts;

    /// Derivative parts that are all zero.
    ///
    /// ```
    /// use neolung::scalar::Scalar;
    /// use num_dual::DualSVec64;
    /// assert_eq!(<DualSVec64<3> as Scalar>::zero_parts(), [0.0; 3]);
    /// ```
    fn zero_parts() -> Self::Parts;

    /// The same derivative parts with another real part.
    ///
    /// ```
    /// use neolung::scalar::{DualStruct, Scalar};
    /// use num_dual::DualSVec64;
    /// let x = DualSVec64::<1>::from_parts(2.0, &[4.0]).with_re(-1.0);
    /// assert_eq!((x.re(), x.deriv(0)), (-1.0, 4.0));
    /// assert_eq!(2.0_f64.with_re(5.0), 5.0);
    /// ```
    fn with_re(self, re: f64) -> Self {
        self + (re - self.re())
    }
}

impl Scalar for f64 {
    const N_DERIV: usize = 0;
    #[inline]
    fn deriv(&self, _i: usize) -> f64 {
        0.0
    }
    #[inline]
    fn from_parts(re: f64, _d: &[f64]) -> Self {
        re
    }
    type Parts = [f64; 0];
    #[inline]
    fn parts_ref(&self) -> Option<&[f64; 0]> {
        None
    }
    #[inline]
    fn parts_mut(&mut self) -> &mut [f64; 0] {
        &mut []
    }
    #[inline]
    fn zero_parts() -> [f64; 0] {
        []
    }
    #[inline]
    fn with_re(self, re: f64) -> Self {
        re
    }
}

impl<const M: usize> Scalar for DualSVec64<M> {
    const N_DERIV: usize = M;
    #[inline]
    fn deriv(&self, i: usize) -> f64 {
        match &self.eps.0 {
            Some(v) if i < M => v[i],
            _ => 0.0,
        }
    }
    fn from_parts(re: f64, d: &[f64]) -> Self {
        let v = SVector::<f64, M>::from_fn(|i, _| d.get(i).copied().unwrap_or(0.0));
        DualSVec64::new(re, Derivative::some(v))
    }
    type Parts = [f64; M];
    #[inline]
    fn parts_ref(&self) -> Option<&[f64; M]> {
        self.eps.0.as_ref().map(|v| {
            let [parts] = &v.data.0;
            parts
        })
    }
    #[inline]
    fn parts_mut(&mut self) -> &mut [f64; M] {
        let v = self.eps.0.get_or_insert_with(SVector::zeros);
        let [parts] = &mut v.data.0;
        parts
    }
    #[inline]
    fn zero_parts() -> [f64; M] {
        [0.0; M]
    }
    #[inline]
    fn with_re(mut self, re: f64) -> Self {
        self.re = re;
        self
    }
}

/// Whether `v` is finite, as `v − v == 0` (0 exactly for finite v, NaN for ±∞ and NaN): two
/// instructions on the hot paths, where `is_finite` (or `|v| < ∞`) next to a sign test on the
/// same value is merged by LLVM into an integer class test of some twenty.
#[inline(always)]
pub(crate) fn finite(v: f64) -> bool {
    #[allow(clippy::eq_op)]
    let zero = v - v;
    zero == 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn with_re_keeps_derivatives() {
        let x = DualSVec64::<3>::from_parts(1.0, &[1.0, 2.0, 3.0]).with_re(5.0);
        assert_eq!(x.re, 5.0);
        assert_eq!(
            [x.deriv(0), x.deriv(1), x.deriv(2), x.deriv(3)],
            [1.0, 2.0, 3.0, 0.0]
        );
    }
}
