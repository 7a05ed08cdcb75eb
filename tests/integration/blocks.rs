//! A Jacobian in blocks (a long recording's) against the same Jacobian dense: the solvers'
//! steps, the estimate and its Wald uncertainty, on a problem with shared and local columns
//! whose dense path (SVDs, Cholesky-QR2) is computed independently.

use nalgebra::{DMatrix, DVector};
use neolung::fit::lm::{Block, Blocks, Jacobian, LmOptions, Problem, minimize, minimize_scaled};
use neolung::fit::uncertainty::{wald, wald_of};

/// y(t) = a e^{−b t} + Σ_k c_k bump_k(t) on 3,000 samples: two shared columns (a, b) and 42
/// local ones, each acting on 120 samples, neighbours overlapping by 52.
struct Bumps {
    t: Vec<f64>,
    y: Vec<f64>,
    /// Whether the Jacobian is given in blocks.
    blocks: bool,
}

const LOCAL: usize = 42;
const WIDTH: usize = 120;
const STEP: usize = 68;

impl Bumps {
    fn new(blocks: bool) -> Bumps {
        let t: Vec<f64> = (0..3000).map(|i| i as f64 * 0.01).collect();
        let truth: Vec<f64> = [2.0, 0.3]
            .into_iter()
            .chain((0..LOCAL).map(|k| 0.5 + 0.3 * ((k * 7) % 5) as f64))
            .collect();
        let mut y = Self::model(&t, &truth);
        for (i, v) in y.iter_mut().enumerate() {
            *v += 0.01 * ((i * 7919) as f64 * 0.61).sin();
        }
        Bumps { t, y, blocks }
    }

    /// The rows bump `k` acts on.
    fn rows(k: usize) -> std::ops::Range<usize> {
        k * STEP..k * STEP + WIDTH
    }

    fn bump(k: usize, i: usize) -> f64 {
        let u = (i as f64 - (k * STEP) as f64) / WIDTH as f64;
        (std::f64::consts::PI * u).sin().powi(2)
    }

    fn model(t: &[f64], x: &[f64]) -> Vec<f64> {
        let mut y: Vec<f64> = t.iter().map(|t| x[0] * (-x[1] * t).exp()).collect();
        for k in 0..LOCAL {
            for i in Self::rows(k) {
                y[i] += x[2 + k] * Self::bump(k, i);
            }
        }
        y
    }

    fn blocks_at(&self, x: &[f64]) -> Blocks {
        let m = self.t.len();
        let e = |i: usize| (-x[1] * self.t[i]).exp();
        let mut blocks = vec![
            Block {
                row: 0,
                columns: vec![0],
                values: DMatrix::from_fn(m, 1, |i, _| e(i)),
            },
            Block {
                row: 0,
                columns: vec![1],
                values: DMatrix::from_fn(m, 1, |i, _| -x[0] * self.t[i] * e(i)),
            },
        ];
        for k in 0..LOCAL {
            let rows = Self::rows(k);
            blocks.push(Block {
                row: rows.start,
                columns: vec![2 + k],
                values: DMatrix::from_fn(WIDTH, 1, |i, _| Self::bump(k, rows.start + i)),
            });
        }
        Blocks::new(m, 2 + LOCAL, blocks).unwrap()
    }
}

impl Problem for Bumps {
    type Error = String;
    fn residuals(&mut self, x: &[f64]) -> Result<DVector<f64>, String> {
        let y = Self::model(&self.t, x);
        Ok(DVector::from_iterator(
            y.len(),
            y.iter().zip(&self.y).map(|(m, d)| m - d),
        ))
    }
    fn jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, DMatrix<f64>), String> {
        Ok((self.residuals(x)?, self.blocks_at(x).to_dense()))
    }
    fn structured_jacobian(&mut self, x: &[f64]) -> Result<(DVector<f64>, Jacobian), String> {
        if !self.blocks {
            return self.jacobian(x).map(|(r, j)| (r, Jacobian::Dense(j)));
        }
        Ok((self.residuals(x)?, Jacobian::Blocks(self.blocks_at(x))))
    }
}

fn start_and_bounds() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let start: Vec<f64> = [1.0, 0.6].into_iter().chain([1.0; LOCAL]).collect();
    let lower = vec![0.01; 2 + LOCAL];
    let upper = vec![5.0; 2 + LOCAL];
    (start, lower, upper)
}

/// Both solvers reach the same estimate in the same steps from a Jacobian in blocks as from
/// the dense one (to rounding), and the estimate's Wald uncertainty from the blocks' sparse
/// Cholesky factor and Lanczos equals the dense SVD's.
#[test]
fn blocks_and_dense_give_the_same_fit_and_uncertainty() {
    let (start, lower, upper) = start_and_bounds();
    let opts = LmOptions::default();
    for scaled in [true, false] {
        let solve = |blocks: bool| {
            let mut p = Bumps::new(blocks);
            match scaled {
                true => minimize_scaled(&mut p, &start, &lower, &upper, &opts).unwrap(),
                false => minimize(&mut p, &start, &lower, &upper, &opts).unwrap(),
            }
        };
        let (b, d) = (solve(true), solve(false));
        assert!(
            b.status.converged() && d.status.converged(),
            "{:?} {:?}",
            b.status,
            d.status
        );
        assert!(matches!(b.jacobian, Jacobian::Blocks(_)));
        assert!(matches!(d.jacobian, Jacobian::Dense(_)));
        assert_eq!(b.iterations, d.iterations, "scaled {scaled}");
        for (x, y) in b.x.iter().zip(&d.x) {
            assert!(
                (x - y).abs() < 1e-9 * y.abs().max(1.0),
                "scaled {scaled}: {x} vs {y}"
            );
        }
        assert!((b.cost - d.cost).abs() < 1e-12 * d.cost);
        for (hb, hd) in b.history.iter().zip(&d.history) {
            assert!(
                (hb.cond_j - hd.cond_j).abs() < 1e-8 * hd.cond_j,
                "{} vs {}",
                hb.cond_j,
                hd.cond_j
            );
        }
    }
    let mut p = Bumps::new(true);
    let fit = minimize_scaled(&mut p, &start, &lower, &upper, &opts).unwrap();
    let names: Vec<String> = (0..2 + LOCAL).map(|k| format!("x{k}")).collect();
    let (r, blocks) = p.structured_jacobian(&fit.x).unwrap();
    let dense = blocks.clone().into_dense();
    let ub = wald_of(&blocks, &r, &fit.x, &names, &lower, &upper);
    let ud = wald(&dense, &r, &fit.x, &names, &lower, &upper);
    assert_eq!(ub.dof, ud.dof);
    assert!((ub.sigma - ud.sigma).abs() < 1e-14 * ud.sigma);
    assert!((ub.condition_number - ud.condition_number).abs() < 1e-8 * ud.condition_number);
    for (a, b) in ub.std_error.iter().zip(&ud.std_error) {
        assert!((a - b).abs() < 1e-9 * b, "{a} vs {b}");
    }
    for (ra, rb) in ub.correlation.iter().zip(&ud.correlation) {
        for (a, b) in ra.iter().zip(rb) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
    }
    // The SE of a local column is that of least squares on its own rows with the others
    // known: close to σ̂/‖bump‖ where the neighbours overlap little.
    let norm: f64 = Bumps::rows(0)
        .map(|i| Bumps::bump(0, i).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(ub.std_error[2] > ud.sigma / norm * 0.99);
}

/// A Jacobian in blocks that is singular (a column of zeros) gets no covariance, and a singular
/// warning, as the dense one does.
#[test]
fn singular_blocks_are_reported_as_the_dense_ones() {
    let mut p = Bumps::new(true);
    let (start, lower, upper) = start_and_bounds();
    let (r, j) = p.structured_jacobian(&start).unwrap();
    let Jacobian::Blocks(blocks) = j else {
        panic!("blocks expected")
    };
    let mut all = blocks.into_blocks();
    all[5].values.fill(0.0);
    let singular = Blocks::new(3000, 2 + LOCAL, all).unwrap();
    let names: Vec<String> = (0..2 + LOCAL).map(|k| format!("x{k}")).collect();
    let ub = wald_of(
        &Jacobian::Blocks(singular.clone()),
        &r,
        &start,
        &names,
        &lower,
        &upper,
    );
    let ud = wald(&singular.to_dense(), &r, &start, &names, &lower, &upper);
    assert!(ub.std_error[5].is_infinite() && ud.std_error[5].is_infinite());
    assert_eq!(ub.warnings, ud.warnings);
}
