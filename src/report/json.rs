//! The JSON objects of the command line's `--json` outputs, built once here so that the command
//! line and the Python package give the same fields and the same numbers.
// Per-parameter vectors are indexed by the positions of the same analysis's parameters.
#![allow(clippy::indexing_slicing)]

use crate::fit::FitResult;
use crate::fit::profile::{CHI2_1_95, Profile, threshold_label};
use crate::ident::subsets::{Dropped, Subsets};
use crate::models::analysis::{Analysed, Identified};
use crate::models::design::DesignReport;
use crate::models::fitting::Fitted;
use crate::models::lung::params::MU_EST;
use crate::sens::Method;
use serde_json::{Map, Value, json};

/// What a profile interval is, as the outputs state it.
///
/// ```
/// assert!(neolung::report::json::PROFILE_CONVENTION.contains("3.84"));
/// ```
pub const PROFILE_CONVENTION: &str =
    "95 % profile interval: Δ(rᵀr)/σ̂² ≤ χ²₁,₀.₉₅ = 3.84 (ΔNLL = 1.92); null = open (bound reached)";

/// What a profile interval at `threshold` is: [`PROFILE_CONVENTION`] at χ²₁,₀.₉₅, else the
/// simultaneous interval's.
///
/// ```
/// use neolung::fit::profile::{CHI2_1_95, ProfileOptions};
/// use neolung::report::json::{PROFILE_CONVENTION, profile_convention};
/// assert_eq!(profile_convention(CHI2_1_95), PROFILE_CONVENTION);
/// assert!(profile_convention(ProfileOptions::simultaneous().threshold_for(2)).contains("simultaneous"));
/// ```
pub fn profile_convention(threshold: f64) -> String {
    match threshold == CHI2_1_95 {
        true => PROFILE_CONVENTION.to_string(),
        false => format!(
            "95 % simultaneous profile interval: Δ(rᵀr)/σ̂² ≤ {} (ΔNLL = {:.2}); null = open (bound reached)",
            threshold_label(threshold),
            0.5 * threshold
        ),
    }
}

/// The names of `params` at positions `idx`.
///
/// ```
/// assert_eq!(neolung::report::json::names(&["a", "b", "c"], &[2, 0]), ["c", "a"]);
/// ```
pub fn names<P: ToString>(params: &[P], idx: &[usize]) -> Vec<String> {
    idx.iter().map(|&j| params[j].to_string()).collect()
}

/// An object `{name: values(j)}` over `params`.
///
/// ```
/// use serde_json::json;
/// let v = neolung::report::json::by_name(&["a", "b"], |j| json!(j * 10));
/// assert_eq!(v, json!({"a": 0, "b": 10}));
/// ```
pub fn by_name<P: ToString>(params: &[P], values: impl Fn(usize) -> Value) -> Value {
    let mut m = Map::new();
    for (j, p) in params.iter().enumerate() {
        m.insert(p.to_string(), values(j));
    }
    Value::Object(m)
}

/// One fit (`neolung fit --json`, before the caller adds what it knows of the data).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, 0)).unwrap();
/// let r = fit(&Decay, &FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad), &data).unwrap();
/// let v = neolung::report::json::fit(&r);
/// assert_eq!(v["params"][0]["name"], "k");
/// assert_eq!(v["converged"], true);
/// ```
pub fn fit(r: &FitResult) -> Value {
    let detail = match &r.status {
        crate::fit::lm::Status::ModelFailure(m) => Value::String(m.clone()),
        _ => Value::Null,
    };
    json!({
        "params": r.params,
        "converged": r.converged,
        "status": r.status.name(),
        "status_detail": detail,
        "iterations": r.iterations,
        "cost": r.cost,
        "gradient_norm": r.gradient_norm,
        "history": r.history,
        "sigma": r.sigma,
        "dof": r.dof,
        "correlation": r.correlation,
        "condition_number": r.condition_number,
        "warnings": r.warnings,
        "rhs_evals": r.rhs_evals,
        "wall_seconds": r.wall_seconds,
    })
}

/// A robust fit's loss, its name and scale in noise SDs (`None` for least squares, whose JSON
/// has no `loss`).
fn loss(e: &crate::fit::Estimation) -> Option<Value> {
    (e.lm.loss != crate::fit::lm::Loss::Linear)
        .then(|| json!({"name": e.lm.loss.name(), "scale": e.loss_scale}))
}

/// A fit of any model as `fit --json` prints it ([`fit()`] with the scenario, the Jacobian, the
/// LM variant as `solver` and the sample count); a model besides the lung also names itself,
/// the start and whether the truth is known (pseudo-data).
///
/// ```
/// use neolung::fit::Noise;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::fitting::{FitData, fit};
/// use neolung::models::foster::Foster;
/// let m = Foster::scenario("treated-cpap4").unwrap();
/// let data = FitData::Pseudo { level: 0.01, noise: Noise::Additive };
/// let p = Foster::table().parse_list("Amus").unwrap();
/// let f = fit(&m, &p, &data, &Default::default()).unwrap();
/// let v = neolung::report::json::fitted("foster", "treated-cpap4", &f);
/// assert_eq!((v["samples"].as_u64(), v["converged"].as_bool()), (Some(200), Some(true)));
/// assert_eq!((v["model"].as_str(), v["solver"].as_str()), (Some("foster"), Some("scaled")));
/// ```
pub fn fitted(model: &str, scenario: &str, f: &Fitted) -> Value {
    let mut v = fit(&f.result);
    let (spec, lung) = (&f.spec, model == "lung");
    let mut put = |key: &str, value: Value| {
        if let Some(o) = v.as_object_mut() {
            o.insert(key.to_string(), value);
        }
    };
    put("scenario", json!(scenario));
    put("jacobian", json!(spec.jacobian.name()));
    put("solver", json!(spec.lm_variant.name()));
    put("samples", json!(f.data.t.len()));
    if let Some(loss) = loss(spec) {
        put("loss", loss);
    }
    if !lung {
        put("model", json!(model));
        put("start", json!(spec.start));
        put("truth_known", json!(spec.truth_known));
    }
    v
}

/// One profile: its interval, why each side ended, and its points (the other parameters by name).
///
/// ```
/// # use neolung::doc_models::Decay;
/// use neolung::fit::profile::{ProfileOptions, profile};
/// use neolung::fit::{FitSpec, JacobianKind, Noise, fit, pseudo_data, rng};
/// let times: Vec<f64> = (0..=20).map(|i| 0.1 * i as f64).collect();
/// let data = pseudo_data(&Decay, &times, (0.0, 3.0), 0.01, Noise::Additive, &Default::default(), &mut rng(1, 0)).unwrap();
/// let spec = FitSpec::new(&Decay, &[0, 1], JacobianKind::Ad);
/// let r = fit(&Decay, &spec, &data).unwrap();
/// let p = &profile(&Decay, &spec, &data, &r, &[1], &ProfileOptions::default()).unwrap()[0];
/// let v = neolung::report::json::profile(p);
/// assert_eq!(v["name"], "y0");
/// assert!(v["points"][0]["others"]["k"].is_number());
/// ```
pub fn profile(p: &Profile) -> Value {
    let points: Vec<Value> = (p.points.iter())
        .map(|q| {
            let others: Map<String, Value> = (p.others.iter().zip(&q.others))
                .map(|(n, v)| (n.clone(), json!(v)))
                .collect();
            json!({"value": q.value, "cost": q.cost, "others": others})
        })
        .collect();
    json!({
        "name": p.name,
        "estimate": p.estimate,
        "profile_low": p.profile_low,
        "profile_high": p.profile_high,
        "ends": p.ends,
        "better": p.better,
        "threshold": p.threshold,
        "points": points,
    })
}

/// A fit's object with its profiles: `{convention, threshold, profiles, fit}`.
///
/// ```
/// use serde_json::json;
/// let v = neolung::report::json::with_profiles(json!({"cost": 1.0}), &[]);
/// assert_eq!((v["fit"]["cost"].clone(), v["profiles"].clone()), (json!(1.0), json!([])));
/// ```
pub fn with_profiles(fit: Value, profiles: &[Profile]) -> Value {
    let threshold = profiles.first().map_or(CHI2_1_95, |p| p.threshold);
    json!({
        "convention": profile_convention(threshold),
        "threshold": threshold,
        "profiles": profiles.iter().map(profile).collect::<Vec<_>>(),
        "fit": fit,
    })
}

/// `neolung design --json`: `{criterion, designs: [...], ranking: [...]}`, every design with its
/// criteria, relative SEs and correlation by name, and the ranking best first.
///
/// ```
/// use neolung::models::design::{parse, predict_all};
/// use neolung::models::lung::LungModel;
/// use neolung::ident::design::Criterion;
/// use std::path::Path;
/// let c = parse::<LungModel, 4>("c.toml", "params = [\"gamma\", \"k\"]\n[[condition]]\nid = \"a\"\nscenario = \"high-cpap\"\n[[design]]\nname = \"one\"\nconditions = [\"a\"]\n", Path::new(".")).unwrap();
/// let v = neolung::report::json::design(&predict_all(&c, Criterion::D).unwrap());
/// assert_eq!((v["criterion"].as_str(), v["ranking"][0]["name"].as_str()), (Some("d"), Some("one")));
/// assert!(v["designs"][0]["relative_se"]["gamma"].is_number());
/// ```
pub fn design(report: &DesignReport) -> Value {
    let designs = (report.designs.iter())
        .map(|d| {
            let c = &d.criteria;
            let by_name = |v: &[Option<f64>]| -> Map<String, Value> {
                (d.params.iter().zip(v))
                    .map(|(n, x)| (n.clone(), json!(x)))
                    .collect()
            };
            let null_direction = (c.null_direction.as_ref()).map(|n| {
                let v: Vec<Option<f64>> = n.iter().map(|x| Some(*x)).collect();
                by_name(&v)
            });
            json!({
                "name": d.name,
                "conditions": d.conditions,
                "observables": d.observables,
                "sampling": d.sampling,
                "noise": d.noise,
                "samples": d.samples,
                "params": d.params,
                "identifiable": c.identifiable,
                "relative_se": by_name(&c.relative_se),
                "log_det": c.log_det,
                "a_criterion": c.a_criterion,
                "e_criterion": c.e_criterion,
                "condition_number": c.condition_number,
                "max_correlation": c.max_correlation,
                "null_direction": null_direction,
                "fisher": {"params": d.params, "matrix": c.fisher},
            })
        })
        .collect::<Vec<_>>();
    let ranked = report.ranking.iter().filter_map(|&i| report.designs.get(i));
    let ranking = (ranked.enumerate())
        .map(|(rank, d)| {
            json!({
                "rank": rank + 1,
                "name": d.name,
                "criterion": report.criterion.name(),
                "value": report.criterion.value(&d.criteria),
                "identifiable": d.criteria.identifiable,
            })
        })
        .collect::<Vec<_>>();
    json!({"criterion": report.criterion.name(), "designs": designs, "ranking": ranking})
}

/// Which subset methods beside the paper's SVD/QR an identification reports.
///
/// ```
/// let m = neolung::report::json::SubsetMethods { correlation: true, subspace: false };
/// assert!(m.any());
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SubsetMethods {
    /// Structured correlation.
    pub correlation: bool,
    /// The Hessian subspace method.
    pub subspace: bool,
}

impl SubsetMethods {
    /// Whether either is asked for.
    ///
    /// ```
    /// assert!(!neolung::report::json::SubsetMethods::default().any());
    /// ```
    pub fn any(self) -> bool {
        self.correlation || self.subspace
    }

    /// A comma-separated list of `svdqr` (always on), `correlation`, `subspace` or `all`.
    ///
    /// ```
    /// use neolung::report::json::SubsetMethods;
    /// assert_eq!(SubsetMethods::parse("svdqr,subspace").unwrap(), SubsetMethods { correlation: false, subspace: true });
    /// assert!(SubsetMethods::parse("all").unwrap().correlation);
    /// assert_eq!(SubsetMethods::parse("qr").unwrap_err(), "'qr': svdqr, correlation, subspace or all");
    /// ```
    pub fn parse(list: &str) -> Result<SubsetMethods, String> {
        let mut m = SubsetMethods::default();
        for name in list.split(',').map(|n| n.trim().to_ascii_lowercase()) {
            match name.as_str() {
                "" | "svdqr" => {}
                "correlation" => m.correlation = true,
                "subspace" => m.subspace = true,
                "all" => (m.correlation, m.subspace) = (true, true),
                other => return Err(format!("'{other}': svdqr, correlation, subspace or all")),
            }
        }
        Ok(m)
    }
}

/// One scenario's subsets by the methods asked for, over the analysis's parameter names.
///
/// ```
/// use nalgebra::DMatrix;
/// use neolung::ident::{ETA, analyse, subsets};
/// use neolung::report::json::{SubsetMethods, subsets_json};
/// let s = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
/// let r = subsets::all(&s, &analyse(&s, ETA).unwrap(), 0.95, 1000).unwrap();
/// let names = ["a".to_string(), "b".to_string()];
/// let v = subsets_json(&names, "one", &r, SubsetMethods { correlation: true, subspace: false });
/// assert_eq!((v["svdqr"].as_array().unwrap().len(), v["subspace"].is_null()), (2, true));
/// ```
pub fn subsets_json(
    params: &[String],
    scenario: &str,
    s: &Subsets,
    methods: SubsetMethods,
) -> Value {
    let mut v = json!({ "scenario": scenario, "svdqr": names(params, &s.svdqr) });
    let Some(o) = v.as_object_mut() else {
        return v;
    };
    if methods.correlation {
        let c = json!({
            "subset": names(params, &s.correlation.subset),
            "dropped": dropped_json(params, &s.correlation.dropped),
            "max_correlation": s.correlation.max_correlation,
        });
        o.insert("correlation".into(), c);
    }
    if methods.subspace {
        let sub = json!({
            "subset": names(params, &s.subspace.subset),
            "largest_angle_degrees": s.subspace.largest_angle_degrees,
            "search": s.subspace.search,
            "evaluated": s.subspace.evaluated,
        });
        o.insert("subspace".into(), sub);
    }
    v
}

/// The correlation method's dropped parameters, by name, with why.
fn dropped_json(params: &[String], dropped: &[Dropped]) -> Vec<Value> {
    let name = |j: usize| params.get(j).map_or(j.to_string(), ToString::to_string);
    (dropped.iter())
        .map(|d| match d {
            Dropped::RankDeficient { param, sigma_ratio } => {
                json!({"param": name(*param), "reason": "rank-deficient", "sigma_ratio": sigma_ratio})
            }
            Dropped::Correlated { param, with, correlation } => {
                json!({"param": name(*param), "reason": "correlated", "with": name(*with), "correlation": correlation})
            }
        })
        .collect()
}

/// Sets what a model other than the seed lung adds to an object: its name (the lung's
/// outputs, older than the other models, never carried one).
fn with_model(v: &mut Value, model: &str) {
    if model != "lung"
        && let Some(o) = v.as_object_mut()
    {
        o.insert("model".into(), json!(model));
    }
}

/// `neolung sensitivity --json` of one scenario: the ranking, singular values and SVD/QR
/// subset of Ŝ by parameter name, and the solver's statistics. A model other than the lung
/// adds its name, its analysis window and the outputs Ŝ stacks.
///
/// ```
/// use neolung::models::analysis::analyse;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::sens::Method;
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let r = analyse(&m, &Foster::table().parse_list("Amus,k").unwrap(), &Method::Ad, &Default::default()).unwrap();
/// let v = neolung::report::json::sensitivity("foster", "treated-cpap0", &Method::Ad, &r, m.window());
/// assert_eq!((v["model"].as_str(), v["params"][1].as_str()), (Some("foster"), Some("k")));
/// assert!(v["composite"]["Amus"].is_number());
/// ```
pub fn sensitivity(
    model: &str,
    scenario: &str,
    method: &Method,
    r: &Analysed,
    window: (f64, f64),
) -> Value {
    let (an, params) = (&r.analysis, &r.sens.params);
    let mut solver = serde_json::to_value(r.sens.stats).unwrap_or(Value::Null);
    if let Some(o) = solver.as_object_mut() {
        o.insert("wall_seconds".into(), json!(r.sens.wall_seconds));
    }
    let mut v = json!({
        "scenario": scenario,
        "method": method.name(),
        "params": params,
        "composite": by_name(params, |j| json!(an.composite[j])),
        "rank": by_name(params, |j| json!(an.rank[j])),
        "singular_values": an.singular_values,
        "numerical_rank": an.numerical_rank,
        "subset": names(params, &an.subset),
        "solver": solver,
    });
    if model != "lung"
        && let Some(o) = v.as_object_mut()
    {
        o.insert("window".into(), json!(window));
        o.insert("outputs".into(), json!(r.sens.outputs));
    }
    with_model(&mut v, model);
    v
}

/// `neolung identify --json`: each scenario's ranking and subsets over the model's analysed
/// parameters, combined into μ_sens and μ_est; the seed lung's beside the paper's μ_est, any
/// other model's with its name.
///
/// ```
/// use neolung::models::analysis::identify;
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::report::json::SubsetMethods;
/// use neolung::sens::Method;
/// let two = Foster::table().scenario_list("treated-cpap0,treated-cpap8").unwrap();
/// let r = identify::<Foster, 4>(&two, &Method::Ad, &Default::default(), &|| {}).unwrap();
/// let v = neolung::report::json::identify("foster", &Method::Ad, &r, &[], SubsetMethods::default());
/// assert_eq!((v["scenarios"].as_array().unwrap().len(), v["model"].as_str()), (2, Some("foster")));
/// ```
pub fn identify(
    model: &str,
    method: &Method,
    r: &Identified,
    subsets: &[Subsets],
    methods: SubsetMethods,
) -> Value {
    let (params, c) = (&r.params, &r.combined);
    let scenarios: Vec<Value> = (r.scenarios.iter())
        .map(|(s, a)| {
            let a = &a.analysis;
            json!({
                "scenario": s.name,
                "rank": by_name(params, |j| json!(a.rank[j])),
                "composite": by_name(params, |j| json!(a.composite[j])),
                "subset": names(params, &a.subset),
                "numerical_rank": a.numerical_rank,
                "singular_values": a.singular_values,
            })
        })
        .collect();
    let subsets: Vec<Value> = (subsets.iter().zip(&r.scenarios))
        .map(|(x, (s, _))| subsets_json(params, s.name, x, methods))
        .collect();
    let mut v = json!({
        "method": method.name(),
        "params": params,
        "scenarios": scenarios,
        "subsets": subsets,
        "average_rank": by_name(params, |j| json!(c.average_rank[j])),
        "average_composite": by_name(params, |j| json!(c.average_composite[j])),
        "chosen_count": by_name(params, |j| json!(c.chosen_count[j])),
        "order": names(params, &c.order),
        "gaps_after": c.gaps,
        "mu_sens": names(params, &c.sensitive),
        "mu_est": names(params, &c.estimated),
    });
    if model == "lung"
        && let Some(o) = v.as_object_mut()
    {
        o.insert("paper_mu_est".into(), json!(MU_EST.map(|p| p.name())));
    }
    with_model(&mut v, model);
    v
}

/// The JSON of a breath-by-breath fit (`fit --breathing … --json`): [`fit`]'s object of the
/// shared mechanics, then `model` (other than the lung), `scenario`, the Jacobian and
/// least-squares method, the samples and parameters fitted, the observables and `breathing`.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::fit::{JacobianKind, LmVariant};
/// use neolung::models::catalogue::Catalogued;
/// use neolung::models::foster::Foster;
/// use neolung::models::recording::{BreathingOptions, Source, fit_recording, synthesize};
/// let m = Foster::scenario("treated-cpap0").unwrap();
/// let onsets = vec![-0.3, 0.7, 1.8, 2.7, 3.9, 4.9];
/// let p = Pattern::new(Waveform::Sine, onsets, vec![1.85, 1.7, 2.0, 1.8, 1.9], 0.4).unwrap();
/// let rec = synthesize(&m, &p, (0.0, 5.0), 0.01, 0.01, &["flow", "ppl"], 1).unwrap();
/// let opts = BreathingOptions::new(Source::detect(), Waveform::Sine, vec![Foster::fittable("Rum").unwrap()]);
/// let fit = fit_recording(&m, &rec, &opts).unwrap();
/// let v = neolung::report::json::breathing_fit(&fit, "foster", "treated-cpap0", JacobianKind::Ad, LmVariant::Scaled);
/// assert_eq!((v["model"].as_str(), v["observables"][1].as_str()), (Some("foster"), Some("Ppl")));
/// ```
pub fn breathing_fit<Mo: crate::model::ParametricModel<N>, const N: usize>(
    f: &crate::models::recording::RecordingFit<Mo>,
    model: &str,
    scenario: &str,
    jacobian: crate::fit::JacobianKind,
    method: crate::fit::LmVariant,
) -> Value {
    let mut v = fit(&f.reported_result());
    if let Some(o) = v.as_object_mut() {
        if model != "lung" {
            o.insert("model".into(), json!(model));
        }
        o.insert("scenario".into(), json!(scenario));
        o.insert("jacobian".into(), json!(jacobian.name()));
        o.insert("solver".into(), json!(method.name()));
        o.insert("samples".into(), json!(f.observations.t.len()));
        if let Some(loss) = loss(&f.spec) {
            o.insert("loss".into(), loss);
        }
        o.insert("fitted_parameters".into(), json!(f.result.params.len()));
        o.insert("observables".into(), json!(f.model.observable_names()));
        let breathing = serde_json::to_value(&f.breathing).unwrap_or(Value::Null);
        o.insert("breathing".into(), breathing);
    }
    v
}

/// The JSON of a problem's joint fit (`fit --problem FILE --json`): the mechanics' fit, the
/// problem file, the model (other than the lung), the Jacobian and method, how many
/// parameters were fitted in all, and each condition's part.
///
/// ```
/// use neolung::models::problem::{AnyProblem, ProblemOptions};
/// let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/problem/two-conditions.toml"));
/// let fit = AnyProblem::read(path).unwrap().fit(&ProblemOptions::default()).unwrap();
/// let v = neolung::report::json::problem_fit(&fit, path);
/// // 5 shared, A_mus of each condition, and each recorded volume's offset and drift.
/// assert_eq!((v["conditions"][1]["id"].as_str(), v["fitted_parameters"].as_u64()), (Some("cpap"), Some(11)));
/// assert!(v.get("model").is_none()); // the lung's, as before models were named
/// ```
pub fn problem_fit(f: &crate::models::problem::ProblemFit, path: &std::path::Path) -> Value {
    let mut v = fit(&f.reported_result());
    if let Some(o) = v.as_object_mut() {
        o.insert("problem".into(), json!(path.display().to_string()));
        if f.model != "lung" {
            o.insert("model".into(), json!(f.model));
        }
        o.insert("jacobian".into(), json!(f.jacobian.name()));
        o.insert("solver".into(), json!(f.method.name()));
        o.insert("fitted_parameters".into(), json!(f.result.params.len()));
        let conditions = serde_json::to_value(&f.conditions).unwrap_or(Value::Null);
        o.insert("conditions".into(), conditions);
    }
    v
}
