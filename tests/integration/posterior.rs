//! The posterior's pieces against an independent implementation: the convergence diagnostics
//! against ArviZ 0.22.0 (`arviz.rhat(x, method="rank")`, `arviz.ess(x, method="bulk")`,
//! `method="tail"`, `arviz.mcse(x, method="mean")`) on two deterministic sets of chains; ArviZ's
//! outputs are written here as it printed them.

use neolung::posterior::diagnostics::{ess_bulk, ess_tail, mcse_mean, rhat};

/// 4 chains × 61 draws: `sin(0.7 i + c) + 0.3 cos(2.1 i (c + 1)) + 0.1 c + 0.02 i`.
fn smooth_chains() -> Vec<Vec<f64>> {
    (0..4)
        .map(|c| {
            let c = c as f64;
            (0..61)
                .map(|i| {
                    let i = i as f64;
                    (0.7 * i + c).sin() + 0.3 * (2.1 * i * (c + 1.0)).cos() + 0.1 * c + 0.02 * i
                })
                .collect()
        })
        .collect()
}

/// 3 chains × 40 draws of `v ← 0.9 v + sin(1.7 j + 0.4 k)`.
fn autoregressive_chains() -> Vec<Vec<f64>> {
    (0..3)
        .map(|k| {
            let mut v = 0.0;
            (0..40)
                .map(|j| {
                    v = 0.9 * v + (1.7 * j as f64 + 0.4 * k as f64).sin();
                    v
                })
                .collect()
        })
        .collect()
}

fn close(what: &str, got: f64, arviz: f64) {
    assert!(
        (got - arviz).abs() <= 1e-9 * arviz.abs(),
        "{what}: neolung {got}, ArviZ {arviz}"
    );
}

#[test]
fn diagnostics_match_arviz() {
    let x = smooth_chains();
    close("rhat", rhat(&x), 1.0919778022603566);
    close("ess bulk", ess_bulk(&x), 85.07641753310095);
    close("ess tail", ess_tail(&x), 178.1457070454665);
    close("mcse mean", mcse_mean(&x), 0.08626445782058542);
    let y = autoregressive_chains();
    close("rhat", rhat(&y), 1.0175593892623769);
    close("ess bulk", ess_bulk(&y), 127.84665621627245);
    close("ess tail", ess_tail(&y), 147.195353512789);
    close("mcse mean", mcse_mean(&y), 0.043262102633649324);
}
