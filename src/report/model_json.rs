//! The JSON objects of the catalogued models' `--json` outputs (`--model foster|taa`), built
//! once for the command line and the Python package.

use crate::ident::Analysis;
use crate::models::analysis::{Analysed, Fitted, Identified};
use crate::models::breaths::{NAMES, UNITS};
use crate::models::catalogue::{Catalogued, Simulation};
use crate::models::table::ScenarioDef;
use crate::sens::Method;
use serde_json::{Map, Value, json};

fn set(v: &mut Value, key: &str, value: Value) {
    if let Some(o) = v.as_object_mut() {
        o.insert(key.to_string(), value);
    }
}

fn names(params: &[String], positions: &[usize]) -> Vec<String> {
    (positions.iter())
        .filter_map(|&j| params.get(j).cloned())
        .collect()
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

/// Ranking and subset of one Ŝ over `params`.
///
/// ```
/// use nalgebra::DMatrix;
/// let a = neolung::ident::analyse(&DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 2.0]), 1e-3).unwrap();
/// let v = neolung::report::model_json::analysis(&["a".into(), "b".into()], &a);
/// assert_eq!((v["numerical_rank"].as_u64(), v["subset"].as_array().unwrap().len()), (Some(2), 2));
/// ```
pub fn analysis(params: &[String], a: &Analysis) -> Value {
    json!({
        "params": params,
        "composite": a.composite,
        "rank": a.rank,
        "singular_values": a.singular_values,
        "numerical_rank": a.numerical_rank,
        "pivots": names(params, &a.pivots),
        "subset": names(params, &a.subset),
    })
}

/// `sensitivity --json`: one scenario's analysis with its setting.
///
/// ```
/// use neolung::models::analysis::analyse;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::sens::Method;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let r = analyse(&m, &Foster::table().parse_list("Amus,k").unwrap(), &Method::Ad, &Default::default()).unwrap();
/// let s = Foster::table().scenario("treated-cpap0").unwrap();
/// let v = neolung::report::model_json::sensitivity(&m, s, &Method::Ad, &r);
/// assert_eq!((v["model"].as_str(), v["params"][1].as_str()), (Some("foster"), Some("k")));
/// ```
pub fn sensitivity<M: Catalogued<N>, const N: usize>(
    model: &M,
    s: &ScenarioDef,
    method: &Method,
    r: &Analysed,
) -> Value {
    let mut v = analysis(&r.sens.params, &r.analysis);
    set(&mut v, "model", json!(M::NAME));
    set(&mut v, "scenario", json!(s.name));
    set(&mut v, "method", json!(method.name()));
    set(&mut v, "window", json!(model.window()));
    set(&mut v, "outputs", json!(r.sens.outputs));
    set(
        &mut v,
        "solver",
        serde_json::to_value(r.sens.stats).unwrap_or(Value::Null),
    );
    v
}

/// `identify --json`: every scenario's analysis and their combination.
///
/// ```
/// use neolung::models::analysis::identify;
/// use neolung::models::foster::Foster;
/// use neolung::sens::Method;
/// let r = identify::<Foster, 4>(&Method::Ad, &Default::default(), &|| {}).unwrap();
/// let v = neolung::report::model_json::identify("foster", &Method::Ad, &r);
/// assert_eq!(v["scenarios"].as_array().unwrap().len(), 10);
/// ```
pub fn identify(model: &str, method: &Method, r: &Identified) -> Value {
    let (params, c) = (&r.params, &r.combined);
    let scenarios: Vec<Value> = (r.scenarios.iter())
        .map(|(s, a)| {
            let mut v = analysis(params, a);
            set(&mut v, "scenario", json!(s.name));
            v
        })
        .collect();
    json!({
        "model": model,
        "method": method.name(),
        "scenarios": scenarios,
        "combined": {
            "order": names(params, &c.order),
            "average_composite": c.average_composite,
            "average_rank": c.average_rank,
            "chosen_count": c.chosen_count,
            "sensitive": names(params, &c.sensitive),
            "estimated": names(params, &c.estimated),
        },
    })
}

/// `fit --json`: the fit with its model, scenario, Jacobian and sample count.
///
/// ```
/// use neolung::fit::{JacobianKind, Noise};
/// use neolung::models::analysis::{FitData, Start, fit};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// let m = Foster::scenario("treated-cpap4").unwrap();
/// let data = FitData::Pseudo { level: 0.01, noise: Noise::Additive, seed: 2 };
/// let p = Foster::table().parse_list("Amus").unwrap();
/// let f = fit(&m, &p, &data, JacobianKind::Ad, Start::Nominal, &Default::default()).unwrap();
/// let s = Foster::table().scenario("treated-cpap4").unwrap();
/// let v = neolung::report::model_json::fit("foster", s, &f);
/// assert_eq!((v["samples"].as_u64(), v["converged"].as_bool()), (Some(200), Some(true)));
/// ```
pub fn fit(model: &str, s: &ScenarioDef, f: &Fitted) -> Value {
    let mut v = super::json::fit(&f.result);
    set(&mut v, "model", json!(model));
    set(&mut v, "scenario", json!(s.name));
    set(&mut v, "jacobian", json!(f.spec.jacobian.name()));
    set(&mut v, "samples", json!(f.data.t.len()));
    set(&mut v, "start", json!(f.spec.start));
    set(&mut v, "truth_known", json!(f.spec.truth_known));
    v
}

/// `scenarios --model M --json`: the scenarios, the parameter table and the states.
///
/// ```
/// use neolung::models::foster::Foster;
/// let v = neolung::report::model_json::scenarios::<Foster, 4>();
/// assert_eq!(v["params"].as_array().unwrap().len(), 23);
/// ```
pub fn scenarios<M: Catalogued<N>, const N: usize>() -> Value {
    let table = M::table();
    let scenarios: Vec<Value> = (table.scenarios().iter())
        .map(|s| {
            let o: Vec<Value> = (s.overrides.iter())
                .map(|(n, v)| json!({"name": n, "value": v}))
                .collect();
            json!({ "name": s.name, "label": s.label, "overrides": o })
        })
        .collect();
    let params: Vec<Value> = (table.rows().iter())
        .map(|r| {
            json!({
                "name": r.name, "symbol": r.symbol, "unit": r.unit, "nominal": r.nominal,
                "role": r.role, "domain": r.domain.describe(), "to_model": r.to_model,
                "description": r.description,
            })
        })
        .collect();
    json!({
        "model": M::NAME,
        "scenarios": scenarios,
        "params": params,
        "states": M::STATE_NAMES.as_slice(),
        "observables": M::scenario(table.scenarios().first().map_or("", |s| s.name))
            .map(|m| m.observable_names())
            .unwrap_or_default(),
    })
}
