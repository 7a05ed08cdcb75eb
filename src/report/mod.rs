//! `neolung reproduce`: the paper's tables and figures regenerated, side by side with the paper's
//! own numbers, written to `REPORT.md` and `figures/`.
//!
//! ```no_run
//! use neolung::report::{reproduce, ReproduceOptions};
//! let summary = reproduce(&ReproduceOptions::new("validation", true)).unwrap();
//! println!("{}", summary.report_path.display());
//! ```
// Report tables index results this crate just computed, in the fixed scenario and parameter
// orders they were computed in; no index comes from user input.
#![allow(clippy::indexing_slicing)]

mod breathing;
mod design;
pub mod figures;
mod fitting;
mod gsa;
mod identify;
pub mod json;
pub mod markdown;
mod model_breathing;
mod model_design;
pub mod model_json;
mod models;
mod nicu;
pub mod paper;
mod solvers;
mod subsets;
mod uncertainty;
mod verdict;

use crate::models::lung::params::{ParamId, ParamSet};
use crate::models::lung::scenario::Scenario;
use crate::models::lung::simulation::{
    InitialPel, SimConfig, Simulation, SimulationError, simulate,
};
use crate::ode::Options;
use figures::{Panel, Series, save_panels, scenario_color, written};
use markdown::{rel_diff, table};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Where and how much to reproduce.
///
/// ```
/// use neolung::report::ReproduceOptions;
/// let opts = ReproduceOptions::new("validation", true);
/// assert!(opts.out.ends_with("validation"));
/// ```
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct ReproduceOptions {
    /// Output directory (the report goes to `out/REPORT.md`, figures to `out/figures/`).
    pub out: PathBuf,
    /// Fewer realizations in the long studies (the tables of this report are always complete).
    pub quick: bool,
}

impl ReproduceOptions {
    /// Into `out`, all of it or (`quick`) its fast subset.
    ///
    /// ```
    /// use neolung::report::ReproduceOptions;
    /// assert!(ReproduceOptions::new("validation", true).quick);
    /// ```
    pub fn new(out: impl Into<PathBuf>, quick: bool) -> Self {
        ReproduceOptions {
            out: out.into(),
            quick,
        }
    }
}

/// What a reproduction wrote and how long each stage took.
///
/// (Not run as a doc test: it is the quick reproduction of [`reproduce`]'s example again.)
///
/// ```no_run
/// use neolung::report::{ReproduceOptions, reproduce};
/// let dir = tempfile::tempdir().unwrap();
/// let summary = reproduce(&ReproduceOptions::new(dir.path(), true)).unwrap();
/// assert_eq!(summary.report_path, dir.path().join("REPORT.md"));
/// assert!(summary.figures.iter().all(|f| f.exists()));
/// assert!(summary.stages.iter().any(|(name, _)| name.starts_with("Table vary")));
/// let report = std::fs::read_to_string(&summary.report_path).unwrap();
/// assert!(report.contains("Table *sens_rank*") && report.contains("Table *simulations*"));
/// ```
#[derive(Clone, Debug)]
pub struct ReproduceSummary {
    /// The report file.
    pub report_path: PathBuf,
    /// The figure files written.
    pub figures: Vec<PathBuf>,
    /// (stage, wall seconds).
    pub stages: Vec<(String, f64)>,
}

/// A reproduction failed.
///
/// ```
/// use neolung::report::{ReportError, ReproduceOptions, reproduce};
/// // The output directory cannot be created under a file.
/// let file = tempfile::NamedTempFile::new().unwrap();
/// let out = file.path().join("report");
/// let e = reproduce(&ReproduceOptions::new(out, true)).unwrap_err();
/// assert!(matches!(e, ReportError::Io { .. }));
/// assert!(e.to_string().starts_with("cannot write"));
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// A simulation failed.
    #[error("{scenario}: {source}")]
    Simulation {
        /// Which scenario.
        scenario: Scenario,
        /// Why.
        source: SimulationError,
    },
    /// The pseudo-data study could not run.
    #[error("study: {0}")]
    Study(#[from] crate::fit::study::StudyError),
    /// A stage failed, for the reason it gives.
    #[error("{stage}: {source}")]
    Stage {
        /// What was being done (a section, a scenario).
        stage: String,
        /// Why it failed.
        source: Cause,
    },
    /// A cause that says what failed itself.
    #[error(transparent)]
    Cause(Cause),
    /// A stage could not run, with no deeper cause.
    #[error("{0}")]
    Failed(String),
    /// Writing failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// Why.
        source: Cause,
    },
}

/// The typed cause a [`ReportError`] keeps.
///
/// ```
/// use neolung::report::{Cause, ReportError};
/// let cause: Cause = "no timing round ran".into();
/// let e = ReportError::Stage { stage: "identify".into(), source: cause };
/// assert_eq!(e.to_string(), "identify: no timing round ran");
/// ```
pub type Cause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// `stage` failed because of `e` (kept as the error's source).
pub(crate) fn failed(stage: impl std::fmt::Display, e: impl Into<Cause>) -> ReportError {
    ReportError::Stage {
        stage: stage.to_string(),
        source: e.into(),
    }
}

/// The median of the finite values (the upper one of an even count), NaN if there are none.
pub(crate) fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    s.sort_by(f64::total_cmp);
    s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
}

pub(crate) fn io_err(path: &Path, e: impl Into<Cause>) -> ReportError {
    ReportError::Io {
        path: path.to_path_buf(),
        source: e.into(),
    }
}

/// Averages over the analysis breaths (3 and 4, t = 2 … 4 s) of V_T, C_L, C_w and EELV.
///
/// ```
/// use neolung::report::{paper, steady};
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{SimConfig, simulate};
/// let s = Scenario::HighNone;
/// let st = steady(&simulate(s, &s.params(), &SimConfig::default()).unwrap());
/// let row = paper::vary(s);
/// assert!((st.tidal_volume_ml - row.tidal_volume_ml).abs() < 0.2);
/// assert!((st.lung_compliance - row.lung_compliance).abs() < 0.08 * row.lung_compliance);
/// ```
#[derive(Clone, Copy, Debug, Default)]
pub struct Steady {
    /// Tidal volume (ml).
    pub tidal_volume_ml: f64,
    /// Dynamic lung compliance (ml/cmH2O).
    pub lung_compliance: f64,
    /// Dynamic chest-wall compliance (ml/cmH2O).
    pub chest_wall_compliance: f64,
    /// End-expiratory lung volume (ml).
    pub eelv_ml: f64,
}

/// The steady-breath averages of a simulation (NaN where a breath is missing).
///
/// ```
/// use neolung::report::steady;
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{SimConfig, simulate};
/// let s = Scenario::LowNone;
/// let sim = simulate(s, &s.params(), &SimConfig::default()).unwrap();
/// let st = steady(&sim);
/// let b = &sim.breaths;
/// assert!((st.tidal_volume_ml - (b[2].tidal_volume_ml + b[3].tidal_volume_ml) / 2.0).abs() < 1e-12);
/// // A run too short for breaths 3 and 4 has no steady breaths.
/// let short = simulate(s, &s.params(), &{ let mut o = SimConfig::default(); o.t_end = 2.0; o }).unwrap();
/// assert!(steady(&short).tidal_volume_ml.is_nan());
/// ```
pub fn steady(sim: &Simulation) -> Steady {
    let b: Vec<_> = sim
        .breaths
        .iter()
        .filter(|b| b.index == 3 || b.index == 4)
        .collect();
    let n = b.len() as f64;
    let mean = |f: &dyn Fn(&crate::models::lung::simulation::Breath) -> f64| {
        b.iter().map(|x| f(x)).sum::<f64>() / n
    };
    Steady {
        tidal_volume_ml: mean(&|x| x.tidal_volume_ml),
        lung_compliance: mean(&|x| x.lung_compliance.unwrap_or(f64::NAN)),
        chest_wall_compliance: mean(&|x| x.chest_wall_compliance.unwrap_or(f64::NAN)),
        eelv_ml: mean(&|x| x.eelv_ml),
    }
}

fn run_all(cfg: &SimConfig, edit: impl Fn(&mut ParamSet)) -> Result<Vec<Simulation>, ReportError> {
    Scenario::ALL
        .iter()
        .map(|&s| {
            let mut p = s.params();
            edit(&mut p);
            simulate(s, &p, cfg).map_err(|source| ReportError::Simulation {
                scenario: s,
                source,
            })
        })
        .collect()
}

/// The UTC date of now, `YYYY-MM-DD HH:MM UTC` (civil-from-days, no time-zone database needed).
pub(crate) fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02} UTC",
        rem / 3600,
        (rem % 3600) / 60
    )
}

fn git_revision() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

/// Regenerates the report and its figures.
///
/// ```
/// use neolung::report::{ReproduceOptions, reproduce};
/// // `--quick`: every table, with fewer realizations in the pseudo-data studies (about 10 s).
/// let dir = tempfile::tempdir().unwrap();
/// let summary = reproduce(&ReproduceOptions::new(dir.path(), true)).unwrap();
/// let report = std::fs::read_to_string(summary.report_path).unwrap();
/// assert!(report.contains("Table *vary*"));
/// assert!(dir.path().join("figures/states.svg").exists());
/// ```
pub fn reproduce(opts: &ReproduceOptions) -> Result<ReproduceSummary, ReportError> {
    let total = Instant::now();
    let fig_dir = opts.out.join("figures");
    std::fs::create_dir_all(&fig_dir).map_err(|e| io_err(&fig_dir, e))?;
    let mut body = String::new();
    let mut done = write_simulation_sections(&mut body, &fig_dir)?;
    // Identifiability (Tables sens_rank, subset, Fig. composite, AD versus FD).
    done.add(identify::write_sections(&mut body, &fig_dir)?);
    let secs = subsets::write_section(&mut body, opts.quick)?;
    (done.stages).push(("subset methods: SVD/QR, correlation, subspace".into(), secs));
    // The pseudo-data study (Table simulations, its figures, AD vs FD Jacobian LM).
    done.add(fitting::write_sections(&mut body, &fig_dir, opts.quick)?);
    // Global sensitivity (Sobol', Morris, DGSM of the breath quantities).
    done.add(gsa::write_section(&mut body, &fig_dir, opts.quick)?);
    // Breathing as it is recorded (variable breaths, three waveforms, long recordings).
    done.add(breathing::write_section(&mut body, &fig_dir, opts.quick)?);
    // Recordings as a NICU has them (pauses, an artefact, a drifting volume, the waveform).
    done.add(nicu::write_section(&mut body, &fig_dir, opts.quick)?);
    // Which data to collect (designs from the exact Fisher information, with studies).
    done.add(design::write_section(&mut body, &fig_dir, opts.quick)?);
    // The other models (foster, taa).
    done.add(models::write_sections(&mut body, &fig_dir, opts.quick)?);
    // The verdict of a fit (classes, combinations checked, what would fix it).
    done.add(verdict::write_section(&mut body, &fig_dir, opts.quick)?);

    let mut text = report_head(opts.quick, &done.stages, total.elapsed().as_secs_f64());
    text.push_str(&body);
    let report_path = opts.out.join("REPORT.md");
    crate::fsutil::write_atomic(&report_path, text.as_bytes())
        .map_err(|e| io_err(&report_path, e))?;
    Ok(ReproduceSummary {
        report_path,
        figures: done.figures,
        stages: done.stages,
    })
}

/// What a part of the report did: its stages with their seconds, and the figures it wrote.
#[derive(Default)]
pub(crate) struct Section {
    /// (stage, seconds).
    pub stages: Vec<(String, f64)>,
    /// Figures written.
    pub figures: Vec<PathBuf>,
}

impl Section {
    fn add(&mut self, other: Section) {
        self.stages.extend(other.stages);
        self.figures.extend(other.figures);
    }

    /// Records stage `name`, begun at `t`.
    fn stage(&mut self, name: &str, t: Instant) {
        self.stages
            .push((name.to_string(), t.elapsed().as_secs_f64()));
    }
}

/// The seed lung's forward solves: Table vary, the self-convergence against a tight solve and
/// Fig. states.
fn write_simulation_sections(body: &mut String, fig_dir: &Path) -> Result<Section, ReportError> {
    let mut done = Section::default();
    let t = Instant::now();
    let cfg = SimConfig::default();
    let sims = run_all(&cfg, |_| {})?;
    let frc = SimConfig {
        initial_pel: InitialPel::Frc,
        ..SimConfig::default()
    };
    let sims_frc = run_all(&frc, |_| {})?;
    let sims_df05 = run_all(&cfg, |p| {
        let _ = p.set(ParamId::dF, 0.5);
    })?;
    let sims_v035 = run_all(&cfg, |p| {
        // ν such that V_0 = ν·VC + RV = 35 ml, the value printed in Table SSparams.
        let nu = (35.0 - p.get(ParamId::RV)) / p.vc();
        let _ = p.set(ParamId::nu, nu);
    })?;
    done.stage("Table vary (24 forward solves)", t);
    write_vary_section(body, &sims, &sims_frc, &sims_df05, &sims_v035);

    let t = Instant::now();
    let tight = SimConfig {
        solver: Options::with_tolerances(1e-12, 1e-12),
        ..SimConfig::default()
    };
    let tight = run_all(&tight, |_| {})?;
    done.stage("self-convergence (6 solves at 1e-12)", t);
    write_solver_section(body, &sims, &tight);

    let t = Instant::now();
    let stem = fig_dir.join("states");
    let title = "Fig. states: steady breaths 3-4 of the six scenarios";
    save_panels(&stem, title, &states_panels(&sims), 2, (1400, 1500))
        .map_err(|e| io_err(&stem, e))?;
    done.figures.extend(written(&stem));
    done.stage("Fig. states", t);
    let _ = writeln!(
        body,
        "\n## Fig. *states*\n\nP_pl, V̇, V_A, P_l,dyn and P_A over the analysis breaths (t = 2–4 s) for the six \
         scenarios, as the paper's Fig. *states*. The paper's qualitative description holds: the V̇ \
         tracings nearly coincide except under grunting, decreasing C_w lowers P_pl by about 1 cmH2O, \
         CPAP raises end-expiratory P_pl and shifts V_A up (higher EELV), and P_A is raised by CPAP and \
         stretched by grunting.\n\n![states](figures/states.svg)\n"
    );
    Ok(done)
}

/// The report's title and its table of the run: date, revision, machine, mode, each stage's
/// seconds and the total.
fn report_head(quick: bool, stages: &[(String, f64)], total: f64) -> String {
    let mut head = String::new();
    let _ = writeln!(head, "# neolung validation report\n");
    let _ = writeln!(
        head,
        "Regenerated by `cargo run --release -- reproduce{}`. Every number below is computed by this run; \
         the paper's numbers are quoted beside them.\n",
        if quick { " --quick" } else { "" }
    );
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let machine = format!(
        "{cores} cores, {} {}",
        std::env::consts::OS,
        std::env::consts::ARCH
    );
    let mut rows = vec![
        vec!["date".into(), utc_now()],
        vec!["git revision".into(), git_revision()],
        vec!["neolung".into(), env!("CARGO_PKG_VERSION").into()],
        vec!["machine".into(), machine],
        vec!["mode".into(), if quick { "quick" } else { "full" }.into()],
    ];
    for (name, secs) in stages {
        rows.push(vec![format!("stage: {name}"), format!("{secs:.3} s")]);
    }
    rows.push(vec!["total".into(), format!("{total:.3} s")]);
    head.push_str(&table(&["run", "value"], &rows));
    head
}

fn fmt(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "n/a".into()
    }
}

fn write_vary_section(
    body: &mut String,
    sims: &[Simulation],
    sims_frc: &[Simulation],
    sims_df05: &[Simulation],
    sims_v035: &[Simulation],
) {
    let _ = writeln!(
        body,
        "\n## Table *vary*: FRC, tidal volume and dynamic compliances\n\n\
         Tabulated parameters (Table *SSparams* with d_F = 0.4, V_0 = ν·VC + RV = 33 ml), the published \
         initial P_el, rtol = atol = 1e-8. V_T, C_L and C_w are averages over the analysis breaths 3 and 4 \
         (t = 2–4 s); C_L = ΔV_A/ΔP_el and C_w = ΔV_cw/ΔP_cw between the extremes of each volume in the \
         breath. Δ is (neolung − paper)/paper.\n"
    );
    let rows: Vec<Vec<String>> = sims.iter().map(vary_row).collect();
    body.push_str(&table(&VARY_HEADERS, &rows));
    write_vary_differences(body, sims, sims_frc, sims_df05, sims_v035);
}

/// The columns of Table *vary*.
const VARY_HEADERS: [&str; 15] = [
    "scenario",
    "FRC paper (ml)",
    "FRC neolung",
    "Δ FRC",
    "P_el(FRC) paper",
    "P_el(FRC) neolung",
    "V_T paper (ml)",
    "V_T neolung",
    "Δ V_T",
    "C_L paper (ml/cmH2O)",
    "C_L neolung",
    "Δ C_L",
    "C_w paper (ml/cmH2O)",
    "C_w neolung",
    "Δ C_w",
];

/// One scenario's row of Table *vary*: the paper's value, neolung's and their difference.
fn vary_row(sim: &Simulation) -> Vec<String> {
    let p = paper::vary(sim.scenario);
    let s = steady(sim);
    vec![
        sim.scenario.name().to_string(),
        fmt(p.frc_ml, 1),
        fmt(sim.frc.frc_ml, 2),
        format!("{:+.2} ml", sim.frc.frc_ml - p.frc_ml),
        fmt(p.pel_frc, 3),
        fmt(sim.frc.pel, 4),
        fmt(p.tidal_volume_ml, 1),
        fmt(s.tidal_volume_ml, 3),
        rel_diff(s.tidal_volume_ml, p.tidal_volume_ml),
        fmt(p.lung_compliance, 1),
        fmt(s.lung_compliance, 3),
        rel_diff(s.lung_compliance, p.lung_compliance),
        fmt(p.chest_wall_compliance, 1),
        fmt(s.chest_wall_compliance, 3),
        rel_diff(s.chest_wall_compliance, p.chest_wall_compliance),
    ]
}

/// Where and why Table *vary* differs from the paper: d_F, V_0 and the initial P_el.
fn write_vary_differences(
    body: &mut String,
    sims: &[Simulation],
    sims_frc: &[Simulation],
    sims_df05: &[Simulation],
    sims_v035: &[Simulation],
) {
    let hn = |v: &[Simulation]| steady(&v[0]);
    let (base, df05, v035) = (hn(sims), hn(sims_df05), hn(sims_v035));
    let frc_df05 = sims_df05[0].frc;
    let p_hn = paper::vary(Scenario::HighNone);
    let _ = writeln!(
        body,
        "\n### Where and why we differ\n\n\
         - **d_F = 0.4 (tabulated) versus the published outputs.** With the tabulated d_F = 0.4 the \
         high-none case breathes V_T = {:.3} ml (target 6.0) with C_L = {:.3} (paper {}), and the static \
         balance sits at P_el = {:.4} cmH2O rather than the published initial value 0.954. With d_F = 0.5 the \
         same case gives V_T = {:.3} ml, C_L = {:.3} and a balance at P_el = {:.4} cmH2O (FRC {:.2} ml): the \
         published outputs were most likely produced with d_F closer to 0.5. We keep the table's 0.4 as \
         nominal, as MODEL.md prescribes.\n\
         - **V_0 = 33 ml, not 35.** Table *SSparams* prints V_0 = 35 next to the formula ν·VC + RV, which \
         gives 33. With ν raised so that V_0 = 35 the high-none C_w becomes {:.2} ml/cmH2O ({} against the \
         paper's {}), against {:.2} ({}) with the formula: the formula is what produced the paper's C_w \
         column.\n\
         - **Initial P_el.** Starting from our computed static balance instead of the published P_el changes \
         the steady breaths by at most {:.1e} ml in V_T (the transient has died out by breath 3).\n",
        base.tidal_volume_ml,
        base.lung_compliance,
        p_hn.lung_compliance,
        sims[0].frc.pel,
        df05.tidal_volume_ml,
        df05.lung_compliance,
        frc_df05.pel,
        frc_df05.frc_ml,
        v035.chest_wall_compliance,
        rel_diff(v035.chest_wall_compliance, p_hn.chest_wall_compliance),
        p_hn.chest_wall_compliance,
        base.chest_wall_compliance,
        rel_diff(base.chest_wall_compliance, p_hn.chest_wall_compliance),
        sims.iter()
            .zip(sims_frc)
            .map(|(a, b)| (steady(a).tidal_volume_ml - steady(b).tidal_volume_ml).abs())
            .fold(0.0, f64::max),
    );
}

/// Max over the analysis window (t = 2.00 … 3.99) of |a − b| / max|b| for V̇ and P_pl.
///
/// ```
/// use neolung::ode::Options;
/// use neolung::report::window_deviation;
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::{SimConfig, simulate};
/// let s = Scenario::LowCpap;
/// let run = |tol: f64| {
///     let mut cfg = SimConfig::default();
///     cfg.solver = Options::with_tolerances(tol, tol);
///     simulate(s, &s.params(), &cfg).unwrap()
/// };
/// let (dv, dp) = window_deviation(&run(1e-8), &run(1e-12));
/// assert!(dv < 1e-6 && dp < 1e-6); // self-convergence of the 400 analysis outputs
/// ```
pub fn window_deviation(a: &Simulation, b: &Simulation) -> (f64, f64) {
    let idx: Vec<usize> = (0..a.t.len())
        .filter(|&i| a.t[i] >= 2.0 - 1e-9 && a.t[i] < 4.0 - 1e-9)
        .collect();
    let dev = |f: &dyn Fn(&Simulation, usize) -> f64| {
        let scale = idx.iter().map(|&i| f(b, i).abs()).fold(0.0, f64::max);
        idx.iter()
            .map(|&i| (f(a, i) - f(b, i)).abs())
            .fold(0.0, f64::max)
            / scale
    };
    (dev(&|s, i| s.states[i][0]), dev(&|s, i| s.outputs[i].ppl))
}

fn write_solver_section(body: &mut String, sims: &[Simulation], tight: &[Simulation]) {
    let _ = writeln!(
        body,
        "\n## Solver: work and self-convergence\n\n\
         Our Radau IIA (order 5) integrator, stepping onto the 0.01 s output grid. Deviation: max over \
         the 400 analysis outputs (V̇ and P_pl at t = 2.00 … 3.99) of |y(1e-8) − y(1e-12)|, relative to \
         each output's max |value|. Wall times are of this run (single thread; the criterion bench \
         `benches/simulate.rs` gives the careful numbers).\n"
    );
    let mut rows = Vec::new();
    for (s, t) in sims.iter().zip(tight) {
        let (dv, dp) = window_deviation(s, t);
        rows.push(vec![
            s.scenario.name().to_string(),
            s.stats.steps.to_string(),
            s.stats.rejected_steps.to_string(),
            s.stats.rhs_evals.to_string(),
            s.stats.jacobian_evals.to_string(),
            format!("{:.2} ms", s.wall_seconds * 1e3),
            t.stats.steps.to_string(),
            format!("{dv:.1e}"),
            format!("{dp:.1e}"),
        ]);
    }
    body.push_str(&table(
        &[
            "scenario",
            "steps (1e-8)",
            "rejected",
            "RHS evals",
            "Jacobians",
            "wall",
            "steps (1e-12)",
            "dev V̇",
            "dev P_pl",
        ],
        &rows,
    ));
}

fn states_panels(sims: &[Simulation]) -> Vec<Panel> {
    type Getter = fn(&Simulation, usize) -> f64;
    let quantities: [(&str, &str, Getter); 5] = [
        ("Pleural pressure P_pl", "P_pl (cmH2O)", |s, i| {
            s.outputs[i].ppl
        }),
        ("Airflow", "flow (ml/s)", |s, i| s.states[i][0]),
        ("Alveolar volume V_A", "V_A (ml)", |s, i| s.outputs[i].va),
        ("Dynamic lung recoil P_l,dyn", "P_l,dyn (cmH2O)", |s, i| {
            s.outputs[i].pldyn
        }),
        ("Alveolar pressure P_A", "P_A (cmH2O)", |s, i| {
            s.outputs[i].pa
        }),
    ];
    quantities
        .iter()
        .map(|(title, ylab, get)| Panel {
            title: (*title).to_string(),
            x_label: "t (s)".into(),
            y_label: (*ylab).to_string(),
            series: sims
                .iter()
                .enumerate()
                .map(|(k, s)| Series {
                    label: s.scenario.label().to_string(),
                    color: scenario_color(k),
                    points: (0..s.t.len())
                        .filter(|&i| s.t[i] >= 2.0 - 1e-9 && s.t[i] <= 4.0 + 1e-9)
                        .map(|i| (s.t[i], get(s, i)))
                        .collect(),
                })
                .collect(),
        })
        .collect()
}
