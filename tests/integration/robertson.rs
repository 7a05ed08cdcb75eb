//! The Robertson kinetics example (SUNDIALS' cvsRoberts_FSA_dns) against a converged reference
//! of our own: the published output was made at rtol = 1e-4 and is off by up to ~2 % late.

#[allow(dead_code, clippy::indexing_slicing)]
#[path = "../../examples/robertson.rs"]
mod example;

/// The largest error of `a` against `r` over every entry, each judged against 1e-5 of its own
/// magnitude or 1e-8 of its component's largest magnitude over time, whichever is larger.
fn worst(a: &[example::Point], r: &[example::Point]) -> f64 {
    let entries = |p: &example::Point| -> Vec<f64> {
        p.y.iter().chain(p.s.iter().flatten()).copied().collect()
    };
    let (ea, er): (Vec<Vec<f64>>, Vec<Vec<f64>>) = (
        a.iter().map(entries).collect(),
        r.iter().map(entries).collect(),
    );
    let n = er[0].len();
    let peak: Vec<f64> = (0..n)
        .map(|c| er.iter().map(|e| e[c].abs()).fold(0.0, f64::max))
        .collect();
    let mut worst = 0.0f64;
    for (x, y) in ea.iter().zip(&er) {
        for c in 0..n {
            let allowed = (1e-5 * y[c].abs()).max(1e-8 * peak[c]);
            worst = worst.max((x[c] - y[c]).abs() / allowed);
        }
    }
    worst
}

#[test]
fn robertson_at_1e_10_meets_a_converged_reference() {
    let (reference, ..) = example::run(1e-12).unwrap();
    let (tighter, ..) = example::run(1e-13).unwrap();
    // The reference is converged: ten times tighter changes it by far less than the tolerance.
    assert!(
        worst(&reference, &tighter) < 0.05,
        "{}",
        worst(&reference, &tighter)
    );
    let (at_1e10, steps, _) = example::run(1e-10).unwrap();
    assert_eq!(at_1e10.len(), 12);
    let w = worst(&at_1e10, &reference);
    assert!(
        w <= 1.0,
        "worst entry at {w} × its allowance ({steps} steps)"
    );
    // Mass is conserved: y1 + y2 + y3 = 1, so every sensitivity's components sum to zero.
    for p in &at_1e10 {
        assert!((p.y.iter().sum::<f64>() - 1.0).abs() < 1e-9, "t = {}", p.t);
        for (j, s) in p.s.iter().enumerate() {
            let scale = s.iter().map(|v| v.abs()).fold(0.0, f64::max);
            assert!(
                s.iter().sum::<f64>().abs() <= 1e-7 * scale,
                "t = {}, p{}",
                p.t,
                j + 1
            );
        }
    }
}

#[test]
fn robertson_at_the_published_tolerance_misses_the_reference() {
    // The check can fail: at the example's own rtol = 1e-4 (as published) the late entries are
    // off by far more than 1e-5.
    let (reference, ..) = example::run(1e-12).unwrap();
    let (loose, ..) = example::run(1e-4).unwrap();
    assert!(worst(&loose, &reference) > 10.0);
}
