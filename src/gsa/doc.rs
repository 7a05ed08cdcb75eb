//! Test functions with known indices, for examples and tests.

use super::{PointFailure, Quantities};

/// The Ishigami function f = sin x₁ + a sin² x₂ + b x₃⁴ sin x₁ on [−π, π]³; with a = 7, b = 0.1
/// its indices are S = (0.3139, 0.4424, 0) and S_T = (0.5576, 0.4424, 0.2437), V = 13.8446.
///
/// ```
/// use neolung::gsa::{Quantities, doc::Ishigami};
/// let f = Ishigami::default();
/// assert_eq!((f.a, f.b), (7.0, 0.1));
/// let v = f.values(&[std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2, 0.0]).unwrap();
/// assert!((v[0] - 8.0).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Ishigami {
    /// Weight of sin² x₂.
    pub a: f64,
    /// Weight of x₃⁴ sin x₁.
    pub b: f64,
}

impl Default for Ishigami {
    fn default() -> Self {
        Ishigami { a: 7.0, b: 0.1 }
    }
}

impl Ishigami {
    /// The closed-form variance, first-order and total indices.
    ///
    /// ```
    /// use neolung::gsa::doc::Ishigami;
    /// let (v, s, st) = Ishigami::default().indices();
    /// assert!((v - 13.8446).abs() < 1e-4 && (s[0] - 0.3139).abs() < 1e-4 && (st[2] - 0.2437).abs() < 1e-4);
    /// ```
    pub fn indices(&self) -> (f64, [f64; 3], [f64; 3]) {
        let (a, b, pi4) = (self.a, self.b, std::f64::consts::PI.powi(4));
        let v1 = 0.5 * (1.0 + b * pi4 / 5.0).powi(2);
        let v2 = a * a / 8.0;
        let v13 = b * b * pi4 * pi4 * (1.0 / 18.0 - 1.0 / 50.0);
        let v = v1 + v2 + v13;
        (v, [v1 / v, v2 / v, 0.0], [(v1 + v13) / v, v2 / v, v13 / v])
    }
}

impl Quantities for Ishigami {
    fn names(&self) -> Vec<String> {
        vec!["f".into()]
    }
    fn values(&self, x: &[f64]) -> Result<Vec<f64>, PointFailure> {
        let [x1, x2, x3] = three(x)?;
        Ok(vec![
            x1.sin() + self.a * x2.sin().powi(2) + self.b * x3.powi(4) * x1.sin(),
        ])
    }
    fn gradients(&self, x: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>), PointFailure> {
        let [x1, x2, x3] = three(x)?;
        let g = vec![
            x1.cos() * (1.0 + self.b * x3.powi(4)),
            2.0 * self.a * x2.sin() * x2.cos(),
            4.0 * self.b * x3.powi(3) * x1.sin(),
        ];
        Ok((self.values(x)?, vec![g]))
    }
}

fn three(x: &[f64]) -> Result<[f64; 3], PointFailure> {
    <[f64; 3]>::try_from(x).map_err(|_| PointFailure::new(format!("{} inputs for 3", x.len())))
}

/// A linear function f = Σ cᵢ xᵢ: with uniform inputs S_i = S_T,i = cᵢ² wᵢ²/12 / V (wᵢ the
/// range widths), and ν_i = cᵢ².
///
/// ```
/// use neolung::gsa::{Quantities, doc::Linear};
/// let f = Linear { c: vec![1.0, 2.0] };
/// assert_eq!(f.values(&[1.0, 1.0]).unwrap(), vec![3.0]);
/// ```
#[derive(Clone, Debug)]
pub struct Linear {
    /// The coefficients.
    pub c: Vec<f64>,
}

impl Quantities for Linear {
    fn names(&self) -> Vec<String> {
        vec!["f".into()]
    }
    fn values(&self, x: &[f64]) -> Result<Vec<f64>, PointFailure> {
        Ok(vec![self.c.iter().zip(x).map(|(c, x)| c * x).sum()])
    }
    fn gradients(&self, x: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>), PointFailure> {
        Ok((self.values(x)?, vec![self.c.clone()]))
    }
}
