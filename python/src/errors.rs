//! The library's errors as Python exceptions: what the user gave is a `ValueError`; a solve the
//! integrator could not finish (in a simulation, a sensitivity computation, a fit or a profile)
//! is a `SolveError`, a `RuntimeError`. A fit that runs but does not converge is no exception:
//! its result says so (`converged`, `status`), as pyPESTO's do. Every message is the library's
//! own.

use neolung::fit::FitError as LibFitError;
use neolung::model::SolveError as LibSolveError;
use neolung::models::analysis::AnalysisError;
use neolung::sens::SensError;
use pyo3::PyErr;
use pyo3::exceptions::{PyRuntimeError, PyValueError};

pyo3::create_exception!(
    _neolung,
    SolveError,
    PyRuntimeError,
    "The integrator could not meet its tolerance (or the state left the model's domain)."
);

/// Invalid input: a `ValueError` with `e`'s message.
pub fn value(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn solve(e: impl std::fmt::Display) -> PyErr {
    SolveError::new_err(e.to_string())
}

/// An analysis's failure: its fit's as [`fit`], its sensitivities' as [`sens`], anything
/// else (a name, a value, a set-up) a `ValueError`.
pub fn analysis(e: AnalysisError) -> PyErr {
    match e {
        AnalysisError::Fit(f) => fit(f),
        AnalysisError::Sens(s) => sens(s),
        other => value(other),
    }
}

/// A generic solve's failure (the model refused its parameters, or the integrator stopped).
pub fn model_solve(e: LibSolveError) -> PyErr {
    match e {
        LibSolveError::Integration(_) => solve(e),
        _ => value(e),
    }
}

/// A sensitivity computation's failure.
pub fn sens(e: SensError) -> PyErr {
    match e {
        SensError::Solve(s) => model_solve(s),
        SensError::NotFinite { .. } => solve(e),
        other => value(other),
    }
}

/// A problem file's failure: its fit's as [`fit`], anything else (the file) a `ValueError`.
pub fn problem(e: neolung::models::problem::ProblemError) -> PyErr {
    match e {
        neolung::models::problem::ProblemError::Fit(f) => fit(f),
        neolung::models::problem::ProblemError::Verdict(v) => verdict(v),
        other => value(other),
    }
}

/// A verdict's failure: its re-fits' as [`fit`], anything else a `ValueError`.
pub fn verdict(e: neolung::fit::verdict::VerdictError) -> PyErr {
    match e {
        neolung::fit::verdict::VerdictError::Fit(f) => fit(f),
        other => value(other),
    }
}

/// A catalogued model's verdict's failure: as [`verdict`] and [`analysis`].
pub fn identifiability(e: neolung::models::verdict::IdentifiabilityError) -> PyErr {
    use neolung::models::verdict::IdentifiabilityError as E;
    match e {
        E::Verdict(v) => verdict(v),
        E::Analysis(a) => analysis(a),
        other => value(other),
    }
}

/// A fit's failure: a solve the integrator could not finish is a `SolveError`; everything else
/// (a bad start, bounds, parameter or data) a `ValueError`.
pub fn fit(e: LibFitError) -> PyErr {
    if is_solve(&e) { solve(e) } else { value(e) }
}

fn is_solve(e: &LibFitError) -> bool {
    match e {
        LibFitError::Solve(LibSolveError::Integration(_))
        | LibFitError::Sens(SensError::Solve(LibSolveError::Integration(_)))
        | LibFitError::Sens(SensError::NotFinite { .. }) => true,
        LibFitError::Condition { source, .. } => is_solve(source),
        _ => false,
    }
}
