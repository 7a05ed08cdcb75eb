//! The JSON objects of the catalogued models' `--json` outputs (`scenarios` of every model,
//! `simulate` of foster and taa), built once for the command line and the Python package.

use crate::models::breaths::{NAMES, UNITS};
use crate::models::catalogue::{Catalogued, Simulation};
use crate::models::table::ScenarioDef;
use serde_json::{Map, Value, json};

fn set(v: &mut Value, key: &str, value: Value) {
    if let Some(o) = v.as_object_mut() {
        o.insert(key.to_string(), value);
    }
}

/// A number, or null where it is not finite.
fn finite(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// One simulation: the balance, each breath's quantities (null where undefined), the solver.
///
/// ```
/// use neolung::models::catalogue::{Catalogued, simulate};
/// use neolung::models::taa::Taa;
/// let m = Taa::scenario("baseline").unwrap();
/// let sim = simulate(&m, 2.0, 0.01, &Default::default()).unwrap();
/// let v = neolung::report::model_json::simulation::<Taa, 5>(Taa::table().scenario("baseline").unwrap(), &sim);
/// assert_eq!(v["breaths"].as_array().unwrap().len(), 2);
/// assert!(v["breaths"][1]["phase"].is_number());
/// ```
pub fn simulation<M: Catalogued<N>, const N: usize>(s: &ScenarioDef, sim: &Simulation<N>) -> Value {
    let mut solver = serde_json::to_value(sim.stats).unwrap_or(Value::Null);
    set(&mut solver, "wall_seconds", json!(sim.wall_seconds));
    let units: Map<String, Value> = (NAMES.iter().zip(UNITS))
        .map(|(n, u)| (n.to_string(), json!(u)))
        .collect();
    let breaths: Vec<Value> = (sim.breaths.iter().enumerate())
        .map(|(i, q)| {
            let mut o = json!({ "index": i + 1 });
            for (name, v) in sim.quantity_names.iter().zip(q) {
                set(&mut o, name, finite(*v));
            }
            o
        })
        .collect();
    json!({
        "model": M::NAME,
        "scenario": s.name,
        "label": s.label,
        "frc_ml": sim.balance.1,
        "pel_at_frc": sim.balance.0,
        "initial_pel": sim.initial_pel,
        "state_names": M::STATE_NAMES.as_slice(),
        "series_names": M::SERIES,
        "quantity_units": units,
        "breaths": breaths,
        "solver": solver,
    })
}

/// `scenarios --model M --json`: the scenarios (with the published P_el(0) where a scenario
/// has one), the parameter table, the derived quantities, the states and the observables, and
/// `configured` null (`scenarios --config` fills it); the lung keeps its earlier `parameters`
/// (the rows with `allowed` for `domain`) beside `params`.
///
/// ```
/// use neolung::models::foster::Foster;
/// use neolung::models::lung::LungModel;
/// let v = neolung::report::model_json::scenarios::<Foster, 4>();
/// assert_eq!(v["params"].as_array().unwrap().len(), 23);
/// let lung = neolung::report::model_json::scenarios::<LungModel, 4>();
/// assert_eq!(lung["scenarios"][2]["published_initial_pel"], 0.954);
/// assert_eq!(lung["parameters"][0]["allowed"], "a value > 0"); // TLC
/// assert_eq!(lung["derived"][0]["formula"], "TLC − RV");
/// ```
pub fn scenarios<M: Catalogued<N>, const N: usize>() -> Value {
    let table = M::table();
    let scenarios: Vec<Value> = (table.scenarios().iter())
        .map(|s| {
            let o: Vec<Value> = (s.overrides.iter())
                .map(|(n, v)| json!({"name": n, "value": v}))
                .collect();
            let mut v = json!({ "name": s.name, "label": s.label, "overrides": o });
            if let Some(pel) = M::scenario(s.name).ok().and_then(|m| m.initial_pel()) {
                set(&mut v, "published_initial_pel", json!(pel));
            }
            v
        })
        .collect();
    let row = |r: &crate::models::table::ParamInfo| {
        json!({
            "name": r.name, "symbol": r.symbol, "unit": r.unit, "nominal": r.nominal,
            "role": r.role, "domain": r.domain.describe(), "to_model": r.to_model,
            "description": r.description,
        })
    };
    let params: Vec<Value> = table.rows().iter().map(row).collect();
    let derived: Vec<Value> = (table.derived().iter())
        .map(|(n, sym, unit, formula)| json!({"name": n, "symbol": sym, "unit": unit, "formula": formula}))
        .collect();
    let mut v = json!({
        "model": M::NAME,
        "configured": Value::Null,
        "scenarios": scenarios,
        "params": params,
        "derived": derived,
        "states": M::STATE_NAMES.as_slice(),
        "observables": M::scenario(table.scenarios().first().map_or("", |s| s.name))
            .map(|m| m.observable_names())
            .unwrap_or_default(),
    });
    // The lung's earlier name of the table, kept for the scripts that read it.
    // The same rows with `allowed` for `domain` and without `to_model`.
    if M::NAME == "lung" {
        let rows: Vec<Value> = (table.rows().iter().map(row))
            .map(|mut r| {
                if let Some(o) = r.as_object_mut() {
                    o.remove("to_model");
                    if let Some(d) = o.remove("domain") {
                        o.insert("allowed".into(), d);
                    }
                }
                r
            })
            .collect();
        set(&mut v, "parameters", json!(rows));
    }
    v
}
