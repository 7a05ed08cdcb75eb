//! A dual number whose `N` derivative parts are always stored: no `Option` to test on every
//! operation.
//!
//! num-dual's `DualSVec64<N>` keeps its derivative parts in an `Option` (a constant carries
//! none), so each product branches on two options. Where every value carries derivatives — the
//! sensitivity solve, its stage evaluation seeded in all state and parameter directions, the
//! state-direction Jacobian — that buys nothing. [`DenseDual`] computes the same quantities with
//! the same formulas in the same order: results agree with `DualSVec64` bit for bit, except that
//! a product with a constant is `0 · x` here where num-dual skips it (they differ only where
//! `x` is infinite or NaN, and then both results are unusable).
//!
//! The sums, scalings, quotient and elementary functions are always inlined (a quotient left as
//! a call ran at the baseline vector width inside the AVX2 copy of the stage evaluation, see
//! `crate::cpu`); the product is left to the compiler, which keeps some as calls: at 24
//! directions forcing products and quotients inline at the baseline width gave 2 % more executed
//! instructions and a 4–5 % slower stage evaluation (register spills).

// The product, quotient and remainder rules use other operators inside each operator's impl.
#![allow(clippy::suspicious_arithmetic_impl)]

use super::Scalar;
use num_dual::{DualNum, DualStruct, Mappable};
use num_traits::{FromPrimitive, Inv, Num, One, Signed, Zero};
use std::fmt;
use std::iter::{Product, Sum};
use std::ops::{
    Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Rem, RemAssign, Sub, SubAssign,
};

/// A first-order dual number `re + Σ eps[i] εᵢ` with `N` derivative directions stored inline.
///
/// ```
/// use neolung::scalar::{DenseDual, DualStruct, Scalar};
/// use num_dual::DualNum;
/// let x = DenseDual::<2>::variable(3.0, 0); // ∂/∂x
/// let y = DenseDual::<2>::variable(2.0, 1); // ∂/∂y
/// let z = x * y.exp();
/// assert_eq!(z.re(), 3.0 * 2.0f64.exp());
/// assert_eq!(z.eps, [2.0f64.exp(), 3.0 * 2.0f64.exp()]);
/// assert_eq!(<DenseDual<2> as Scalar>::N_DERIV, 2);
/// ```
// The derivative parts first, on a 32-byte boundary: every 4-wide vector load and store of
// them is aligned and none straddles a cache line (the real part first put them 8 bytes off;
// the 20-direction sensitivity solve then took ~10 % longer).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct DenseDual<const N: usize> {
    /// The derivative parts.
    pub eps: [f64; N],
    /// The real part.
    pub re: f64,
}

impl<const N: usize> DenseDual<N> {
    /// The dual number with real part `re` and derivative parts `eps`.
    ///
    /// ```
    /// use neolung::scalar::DenseDual;
    /// let x = DenseDual::new(1.5, [1.0, 0.0]);
    /// assert_eq!((x.re, x.eps), (1.5, [1.0, 0.0]));
    /// ```
    #[inline(always)]
    pub const fn new(re: f64, eps: [f64; N]) -> Self {
        DenseDual { re, eps }
    }

    /// The constant `re` (all derivative parts zero).
    ///
    /// ```
    /// use neolung::scalar::DenseDual;
    /// assert_eq!(DenseDual::<3>::constant(2.0).eps, [0.0; 3]);
    /// ```
    #[inline(always)]
    pub const fn constant(re: f64) -> Self {
        DenseDual { re, eps: [0.0; N] }
    }

    /// The independent variable `re` in direction `i` (its part `i` is 1; none when `i ≥ N`).
    ///
    /// ```
    /// use neolung::scalar::DenseDual;
    /// assert_eq!(DenseDual::<3>::variable(2.0, 1).eps, [0.0, 1.0, 0.0]);
    /// assert_eq!(DenseDual::<2>::variable(2.0, 7).eps, [0.0, 0.0]);
    /// ```
    #[inline(always)]
    pub fn variable(re: f64, i: usize) -> Self {
        let mut x = Self::constant(re);
        if let Some(e) = x.eps.get_mut(i) {
            *e = 1.0;
        }
        x
    }

    /// `f(x)` given `f0 = f(re)` and `f1 = f'(re)`: the chain rule.
    #[inline(always)]
    fn chain(&self, f0: f64, f1: f64) -> Self {
        DenseDual::new(f0, Self::each(&self.eps, |e| e * f1))
    }

    /// `f` of every derivative part of `a` (a plain loop: `[T; N]::map` goes through a
    /// `try_map` the compiler does not always inline, which kept it out of the AVX2 copies).
    #[inline(always)]
    fn each(a: &[f64; N], f: impl Fn(f64) -> f64) -> [f64; N] {
        let mut out = [0.0; N];
        for (o, &x) in out.iter_mut().zip(a) {
            *o = f(x);
        }
        out
    }

    /// Every derivative part of `a` and `b` combined by `f`.
    #[inline(always)]
    fn zip(a: &[f64; N], b: &[f64; N], f: impl Fn(f64, f64) -> f64) -> [f64; N] {
        let mut out = [0.0; N];
        for ((o, &x), &y) in out.iter_mut().zip(a).zip(b) {
            *o = f(x, y);
        }
        out
    }
}

impl<const N: usize> Scalar for DenseDual<N> {
    const N_DERIV: usize = N;
    #[inline(always)]
    fn deriv(&self, i: usize) -> f64 {
        self.eps.get(i).copied().unwrap_or(0.0)
    }
    #[inline]
    fn from_parts(re: f64, d: &[f64]) -> Self {
        DenseDual::new(
            re,
            std::array::from_fn(|i| d.get(i).copied().unwrap_or(0.0)),
        )
    }
    type Parts = [f64; N];
    #[inline(always)]
    fn parts_ref(&self) -> Option<&[f64; N]> {
        Some(&self.eps)
    }
    #[inline(always)]
    fn parts_mut(&mut self) -> &mut [f64; N] {
        &mut self.eps
    }
    #[inline(always)]
    fn zero_parts() -> [f64; N] {
        [0.0; N]
    }
    #[inline(always)]
    fn with_re(mut self, re: f64) -> Self {
        self.re = re;
        self
    }
}

// ---- arithmetic: the product and quotient rules in num-dual's order ----

impl<const N: usize> Add for DenseDual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        DenseDual::new(self.re + o.re, Self::zip(&self.eps, &o.eps, |a, b| a + b))
    }
}

impl<const N: usize> Sub for DenseDual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        DenseDual::new(self.re - o.re, Self::zip(&self.eps, &o.eps, |a, b| a - b))
    }
}

impl<const N: usize> Mul for DenseDual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        let (a, b) = (self.re, o.re);
        DenseDual::new(a * b, Self::zip(&self.eps, &o.eps, |x, y| x * b + y * a))
    }
}

impl<const N: usize> Div for DenseDual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let (a, b) = (self.re, o.re);
        let inv = b.recip();
        let eps = Self::zip(&self.eps, &o.eps, |x, y| (x * b - y * a) * inv * inv);
        DenseDual::new(a * inv, eps)
    }
}

/// `a % b = a − b·trunc(a/b)`: derivative `da − db·trunc(a/b)` (away from the jumps).
impl<const N: usize> Rem for DenseDual<N> {
    type Output = Self;
    #[inline]
    fn rem(self, o: Self) -> Self {
        let q = (self.re / o.re).trunc();
        let eps = Self::zip(&self.eps, &o.eps, |x, y| x - y * q);
        DenseDual::new(self.re % o.re, eps)
    }
}

impl<const N: usize> Neg for DenseDual<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        DenseDual::new(-self.re, Self::each(&self.eps, |e| -e))
    }
}

impl<const N: usize> Add<f64> for DenseDual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: f64) -> Self {
        self.re += o;
        self
    }
}

impl<const N: usize> Sub<f64> for DenseDual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: f64) -> Self {
        self.re -= o;
        self
    }
}

impl<const N: usize> Mul<f64> for DenseDual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: f64) -> Self {
        DenseDual::new(self.re * o, Self::each(&self.eps, |e| e * o))
    }
}

impl<const N: usize> Div<f64> for DenseDual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: f64) -> Self {
        DenseDual::new(self.re / o, Self::each(&self.eps, |e| e / o))
    }
}

impl<const N: usize> Rem<f64> for DenseDual<N> {
    type Output = Self;
    #[inline]
    fn rem(mut self, o: f64) -> Self {
        self.re %= o;
        self
    }
}

/// The operators taking `&DenseDual`, the assignments and the sums and products, all from the
/// by-value operators above.
macro_rules! derived_ops {
    ($($op:ident $f:ident $opa:ident $fa:ident),*) => {$(
        impl<const N: usize> $op<&DenseDual<N>> for DenseDual<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: &Self) -> Self {
                $op::$f(self, *o)
            }
        }
        impl<const N: usize> $op<DenseDual<N>> for &DenseDual<N> {
            type Output = DenseDual<N>;
            #[inline(always)]
            fn $f(self, o: DenseDual<N>) -> DenseDual<N> {
                $op::$f(*self, o)
            }
        }
        impl<const N: usize> $op<&DenseDual<N>> for &DenseDual<N> {
            type Output = DenseDual<N>;
            #[inline(always)]
            fn $f(self, o: &DenseDual<N>) -> DenseDual<N> {
                $op::$f(*self, *o)
            }
        }
        impl<const N: usize> $opa for DenseDual<N> {
            #[inline(always)]
            fn $fa(&mut self, o: Self) {
                *self = $op::$f(*self, o);
            }
        }
        impl<const N: usize> $opa<f64> for DenseDual<N> {
            #[inline(always)]
            fn $fa(&mut self, o: f64) {
                *self = $op::$f(*self, o);
            }
        }
    )*};
}
derived_ops!(
    Add add AddAssign add_assign,
    Sub sub SubAssign sub_assign,
    Mul mul MulAssign mul_assign,
    Div div DivAssign div_assign,
    Rem rem RemAssign rem_assign
);

impl<const N: usize> Sum for DenseDual<N> {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::zero(), |acc, x| acc + x)
    }
}

impl<'a, const N: usize> Sum<&'a DenseDual<N>> for DenseDual<N> {
    fn sum<I: Iterator<Item = &'a Self>>(iter: I) -> Self {
        iter.fold(Self::zero(), |acc, x| acc + x)
    }
}

impl<const N: usize> Product for DenseDual<N> {
    fn product<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::one(), |acc, x| acc * x)
    }
}

impl<'a, const N: usize> Product<&'a DenseDual<N>> for DenseDual<N> {
    fn product<I: Iterator<Item = &'a Self>>(iter: I) -> Self {
        iter.fold(Self::one(), |acc, x| acc * x)
    }
}

// ---- the num-traits and num-dual plumbing ----

impl<const N: usize> From<f64> for DenseDual<N> {
    #[inline(always)]
    fn from(re: f64) -> Self {
        Self::constant(re)
    }
}

impl<const N: usize> Zero for DenseDual<N> {
    #[inline(always)]
    fn zero() -> Self {
        Self::constant(0.0)
    }
    #[inline(always)]
    fn is_zero(&self) -> bool {
        self.re.is_zero()
    }
}

impl<const N: usize> One for DenseDual<N> {
    #[inline(always)]
    fn one() -> Self {
        Self::constant(1.0)
    }
}

impl<const N: usize> Num for DenseDual<N> {
    type FromStrRadixErr = <f64 as Num>::FromStrRadixErr;
    fn from_str_radix(s: &str, radix: u32) -> Result<Self, Self::FromStrRadixErr> {
        f64::from_str_radix(s, radix).map(Self::constant)
    }
}

/// Signs as num-dual takes them, from the real part (so `|x|` at `+0.0` keeps the derivative).
impl<const N: usize> Signed for DenseDual<N> {
    #[inline(always)]
    fn abs(&self) -> Self {
        if self.is_positive() { *self } else { -*self }
    }
    fn abs_sub(&self, other: &Self) -> Self {
        if self.re > other.re {
            *self - *other
        } else {
            Self::zero()
        }
    }
    fn signum(&self) -> Self {
        if self.is_positive() {
            Self::one()
        } else if self.is_zero() {
            Self::zero()
        } else {
            -Self::one()
        }
    }
    #[inline(always)]
    fn is_positive(&self) -> bool {
        self.re.is_sign_positive()
    }
    #[inline(always)]
    fn is_negative(&self) -> bool {
        self.re.is_sign_negative()
    }
}

impl<const N: usize> Inv for DenseDual<N> {
    type Output = Self;
    #[inline(always)]
    fn inv(self) -> Self {
        self.recip()
    }
}

impl<const N: usize> FromPrimitive for DenseDual<N> {
    fn from_i64(n: i64) -> Option<Self> {
        f64::from_i64(n).map(Self::constant)
    }
    fn from_u64(n: u64) -> Option<Self> {
        f64::from_u64(n).map(Self::constant)
    }
    fn from_f64(n: f64) -> Option<Self> {
        Some(Self::constant(n))
    }
}

impl<const N: usize> DualStruct for DenseDual<N> {
    type Real = f64;
    type Inner = f64;
    #[inline(always)]
    fn re(&self) -> f64 {
        self.re
    }
    #[inline(always)]
    fn from_inner(inner: &f64) -> Self {
        Self::constant(*inner)
    }
}

impl<const N: usize> Mappable<Self> for DenseDual<N> {
    type Output<O> = O;
    fn map_dual<G: Fn(Self) -> O, O>(self, g: G) -> O {
        g(self)
    }
}

impl<const N: usize> fmt::Display for DenseDual<N> {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "{} + {:?}ε", self.re, self.eps)
    }
}

/// Comparisons look at the real part only, so code takes the branches it takes on `f64`.
impl<const N: usize> PartialEq for DenseDual<N> {
    fn eq(&self, other: &Self) -> bool {
        self.re == other.re
    }
}

impl<const N: usize> PartialEq<f64> for DenseDual<N> {
    fn eq(&self, other: &f64) -> bool {
        self.re == *other
    }
}

impl<const N: usize> PartialOrd for DenseDual<N> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        self.re.partial_cmp(&other.re)
    }
}

impl<const N: usize> PartialOrd<f64> for DenseDual<N> {
    fn partial_cmp(&self, other: &f64) -> Option<std::cmp::Ordering> {
        self.re.partial_cmp(other)
    }
}

// ---- the elementary functions: f(re) and f'(re) as num-dual computes them ----

impl<const N: usize> DualNum for DenseDual<N> {
    type Primitive = f64;
    const NDERIV: usize = 1;
    type InnerDual = f64;

    #[inline(always)]
    fn from_re(re: f64) -> Self {
        Self::constant(re)
    }
    #[inline(always)]
    fn scale(self, factor: &f64) -> Self {
        self * *factor
    }
    #[inline(always)]
    fn recip(&self) -> Self {
        let rec = self.re.recip();
        self.chain(rec, -rec * rec)
    }
    fn powi(&self, n: i32) -> Self {
        match n {
            0 => Self::one(),
            1 => *self,
            2 => *self * *self,
            _ => {
                let pow3 = self.re.powi(n - 3);
                let f0 = pow3 * self.re * self.re * self.re;
                self.chain(f0, pow3 * self.re * self.re * f64::from(n))
            }
        }
    }
    fn powf(&self, n: f64) -> Self {
        if n == 0.0 {
            Self::one()
        } else if n == 1.0 {
            *self
        } else if (n - 1.0 - 1.0).abs() < f64::EPSILON {
            *self * *self
        } else {
            let pow3 = self.re.powf(n - 1.0 - 1.0 - 1.0);
            let f0 = pow3 * self.re * self.re * self.re;
            self.chain(f0, pow3 * self.re * self.re * n)
        }
    }
    #[inline(always)]
    fn sqrt(&self) -> Self {
        let f0 = self.re.sqrt();
        self.chain(f0, f0 * self.re.recip() * 0.5)
    }
    fn cbrt(&self) -> Self {
        let f0 = self.re.cbrt();
        self.chain(f0, f0 * self.re.recip() * (1.0 / 3.0))
    }
    #[inline(always)]
    fn exp(&self) -> Self {
        let f = self.re.exp();
        self.chain(f, f)
    }
    fn exp2(&self) -> Self {
        let f0 = self.re.exp2();
        self.chain(f0, f0 * 2.0f64.ln())
    }
    #[inline(always)]
    fn exp_m1(&self) -> Self {
        self.chain(self.re.exp_m1(), self.re.exp())
    }
    #[inline(always)]
    fn ln(&self) -> Self {
        self.chain(self.re.ln(), self.re.recip())
    }
    fn log(&self, base: f64) -> Self {
        self.chain(self.re.log(base), self.re.recip() / base.ln())
    }
    fn log2(&self) -> Self {
        self.chain(self.re.log2(), self.re.recip() / 2.0f64.ln())
    }
    fn log10(&self) -> Self {
        self.chain(self.re.log10(), self.re.recip() / std::f64::consts::LN_10)
    }
    fn ln_1p(&self) -> Self {
        self.chain(self.re.ln_1p(), (self.re + 1.0).recip())
    }
    #[inline(always)]
    fn sin(&self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(s, c)
    }
    #[inline(always)]
    fn cos(&self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(c, -s)
    }
    fn tan(&self) -> Self {
        let (s, c) = self.sin_cos();
        s / c
    }
    #[inline(always)]
    fn sin_cos(&self) -> (Self, Self) {
        let (s, c) = self.re.sin_cos();
        (self.chain(s, c), self.chain(c, -s))
    }
    fn asin(&self) -> Self {
        let rec = (1.0 - self.re * self.re).recip();
        self.chain(self.re.asin(), rec.sqrt())
    }
    fn acos(&self) -> Self {
        let rec = (1.0 - self.re * self.re).recip();
        self.chain(self.re.acos(), -rec.sqrt())
    }
    fn atan(&self) -> Self {
        let rec = (1.0 + self.re * self.re).recip();
        self.chain(self.re.atan(), rec)
    }
    fn atan2(&self, other: Self) -> Self {
        let mut r = (*self / other).atan();
        r.re = self.re.atan2(other.re);
        r
    }
    fn sinh(&self) -> Self {
        self.chain(self.re.sinh(), self.re.cosh())
    }
    fn cosh(&self) -> Self {
        self.chain(self.re.cosh(), self.re.sinh())
    }
    fn tanh(&self) -> Self {
        self.sinh() / self.cosh()
    }
    fn asinh(&self) -> Self {
        let rec = (1.0 + self.re * self.re).recip();
        self.chain(self.re.asinh(), rec.sqrt())
    }
    fn acosh(&self) -> Self {
        let rec = (self.re * self.re - 1.0).recip();
        self.chain(self.re.acosh(), rec.sqrt())
    }
    fn atanh(&self) -> Self {
        let rec = (1.0 - self.re * self.re).recip();
        self.chain(self.re.atanh(), rec)
    }
    fn sph_j0(&self) -> Self {
        if self.re.abs() < f64::EPSILON {
            Self::one() - *self * *self / 6.0
        } else {
            self.sin() / *self
        }
    }
    fn sph_j1(&self) -> Self {
        if self.re.abs() < f64::EPSILON {
            *self / 3.0
        } else {
            let (s, c) = self.sin_cos();
            (s - *self * c) / (*self * *self)
        }
    }
    fn sph_j2(&self) -> Self {
        if self.re.abs() < f64::EPSILON {
            *self * *self / 15.0
        } else {
            let (s, c) = self.sin_cos();
            let s2 = *self * *self;
            ((s - *self * c) * 3.0 - s2 * s) / (s2 * *self)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::DualSVec64;

    const N: usize = 3;
    type Reference = DualSVec64<N>;

    /// A function's name, the index of its test point, its dense and its num-dual evaluation.
    type Case = (
        &'static str,
        usize,
        fn(DenseDual<N>) -> DenseDual<N>,
        fn(Reference) -> Reference,
    );

    fn pair(re: f64, eps: [f64; N]) -> (DenseDual<N>, Reference) {
        (DenseDual::new(re, eps), Reference::from_parts(re, &eps))
    }

    fn parts(r: &Reference) -> [f64; N] {
        std::array::from_fn(|i| r.deriv(i))
    }

    /// Same real part and derivative parts, bit for bit, as num-dual.
    fn same(d: DenseDual<N>, r: Reference, what: &str) {
        assert_eq!(d.re.to_bits(), r.re.to_bits(), "{what}: real part");
        let (dp, rp) = (d.eps, parts(&r));
        for i in 0..N {
            assert_eq!(dp[i].to_bits(), rp[i].to_bits(), "{what}: part {i}");
        }
    }

    #[test]
    fn binary_operations_match_num_dual_bit_for_bit() {
        let (a, ra) = pair(0.7, [1.0, -0.3, 2.5]);
        let (b, rb) = pair(-1.9, [0.2, 4.0, -1.0]);
        same(a + b, ra + rb, "+");
        same(a - b, ra - rb, "−");
        same(a * b, ra * rb, "×");
        same(a / b, ra / rb, "÷");
        same(a + 2.5, ra + 2.5, "+ f64");
        same(a - 2.5, ra - 2.5, "− f64");
        same(a * 2.5, ra * 2.5, "× f64");
        same(a / 2.5, ra / 2.5, "÷ f64");
        same(-a, -ra, "negation");
        let (mut c, mut rc) = (a, ra);
        c *= b;
        rc *= rb;
        same(c, rc, "×=");
    }

    #[test]
    fn elementary_functions_match_num_dual_bit_for_bit() {
        // Every function at a point where it is defined (x > 1 for acosh, |x| < 1 for asin).
        let points = [pair(0.43, [1.0, 0.25, -2.0]), pair(1.7, [0.5, -1.0, 3.0])];
        let cases: [Case; 33] = [
            ("exp", 0, |x| x.exp(), |x| x.exp()),
            ("exp_m1", 0, |x| x.exp_m1(), |x| x.exp_m1()),
            ("exp2", 0, |x| x.exp2(), |x| x.exp2()),
            ("ln", 0, |x| x.ln(), |x| x.ln()),
            ("ln_1p", 0, |x| x.ln_1p(), |x| x.ln_1p()),
            ("log10", 0, |x| x.log10(), |x| x.log10()),
            ("log(3)", 0, |x| x.log(3.0), |x| x.log(3.0)),
            ("sqrt", 0, |x| x.sqrt(), |x| x.sqrt()),
            ("recip", 0, |x| x.recip(), |x| x.recip()),
            ("powi(5)", 0, |x| x.powi(5), |x| x.powi(5)),
            ("powf(2.7)", 0, |x| x.powf(2.7), |x| x.powf(2.7)),
            ("sin", 0, |x| x.sin(), |x| x.sin()),
            ("cos", 0, |x| x.cos(), |x| x.cos()),
            ("tan", 0, |x| x.tan(), |x| x.tan()),
            ("asin", 0, |x| x.asin(), |x| x.asin()),
            ("acos", 0, |x| x.acos(), |x| x.acos()),
            ("atan", 0, |x| x.atan(), |x| x.atan()),
            ("sinh", 0, |x| x.sinh(), |x| x.sinh()),
            ("tanh", 0, |x| x.tanh(), |x| x.tanh()),
            ("atanh", 0, |x| x.atanh(), |x| x.atanh()),
            ("abs of −x", 0, |x| (-x).abs(), |x| (-x).abs()),
            ("cbrt", 1, |x| x.cbrt(), |x| x.cbrt()),
            ("log2", 1, |x| x.log2(), |x| x.log2()),
            ("cosh", 1, |x| x.cosh(), |x| x.cosh()),
            ("asinh", 1, |x| x.asinh(), |x| x.asinh()),
            ("acosh", 1, |x| x.acosh(), |x| x.acosh()),
            ("powi(2)", 1, |x| x.powi(2), |x| x.powi(2)),
            ("powf(2)", 1, |x| x.powf(2.0), |x| x.powf(2.0)),
            ("sph_j0", 1, |x| x.sph_j0(), |x| x.sph_j0()),
            ("sph_j1", 1, |x| x.sph_j1(), |x| x.sph_j1()),
            ("sph_j2", 1, |x| x.sph_j2(), |x| x.sph_j2()),
            ("atan2", 1, |x| x.atan2(x * x), |x| x.atan2(x * x)),
            ("mul_add", 1, |x| x.mul_add(x, x), |x| x.mul_add(x, x)),
        ];
        for (name, point, dense, reference) in cases {
            let (x, rx) = points[point];
            same(dense(x), reference(rx), name);
        }
    }

    #[test]
    fn signs_follow_the_real_part() {
        let x = DenseDual::<2>::new(-2.0, [1.0, 3.0]);
        assert_eq!(x.abs().eps, [-1.0, -3.0]);
        assert_eq!((x.signum().re, x.signum().eps), (-1.0, [0.0, 0.0]));
        assert!(x.is_negative() && !x.is_positive());
        let zero = DenseDual::<2>::new(0.0, [1.0, 3.0]);
        assert_eq!(zero.abs().eps, [1.0, 3.0]); // +0.0 keeps the derivative, as num-dual
        assert_eq!(x.abs_sub(&zero).re, 0.0);
    }

    #[test]
    fn derivatives_match_central_differences() {
        // An independent check of the chain rules: d/dx of f at x, one direction.
        let f = |x: DenseDual<1>| (x * x.sin()).exp() / (x.ln_1p() + x.cbrt() + x.atan());
        let g = |x: f64| (x * x.sin()).exp() / (x.ln_1p() + x.cbrt() + x.atan());
        for x0 in [0.3, 1.1, 2.4] {
            let d = f(DenseDual::variable(x0, 0));
            let h = 1e-5;
            let fd = (g(x0 + h) - g(x0 - h)) / (2.0 * h);
            assert!((d.re - g(x0)).abs() < 1e-15 * g(x0).abs()); // a·(1/b), as num-dual
            assert!((d.eps[0] - fd).abs() < 1e-8 * fd.abs().max(1.0), "{x0}");
        }
    }

    #[test]
    fn remainder_differentiates_away_from_the_jumps() {
        let x = DenseDual::<2>::new(7.5, [1.0, 0.0]);
        let y = DenseDual::<2>::new(2.0, [0.0, 1.0]);
        let r = x % y; // 7.5 − 3·2
        assert_eq!((r.re, r.eps), (1.5, [1.0, -3.0]));
    }

    #[test]
    fn comparisons_and_conversions_use_the_real_part() {
        let x = DenseDual::<2>::new(2.0, [5.0, -1.0]);
        assert!(x > 1.0 && x == 2.0 && x < DenseDual::constant(3.0));
        assert_eq!(DenseDual::<2>::from_i64(4).map(|v| v.re), Some(4.0));
        let parsed = DenseDual::<2>::from_str_radix("1.5", 10).map(|v| v.re);
        assert_eq!(parsed.ok(), Some(1.5));
        let s: DenseDual<2> = [x, x].iter().sum();
        assert_eq!(s.eps, [10.0, -2.0]);
    }
}
