//! The lung model as a [`ParametricModel`]: a scenario resolved into one instance (its 26 table
//! parameters and the initial P_el), the quantities sensitivities are taken with respect to, and
//! the paper's analysis window.

use super::model::{self, ModelParams, N_STATES, VC_INITIAL_ML};
use super::params::{MU_INC, N_PARAMS, ParamError, ParamId, ParamSet};
use super::scenario::Scenario;
use super::simulation::{InitialPel, SimulationError};
use crate::breathing::{Drive, Pattern};
use crate::model::{ModelError, ParametricModel};
use crate::models::breathed::Breathing;
use crate::ode::{RhsError, Side, TimeTerms};
use crate::scalar::Scalar;
use std::fmt;

/// Start and end (exclusive) of the analysis window: breaths 3 and 4, t = 2.00 … 3.99 s.
pub const ANALYSIS_WINDOW: (f64, f64) = (2.0, 4.0);

/// The position of P_el(0) in the lung model's parameter vector (after the 26 table entries).
pub const PEL0_INDEX: usize = N_PARAMS;

/// The observables the paper fits and analyses: airflow V̇ (ml/s) and pleural pressure P_pl
/// (cmH2O).
pub const OBSERVABLES: [&str; 2] = ["Vdot", "Ppl"];

/// The lung model at one parameter set and initial P_el: 27 parameters (the table, then `Pel0`),
/// observables V̇ and P_pl.
///
/// ```
/// use neolung::models::lung::LungModel;
/// use neolung::models::lung::scenario::Scenario;
/// use neolung::models::lung::simulation::InitialPel;
/// use neolung::model::ParametricModel;
/// let s = Scenario::LowNone;
/// let m = LungModel::resolve(s, &s.params(), InitialPel::Published).unwrap();
/// assert_eq!(m.parameter_values().len(), 27);
/// assert_eq!(m.parameter_values()[26], 2.015); // the published P_el(0) of low C_w
/// assert_eq!(m.observable_names(), ["Vdot", "Ppl"]);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct LungModel {
    params: ParamSet,
    pel0: f64,
    /// Whether the alveolar volume V_A is observed as well (a third observable, `VA`).
    volume: bool,
    /// Whether the volume relative to FRC, V_A − FRC, is observed (observable `volume`).
    relative_volume: bool,
    /// A breathing pattern in place of the regular sine.
    breathing: Option<Breathing>,
}

/// The position of the inspiratory fraction φ in a breathing model's parameter vector.
///
/// ```
/// use neolung::breathing::{Pattern, Waveform};
/// use neolung::models::lung::{LungModel, PHI_INDEX};
/// use neolung::models::lung::params::ParamSet;
/// use neolung::model::ParametricModel;
/// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 2, 0.4).unwrap();
/// let m = LungModel::new(&ParamSet::nominal(), 1.0).with_breathing(p, 3.0);
/// assert_eq!(m.parameter_names()[PHI_INDEX], "phi");
/// ```
pub const PHI_INDEX: usize = PEL0_INDEX + 1;

/// The lung model's constants: the model constants and the initial P_el.
///
/// ```
/// use neolung::models::lung::LungModel;
/// use neolung::models::lung::params::ParamSet;
/// use neolung::model::ParametricModel;
/// let m = LungModel::new(&ParamSet::nominal(), 1.0);
/// let c = m.constants(&m.parameter_values()).unwrap();
/// assert_eq!((c.model.rum, c.pel0), (0.02, 1.0));
/// ```
#[derive(Clone, Debug)]
pub struct LungConstants<D> {
    /// The model constants in model units.
    pub model: ModelParams<D>,
    /// The initial elastic recoil pressure (cmH2O).
    pub pel0: D,
    /// Whether the derivative parts carry a derivative with respect to R_u,mult: then even at
    /// R_u,mult = 1 (no grunting, no kink of f) the derivative of f jumps at V̇ = 0.
    pub rumult_derivative: bool,
    /// The breathing pattern's muscle drive, in place of the regular sine.
    pub drive: Option<Drive<D>>,
    /// FRC (V_A at the static balance, ml), where the volume relative to it is observed.
    pub frc: Option<D>,
}

impl<D: Scalar> LungConstants<D> {
    /// The constants of `model` starting from P_el(0) = `pel0`, noting whether R_u,mult carries
    /// derivative parts.
    ///
    /// ```
    /// use neolung::models::lung::LungConstants;
    /// use neolung::models::lung::model::ModelParams;
    /// use neolung::models::lung::params::ParamSet;
    /// use neolung::scalar::Scalar;
    /// use num_dual::DualSVec64;
    /// let p = ModelParams::from_set(&ParamSet::nominal()); // no grunting: R_u,mult = 1
    /// assert!(!LungConstants::new(p, 1.0).rumult_derivative);
    /// // Differentiating with respect to R_u,mult: its derivative jumps at V̇ = 0.
    /// let mut d = p.lift::<DualSVec64<1>>();
    /// d.rumult = DualSVec64::from_parts(1.0, &[1.0]);
    /// assert!(LungConstants::new(d, DualSVec64::from(1.0)).rumult_derivative);
    /// ```
    pub fn new(model: ModelParams<D>, pel0: D) -> Self {
        let r = model.rumult;
        let rumult_derivative = (0..D::N_DERIV).any(|k| r.deriv(k) != 0.0);
        LungConstants {
            model,
            pel0,
            rumult_derivative,
            drive: None,
            frc: None,
        }
    }

    /// The muscle pressure at `t`: the pattern's, or the paper's sine.
    #[inline(always)]
    pub(crate) fn pmus(&self, t: f64) -> D {
        match &self.drive {
            Some(d) => d.pressure(t),
            None => model::muscle_pressure(&self.model, t),
        }
    }
}

impl LungModel {
    /// The model at `params` starting from P_el(0) = `pel0`.
    ///
    /// ```
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::ParamSet;
    /// assert_eq!(LungModel::new(&ParamSet::nominal(), 0.9).pel0(), 0.9);
    /// ```
    pub fn new(params: &ParamSet, pel0: f64) -> Self {
        LungModel {
            params: params.clone(),
            pel0,
            volume: false,
            relative_volume: false,
            breathing: None,
        }
    }

    /// The same model observing the volume relative to FRC, V_A − FRC (ml), as observable
    /// `volume` (after `VA` where that is observed): what inductance plethysmography records.
    /// FRC is the static balance of the same parameters, so its derivatives are exact too.
    ///
    /// ```
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::ParamSet;
    /// use neolung::model::ParametricModel;
    /// let m = LungModel::new(&ParamSet::nominal(), 1.0).with_relative_volume();
    /// assert_eq!(m.observable_names(), ["Vdot", "Ppl", "volume"]);
    /// ```
    pub fn with_relative_volume(self) -> Self {
        LungModel {
            relative_volume: true,
            ..self
        }
    }

    /// The same model breathing `pattern`, from the static balance (exact in every scalar) at
    /// `warmup` durations of the first breath before its onset. Its parameters gain `phi`,
    /// `onset0` … and `A0` … (see [`Breathing`]); A_mus and RR no longer enter.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::ParamSet;
    /// use neolung::model::ParametricModel;
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 4, 0.4).unwrap();
    /// let m = LungModel::new(&ParamSet::nominal(), 1.0).with_breathing(p, 3.0);
    /// assert_eq!(m.parameter_names().len(), 27 + 1 + 5 + 4);
    /// assert_eq!(m.start_time(), -3.0);
    /// assert_eq!(m.parameter_values()[28], 1.0); // onset0, 1 s after its anchor
    /// ```
    pub fn with_breathing(self, pattern: Pattern, warmup: f64) -> Self {
        LungModel {
            breathing: Some(Breathing::new(pattern, warmup)),
            ..self
        }
    }

    /// The same breathing model starting no later than `t` (from the static balance there):
    /// for outputs before the warm-up would begin. No effect without a pattern.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::ParamSet;
    /// use neolung::model::ParametricModel;
    /// let p = Pattern::new(Waveform::Sine, vec![10.0, 11.0], vec![3.5], 0.4).unwrap();
    /// let m = LungModel::new(&ParamSet::nominal(), 1.0).with_breathing(p, 3.0);
    /// assert_eq!((m.start_time(), m.clone().starting_by(0.0).start_time()), (7.0, 0.0));
    /// ```
    pub fn starting_by(self, t: f64) -> Self {
        LungModel {
            breathing: self.breathing.map(|b| b.starting_by(t)),
            ..self
        }
    }

    /// The breathing pattern, where one is set.
    ///
    /// ```
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::ParamSet;
    /// assert!(LungModel::new(&ParamSet::nominal(), 1.0).breathing().is_none());
    /// ```
    pub fn breathing(&self) -> Option<&Breathing> {
        self.breathing.as_ref()
    }

    /// The position of onset `i` in the parameter vector.
    ///
    /// ```
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::ParamSet;
    /// assert_eq!(LungModel::new(&ParamSet::nominal(), 1.0).onset_index(0), 28);
    /// ```
    pub fn onset_index(&self, i: usize) -> usize {
        PHI_INDEX + 1 + i
    }

    /// The position of amplitude `i` in the parameter vector.
    ///
    /// ```
    /// use neolung::breathing::{Pattern, Waveform};
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::ParamSet;
    /// let p = Pattern::regular(Waveform::Sine, 1.0, 3.5, 4, 0.4).unwrap();
    /// let m = LungModel::new(&ParamSet::nominal(), 1.0).with_breathing(p, 3.0);
    /// assert_eq!(m.amplitude_index(0), 28 + 5);
    /// ```
    pub fn amplitude_index(&self, i: usize) -> usize {
        let first = self.breathing.as_ref().map_or(1, |b| b.amplitude_offset(0));
        PHI_INDEX + first + i
    }

    /// The breathing constants of parameter vector `p` (from position [`PHI_INDEX`]), checked.
    fn drive<D: Scalar>(&self, b: &Breathing, p: &[D]) -> Result<Drive<D>, ModelError> {
        match p.get(PHI_INDEX..) {
            Some(pattern) if pattern.len() == b.count() => b.drive(pattern),
            _ => Err(ModelError::ParameterCount {
                expected: PHI_INDEX + b.count(),
                got: p.len(),
            }),
        }
    }

    /// The same model observing the alveolar volume V_A (ml) as a third observable, `VA` (for
    /// quantities such as tidal volume; the paper's fits and analyses use the first two).
    ///
    /// ```
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::ParamSet;
    /// use neolung::model::ParametricModel;
    /// let m = LungModel::new(&ParamSet::nominal(), 1.0).with_volume();
    /// assert_eq!(m.observable_names(), ["Vdot", "Ppl", "VA"]);
    /// ```
    pub fn with_volume(self) -> Self {
        LungModel {
            volume: true,
            ..self
        }
    }

    /// A scenario's parameters (with any overrides) resolved into an instance: the initial P_el
    /// published, from the FRC balance, or given.
    ///
    /// ```
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::scenario::Scenario;
    /// use neolung::models::lung::simulation::InitialPel;
    /// let s = Scenario::HighNone;
    /// let m = LungModel::resolve(s, &s.params(), InitialPel::Value(1.1)).unwrap();
    /// assert_eq!(m.pel0(), 1.1);
    /// ```
    pub fn resolve(
        scenario: Scenario,
        params: &ParamSet,
        initial: InitialPel,
    ) -> Result<Self, SimulationError> {
        params.check_consistency()?;
        let pel0 = match initial {
            InitialPel::Published => scenario.published_pel0(),
            InitialPel::Frc => model::frc(&ModelParams::from_set(params))?.pel,
            InitialPel::Value(v) => v,
        };
        Ok(LungModel::new(params, pel0))
    }

    /// The table parameters.
    ///
    /// ```
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::ParamSet;
    /// assert_eq!(LungModel::new(&ParamSet::nominal(), 1.0).params(), &ParamSet::nominal());
    /// ```
    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// The initial P_el (cmH2O).
    ///
    /// ```
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::ParamSet;
    /// assert_eq!(LungModel::new(&ParamSet::nominal(), 2.0).pel0(), 2.0);
    /// ```
    pub fn pel0(&self) -> f64 {
        self.pel0
    }

    /// One breath period, 60/RR (s).
    ///
    /// ```
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::{ParamId, ParamSet};
    /// let mut p = ParamSet::nominal();
    /// p.set(ParamId::RR, 40.0).unwrap();
    /// assert_eq!(LungModel::new(&p, 1.0).breath_period(), 1.5);
    /// ```
    pub fn breath_period(&self) -> f64 {
        60.0 / self.params.get(ParamId::RR)
    }
}

fn domain(e: ParamError) -> ModelError {
    ModelError::cause(e)
}

/// The grunting branch of a step's side of the V̇ = 0 switch.
fn expiratory(side: Side) -> Option<bool> {
    match side {
        Side::Auto => None,
        Side::Positive => Some(false),
        Side::Negative => Some(true),
    }
}

fn rhs_error(e: model::DomainError) -> RhsError {
    RhsError(e.to_string())
}

impl ParametricModel<N_STATES> for LungModel {
    type Constants<D: Scalar> = LungConstants<D>;

    fn parameter_names(&self) -> Vec<String> {
        let table = ParamId::ALL.iter().map(|p| p.name().to_string());
        let mut names: Vec<String> = table.chain(std::iter::once("Pel0".to_string())).collect();
        if let Some(b) = &self.breathing {
            names.extend(b.names());
        }
        names
    }

    fn parameter_values(&self) -> Vec<f64> {
        let mut v = self.params.values().to_vec();
        v.push(self.pel0);
        if let Some(b) = &self.breathing {
            v.extend(b.values());
        }
        v
    }

    fn constants<D: Scalar>(&self, p: &[D]) -> Result<LungConstants<D>, ModelError> {
        let count = if self.breathing.is_some() {
            p.len().max(PHI_INDEX + 1)
        } else {
            N_PARAMS + 1
        };
        let (Some(table), Some(&pel0), true) =
            (p.get(..N_PARAMS), p.get(PEL0_INDEX), p.len() == count)
        else {
            return Err(ModelError::ParameterCount {
                expected: count,
                got: p.len(),
            });
        };
        let values: [D; N_PARAMS] = crate::model::fixed_length(table)?;
        ParamSet::from_values(&values.map(|v| v.re())).map_err(domain)?;
        let model = ModelParams::from_values(&values);
        // The balance's real parts as the f64 path computes them (the dual numbers divide
        // through reciprocals): a replay starts from the recorded state to the bit.
        let balance = || -> Result<(D, D), ModelError> {
            let domain = ModelError::cause::<model::FrcError>;
            let (pel, va) = model::frc_in(&model).map_err(domain)?;
            if D::N_DERIV == 0 {
                return Ok((pel, va));
            }
            let real = ModelParams::<f64>::from_values(&values.map(|v| v.re()));
            let (pel_re, va_re) = model::frc_in(&real).map_err(domain)?;
            Ok((pel.with_re(pel_re), va.with_re(va_re)))
        };
        let mut c = LungConstants::new(model, pel0);
        if let Some(b) = &self.breathing {
            c.drive = Some(self.drive(b, p)?);
        }
        // One balance for both the breathing start and the FRC.
        let at_balance = match self.breathing.is_some() || self.relative_volume {
            true => Some(balance()?),
            false => None,
        };
        if let (Some(_), Some((pel, _))) = (&self.breathing, at_balance) {
            c.pel0 = pel;
        }
        if self.relative_volume {
            c.frc = at_balance.map(|(_, frc)| frc);
        }
        Ok(c)
    }

    fn map_constants<D: Scalar, E: Scalar>(
        c: &LungConstants<D>,
        f: impl Fn(D) -> E,
    ) -> LungConstants<E> {
        LungConstants {
            model: c.model.map(&f),
            pel0: f(c.pel0),
            rumult_derivative: c.rumult_derivative,
            drive: c.drive.as_ref().map(|d| d.map(&f)),
            frc: c.frc.map(&f),
        }
    }

    fn initial_state<D: Scalar>(&self, c: &LungConstants<D>) -> [D; N_STATES] {
        [D::from(0.0), D::from(VC_INITIAL_ML), c.pel0, D::from(0.0)]
    }

    fn start_time(&self) -> f64 {
        self.breathing.as_ref().map_or(0.0, Breathing::start)
    }

    fn stops(&self, c: &LungConstants<f64>, from: f64, to: f64) -> Vec<f64> {
        c.drive
            .as_ref()
            .map_or_else(Vec::new, |d| d.stops(from, to))
    }

    /// An onset acts on the breaths it ends and starts, an amplitude on its breath.
    fn support(&self, c: &LungConstants<f64>, index: usize) -> Option<(f64, f64)> {
        let (b, d) = (self.breathing.as_ref()?, c.drive.as_ref()?);
        b.support(d, index.checked_sub(PHI_INDEX)?)
    }

    #[inline(always)]
    fn rhs<D: Scalar>(
        &self,
        c: &LungConstants<D>,
        t: f64,
        y: &[D; N_STATES],
        side: Side,
    ) -> Result<[D; N_STATES], RhsError> {
        model::rhs_given_pmus(&c.model, c.pmus(t), y, expiratory(side)).map_err(rhs_error)
    }

    /// Grunting multiplies R_u while V̇ < 0: the right-hand side has a kink at V̇ = 0.
    fn switch(&self, c: &LungConstants<f64>, _t: f64, y: &[f64; N_STATES]) -> Option<f64> {
        (c.model.rumult != 1.0).then_some(y[0])
    }

    /// Without grunting f is smooth at V̇ = 0, but its derivative with respect to R_u,mult
    /// (zero while V̇ > 0) jumps there.
    fn derivative_switch(
        &self,
        c: &LungConstants<f64>,
        _t: f64,
        y: &[f64; N_STATES],
    ) -> Option<f64> {
        c.rumult_derivative.then_some(y[0])
    }

    fn time_terms(&self, c: &LungConstants<f64>, t: f64) -> TimeTerms {
        TimeTerms::with(t, [c.pmus(t), 0.0])
    }

    fn rhs_at(
        &self,
        c: &LungConstants<f64>,
        terms: &TimeTerms,
        y: &[f64; N_STATES],
        side: Side,
    ) -> Result<[f64; N_STATES], RhsError> {
        let pmus = terms.values()[0];
        model::rhs_given_pmus(&c.model, pmus, y, expiratory(side)).map_err(rhs_error)
    }

    fn observable_names(&self) -> Vec<String> {
        let mut names = OBSERVABLES.map(String::from).to_vec();
        if self.volume {
            names.push("VA".into());
        }
        if self.relative_volume {
            names.push("volume".into());
        }
        names
    }

    fn observables<D: Scalar>(
        &self,
        c: &LungConstants<D>,
        t: f64,
        y: &[D; N_STATES],
    ) -> Result<Vec<D>, ModelError> {
        let (_, alg) =
            model::evaluate_given_pmus(&c.model, c.pmus(t), y).map_err(ModelError::cause)?;
        let mut out = vec![y[0], alg.ppl];
        if self.volume {
            out.push(alg.va);
        }
        if let (true, Some(frc)) = (self.relative_volume, c.frc) {
            out.push(alg.va - frc);
        }
        Ok(out)
    }
}

/// A quantity sensitivities are taken with respect to.
///
/// ```
/// use neolung::models::lung::SensParam;
/// use neolung::models::lung::params::ParamId;
/// assert_eq!(SensParam::Param(ParamId::Ku).to_string(), "Ku");
/// assert_eq!(SensParam::InitialPel.to_string(), "Pel0");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SensParam {
    /// One of the 20 analysed parameters.
    Param(ParamId),
    /// The initial elastic recoil pressure P_el(0) (name `Pel0`).
    InitialPel,
}

impl fmt::Display for SensParam {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SensParam::Param(p) => f.write_str(p.name()),
            SensParam::InitialPel => f.write_str("Pel0"),
        }
    }
}

impl SensParam {
    /// Parses a name: one of the 20 analysed parameters, or `Pel0`.
    ///
    /// ```
    /// use neolung::models::lung::SensParam;
    /// use neolung::models::lung::params::ParamId;
    /// assert_eq!(SensParam::parse("Pel0").unwrap(), SensParam::InitialPel);
    /// assert_eq!(SensParam::parse("gamma").unwrap(), SensParam::Param(ParamId::gamma));
    /// assert!(SensParam::parse("TLC").is_err()); // fixed, not analysed
    /// ```
    pub fn parse(name: &str) -> Result<SensParam, ParamError> {
        if name.trim().eq_ignore_ascii_case("pel0") {
            return Ok(SensParam::InitialPel);
        }
        let id = ParamId::from_name(name)?;
        if !id.is_analysed() {
            return Err(ParamError::NotAnalysed(
                id.name(),
                MU_INC.map(|p| p.name()).join(" "),
            ));
        }
        Ok(SensParam::Param(id))
    }

    /// Parses `all` (the 20 of μ_inc in the paper's order) or a comma-separated list without
    /// repetitions.
    ///
    /// ```
    /// use neolung::models::lung::SensParam;
    /// assert_eq!(SensParam::parse_list("all").unwrap().len(), 20);
    /// assert_eq!(SensParam::parse_list("Amus,Pel0").unwrap().len(), 2);
    /// assert!(SensParam::parse_list("Amus,TLC").is_err()); // TLC is fixed, not analysed
    /// ```
    pub fn parse_list(list: &str) -> Result<Vec<SensParam>, ParamError> {
        if list.trim().eq_ignore_ascii_case("all") {
            return Ok(MU_INC.map(SensParam::Param).to_vec());
        }
        let mut out: Vec<SensParam> = Vec::new();
        for name in list.split(',').filter(|s| !s.trim().is_empty()) {
            let p = SensParam::parse(name)?;
            if out.contains(&p) {
                return Err(ParamError::Repeated(match p {
                    SensParam::Param(id) => id.name(),
                    SensParam::InitialPel => "Pel0",
                }));
            }
            out.push(p);
        }
        if out.is_empty() {
            return Err(ParamError::EmptyList);
        }
        let max = crate::model::MAX_DIRECTIONS;
        if out.len() > max {
            return Err(ParamError::TooMany(out.len(), max));
        }
        Ok(out)
    }

    /// The position in the lung model's parameter vector.
    ///
    /// ```
    /// use neolung::models::lung::SensParam;
    /// use neolung::models::lung::params::ParamId;
    /// assert_eq!(SensParam::Param(ParamId::TLC).index(), 0);
    /// assert_eq!(SensParam::InitialPel.index(), 26);
    /// ```
    pub fn index(self) -> usize {
        match self {
            SensParam::Param(p) => p as usize,
            SensParam::InitialPel => PEL0_INDEX,
        }
    }

    /// The positions of a list.
    ///
    /// ```
    /// use neolung::models::lung::SensParam;
    /// assert_eq!(SensParam::indices(&SensParam::parse_list("Pel0").unwrap()), [26]);
    /// ```
    pub fn indices(list: &[SensParam]) -> Vec<usize> {
        list.iter().map(|p| p.index()).collect()
    }
}
