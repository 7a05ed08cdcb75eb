//! Configuration files: one TOML file holding a patient or scenario — parameter overrides, the
//! initial state, tolerances, the time span and window, and the fitted parameters with their
//! start values and bounds — that every subcommand takes with `--config FILE.toml`. Options
//! given on the command line win over the file.
//!
//! ```toml
//! model = "lung"                # the default; or "foster" or "taa", whose tables then apply
//! scenario = "low-grunt"
//! initial_pel = "published"     # or "frc", or a value in cmH2O
//!
//! [params]                      # overrides, in the paper's units
//! Amus = 5.5
//! dw = 1.1
//!
//! [solver]
//! rtol = 1e-8
//! atol = 1e-8
//!
//! [time]
//! t_end = 5.0
//! dt_out = 0.01
//! window = [2.0, 4.0]           # the fitted window of a recording (s)
//!
//! [fit]
//! params = ["gamma", "k", "Rum", "Rumult", "Amus", "dw"]
//! start = { gamma = 0.9 }
//! bounds = { gamma = [0.5, 1.5] }
//! jacobian = "ad"
//! noise = 0.02
//! seed = 2019
//! ```
//!
//! A schema error (unknown key, wrong type, unknown parameter or scenario) names the file, the
//! line and the key:
//!
//! ```
//! use neolung::config::Config;
//! let err = Config::parse("patient.toml", "[params]\nAmus = 5.5\nAmuss = 1\n").unwrap_err();
//! assert_eq!((err.line, err.key.as_deref()), (Some(3), Some("Amuss")));
//! let cfg = Config::parse("patient.toml", "scenario = \"low-none\"\n[params]\nAmus = 5.5\n").unwrap();
//! assert_eq!(cfg.params["Amus"], 5.5);
//! ```

use crate::models::catalogue::Catalogued;
use crate::ode::Options;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// A configuration file's contents (every section optional).
///
/// ```
/// use neolung::config::Config;
/// let c = Config::parse("p.toml", "scenario = \"low-grunt\"\n[time]\nt_end = 6.0\n").unwrap();
/// assert_eq!(c.scenario.as_deref(), Some("low-grunt"));
/// assert_eq!(c.time.unwrap().t_end, Some(6.0));
/// assert!(c.fit.is_none() && c.params.is_empty());
/// ```
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct Config {
    /// The model whose table the file's names are of: `lung` (the default), `foster` or `taa`.
    pub model: Option<String>,
    /// Scenario name, a comma-separated list or `all` (for `study`).
    pub scenario: Option<String>,
    /// `published`, `frc` or a value in cmH2O.
    pub initial_pel: Option<InitialPelValue>,
    /// Parameter overrides, paper units, by ASCII name.
    #[serde(default)]
    pub params: BTreeMap<String, f64>,
    /// Integrator tolerances.
    pub solver: Option<SolverSection>,
    /// Time span and fitted window.
    pub time: Option<TimeSection>,
    /// Fitting.
    pub fit: Option<FitSection>,
    /// Where `reproduce` writes, and whether it runs the quick version.
    pub reproduce: Option<ReproduceSection>,
    /// The file the configuration came from (for messages).
    #[serde(skip)]
    pub file: String,
    #[serde(skip)]
    text: String,
}

/// `initial_pel`'s value as written (kept under this path for the files' readers).
pub use crate::models::catalogue::InitialPelValue;

/// `[solver]`.
///
/// ```
/// use neolung::config::Config;
/// let c = Config::parse("p.toml", "[solver]\nrtol = 1e-10\n").unwrap();
/// let s = c.solver.unwrap();
/// assert_eq!((s.rtol, s.atol), (Some(1e-10), None));
/// ```
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSection {
    /// Relative tolerance.
    pub rtol: Option<f64>,
    /// Absolute tolerance.
    pub atol: Option<f64>,
}

/// `[time]`.
///
/// ```
/// use neolung::config::Config;
/// let c = Config::parse("p.toml", "[time]\nwindow = [2.0, 4.0]\n").unwrap();
/// assert_eq!(c.time.unwrap().window, Some([2.0, 4.0]));
/// let e = Config::parse("p.toml", "[time]\nwindow = [4.0, 2.0]\n").unwrap_err();
/// assert_eq!(e.key.as_deref(), Some("window"));
/// ```
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSection {
    /// End time (s).
    pub t_end: Option<f64>,
    /// Output interval (s).
    pub dt_out: Option<f64>,
    /// Fitted window `[A, B]` of a recording (s).
    #[serde(default, deserialize_with = "crate::pair::option")]
    pub window: Option<[f64; 2]>,
}

/// `[fit]`.
///
/// ```
/// use neolung::config::Config;
/// let text = "[fit]\nparams = [\"k\", \"dw\"]\nstart = { k = 0.08 }\nbounds = { k = [0.05, 0.1] }\n";
/// let f = Config::parse("p.toml", text).unwrap().fit.unwrap();
/// assert_eq!(f.params.unwrap(), vec!["k", "dw"]);
/// assert_eq!(f.start["k"], 0.08);
/// assert_eq!(f.bounds["k"], [0.05, 0.1]);
/// ```
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitSection {
    /// Fitted parameters.
    pub params: Option<Vec<String>>,
    /// Start values by name (paper units); the others start nominal.
    #[serde(default)]
    pub start: BTreeMap<String, f64>,
    /// Bounds `[lower, upper]` by name (paper units); the others get 0.5×/2× the start.
    #[serde(default, deserialize_with = "crate::pair::map")]
    pub bounds: BTreeMap<String, [f64; 2]>,
    /// `ad` or `fd` (`both` for `study`).
    pub jacobian: Option<String>,
    /// Pseudo-data noise level(s).
    pub noise: Option<NoiseValue>,
    /// Seed.
    pub seed: Option<u64>,
}

/// `noise`: one level, or a list of levels (for `study`).
///
/// ```
/// use neolung::config::{Config, NoiseValue};
/// let f = Config::parse("p.toml", "[fit]\nnoise = [0.02, 0.05]\n").unwrap().fit.unwrap();
/// assert!(matches!(f.noise, Some(NoiseValue::Many(_))));
/// ```
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum NoiseValue {
    /// One level.
    One(f64),
    /// Several levels.
    Many(Vec<f64>),
}

impl NoiseValue {
    /// The levels as a list.
    ///
    /// ```
    /// use neolung::config::NoiseValue;
    /// assert_eq!(NoiseValue::One(0.02).levels(), vec![0.02]);
    /// assert_eq!(NoiseValue::Many(vec![0.02, 0.1]).levels(), vec![0.02, 0.1]);
    /// ```
    pub fn levels(&self) -> Vec<f64> {
        match self {
            NoiseValue::One(v) => vec![*v],
            NoiseValue::Many(v) => v.clone(),
        }
    }
}

/// `[reproduce]`.
///
/// ```
/// use neolung::config::Config;
/// let r = Config::parse("p.toml", "[reproduce]\nquick = true\n").unwrap().reproduce.unwrap();
/// assert_eq!((r.out, r.quick), (None, Some(true)));
/// ```
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReproduceSection {
    /// Output directory.
    pub out: Option<String>,
    /// Few realizations.
    pub quick: Option<bool>,
}

/// A configuration file that cannot be used.
///
/// ```
/// use neolung::config::Config;
/// let e = Config::parse("p.toml", "[solver]\nrtol = \"tight\"\n").unwrap_err();
/// assert_eq!((e.file.as_str(), e.line, e.key.as_deref()), ("p.toml", Some(2), Some("rtol")));
/// assert!(e.to_string().starts_with("p.toml, line 2, key 'rtol'"));
/// ```
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{file}{}{}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default(), key.as_ref().map(|k| format!(", key '{k}'")).unwrap_or_default())]
pub struct ConfigError {
    /// The file.
    pub file: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// The offending key, when known.
    pub key: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl Config {
    /// Reads and checks a configuration file.
    ///
    /// ```
    /// use neolung::config::Config;
    /// let dir = tempfile::tempdir().unwrap();
    /// let path = dir.path().join("patient.toml");
    /// std::fs::write(&path, "scenario = \"high-cpap\"\n[solver]\nrtol = 1e-9\n").unwrap();
    /// let c = Config::read(&path).unwrap();
    /// assert_eq!(c.scenario.as_deref(), Some("high-cpap"));
    /// assert!(Config::read(&dir.path().join("missing.toml")).is_err());
    /// ```
    pub fn read(path: &Path) -> Result<Config, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: file.clone(),
            line: None,
            key: None,
            message: format!("cannot read: {e}"),
        })?;
        Config::parse(&file, &text)
    }

    /// Parses and checks configuration text (`file` names it in messages).
    ///
    /// ```
    /// use neolung::config::Config;
    /// assert!(Config::parse("p.toml", "scenario = \"high-none\"\n").is_ok());
    /// let e = Config::parse("p.toml", "scenario = \"mid-none\"\n").unwrap_err();
    /// assert_eq!((e.line, e.key.as_deref()), (Some(1), Some("scenario")));
    /// ```
    pub fn parse(file: &str, text: &str) -> Result<Config, ConfigError> {
        let mut cfg: Config = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text.get(..s.start).unwrap_or("").matches('\n').count() + 1);
            let key = line
                .and_then(|l| text.lines().nth(l - 1))
                .and_then(|l| l.split_once('='))
                .map(|(k, _)| k.trim().trim_matches('"').to_string())
                .filter(|k| !k.is_empty());
            ConfigError {
                file: file.to_string(),
                line,
                key,
                message: e.message().trim().to_string(),
            }
        })?;
        cfg.file = file.to_string();
        cfg.text = text.to_string();
        cfg.check()?;
        Ok(cfg)
    }

    /// An error about `key`, located at the first line that assigns it.
    ///
    /// ```
    /// use neolung::config::Config;
    /// let c = Config::parse("p.toml", "scenario = \"low-none\"\n[time]\nt_end = 3.0\n").unwrap();
    /// let e = c.error("t_end", "shorter than the fitted window".into());
    /// assert_eq!((e.line, e.key.as_deref()), (Some(3), Some("t_end")));
    /// ```
    pub fn error(&self, key: &str, message: String) -> ConfigError {
        self.error_at(key, key, message)
    }

    /// An error about `key`, located at the first line that assigns `locate`, or else the first
    /// that quotes it (an item of a list).
    fn error_at(&self, key: &str, locate: &str, message: String) -> ConfigError {
        // `key = …` at the start of a line or inside an inline table `{ a = …, key = … }`.
        let assigns = |l: &str| {
            l.split(['{', ','])
                .filter_map(|seg| seg.split_once('='))
                .any(|(k, _)| k.trim().trim_matches('"') == locate)
        };
        let quoted = format!("\"{locate}\"");
        let line = (self.text.lines().position(assigns))
            .or_else(|| self.text.lines().position(|l| l.contains(&quoted)));
        ConfigError {
            file: self.file.clone(),
            line: line.map(|l| l + 1),
            key: Some(key.to_string()),
            message,
        }
    }

    /// The model the file is for: its `model`, or the seed lung.
    ///
    /// ```
    /// use neolung::config::Config;
    /// assert_eq!(Config::parse("p.toml", "").unwrap().model(), "lung");
    /// let c = Config::parse("p.toml", "model = \"taa\"\n[params]\nmrc = 0.5\n").unwrap();
    /// assert_eq!(c.model(), "taa");
    /// ```
    pub fn model(&self) -> &str {
        self.model.as_deref().map_or("lung", str::trim)
    }

    fn check(&self) -> Result<(), ConfigError> {
        crate::for_model!(self.model(), M, N => self.check_for::<M, N>(),
            other => Err(self.error("model", format!("unknown model '{other}': lung, foster or taa"))))
    }

    /// The checks of a file for model `M`: its scenarios, parameters, start and fitted list in
    /// that model's table, then what names no parameter.
    fn check_for<M: Catalogued<N>, const N: usize>(&self) -> Result<(), ConfigError> {
        if let Some(s) = &self.scenario {
            (M::table().scenario_list(s)).map_err(|e| self.error("scenario", e.to_string()))?;
        }
        self.overrides::<M, N>()?;
        if let Some(initial) = &self.initial_pel {
            M::check_initial(initial).map_err(|e| self.error("initial_pel", e.to_string()))?;
        }
        self.fitted::<M, N>()?;
        self.check_common::<M, N>()
    }

    /// The checks that name no parameter of a model's table.
    fn check_common<M: Catalogued<N>, const N: usize>(&self) -> Result<(), ConfigError> {
        self.solver_options(Options::default())?;
        if let Some(t) = &self.time {
            for (key, v) in [("t_end", t.t_end), ("dt_out", t.dt_out)] {
                if let Some(v) = v
                    && !(v.is_finite() && v > 0.0)
                {
                    return Err(self.error(key, format!("{v} must be a positive time (s)")));
                }
            }
            if let Some([a, b]) = t.window
                && !(a.is_finite() && b.is_finite() && a < b)
            {
                return Err(
                    self.error("window", format!("[{a}, {b}] must be two increasing times"))
                );
            }
        }
        if let Some(f) = &self.fit {
            for (name, _) in f
                .start
                .iter()
                .chain(f.bounds.iter().map(|(n, b)| (n, &b[0])))
            {
                M::fittable(name).map_err(|e| self.error(name, e.to_string()))?;
            }
            for (name, [lo, hi]) in &f.bounds {
                if !(lo.is_finite() && hi.is_finite() && 0.0 < *lo && lo < hi) {
                    return Err(self.error(
                        name,
                        format!("bounds [{lo}, {hi}] must satisfy 0 < lower < upper"),
                    ));
                }
            }
            if let Some(n) = &f.noise
                && let Some(v) = n
                    .levels()
                    .into_iter()
                    .find(|v| !(v.is_finite() && (0.0..1.0).contains(v)))
            {
                return Err(self.error("noise", format!("noise level {v} must lie in [0, 1)")));
            }
        }
        Ok(())
    }

    /// The `[params]` overrides in model `M`'s table: (position, value), each name checked
    /// against the table and each value against its domain.
    ///
    /// ```
    /// use neolung::config::Config;
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::ParamId;
    /// let c = Config::parse("p.toml", "[params]\ndw = 1.1\nAmus = 5.5\n").unwrap();
    /// let o = c.overrides::<LungModel, 4>().unwrap();
    /// assert_eq!(o, vec![(ParamId::Amus as usize, 5.5), (ParamId::dw as usize, 1.1)]);
    /// let e = Config::parse("p.toml", "[params]\ndw = -1\n").unwrap_err();
    /// assert_eq!((e.line, e.key.as_deref()), (Some(2), Some("dw")));
    /// ```
    pub fn overrides<M: Catalogued<N>, const N: usize>(
        &self,
    ) -> Result<Vec<(usize, f64)>, ConfigError> {
        let table = M::table();
        let mut probe = table.nominal();
        (self.params.iter())
            .map(|(name, &v)| {
                let i = (table.set(&mut probe, name, v))
                    .map_err(|e| self.error(name, e.to_string()))?;
                Ok((i, v))
            })
            .collect()
    }

    /// `base` with the `[solver]` tolerances applied (checked).
    ///
    /// ```
    /// use neolung::config::Config;
    /// use neolung::ode::Options;
    /// let c = Config::parse("p.toml", "[solver]\nrtol = 1e-10\n").unwrap();
    /// let o = c.solver_options(Options::default()).unwrap();
    /// assert_eq!((o.rtol, o.atol), (1e-10, 1e-8)); // atol from the base
    /// ```
    pub fn solver_options(&self, base: Options) -> Result<Options, ConfigError> {
        let Some(s) = &self.solver else {
            return Ok(base);
        };
        let o = Options {
            rtol: s.rtol.unwrap_or(base.rtol),
            atol: s.atol.unwrap_or(base.atol),
            ..base
        };
        o.validate().map_err(|e| {
            let key = if s.rtol.is_some_and(|r| e.0.contains(&format!("rtol = {r}"))) {
                "rtol"
            } else {
                "atol"
            };
            self.error(key, e.0)
        })?;
        Ok(o)
    }

    /// The fitted parameters of `[fit] params` (positions in model `M`'s table), if given;
    /// an error is located at the offending name.
    ///
    /// ```
    /// use neolung::config::Config;
    /// use neolung::models::lung::LungModel;
    /// use neolung::models::lung::params::ParamId;
    /// let c = Config::parse("p.toml", "[fit]\nparams = [\"k\", \"dw\"]\n").unwrap();
    /// let fitted = c.fitted::<LungModel, 4>().unwrap();
    /// assert_eq!(fitted, Some(vec![ParamId::k as usize, ParamId::dw as usize]));
    /// let e = Config::parse("p.toml", "[fit]\nparams = [\"k\", \"TLC\"]\n").unwrap_err();
    /// assert_eq!((e.line, e.key.as_deref()), (Some(2), Some("params")));
    /// ```
    pub fn fitted<M: Catalogued<N>, const N: usize>(
        &self,
    ) -> Result<Option<Vec<usize>>, ConfigError> {
        let Some(list) = self.fit.as_ref().and_then(|f| f.params.as_ref()) else {
            return Ok(None);
        };
        let mut out = Vec::new();
        for name in list {
            let at = |message: String| self.error_at("params", name, message);
            let i = M::fittable(name).map_err(|e| at(e.to_string()))?;
            if out.contains(&i) {
                return Err(at(format!("parameter {name} is listed twice")));
            }
            out.push(i);
        }
        if out.is_empty() {
            return Err(self.error("params", "the list names no parameters".into()));
        }
        Ok(Some(out))
    }

    /// The sections present that a subcommand does not use, for a note on stderr.
    ///
    /// ```
    /// use neolung::config::Config;
    /// let c = Config::parse("p.toml", "scenario = \"low-none\"\n[fit]\nseed = 3\n").unwrap();
    /// assert_eq!(c.unused(&["scenario"]), vec!["[fit]"]);
    /// ```
    pub fn unused(&self, uses: &[&str]) -> Vec<&'static str> {
        let present = [
            ("scenario", self.scenario.is_some()),
            ("initial_pel", self.initial_pel.is_some()),
            ("[params]", !self.params.is_empty()),
            ("[solver]", self.solver.is_some()),
            ("[time]", self.time.is_some()),
            ("[fit]", self.fit.is_some()),
            ("[reproduce]", self.reproduce.is_some()),
        ];
        present
            .into_iter()
            .filter(|(name, here)| *here && !uses.contains(name))
            .map(|(name, _)| name)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_pel_is_a_keyword_or_a_number() {
        let c = Config::parse("p.toml", "initial_pel = 2.5\n").unwrap();
        assert!(matches!(c.initial_pel, Some(InitialPelValue::Value(v)) if v == 2.5));
        let c = Config::parse("p.toml", "initial_pel = \"frc\"\n").unwrap();
        assert!(matches!(c.initial_pel, Some(InitialPelValue::Keyword(k)) if k == "frc"));
        assert!(Config::parse("p.toml", "initial_pel = \"guess\"\n").is_err());
    }

    #[test]
    fn schema_errors_name_line_and_key() {
        let cases = [
            ("scenario = \"low-none\"\nfoo = 1\n", 2, "foo"),
            ("[solver]\nrtol = \"tight\"\n", 2, "rtol"),
            ("[params]\nAmus = 5\nVcmax = 0\n", 3, "Vcmax"),
            ("scenario = \"mid-none\"\n", 1, "scenario"),
            ("[solver]\nrtol = 2.0\n", 2, "rtol"),
            ("[fit]\nparams = [\"gamma\", \"TLC\"]\n", 2, "params"),
            ("[time]\nwindow = [4.0, 2.0]\n", 2, "window"),
            ("initial_pel = \"sometimes\"\n", 1, "initial_pel"),
            ("[fit]\nbounds = { k = [2.0, 1.0] }\n", 2, "k"),
        ];
        for (text, line, key) in cases {
            let e = Config::parse("p.toml", text).unwrap_err();
            assert_eq!(e.line, Some(line), "{text}: {e}");
            assert_eq!(e.key.as_deref(), Some(key), "{text}: {e}");
            assert!(e.to_string().starts_with("p.toml, line"), "{e}");
        }
    }

    #[test]
    fn a_full_file_is_accepted() {
        let text = "scenario = \"low-grunt\"\ninitial_pel = 1.5\n[params]\nAmus = 5.5\n\
                    [solver]\nrtol = 1e-9\n[time]\nt_end = 4.0\nwindow = [2.0, 4.0]\n\
                    [fit]\nparams = [\"gamma\", \"k\"]\nstart = { gamma = 0.9 }\n\
                    bounds = { k = [0.05, 0.2] }\nnoise = [0.02, 0.05]\nseed = 7\n";
        let c = Config::parse("p.toml", text).unwrap();
        type Lung = crate::models::lung::LungModel;
        use crate::models::lung::params::ParamId;
        assert_eq!(
            c.overrides::<Lung, 4>().unwrap(),
            vec![(ParamId::Amus as usize, 5.5)]
        );
        assert!(matches!(c.initial_pel, Some(InitialPelValue::Value(v)) if v == 1.5));
        assert_eq!(c.solver_options(Options::default()).unwrap().rtol, 1e-9);
        let fitted = Some(vec![ParamId::gamma as usize, ParamId::k as usize]);
        assert_eq!(c.fitted::<Lung, 4>().unwrap(), fitted);
        assert_eq!(c.unused(&["scenario"]).len(), 5);
    }
}
