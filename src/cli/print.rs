//! Printing shared by the fits of every door (regular, breath by breath, problems, the other
//! models): the estimates table, profiles and their figure.

use anyhow::Result;
use neolung::fit::FitResult;
use neolung::fit::profile::Profile;
use neolung::report::json::profile_convention;
use std::path::Path;

pub(super) fn print_profiles(profiles: &[Profile]) {
    let threshold = (profiles.first()).map_or(neolung::fit::profile::CHI2_1_95, |p| p.threshold);
    println!("  profile likelihood ({}):", profile_convention(threshold));
    let end = |v: Option<f64>| v.map_or("open".to_string(), |x| format!("{x:.5}"));
    for p in profiles {
        println!(
            "  {:<8} [{:>11}, {:>11}]  ({} points)",
            p.name,
            end(p.profile_low),
            end(p.profile_high),
            p.points.len()
        );
        if let Some(b) = &p.better {
            println!(
                "  note: the profile of {} found a lower cost {:.6e} at {} = {}: the fit had not reached the minimum",
                p.name, b.cost, p.name, b.value
            );
        }
    }
}

/// The profiles' figure ([`neolung::report::figures::save_profiles`]) at `--plot` STEM;
/// nothing without a STEM or without profiles.
pub(super) fn save_profiles(
    stem: Option<&Path>,
    profiles: Option<&[Profile]>,
    r: &FitResult,
    verdict: Option<&neolung::fit::verdict::Verdict>,
) -> Result<()> {
    let (Some(stem), Some(profiles)) = (stem, profiles) else {
        return Ok(());
    };
    neolung::report::figures::save_profiles(stem, profiles, r, verdict)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", stem.display()))
}

/// The readable table of a fit: estimates with their Wald standard errors and 95 % intervals,
/// the correlations, and the warnings.
/// The line naming a robust loss (nothing for least squares).
pub(super) fn loss_line(e: &neolung::fit::Estimation) -> String {
    match e.lm.loss {
        neolung::fit::lm::Loss::Linear => String::new(),
        loss => format!(
            "  {} loss at {} noise SDs: σ̂ and the Wald SEs are the robust cost's (see docs/fitting.md)\n",
            loss.name(),
            e.loss_scale
        ),
    }
}

pub(super) fn print_fit_table(r: &FitResult) {
    // The name column as wide as its longest name (`volume_offset`, `Amus@cpap`).
    let w = (r.params.iter()).fold(8, |w, p| w.max(p.name.chars().count()));
    println!(
        "  {:<w$} {:>12} {:>12} {:>12} {:>12} {:>12} {:>11} {:>25}",
        "param",
        "start",
        "estimate",
        "lower",
        "upper",
        "truth",
        "std error",
        "95 % interval (Wald)"
    );
    for p in &r.params {
        println!(
            "  {:<w$} {:>12.5} {:>12.5} {:>12.5} {:>12.5} {:>12} {:>11.4e} [{:>11.5}, {:>11.5}]",
            p.name,
            p.start,
            p.estimate,
            p.lower,
            p.upper,
            p.truth.map_or("-".into(), |t| format!("{t:.5}")),
            p.std_error,
            p.ci_low,
            p.ci_high,
        );
    }
    println!(
        "  σ̂ = {:.4e} ({} degrees of freedom), condition number of J·diag(θ̂) {:.3e}",
        r.sigma, r.dof, r.condition_number
    );
    println!("  correlation:");
    // Columns at least a space wider than the longest name (`Amus@cpap`), 8 wide as before.
    let longest = r
        .params
        .iter()
        .map(|p| p.name.chars().count())
        .max()
        .unwrap_or(0);
    let (label, cell) = (longest.max(8), (longest + 1).max(8));
    let head: String = r
        .params
        .iter()
        .map(|p| format!("{:>cell$}", p.name))
        .collect();
    println!("  {:<label$} {head}", "");
    for (p, row) in r.params.iter().zip(&r.correlation) {
        let cells: String = row.iter().map(|c| format!("{c:>cell$.3}")).collect();
        println!("  {:<label$} {cells}", p.name);
    }
    for w in &r.warnings {
        println!("  warning: {w}");
    }
}

/// The identifiability verdict: each profiled parameter's class, its profile and Wald
/// intervals and the combination the data fix where it is not identifiable; the weakest
/// direction; the notes.
pub(super) fn print_verdict(v: &neolung::fit::verdict::Verdict) {
    let simultaneous = match v.threshold == neolung::fit::profile::CHI2_1_95 {
        true => "",
        false => "simultaneous ",
    };
    println!(
        "  identifiability (from the 95 % {simultaneous}profile intervals, {}):",
        neolung::fit::profile::threshold_label(v.threshold)
    );
    let end = |x: Option<f64>| x.map_or("open".to_string(), |x| format!("{x:.5}"));
    println!(
        "  {:<8} {:<17} {:>11}  {:>27}  {:>27}  combination the data fix",
        "param", "class", "estimate", "profile interval", "Wald interval"
    );
    for p in &v.params {
        let profile = format!("[{}, {}]", end(p.profile_low), end(p.profile_high));
        let wald = format!("[{:.5}, {:.5}]", p.wald_low, p.wald_high);
        let combination = p
            .combination
            .as_ref()
            .map_or(String::new(), |c| c.describe());
        println!(
            "  {:<8} {:<17} {:>11.5}  {profile:>27}  {wald:>27}  {combination}",
            p.name,
            p.class.name(),
            p.estimate
        );
    }
    let weakest: Vec<String> = (v.weakest.iter())
        .filter(|(_, c)| c.abs() >= 0.1)
        .map(|(n, c)| format!("{n} {c:+.2}"))
        .collect();
    if !weakest.is_empty() {
        println!(
            "  the data know least (the Fisher information's smallest eigenvalue, log-parameters): {}",
            weakest.join(", ")
        );
    }
    for p in &v.params {
        if let Some(h) = &p.held {
            println!("  {}", held_sentence(h));
        }
        for n in &p.notes {
            println!("  note: {}: {n}", p.name);
        }
    }
}

/// The predicted relative SEs of the fit's experiment and of each addition, and which
/// additions make the targets identifiable.
pub(super) fn print_remedies(r: &neolung::models::verdict::Remedies) {
    use neolung::models::verdict::PRACTICAL;
    println!(
        "  what would fix it (predicted relative SE, %, from the exact Fisher information at the \
         estimates, noise {:.2} % of each output's max):",
        100.0 * r.noise
    );
    let names: Vec<&str> = r
        .current
        .relative_se
        .iter()
        .map(|(n, _)| n.as_str())
        .collect();
    let header: String = names.iter().map(|n| format!(" {n:>9}")).collect();
    println!(
        "  {:<34}{header}  targets ≤ {:.0} %",
        "experiment",
        100.0 * PRACTICAL
    );
    for e in std::iter::once(&r.current).chain(&r.additions) {
        let cells: String = (e.relative_se.iter())
            .map(|(_, se)| se.map_or(format!(" {:>9}", "∞"), |s| format!(" {:>9.2}", 100.0 * s)))
            .collect();
        let fixes = if e.fixes { "yes" } else { "no" };
        println!("  {:<34}{cells}  {fixes}", e.name);
    }
    let fixing: Vec<&str> = (r.additions.iter())
        .filter(|a| a.fixes)
        .map(|a| a.name.as_str())
        .collect();
    let targets = r.targets.join(", ");
    match fixing.is_empty() {
        true => println!("  no single addition makes {targets} identifiable"),
        false => println!("  makes {targets} identifiable: {}", fixing.join("; ")),
    }
}

/// What holding a parameter at its estimate did to the others.
fn held_sentence(h: &neolung::fit::verdict::HeldCheck) -> String {
    let classes: Vec<String> = (h.params.iter())
        .map(|(n, c)| format!("{n} {}", c.name()))
        .collect();
    let se = h.relative_se.map_or(String::new(), |s| {
        format!("; the combination's SE there {:.1} %", 100.0 * s)
    });
    let verdict = if h.identifiable {
        "every other parameter identifiable"
    } else {
        "not all the others identifiable"
    };
    let mut s = format!(
        "check: {} held at {:.5}, the others re-fitted: {verdict} ({}){se}",
        h.held,
        h.value,
        classes.join(", ")
    );
    if let Some(why) = &h.failed {
        s.push_str(&format!("; {why}"));
    }
    s
}
