//! `neolung._neolung`: the compiled half of the Python package `neolung`.
//!
//! Thin bindings over the neolung library: each function resolves its input with the library's
//! own parsers (so a bad name or value gets the library's message), releases the interpreter lock
//! for the solve, and hands back numpy arrays (moved, not copied) or the command line's JSON
//! objects as Python values. The classes users meet are in `python/neolung/__init__.py`.

mod analysis;
mod errors;
mod fitting;
mod interrupt;
mod model;

use pyo3::prelude::*;

/// The compiled module.
#[pymodule]
fn _neolung(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("SolveError", py.get_type::<errors::SolveError>())?;
    m.add_class::<model::Model>()?;
    m.add_class::<model::Sensitivities>()?;
    m.add_function(wrap_pyfunction!(model::scenarios, m)?)?;
    m.add_class::<fitting::Fit>()?;
    m.add_class::<fitting::ProblemFit>()?;
    m.add_function(wrap_pyfunction!(analysis::identify, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::gsa, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::design, m)?)?;
    m.add_function(wrap_pyfunction!(fitting::fit_problem, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::_library_seconds, m)?)?;
    Ok(())
}
