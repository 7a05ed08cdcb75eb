//! The TAA authors' saved Morris screening: `Morris_results_TAA.mat` in their repository
//! (`Preterm-Infant-Asynchrony`), the baseline scenario's phase angle (degrees) over 25
//! parameters, 100 trajectories on 60 levels (Δ = 60/118); their nominal phase angle there is
//! 53.3°. Read from that file: each parameter's range and its μ*, μ and σ.
//!
//! The ranges are in the model's units: the authors store volumes in litres, here v_rc, v_ab
//! and V_c,max are in ml (× 1000); every other unit is the authors' own. TLC, RV, RR and P_ao
//! are not varied in that screening. `examples/gsa/taa-saved-box.csv` holds the same box as a
//! file for `gsa --box`.

/// One parameter of the saved screening.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SavedEffect {
    /// The parameter's name in the model's table.
    pub name: &'static str,
    /// The lower end of its range (model units).
    pub lower: f64,
    /// The upper end of its range (model units).
    pub upper: f64,
    /// μ*, the mean absolute elementary effect on the phase angle (degrees per whole range).
    pub mu_star: f64,
    /// μ, the mean elementary effect.
    pub mu: f64,
    /// σ, the elementary effects' standard deviation.
    pub sigma: f64,
}

const fn row(name: &'static str, lower: f64, upper: f64, m: [f64; 3]) -> SavedEffect {
    SavedEffect {
        name,
        lower,
        upper,
        mu_star: m[0],
        mu: m[1],
        sigma: m[2],
    }
}

/// The saved screening, by the authors' μ* (largest first).
///
/// ```
/// use neolung::models::taa::SAVED_MORRIS;
/// assert_eq!(SAVED_MORRIS.len(), 25);
/// assert_eq!(SAVED_MORRIS[0].name, "Pfrac");
/// // v_rc in ml: the authors' 0.001–0.01 L.
/// let vrc = SAVED_MORRIS.iter().find(|r| r.name == "vrc").unwrap();
/// assert_eq!((vrc.lower, vrc.upper), (1.0, 10.0));
/// ```
pub const SAVED_MORRIS: [SavedEffect; 25] = [
    row("Pfrac", 0.2, 0.8, [78.39, 1.42, 86.03]),
    row("Apic", 0.001, 1.0, [48.29, -8.64, 57.51]),
    row("Amus", 1.0, 5.0, [46.13, -4.90, 53.74]),
    row("Rum", 10.0, 300.0, [35.47, 1.43, 38.97]),
    row("mrc", 0.04, 0.8, [34.76, 2.05, 41.11]),
    row("beta", 0.01, 1.0, [16.31, -0.71, 21.42]),
    row("Rsm", 10.0, 120.0, [10.08, -0.96, 11.77]),
    row("popn", 0.1, 15.0, [9.93, -0.72, 18.69]),
    row("vrc", 1.0, 10.0, [7.22, -1.36, 8.86]),
    row("k", 0.04, 0.07, [5.71, 0.55, 6.54]),
    row("Kc", 0.1, 10.0, [5.04, -0.54, 6.29]),
    row("vab", 1.0, 10.0, [4.80, -0.13, 7.52]),
    row("Rrc", 0.1, 10.0, [2.95, 0.42, 4.50]),
    row("pran", 0.5, 3.0, [2.87, -0.95, 8.14]),
    row("gamma", 0.6, 1.0, [2.39, -0.55, 3.59]),
    row("Cve", 0.001, 0.01, [1.57, -0.07, 2.12]),
    row("pcran", 3.0, 5.0, [1.44, -0.45, 2.63]),
    row("pcmax", 3.0, 5.0, [1.25, -0.20, 1.90]),
    row("Rve", 10.0, 40.0, [1.12, 0.35, 1.65]),
    row("Rab", 0.1, 10.0, [1.09, -0.13, 1.32]),
    row("Vcmax", 2.0, 3.0, [0.79, 0.06, 1.19]),
    row("Rsd", 10.0, 30.0, [0.47, 0.04, 0.82]),
    row("Iu", 0.1, 0.5, [0.42, -0.03, 0.78]),
    row("Ks", -20.0, -10.0, [0.33, 0.07, 0.68]),
    row("Ku", 40.0, 70.0, [0.06, -0.03, 0.28]),
];

/// The saved screening's box, `(name, lower, upper)` in the model's table order.
///
/// ```
/// use neolung::models::taa::saved_box;
/// let b = saved_box();
/// assert_eq!(b.len(), 25);
/// assert_eq!(b[0], ("popn", 0.1, 15.0)); // the table's first varied parameter
/// ```
pub fn saved_box() -> Vec<(&'static str, f64, f64)> {
    (super::ROWS.iter())
        .filter_map(|p| SAVED_MORRIS.iter().find(|r| r.name == p.name))
        .map(|r| (r.name, r.lower, r.upper))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::bounds;

    /// The example file `gsa --box` takes is exactly the saved box, and passes the table's box
    /// check (every name the model's, once, each range inside its domain).
    #[test]
    fn the_example_box_file_is_the_saved_box() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/gsa/taa-saved-box.csv"
        );
        let text = std::fs::read_to_string(path).unwrap();
        let t = super::super::table();
        let mut file = bounds::parse(&text, path, &|n| t.bound_param(n)).unwrap();
        let mut saved: Vec<(String, f64, f64)> = (saved_box().into_iter())
            .map(|(n, a, z)| (n.to_string(), a, z))
            .collect();
        file.sort_by(|a, b| a.0.cmp(&b.0));
        saved.sort_by(|a, b| a.0.cmp(&b.0));
        assert_eq!(file, saved);
        assert_eq!(saved.len(), 25);
    }
}
