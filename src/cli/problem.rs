//! `neolung fit --problem FILE` and `neolung profile --problem FILE`: several conditions of one
//! infant fitted jointly.

use super::common::progress;
use super::common::{verdict_of, with_verdict};
use super::print::{print_fit_table, print_profiles, print_verdict};
use anyhow::{Context, Result, bail};
use neolung::fit::profile::ProfileOptions;
use neolung::fit::verdict::{Verdict, VerdictOptions};
use neolung::models::problem::{AnyProblem, ProblemFit, ProblemOptions};
use neolung::report::json::problem_fit as problem_json;
use std::path::Path;

/// What `fit --problem` was given besides the file.
pub(super) struct ProblemInput<'a> {
    pub(super) path: &'a Path,
    /// The model typed (`--model`); `None`: the file's.
    pub(super) model: Option<&'a str>,
    pub(super) solver: neolung::ode::Options,
    pub(super) json: bool,
    pub(super) profile: bool,
    pub(super) profile_params: Option<&'a str>,
    pub(super) plot: Option<&'a Path>,
    /// `--identifiability`'s widest identifiable relative interval, if asked for.
    pub(super) identifiability: Option<f64>,
    /// How the profiles are walked (`--simultaneous`).
    pub(super) profile_options: ProfileOptions,
}

pub(super) fn fit(input: ProblemInput<'_>) -> Result<()> {
    let problem = AnyProblem::read_for(input.path, input.model)?;
    for note in problem.notes() {
        eprintln!("note: {note}");
    }
    // What to profile, checked before anything is fitted.
    let which: Option<Vec<String>> = input.profile_params.map(|l| {
        (l.split(',').map(str::trim))
            .filter(|n| !n.is_empty())
            .map(str::to_string)
            .collect()
    });
    if !input.profile
        && (input.plot.is_some() || which.is_some() || input.profile_options.simultaneous)
    {
        bail!("--plot, --profile-params and --simultaneous need --profile (or `neolung profile`)");
    }
    if which.as_ref().is_some_and(Vec::is_empty) {
        bail!("--profile-params: no parameter named");
    }
    let fit = (problem.fit(&ProblemOptions::new(input.solver)))
        .with_context(|| format!("fitting the problem {}", input.path.display()))?;
    let profiles = if input.profile {
        let pb = progress(1, "profiles");
        let out = fit.profile(which.as_deref(), &input.profile_options)?;
        pb.finish_and_clear();
        Some(out)
    } else {
        None
    };
    let reported = fit.reported_result();
    let check =
        |v: &mut Verdict, po: &ProfileOptions, vo: &VerdictOptions| Ok(fit.check(v, po, vo)?);
    let verdict = verdict_of(
        input.identifiability,
        &fit.result,
        profiles.as_deref(),
        Box::new(check),
        input.plot,
    )?;
    if input.json {
        let mut v = problem_json(&fit, input.path);
        if let Some(p) = &profiles {
            v = neolung::report::json::with_profiles(v, p);
        }
        if let Some(verdict) = &verdict {
            v = with_verdict(v, verdict)?;
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", summary(&fit, input.path));
        print_fit_table(&reported);
        if let Some(p) = &profiles {
            print_profiles(p);
        }
        if let Some(v) = &verdict {
            print_verdict(v);
        }
    }
    if !fit.result.converged {
        bail!("the fit did not converge: {}", fit.result.status.name());
    }
    Ok(())
}

/// The headline and the per-condition table.
fn summary(fit: &ProblemFit, path: &Path) -> String {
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
        fit.jacobian.name(),
        r.status.name(),
        r.iterations,
        r.cost,
        r.gradient_norm,
        r.wall_seconds
    );
    // The lung's scenario names fit in 11 columns; foster's (treated-cpap0) need more.
    let width = (fit.conditions.iter())
        .map(|c| c.scenario.chars().count())
        .fold(11, usize::max);
    let _ = writeln!(
        s,
        "  {:<12} {:<width$} {:>15} {:>8} {:>12} {:>12}  by observable",
        "condition", "scenario", "window (s)", "samples", "cost", "residual SD"
    );
    for c in &fit.conditions {
        let by: Vec<String> = (c.fit.residual_sd_by_observable.iter())
            .map(|(n, v)| format!("{n} {v:.3e}"))
            .collect();
        let _ = writeln!(
            s,
            "  {:<12} {:<width$} {:>7.2}–{:<7.2} {:>8} {:>12.5e} {:>12.4e}  {}",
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
                b.waveform,
                b.inspiratory_fraction
            );
            s.push_str(&super::breathing::spline_line(b));
            s.push_str(&super::breathing::waveform_table(b));
        }
    }
    s
}
