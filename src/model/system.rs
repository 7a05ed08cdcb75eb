//! A model at one parameter vector as the integrator's [`OdeSystem`].

use super::ParametricModel;
use crate::ode::{self, OdeSystem, RhsError, Side, StageDerivatives, TimeTerms};
use crate::scalar::{DenseDual, Scalar};

/// A model with its constants in scalar `D` (and in the real and Jacobian scalars the integrator
/// needs besides), as an [`OdeSystem`].
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::model::{ParametricModel, System};
/// use neolung::ode::{OdeSystem, Options, Side, solve};
/// let sys = System::new(&Decay, Decay.constants(&[2.0, 1.0]).unwrap());
/// assert_eq!(sys.jacobian(0.0, &[1.0], Side::Auto).unwrap(), [[-2.0]]);
/// let sol = solve(&sys, 0.0, [1.0], &[1.0], &Options::default()).unwrap();
/// assert!((sol.y[0][0] - (-2.0f64).exp()).abs() < 1e-7);
/// ```
pub struct System<'m, Mo: ParametricModel<N>, D: Scalar, const N: usize> {
    model: &'m Mo,
    c: Mo::Constants<D>,
    c_re: Mo::Constants<f64>,
    c_jac: Mo::Constants<DenseDual<N>>,
    wide: Option<Box<dyn StageEval<D, N> + 'm>>,
}

/// Stage derivatives in one evaluation (see [`System::with_wide_constants`]).
trait StageEval<D, const N: usize> {
    fn eval(&self, t: f64, y: &[D; N], side: Side) -> Result<StageDerivatives<D, N>, RhsError>;
}

impl<'m, Mo: ParametricModel<N>, D: Scalar, const N: usize> System<'m, Mo, D, N> {
    /// The system of `model` with constants `c`.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::{ParametricModel, System};
    /// let sys = System::new(&Decay, Decay.constants(&[3.0, 1.0]).unwrap());
    /// assert_eq!(sys.constants()[0], 3.0);
    /// ```
    pub fn new(model: &'m Mo, c: Mo::Constants<D>) -> Self {
        let c_re = Mo::map_constants(&c, |d: D| d.re());
        let c_jac = Mo::map_constants(&c_re, DenseDual::<N>::from);
        System {
            model,
            c,
            c_re,
            c_jac,
            wide: None,
        }
    }

    /// The constants in `D`.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::{ParametricModel, System};
    /// let sys = System::new(&Decay, Decay.constants(&[3.0, 0.5]).unwrap());
    /// assert_eq!(sys.constants(), &[3.0, 0.5]);
    /// ```
    pub fn constants(&self) -> &Mo::Constants<D> {
        &self.c
    }

    /// The real parts of the constants.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::{ParametricModel, System};
    /// let sys = System::new(&Decay, Decay.constants(&[3.0, 0.5]).unwrap());
    /// assert_eq!(sys.real_constants(), &[3.0, 0.5]);
    /// ```
    pub fn real_constants(&self) -> &Mo::Constants<f64> {
        &self.c_re
    }

    /// The system evaluating its stage derivatives in one `K = N + M`-direction evaluation (in
    /// [`DenseDual`]: every value there carries derivatives), from
    /// the same constants with parameter direction `j` at direction `N + j` ([`seeded`] with
    /// offset `N`). Where one evaluation of a Jacobian (`N` directions) and one of `M` would
    /// compute every real part twice, this computes it once. Unchanged unless `K = N + M`.
    ///
    /// ```
    /// # use neolung::doc_models::Decay;
    /// use neolung::model::{ParametricModel, System, seeded};
    /// use neolung::ode::{Options, solve};
    /// use neolung::scalar::{DenseDual, Scalar};
    /// use num_dual::DualSVec64;
    /// let p = [2.0, 1.0];
    /// let narrow = Decay.constants(&seeded::<DualSVec64<1>>(&p, &[0], 0)).unwrap();
    /// let wide = Decay.constants(&seeded::<DenseDual<2>>(&p, &[0], 1)).unwrap();
    /// let sys = System::new(&Decay, narrow).with_wide_constants::<2>(wide);
    /// let y0 = [DualSVec64::<1>::from(1.0)];
    /// let sol = solve(&sys, 0.0, y0, &[1.0], &Options::default()).unwrap();
    /// // k ∂y/∂k = −k t e^{−k t} at t = 1.
    /// let exact = -2.0 * (-2.0f64).exp();
    /// assert!((sol.y[0][0].deriv(0) - exact).abs() < 1e-7);
    /// ```
    pub fn with_wide_constants<const K: usize>(self, wide: Mo::Constants<DenseDual<K>>) -> Self {
        if K != N + D::N_DERIV {
            return self;
        }
        let stage = WideStage::<'m, Mo, N, K> {
            model: self.model,
            c: wide,
        };
        System {
            wide: Some(Box::new(stage)),
            ..self
        }
    }
}

/// The model's constants in `K = N + M` directions: state directions first, then parameters.
struct WideStage<'m, Mo: ParametricModel<N>, const N: usize, const K: usize> {
    model: &'m Mo,
    c: Mo::Constants<DenseDual<K>>,
}

impl<Mo: ParametricModel<N>, D: Scalar, const N: usize, const K: usize> StageEval<D, N>
    for WideStage<'_, Mo, N, K>
{
    fn eval(&self, t: f64, y: &[D; N], side: Side) -> Result<StageDerivatives<D, N>, RhsError> {
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::wide_vectors() {
            // SAFETY: the processor has AVX2 and FMA, detected at run time.
            return unsafe { self.eval_avx2(t, y, side) };
        }
        self.eval_portable(t, y, side)
    }
}

impl<Mo: ParametricModel<N>, const N: usize, const K: usize> WideStage<'_, Mo, N, K> {
    /// [`StageEval::eval`] compiled for AVX2 and FMA (the model's right-hand side is inlined into
    /// it): the same numbers, with twice the vector width (see `crate::cpu`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn eval_avx2<D: Scalar>(
        &self,
        t: f64,
        y: &[D; N],
        side: Side,
    ) -> Result<StageDerivatives<D, N>, RhsError> {
        self.eval_portable(t, y, side)
    }

    #[inline(always)]
    fn eval_portable<D: Scalar>(
        &self,
        t: f64,
        y: &[D; N],
        side: Side,
    ) -> Result<StageDerivatives<D, N>, RhsError> {
        // State i carries unit direction i and, in the parameter directions, its own derivative
        // parts ẏ_i: the parameter directions of f are then d f/dμ_k along the solution,
        // ∂f/∂y · ẏ_k + ∂f/∂μ_k, from the dual arithmetic itself.
        let yk: [DenseDual<K>; N] = std::array::from_fn(|i| {
            let mut v = DenseDual::variable(y[i].re(), i);
            if let Some(parts) = y[i].parts_ref() {
                for (x, &s) in v.eps.iter_mut().skip(N).zip(parts.as_ref()) {
                    *x = s;
                }
            }
            v
        });
        // Borrowed where it is returned (a move would copy the 24-direction result).
        let result = self.model.rhs(&self.c, t, &yk, side);
        let f = result.as_ref().map_err(Clone::clone)?;
        // Plain loops: `[T; N]::map` goes through a `try_map` the compiler does not always
        // inline, which would run this copy at the baseline vector width.
        let mut jac = [[0.0; N]; N];
        let mut fd = [D::from(0.0); N];
        for ((row, x), fi) in jac.iter_mut().zip(&mut fd).zip(f) {
            for (x, &e) in row.iter_mut().zip(&fi.eps) {
                *x = e;
            }
            *x = D::from_parts(fi.re, fi.eps.get(N..).unwrap_or_default());
        }
        Ok((jac, fd))
    }
}

/// The parameter vector `p` in scalar `D`, parameter `wrt[j]` carrying direction `offset + j`
/// seeded with its own value (so derivative parts are `μ ∂/∂μ`, relative sensitivities).
///
/// ```
/// use neolung::model::seeded;
/// use neolung::scalar::Scalar;
/// use num_dual::DualSVec64;
/// let p = seeded::<DualSVec64<3>>(&[2.0, 5.0], &[1], 2);
/// assert_eq!((p[0].deriv(2), p[1].deriv(2), p[1].deriv(0)), (0.0, 5.0, 0.0));
/// ```
pub fn seeded<D: Scalar>(p: &[f64], wrt: &[usize], offset: usize) -> Vec<D> {
    let mut d = vec![0.0; D::N_DERIV];
    p.iter()
        .enumerate()
        .map(|(i, &value)| match wrt.iter().position(|&w| w == i) {
            Some(j) if offset + j < d.len() => {
                d.fill(0.0);
                d[offset + j] = value;
                D::from_parts(value, &d)
            }
            _ => D::from(value),
        })
        .collect()
}

impl<Mo: ParametricModel<N>, D: Scalar, const N: usize> OdeSystem<N> for System<'_, Mo, D, N> {
    type Scalar = D;
    fn rhs(&self, t: f64, y: &[D; N], side: Side) -> Result<[D; N], RhsError> {
        self.model.rhs(&self.c, t, y, side)
    }
    fn rhs_re(&self, terms: &TimeTerms, y: &[f64; N], side: Side) -> Result<[f64; N], RhsError> {
        self.model.rhs_at(&self.c_re, terms, y, side)
    }
    fn jacobian(&self, t: f64, y: &[f64; N], side: Side) -> Result<[[f64; N]; N], RhsError> {
        ode::jacobian_from_duals(y, |yd| self.model.rhs(&self.c_jac, t, yd, side))
    }
    fn stage_derivatives(
        &self,
        t: f64,
        y: &[D; N],
        side: Side,
    ) -> Result<StageDerivatives<D, N>, RhsError> {
        match &self.wide {
            Some(w) => w.eval(t, y, side),
            None => ode::stage_derivatives_separately(self, t, y, side),
        }
    }
    fn switch(&self, t: f64, y: &[f64; N]) -> Option<f64> {
        self.model.switch(&self.c_re, t, y)
    }
    fn derivative_switch(&self, t: f64, y: &[f64; N]) -> Option<f64> {
        self.model.derivative_switch(&self.c_re, t, y)
    }
    fn time_terms(&self, t: f64) -> TimeTerms {
        self.model.time_terms(&self.c_re, t)
    }
}
