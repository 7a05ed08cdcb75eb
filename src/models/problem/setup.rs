//! Each condition of a problem set up for the joint fit (its model, data and local
//! specification), the joint fit's columns and its specification.

use super::{Problem, ProblemCondition, ProblemError, ProblemOptions, column_name};
use crate::data::Needs;
use crate::data::exclude::Exclusions;
use crate::fit::baseline::Term;
use crate::fit::joint::JointSpec;
use crate::fit::{FitError, FitSpec, Observations};
use crate::model::{Dispatch, Either, Observing, ParametricModel, StateCount};
use crate::models::breathed::Breathable;
use crate::models::fitting::volume_baseline;
use crate::models::recording::{self, Prepared, RecordingModel};
use crate::models::waveform_choice::{WaveformTrial, fit_recording_auto};

/// A condition's model: `M` breathing regularly, or a recorded pattern; either observing the
/// signals its recording holds.
pub(super) type ConditionModel<M, const N: usize> = Either<Observing<M>, RecordingModel<M, N>>;

/// One condition set up for the joint fit.
pub(super) struct Setup<M: Breathable<N>, const N: usize> {
    pub(super) model: ConditionModel<M, N>,
    pub(super) observations: Observations,
    /// The condition's own fit specification (start values, bounds, positions).
    local: FitSpec,
    /// Which of the local parameters are its own (per-condition or breathing): their names.
    own: Vec<Option<String>>,
    /// Its baseline terms' column names (each its own).
    baseline: Vec<String>,
    pub(super) prepared: Option<Prepared<RecordingModel<M, N>>>,
    /// With `waveform = "auto"`, each waveform's fit of the condition alone.
    pub(super) waveforms: Vec<WaveformTrial>,
}

pub(super) fn setup<M: Breathable<N>, const N: usize>(
    problem: &Problem<M>,
    c: &ProblemCondition<M>,
    options: &ProblemOptions,
) -> Result<Setup<M, N>, ProblemError>
where
    StateCount<N>: Dispatch,
{
    let named = |e: FitError| FitError::Condition {
        id: c.id.clone(),
        source: Box::new(e),
    };
    let mechanics: Vec<usize> = (problem.shared.iter().chain(&problem.per_condition))
        .map(|p| p.0)
        .collect();
    let own_of = |position: usize| {
        (problem.per_condition.iter())
            .find(|p| p.0 == position)
            .map(|p| column_name(&p.1, &c.id))
    };
    if let Some(opts) = &c.breathing {
        let mut opts = opts.clone();
        opts.shared = mechanics.clone();
        opts.jacobian = problem.jacobian;
        opts.lm_variant = problem.method;
        opts.integrator = options.solver.clone();
        opts.exclude = c.exclude.clone();
        opts.volume_baseline = c.volume_baseline;
        let rec = match c.window {
            Some(w) => c.recording.window(
                &c.source,
                w,
                Needs {
                    samples: 1,
                    span: 0.0,
                },
            )?,
            None => c.recording.clone(),
        };
        let waveforms = match c.waveform_auto {
            true => choose_waveform(&c.model, &rec, &mut opts).map_err(named)?,
            false => Vec::new(),
        };
        let prepared = recording::prepare(&c.model, &rec, &opts).map_err(named)?;
        let names = prepared.model.parameter_names();
        let own = (prepared.spec.fitted.iter().enumerate())
            .map(|(k, &pos)| match mechanics.get(k) {
                Some(&position) => own_of(position),
                None => Some(column_name(&names[pos], &c.id)),
            })
            .collect();
        return Ok(Setup {
            baseline: baseline_names(&prepared.spec, &c.id),
            model: Either::B(prepared.model.clone()),
            observations: prepared.observations.clone(),
            local: prepared.spec.clone(),
            own,
            prepared: Some(prepared),
            waveforms,
        });
    }
    let window = c.window.unwrap_or_else(|| c.model.window());
    let needs = Needs {
        samples: 1,
        span: c.model.period(),
    };
    let ex = Exclusions::of(c.exclude.clone(), &c.recording).map_err(|e| named(e.into()))?;
    let data = c.recording.without(&ex).window(&c.source, window, needs)?;
    let observed = data.observed_by(&c.source, M::RECORDABLE, &[])?;
    let model = (c.model.clone().observing(&observed.keep)).map_err(|e| named(e.into()))?;
    let mut local = FitSpec::new(&model, &mechanics, problem.jacobian);
    local.truth_known = false;
    local.lm_variant = problem.method;
    local.integrator = options.solver.clone();
    let terms = volume_baseline(&model, c.volume_baseline, &observed.observations.t);
    local.add_baseline(terms, &observed.observations);
    Ok(Setup {
        baseline: baseline_names(&local, &c.id),
        model: Either::A(model),
        observations: observed.observations,
        own: mechanics.iter().map(|&p| own_of(p)).collect(),
        local,
        prepared: None,
        waveforms: Vec::new(),
    })
}

/// The waveform of least BIC for a condition's recording fitted alone (as `--waveform auto`
/// fits it), set in `opts`; each waveform's fit.
fn choose_waveform<M: Breathable<N>, const N: usize>(
    model: &M,
    rec: &crate::data::Recording,
    opts: &mut recording::BreathingOptions,
) -> Result<Vec<WaveformTrial>, FitError>
where
    StateCount<N>: Dispatch,
{
    let auto = fit_recording_auto(model, rec, opts)?;
    opts.waveform = auto.breathing.waveform;
    Ok(auto.breathing.waveforms)
}

/// A condition's baseline terms as columns: `NAME@ID`.
fn baseline_names(local: &FitSpec, id: &str) -> Vec<String> {
    (local.baseline.iter())
        .map(|t| column_name(&t.name, id))
        .collect()
}

/// The joint fit's column names, each condition's map (position, column) into them, and each
/// condition's baseline terms with their columns.
pub(super) type Columns = (
    Vec<String>,
    Vec<Vec<(usize, usize)>>,
    Vec<Vec<(Term, usize)>>,
);

/// The columns of the joint fit, each condition's map into them, and each condition's
/// baseline terms with their columns.
pub(super) fn columns<M: Breathable<N>, const N: usize>(
    problem: &Problem<M>,
    setups: &[Setup<M, N>],
) -> Columns {
    let mut names: Vec<String> = problem.shared.iter().map(|p| p.1.clone()).collect();
    let mut maps = Vec::with_capacity(setups.len());
    let mut baselines = Vec::with_capacity(setups.len());
    for s in setups {
        let mut map = Vec::with_capacity(s.local.fitted.len());
        for (k, &position) in s.local.fitted.iter().enumerate() {
            let column = match &s.own[k] {
                None => k, // a shared parameter: the setups list the shared ones first, in order
                Some(name) => {
                    names.push(name.clone());
                    names.len() - 1
                }
            };
            map.push((position, column));
        }
        maps.push(map);
        let terms = (s.local.baseline.iter().zip(&s.baseline)).map(|(term, name)| {
            names.push(name.clone());
            (term.clone(), names.len() - 1)
        });
        baselines.push(terms.collect());
    }
    (names, maps, baselines)
}

/// The joint specification: each column's start and bounds from the first condition that fits
/// it, then the file's `[start]` and `[bounds]`.
pub(super) fn joint_spec<M: Breathable<N>, const N: usize>(
    problem: &Problem<M>,
    setups: &[Setup<M, N>],
    names: Vec<String>,
    maps: &[Vec<(usize, usize)>],
    baselines: &[Vec<(Term, usize)>],
) -> Result<JointSpec, ProblemError> {
    let Some(first) = setups.first() else {
        return Err(super::invalid(&problem.file, "no conditions".into()));
    };
    let width = names.len();
    let mut spec = JointSpec::new(names, vec![f64::NAN; width], &first.local);
    let mut seen = vec![false; width];
    for ((s, map), baseline) in setups.iter().zip(maps).zip(baselines) {
        let columns = map.iter().map(|m| m.1).chain(baseline.iter().map(|b| b.1));
        for (k, column) in columns.enumerate() {
            if !seen[column] {
                seen[column] = true;
                spec.start[column] = s.local.start[k];
                spec.lower[column] = s.local.lower[k];
                spec.upper[column] = s.local.upper[k];
            }
        }
    }
    for (name, &v) in &problem.start {
        if let Some(k) = spec.names.iter().position(|n| n == name) {
            spec.start[k] = v;
            let [lo, hi] = if v >= 0.0 {
                [0.5 * v, 2.0 * v]
            } else {
                [2.0 * v, 0.5 * v]
            };
            (spec.lower[k], spec.upper[k]) = (lo, hi);
        }
    }
    for (name, &[lo, hi]) in &problem.bounds {
        if let Some(k) = spec.names.iter().position(|n| n == name) {
            let start = spec.start[k];
            if !(lo <= start && start <= hi) {
                return Err(super::invalid(
                    &problem.file,
                    format!("bounds [{lo}, {hi}] of {name} do not contain its start {start}"),
                ));
            }
            (spec.lower[k], spec.upper[k]) = (lo, hi);
        }
    }
    spec.truth = spec.start.clone();
    Ok(spec)
}
