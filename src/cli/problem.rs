//! `neolung fit --problem FILE` and `neolung profile --problem FILE`: several conditions of one
//! infant fitted jointly.

use super::common::progress;
use super::print::{print_fit_table, print_profiles, save_profiles};
use anyhow::{Context, Result, bail};
use neolung::fit::profile::ProfileOptions;
use neolung::models::lung::problem::{Problem, ProblemFit, ProblemOptions, fit_problem};
use neolung::report::json::fit as fit_json;
use serde_json::json;
use std::path::Path;

/// What `fit --problem` was given besides the file.
pub(super) struct ProblemInput<'a> {
    pub(super) path: &'a Path,
    pub(super) solver: neolung::ode::Options,
    pub(super) json: bool,
    pub(super) profile: bool,
    pub(super) profile_params: Option<&'a str>,
    pub(super) plot: Option<&'a Path>,
}

pub(super) fn fit(input: ProblemInput<'_>) -> Result<()> {
    let problem = Problem::read(input.path)?;
    for c in &problem.conditions {
        if !c.recording.ignored_columns.is_empty() {
            eprintln!(
                "note: {} (condition {}): ignoring columns {}",
                c.source,
                c.id,
                c.recording.ignored_columns.join(", ")
            );
        }
    }
    // What to profile, checked before anything is fitted.
    let which: Option<Vec<String>> = input.profile_params.map(|l| {
        (l.split(',').map(str::trim))
            .filter(|n| !n.is_empty())
            .map(str::to_string)
            .collect()
    });
    if !input.profile && (input.plot.is_some() || which.is_some()) {
        bail!("--plot and --profile-params need --profile (or `neolung profile`)");
    }
    if which.as_ref().is_some_and(Vec::is_empty) {
        bail!("--profile-params: no parameter named");
    }
    let options = ProblemOptions {
        solver: input.solver,
    };
    let fit = fit_problem(&problem, &options)
        .with_context(|| format!("fitting the problem {}", input.path.display()))?;
    let profiles = if input.profile {
        let pb = progress(1, "profiles");
        let out = fit.profile(which.as_deref(), &ProfileOptions::default())?;
        pb.finish_and_clear();
        if let Some(stem) = input.plot {
            save_profiles(stem, &out, &fit.result)?;
        }
        Some(out)
    } else {
        None
    };
    let mechanics = fit.mechanics_result();
    if input.json {
        let mut v = fit_json(&mechanics);
        super::common::set(&mut v, "problem", json!(input.path.display().to_string()));
        super::common::set(&mut v, "jacobian", json!(problem.jacobian.name()));
        super::common::set(&mut v, "solver", json!(problem.method.name()));
        super::common::set(&mut v, "fitted_parameters", json!(fit.result.params.len()));
        super::common::set(&mut v, "conditions", serde_json::to_value(&fit.conditions)?);
        if let Some(p) = &profiles {
            v = neolung::report::json::with_profiles(v, p);
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", summary(&fit, &problem, input.path));
        print_fit_table(&mechanics);
        if let Some(p) = &profiles {
            print_profiles(p);
        }
    }
    if !fit.result.converged {
        bail!("the fit did not converge: {}", fit.result.status.name());
    }
    Ok(())
}

/// The headline and the per-condition table.
fn summary(fit: &ProblemFit, problem: &Problem, path: &Path) -> String {
    use std::fmt::Write as _;
    let r = &fit.result;
    let mut s = format!(
        "{} joint fit of {} ({} conditions, {} parameters, {} Jacobian): {} after {} iterations, \
         cost {:.6e}, ‖pg‖ {:.2e}, {:.3} s\n",
        if r.converged {
            "converged"
        } else {
            "unconverged"
        },
        path.display(),
        fit.conditions.len(),
        r.params.len(),
        problem.jacobian.name(),
        r.status.name(),
        r.iterations,
        r.cost,
        r.gradient_norm,
        r.wall_seconds
    );
    let _ = writeln!(
        s,
        "  {:<12} {:<11} {:>15} {:>8} {:>12} {:>12}  by observable",
        "condition", "scenario", "window (s)", "samples", "cost", "residual SD"
    );
    for c in &fit.conditions {
        let by: Vec<String> = (c.fit.residual_sd_by_observable.iter())
            .map(|(n, v)| format!("{n} {v:.3e}"))
            .collect();
        let _ = writeln!(
            s,
            "  {:<12} {:<11} {:>7.2}–{:<7.2} {:>8} {:>12.5e} {:>12.4e}  {}",
            c.id,
            c.scenario,
            c.window.0,
            c.window.1,
            c.fit.samples,
            c.fit.cost,
            c.fit.residual_sd,
            by.join(", ")
        );
        if let Some(b) = &c.breathing {
            let _ = writeln!(
                s,
                "  {:<12} {} breaths ({}), φ = {:.3}",
                "",
                b.breaths.len(),
                b.waveform.name(),
                b.inspiratory_fraction
            );
        }
    }
    s
}
