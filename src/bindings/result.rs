//! Conversion of the per-ray output arrays ([`HitArrays`], built from the
//! [`Hit`]s in one parallel pass by the core) into the dict of NumPy arrays
//! that `nurbsray.RenderResult` wraps, and of their [`HitSummary`] into the
//! statistics every intersector reports. Shared by every intersector binding.

use crate::intersect::hit::{Hit, HitArrays, HitSummary, Outputs, Status};
use crate::scene::Scene;
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::time::Instant;

/// `data` as a NumPy array of `shape`, without a copy (NumPy takes the Vec).
fn arr<'py, T: numpy::Element>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<T>,
) -> PyResult<Bound<'py, PyAny>> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), data)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py).into_any())
}

/// Phase 2 on the current rayon pool (call it inside the worker of
/// `run_cancellable`, so that `threads=` bounds it too): the arrays and the
/// seconds it took.
pub(crate) fn hit_arrays(scene: &Scene, hits: &[Hit], outputs: Outputs) -> (HitArrays, f64) {
    let t0 = Instant::now();
    let a = HitArrays::build(scene, hits, outputs);
    (a, t0.elapsed().as_secs_f64())
}

/// `{name: array}` for the requested outputs (moved, not copied). `shape`
/// is the ray grid shape ((H, W) for images, (N,) for ray batches).
pub(crate) fn arrays_dict<'py>(
    py: Python<'py>,
    a: HitArrays,
    shape: &[usize],
    outputs: Outputs,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let with = |k: usize| {
        let mut s = shape.to_vec();
        s.push(k);
        s
    };
    if outputs.has(Outputs::T) {
        d.set_item("t", arr(py, shape, a.t)?)?;
    }
    if outputs.has(Outputs::SURFACE) {
        d.set_item("surface", arr(py, shape, a.surface)?)?;
    }
    if outputs.has(Outputs::UV) {
        d.set_item("uv", arr(py, &with(2), a.uv)?)?;
    }
    if outputs.has(Outputs::POSITION) {
        d.set_item("position", arr(py, &with(3), a.position)?)?;
    }
    if outputs.has(Outputs::NORMAL) {
        d.set_item("normal", arr(py, &with(3), a.normal)?)?;
    }
    if outputs.has(Outputs::ITERATIONS) {
        d.set_item("iterations", arr(py, shape, a.iterations)?)?;
    }
    if outputs.has(Outputs::STATUS) {
        d.set_item("status", arr(py, shape, a.status)?)?;
    }
    if outputs.has(Outputs::RESIDUAL) {
        d.set_item("residual", arr(py, shape, a.residual)?)?;
    }
    Ok(d)
}

/// Statistics every intersector reports: rays, hits, mean iterations
/// (over all rays), and counts per status.
pub(crate) fn hit_stats<'py>(py: Python<'py>, s: &HitSummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("rays", s.rays)?;
    d.set_item("hits", s.hits())?;
    d.set_item("mean_iterations", s.mean_iterations())?;
    d.set_item("total_iterations", s.total_iterations)?;
    let c = PyDict::new(py);
    for st in Status::ALL {
        c.set_item(st.name(), s.counts[st as usize])?;
    }
    d.set_item("status_counts", c)?;
    d.set_item("iteration_histogram", s.histogram_trimmed())?;
    Ok(d)
}
