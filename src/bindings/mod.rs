//! The one thin Python bindings module (pyo3). Inputs are extracted and
//! validated here, the pure-Rust work runs inside `py.detach` (GIL
//! released), and every core [`Error`] becomes a Python exception in
//! [`to_py_err`] only.

use crate::error::Error;
use pyo3::exceptions::{PyKeyboardInterrupt, PyTypeError, PyValueError};
use pyo3::prelude::*;

mod clip;
mod martin;
mod render;
pub(crate) mod result;
mod run;
mod scene;
mod surface;
mod trim;

/// The single conversion from core errors to Python exceptions.
pub(crate) fn to_py_err(e: Error) -> PyErr {
    match e {
        Error::InvalidArgument { .. } => PyValueError::new_err(e.to_string()),
        Error::Type { .. } => PyTypeError::new_err(e.to_string()),
        Error::Interrupted => PyKeyboardInterrupt::new_err("render interrupted"),
    }
}

/// Below this many points a batch runs on the calling thread.
pub(crate) const PAR_THRESHOLD: usize = 4096;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("MAX_DEGREE", crate::geometry::knots::MAX_DEGREE)?;
    surface::register(m)?;
    trim::register(m)?;
    scene::register(m)?;
    martin::register(m)?;
    clip::register(m)?;
    render::register(m)?;
    Ok(())
}
