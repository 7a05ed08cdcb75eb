//! The lung model's global-sensitivity quantities: exact gradients against central differences,
//! and a nominal point against the paper's tidal volume.

use neolung::gsa::Quantities;
use neolung::models::lung::SensParam;
use neolung::models::lung::gsa::{QUANTITIES, setup};
use neolung::models::lung::scenario::Scenario;
use neolung::models::lung::simulation::SimConfig;

#[test]
fn exact_gradients_of_the_breath_quantities_match_central_differences() {
    let wrt = SensParam::parse_list("gamma,Rum,Amus,dw").unwrap();
    let (space, q) = setup(Scenario::LowGrunt, &wrt, (0.5, 1.5), &SimConfig::default()).unwrap();
    // A point away from the nominal one, so that the misfit has a non-zero gradient.
    let x = space.point(&[0.3, 0.6, 0.45, 0.7]);
    let (v, g) = q.gradients(&x).unwrap();
    // The dual solve steps under sensitivity error control too: its values agree with the real
    // solve's to the tolerance, not bit for bit.
    for (a, b) in v.iter().zip(q.values(&x).unwrap()) {
        assert!((a - b).abs() <= 1e-6 * b.abs(), "{a} vs {b}");
    }
    for (j, &xj) in x.iter().enumerate() {
        for h_rel in [1e-3, 1e-4] {
            let h = h_rel * xj;
            let at = |s: f64| {
                let mut p = x.clone();
                p[j] += s * h;
                q.values(&p).unwrap()
            };
            let (up, down) = (at(1.0), at(-1.0));
            for k in 0..QUANTITIES.len() {
                let fd = (up[k] - down[k]) / (2.0 * h);
                let scale = g[k][j].abs().max(1e-3 * v[k].abs() / xj);
                assert!(
                    (fd - g[k][j]).abs() <= 2e-3 * scale,
                    "∂{}/∂{} AD {} FD(h = {h_rel}) {fd}",
                    QUANTITIES[k],
                    wrt[j],
                    g[k][j]
                );
            }
        }
    }
}

#[test]
fn the_nominal_point_has_the_tuned_tidal_volume_and_no_misfit() {
    // Each scenario's A_mus was tuned for V_T = 6 ml (MODEL.md); high-none comes out slightly
    // under it with the tabulated d_F.
    for s in [Scenario::LowNone, Scenario::HighCpap] {
        let wrt = SensParam::parse_list("Amus").unwrap();
        let (_, q) = setup(s, &wrt, (0.5, 1.5), &SimConfig::default()).unwrap();
        let v = q
            .values(&[s.params().get(neolung::models::lung::params::ParamId::Amus)])
            .unwrap();
        assert!((v[0] - 6.0).abs() < 0.3, "{s}: V_T {}", v[0]);
        assert!(v[1] > 20.0 && v[1] < 40.0, "{s}: EELV {}", v[1]);
        assert!(v[2] > 0.0 && v[3] > 0.0 && v[4] == 0.0, "{s}: {v:?}");
    }
}
