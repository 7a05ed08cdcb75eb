//! `neolung scenarios` of any model: its scenarios, its parameter table and the quantities it
//! derives, and with `--config` the table a patient file gives.

use super::common::{ConfigArg, Ctx, set};
use anyhow::{Result, bail};
use clap::ArgMatches;
use neolung::models::catalogue::Catalogued;
use neolung::models::table::{Role, ScenarioDef};
use neolung::report::model_json;
use serde_json::json;

pub(super) fn cmd_scenarios(
    model: &str,
    as_json: bool,
    config: &ConfigArg,
    given: Option<&ArgMatches>,
) -> Result<()> {
    let ctx = Ctx::any(given, config, "scenarios", &["scenario", "[params]"])?;
    neolung::for_model!(ctx.model(model)?, M, N => scenarios_with::<M, N>(as_json, &ctx),
        other => bail!("unknown --model '{other}': lung, foster or taa"))
}

/// A configuration's scenario, its values and the file's name.
type Configured = (&'static ScenarioDef, Vec<f64>, String);

fn scenarios_with<M: Catalogued<N>, const N: usize>(as_json: bool, ctx: &Ctx<'_>) -> Result<()> {
    // With a configuration: the table it gives, for checking a patient file.
    let configured: Option<Configured> = match &ctx.cfg {
        Some(c) => {
            let s = M::table().scenario(&ctx.scenario(None)?)?;
            Some((s, ctx.values::<M, N>(s, &[])?, c.file.clone()))
        }
        None => None,
    };
    if as_json {
        let mut v = model_json::scenarios::<M, N>();
        set(&mut v, "configured", configured_json::<M, N>(&configured)?);
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", scenarios_text::<M, N>(&configured)?);
    }
    Ok(())
}

fn configured_json<M: Catalogued<N>, const N: usize>(
    configured: &Option<Configured>,
) -> Result<serde_json::Value> {
    let Some((s, values, file)) = configured else {
        return Ok(serde_json::Value::Null);
    };
    let base = M::table().scenario_values(s.name)?;
    let params: Vec<_> = (M::table().rows().iter().zip(values).zip(&base))
        .map(|((r, v), b)| json!({"name": r.name, "value": v, "scenario_value": b}))
        .collect();
    Ok(json!({"file": file, "scenario": s.name, "params": params}))
}

fn scenarios_text<M: Catalogued<N>, const N: usize>(
    configured: &Option<Configured>,
) -> Result<String> {
    use std::fmt::Write as _;
    let table = M::table();
    let mut out = format!("Scenarios of model {}:\n", M::NAME);
    let width = |f: fn(&ScenarioDef) -> usize| table.scenarios().iter().map(f).max().unwrap_or(0);
    let (wn, wl) = (width(|s| s.name.len()), width(|s| s.label.chars().count()));
    for s in table.scenarios() {
        let o: Vec<String> = (s.overrides.iter())
            .map(|(p, v)| format!("{p}={v}"))
            .collect();
        let pel = (M::scenario(s.name).ok().and_then(|m| m.initial_pel()))
            .map_or(String::new(), |p| format!("  initial P_el {p}"));
        let label = format!("{:<wl$}", s.label);
        let _ = writeln!(out, "  {:<wn$} {label} {}{pel}", s.name, o.join(" "));
    }
    out.push_str("\nParameters (the paper's units; nominal = the first scenario's):\n");
    let _ = writeln!(
        out,
        "  {:<7} {:<9} {:<13} {:>9}  {:<10} description",
        "name", "symbol", "unit", "nominal", "role"
    );
    for r in table.rows() {
        let role = match r.role {
            Role::Fixed => "fixed",
            Role::Analysed => "analysed",
            Role::Condition => "condition",
        };
        let _ = writeln!(
            out,
            "  {:<7} {:<9} {:<13} {:>9}  {:<10} {} ({})",
            r.name,
            r.symbol,
            r.unit,
            r.nominal,
            role,
            r.description,
            r.domain.describe()
        );
    }
    if !table.derived().is_empty() {
        out.push_str("\nDerived (not settable):\n");
        for (n, sym, unit, formula) in table.derived() {
            let _ = writeln!(out, "  {n:<7} {sym:<9} {unit:<13} {formula}");
        }
    }
    if let Some((s, values, file)) = configured {
        let base = table.scenario_values(s.name)?;
        let _ = writeln!(
            out,
            "\n{file}: scenario {} with its overrides (the paper's units):",
            s.name
        );
        for ((r, v), b) in table.rows().iter().zip(values).zip(&base) {
            let mark = if v == b { "" } else { "  (changed)" };
            let _ = writeln!(out, "  {:<7} {v:>10}{mark}", r.name);
        }
    }
    Ok(out)
}
