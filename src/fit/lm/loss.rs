//! Robust losses, applied as scipy's `least_squares` applies them: with `z = (f/C)²` for a
//! residual `f` of scale `C`, the cost is `Σ C² ρ(z)` (`rᵀr` for the linear loss), and each
//! Gauss–Newton model is built from the scaled residual and Jacobian row
//! `f̃ = f ρ'/w`, `J̃ = w J`, `w = √(ρ' + 2zρ'')` (floored at √ε), so that `J̃ᵀf̃ = ρ' Jᵀf` is the
//! cost's half-gradient and `J̃ᵀJ̃` its Gauss–Newton Hessian.
//!
//! ```
//! use neolung::fit::lm::Loss;
//! // Within its scale the Huber loss is the square; beyond it grows linearly.
//! assert_eq!(Loss::Huber.rho(0.25)[0], 0.25);
//! assert_eq!(Loss::Huber.rho(9.0)[0], 2.0 * 3.0 - 1.0);
//! assert!(Loss::Cauchy.rho(9.0)[0] < Loss::SoftL1.rho(9.0)[0]);
//! ```

use super::Jacobian;
use nalgebra::DVector;
use serde::{Deserialize, Serialize};

/// A loss ρ of the squared scaled residual `z = (f/C)²`.
///
/// ```
/// use neolung::fit::lm::Loss;
/// assert_eq!(Loss::default(), Loss::Linear);
/// assert_eq!(Loss::from_name("soft-l1").unwrap(), Loss::SoftL1);
/// assert!(Loss::from_name("tukey").is_err());
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Loss {
    /// ρ(z) = z: least squares.
    #[default]
    Linear,
    /// ρ(z) = z for z ≤ 1, else 2√z − 1.
    Huber,
    /// ρ(z) = 2(√(1 + z) − 1).
    SoftL1,
    /// ρ(z) = ln(1 + z).
    Cauchy,
}

/// An unknown loss name.
///
/// ```
/// let e = neolung::fit::lm::Loss::from_name("l2").unwrap_err();
/// assert!(e.to_string().contains("linear, huber, soft-l1, cauchy"));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown loss '{0}' (linear, huber, soft-l1, cauchy)")]
pub struct UnknownLoss(pub String);

impl Loss {
    /// Every loss, linear first.
    ///
    /// ```
    /// assert_eq!(neolung::fit::lm::Loss::ALL.len(), 4);
    /// ```
    pub const ALL: [Loss; 4] = [Loss::Linear, Loss::Huber, Loss::SoftL1, Loss::Cauchy];

    /// The loss named `name` (`linear`, `huber`, `soft-l1` or `cauchy`; scipy's `soft_l1` too).
    ///
    /// ```
    /// use neolung::fit::lm::Loss;
    /// assert_eq!(Loss::from_name("soft_l1").unwrap(), Loss::SoftL1);
    /// ```
    pub fn from_name(name: &str) -> Result<Loss, UnknownLoss> {
        match name.trim() {
            "linear" => Ok(Loss::Linear),
            "huber" => Ok(Loss::Huber),
            "soft-l1" | "soft_l1" => Ok(Loss::SoftL1),
            "cauchy" => Ok(Loss::Cauchy),
            other => Err(UnknownLoss(other.to_string())),
        }
    }

    /// Its name, as [`from_name`](Self::from_name) reads it.
    ///
    /// ```
    /// assert_eq!(neolung::fit::lm::Loss::SoftL1.name(), "soft-l1");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Loss::Linear => "linear",
            Loss::Huber => "huber",
            Loss::SoftL1 => "soft-l1",
            Loss::Cauchy => "cauchy",
        }
    }

    /// `[ρ(z), ρ'(z), ρ''(z)]`.
    ///
    /// ```
    /// use neolung::fit::lm::Loss;
    /// assert_eq!(Loss::Linear.rho(4.0), [4.0, 1.0, 0.0]);
    /// assert_eq!(Loss::Cauchy.rho(1.0), [2f64.ln(), 0.5, -0.25]);
    /// ```
    pub fn rho(self, z: f64) -> [f64; 3] {
        match self {
            Loss::Linear => [z, 1.0, 0.0],
            Loss::Huber if z <= 1.0 => [z, 1.0, 0.0],
            Loss::Huber => {
                let s = z.sqrt();
                [2.0 * s - 1.0, 1.0 / s, -0.5 / (z * s)]
            }
            Loss::SoftL1 => {
                let t = 1.0 + z;
                let s = t.sqrt();
                [2.0 * (s - 1.0), 1.0 / s, -0.5 / (t * s)]
            }
            Loss::Cauchy => {
                let t = 1.0 + z;
                [t.ln(), 1.0 / t, -1.0 / (t * t)]
            }
        }
    }
}

/// A loss with each residual's scale `C` (all 1 where none is given).
#[derive(Clone, Debug)]
pub(crate) struct Robust {
    pub(crate) loss: Loss,
    pub(crate) scales: Option<DVector<f64>>,
}

impl Robust {
    /// `loss` at `problem`'s residual scales.
    pub(crate) fn new<P: super::Problem + ?Sized>(problem: &P, loss: Loss) -> Robust {
        Robust {
            loss,
            scales: (loss != Loss::Linear)
                .then(|| problem.loss_scales())
                .flatten(),
        }
    }

    /// What the Wald uncertainty of a fit under this loss is computed from: the scaled
    /// Jacobian J̃ (scipy's `jac`: J̃ᵀJ̃ is the cost's Gauss–Newton Hessian) and residuals whose
    /// squares sum to the cost, so that σ̂² = cost/(n − p). `None` for the linear loss: `r`
    /// and `j` themselves.
    pub(crate) fn for_wald(
        &self,
        r: &DVector<f64>,
        j: &Jacobian,
    ) -> Option<(DVector<f64>, Jacobian)> {
        if self.loss == Loss::Linear {
            return None;
        }
        let cost = self.cost(r);
        let (rs, js) = self.scaled(r.clone(), j.clone());
        let norm = rs.norm_squared();
        let factor = if norm > 0.0 {
            (cost / norm).sqrt()
        } else {
            0.0
        };
        Some((rs * factor, js))
    }

    fn scale_of(&self, i: usize) -> f64 {
        self.scales
            .as_ref()
            .and_then(|s| s.get(i).copied())
            .unwrap_or(1.0)
    }

    /// `Σ C² ρ((f/C)²)`: `rᵀr` for the linear loss.
    pub(crate) fn cost(&self, r: &DVector<f64>) -> f64 {
        if self.loss == Loss::Linear {
            return r.norm_squared();
        }
        (r.iter().enumerate())
            .map(|(i, f)| {
                let c = self.scale_of(i);
                c * c * self.loss.rho((f / c).powi(2))[0]
            })
            .sum()
    }

    /// The scaled residuals and Jacobian of the Gauss–Newton model (see the module); unchanged
    /// for the linear loss.
    pub(crate) fn scaled(&self, mut r: DVector<f64>, mut j: Jacobian) -> (DVector<f64>, Jacobian) {
        if self.loss == Loss::Linear {
            return (r, j);
        }
        let mut weights = DVector::zeros(r.len());
        for ((i, f), wi) in r.iter_mut().enumerate().zip(weights.iter_mut()) {
            let c = self.scale_of(i);
            let z = (*f / c).powi(2);
            let [_, d1, d2] = self.loss.rho(z);
            let w = (d1 + 2.0 * z * d2).max(f64::EPSILON).sqrt();
            *f *= d1 / w;
            *wi = w;
        }
        j.scale_rows(&weights);
        (r, j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// Each ρ's derivatives against central differences, and ρ(z) ≈ z near 0 for every loss.
    #[test]
    fn derivatives_match_central_differences() {
        for loss in Loss::ALL {
            for z in [0.01, 0.3, 0.9, 1.5, 4.0, 30.0] {
                let h = 1e-6 * z;
                let [_, d1, d2] = loss.rho(z);
                let fd1 = (loss.rho(z + h)[0] - loss.rho(z - h)[0]) / (2.0 * h);
                let fd2 = (loss.rho(z + h)[1] - loss.rho(z - h)[1]) / (2.0 * h);
                assert!(
                    (d1 - fd1).abs() < 1e-6 * (1.0 + fd1.abs()),
                    "{loss:?} z={z}"
                );
                assert!(
                    (d2 - fd2).abs() < 1e-5 * (1.0 + fd2.abs()),
                    "{loss:?} z={z}"
                );
            }
            assert!((loss.rho(1e-8)[0] - 1e-8).abs() < 1e-15, "{loss:?}");
        }
    }

    /// The scaled model's gradient J̃ᵀf̃ is the robust cost's half-gradient ρ' Jᵀf, checked
    /// against central differences of the cost of a linear residual.
    #[test]
    fn the_scaled_gradient_is_the_costs() {
        let a = DMatrix::from_row_slice(4, 2, &[1.0, 0.5, 2.0, -1.0, 0.3, 1.5, -1.0, 2.0]);
        let b = DVector::from_vec(vec![1.0, 9.0, -0.5, 0.7]);
        let x = DVector::from_vec(vec![0.2, -0.3]);
        for loss in Loss::ALL {
            let robust = Robust {
                loss,
                scales: Some(DVector::from_vec(vec![0.5, 1.0, 2.0, 0.7])),
            };
            let cost = |x: &DVector<f64>| robust.cost(&(&a * x - &b));
            let (rs, js) = robust.scaled(&a * &x - &b, Jacobian::Dense(a.clone()));
            let g = js.tr_mul(&rs);
            for k in 0..2 {
                let mut e = DVector::zeros(2);
                e[k] = 1e-6;
                let fd = (cost(&(&x + &e)) - cost(&(&x - &e))) / 2e-6;
                assert!(
                    (2.0 * g[k] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                    "{loss:?}: {} vs {fd}",
                    2.0 * g[k]
                );
            }
        }
    }
}
