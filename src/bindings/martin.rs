//! Bindings of the Martin et al. (2000) baseline: arbitrary rays
//! (`martin_intersect`) and camera rays (`martin_render`). The BVH of a
//! scene is built once per (scene, flatness) and cached (weakly keyed by
//! the Rust scene, so it dies with it).

use super::result::{arrays_dict, hit_arrays, hit_stats};
use super::run::{run_cancellable, threads_arg, window_arg};
use super::scene::{PyCamera, PyScene};
use super::to_py_err;
use crate::error::{Error, Result};
use crate::intersect::accept::Accept;
use crate::intersect::hit::{HitSummary, Outputs};
use crate::martin::{trace, trace_window, Accel, Criteria, TraceStats};
use crate::scene::Scene;
use glam::DVec3;
use numpy::PyReadonlyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::{Arc, Mutex, Weak};
use std::time::Instant;

type CacheEntry = (Weak<Scene>, u64, Arc<Accel>);
type RenderOut<'py> = (
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
    (usize, usize),
);
static CACHE: Mutex<Vec<CacheEntry>> = Mutex::new(Vec::new());

/// The cached accelerator of `scene` for `flatness`, or a new one.
/// Returns `(accel, cached, build_seconds)`.
fn accel_for(scene: &Arc<Scene>, flatness: f64) -> Result<(Arc<Accel>, bool, f64)> {
    let key = flatness.to_bits();
    {
        let mut c = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        c.retain(|(w, _, _)| w.strong_count() > 0);
        for (w, k, a) in c.iter() {
            if *k == key && std::ptr::eq(w.as_ptr(), Arc::as_ptr(scene)) {
                return Ok((a.clone(), true, 0.0));
            }
        }
    }
    let t0 = Instant::now();
    let acc = Arc::new(Accel::build(scene, flatness)?);
    let dt = t0.elapsed().as_secs_f64();
    let mut c = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    c.push((Arc::downgrade(scene), key, acc.clone()));
    Ok((acc, false, dt))
}

pub(super) fn scene_diameter(scene: &Scene) -> f64 {
    let (lo, hi) = scene.control_bounds();
    let d = (hi - lo).length();
    if d.is_finite() {
        d
    } else {
        0.0
    }
}

pub(super) fn positive(x: f64, arg: &str) -> Result<f64> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(Error::invalid(
            arg,
            format!("must be finite and > 0, got {x}"),
        ))
    }
}

pub(super) fn rays_arg(a: &PyReadonlyArray2<'_, f64>, arg: &str, unit: bool) -> Result<Vec<DVec3>> {
    let v = a.as_array();
    if v.shape()[1] != 3 {
        return Err(Error::invalid(
            arg,
            format!("expected shape (n, 3), got {:?}", v.shape()),
        ));
    }
    let mut out = Vec::with_capacity(v.shape()[0]);
    for (i, r) in v.outer_iter().enumerate() {
        let p = DVec3::new(r[0], r[1], r[2]);
        if !p.is_finite() {
            return Err(Error::invalid(
                arg,
                format!("row {i} is not finite: {:?}", p.to_array()),
            ));
        }
        if unit {
            let l = p.length();
            let d = p / l;
            if !(l > 0.0) || !d.is_finite() {
                return Err(Error::invalid(
                    arg,
                    format!("row {i} is not a usable direction (length {l})"),
                ));
            }
            out.push(d);
        } else {
            out.push(p);
        }
    }
    Ok(out)
}

#[allow(clippy::too_many_arguments)]
fn stats_timings<'py>(
    py: Python<'py>,
    summary: &HitSummary,
    ts: &TraceStats,
    acc: &Accel,
    cached: bool,
    build: f64,
    trace_s: f64,
    t_start: Instant,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let stats = hit_stats(py, summary)?;
    stats.set_item("bvh_cached", cached)?;
    stats.set_item("patches", acc.patches.len())?;
    stats.set_item("bvh_nodes", acc.nodes.len())?;
    stats.set_item("flatness", acc.flatness)?;
    stats.set_item("certified", ts.certified)?;
    stats.set_item("z_fighting", ts.z_fighting)?;
    let tm = PyDict::new(py);
    tm.set_item("build", build)?;
    tm.set_item("trace", trace_s)?;
    tm.set_item("total", t_start.elapsed().as_secs_f64())?;
    Ok((stats, tm))
}

/// Arbitrary rays. Returns `(arrays, stats, timings)`.
#[pyfunction]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
#[pyo3(signature = (scene, origins, directions, tol=None, max_iter=16, t_max=f64::INFINITY, t_min=None, outputs=None, flatness=crate::martin::DEFAULT_FLATNESS, threads=None))]
fn martin_intersect<'py>(
    py: Python<'py>,
    scene: &PyScene,
    origins: PyReadonlyArray2<'py, f64>,
    directions: PyReadonlyArray2<'py, f64>,
    tol: Option<f64>,
    max_iter: i64,
    t_max: f64,
    t_min: Option<f64>,
    outputs: Option<Vec<String>>,
    flatness: f64,
    threads: Option<i64>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let t_start = Instant::now();
    let sc = scene.inner.clone();
    let (o, d, crit, outs) = ray_batch(
        &sc,
        &origins,
        &directions,
        tol,
        max_iter,
        t_min,
        t_max,
        outputs,
    )?;
    let (acc, cached, build) = py.detach(|| accel_for(&sc, flatness)).map_err(to_py_err)?;
    let t1 = Instant::now();
    let (ha, ha_s, ts) = run_cancellable(py, threads_arg(threads)?, |cancel| {
        let (hits, ts) = trace(&acc, &sc, &Accept::for_scene(&sc), &o, &d, &crit, cancel)?;
        let (ha, ha_s) = hit_arrays(&sc, &hits, outs);
        Ok((ha, ha_s, ts))
    })?;
    // the trace alone, as before phase 2 joined its worker
    let trace_s = t1.elapsed().as_secs_f64() - ha_s;
    let n = ha.summary.rays;
    let (stats, tm) = stats_timings(py, &ha.summary, &ts, &acc, cached, build, trace_s, t_start)?;
    let arrays = arrays_dict(py, ha, &[n], outs)?;
    Ok((arrays, stats, tm))
}

/// The arguments of a batch of arbitrary rays, shared by the intersectors'
/// `intersect` entry points: origins and (unit) directions of the same
/// length, the stopping criteria (`tol` in scene units, default 1e-9 of
/// the scene's diameter; `t_min` default 1e-6 of it) and the outputs.
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
pub(super) fn ray_batch(
    sc: &Scene,
    origins: &PyReadonlyArray2<'_, f64>,
    directions: &PyReadonlyArray2<'_, f64>,
    tol: Option<f64>,
    max_iter: i64,
    t_min: Option<f64>,
    t_max: f64,
    outputs: Option<Vec<String>>,
) -> PyResult<(Vec<DVec3>, Vec<DVec3>, Criteria, Outputs)> {
    let o = rays_arg(origins, "origins", false).map_err(to_py_err)?;
    let d = rays_arg(directions, "directions", true).map_err(to_py_err)?;
    if o.len() != d.len() {
        return Err(to_py_err(Error::invalid(
            "directions",
            format!("has {} rows but origins has {}", d.len(), o.len()),
        )));
    }
    let diam = scene_diameter(sc);
    let tol = match tol {
        Some(x) => positive(x, "tol").map_err(to_py_err)?,
        None => (1e-9 * diam).max(f64::MIN_POSITIVE),
    };
    let t_min = match t_min {
        Some(x) if x.is_finite() && x >= 0.0 => x,
        Some(x) => {
            return Err(to_py_err(Error::invalid(
                "t_min",
                format!("must be finite and >= 0, got {x}"),
            )))
        }
        None => 1e-6 * diam,
    };
    let crit = criteria(tol, 0.0, DVec3::ZERO, max_iter, t_min, t_max)?;
    Ok((o, d, crit, parse_outputs(outputs)?))
}

pub(super) fn parse_outputs(outputs: Option<Vec<String>>) -> PyResult<Outputs> {
    match outputs {
        None => Ok(Outputs(0xff)),
        Some(v) => Outputs::parse(&v).map_err(to_py_err),
    }
}

pub(super) fn criteria(
    tol_abs: f64,
    tol_depth: f64,
    forward: DVec3,
    max_iter: i64,
    t_min: f64,
    t_max: f64,
) -> PyResult<Criteria> {
    if !(1..=1000).contains(&max_iter) {
        return Err(to_py_err(Error::invalid(
            "max_iter",
            format!("must be in [1, 1000], got {max_iter}"),
        )));
    }
    if t_max.is_nan() || t_max <= t_min {
        return Err(to_py_err(Error::invalid(
            "t_max",
            format!("must be > t_min ({t_min}), got {t_max}"),
        )));
    }
    Ok(Criteria {
        tol_abs,
        tol_depth,
        forward,
        max_iter: max_iter as u32,
        t_min,
        t_max,
    })
}

/// Camera rays (exactly those of `CameraData.rays()`), with the tolerance
/// `tol_px` in pixels: |F| < tol_px x pixel size x depth (perspective) or
/// tol_px x pixel size (orthographic). Returns `(arrays, stats, timings,
/// (H, W))` with arrays of shape (H, W, ...); with `window = (x0, y0, x1,
/// y1)` only those pixels (`[x0, x1) x [y0, y1)`), shape `(y1 - y0, x1 - x0)`.
#[pyfunction]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
#[pyo3(signature = (scene, camera, tol_px=1e-3, max_iter=16, t_max=f64::INFINITY, outputs=None, flatness=crate::martin::DEFAULT_FLATNESS, threads=None, window=None))]
fn martin_render<'py>(
    py: Python<'py>,
    scene: &PyScene,
    camera: &PyCamera,
    tol_px: f64,
    max_iter: i64,
    t_max: f64,
    outputs: Option<Vec<String>>,
    flatness: f64,
    threads: Option<i64>,
    window: Option<(i64, i64, i64, i64)>,
) -> PyResult<RenderOut<'py>> {
    let t_start = Instant::now();
    let sc = scene.inner.clone();
    let cam = camera.inner;
    let win = window_arg(&cam, window)?;
    let tol_px = positive(tol_px, "tol_px").map_err(to_py_err)?;
    let px = cam.pixel_size();
    let (tol_abs, tol_depth) = if cam.is_perspective() {
        (0.0, tol_px * px)
    } else {
        (tol_px * px, 0.0)
    };
    if t_max.is_nan() || t_max <= 0.0 {
        return Err(to_py_err(Error::invalid(
            "t_max",
            format!("must be > 0, got {t_max}"),
        )));
    }
    let t_far = t_max.min(cam.far);
    let t_min = 1e-6 * scene_diameter(&sc);
    let crit = criteria(
        tol_abs,
        tol_depth,
        cam.forward,
        max_iter,
        t_min,
        t_far.max(t_min * 2.0),
    )?;
    let outs = parse_outputs(outputs)?;
    let (acc, cached, build) = py.detach(|| accel_for(&sc, flatness)).map_err(to_py_err)?;
    let t1 = Instant::now();
    let (ha, ha_s, ts) = run_cancellable(py, threads_arg(threads)?, |cancel| {
        let (hits, ts) = trace_window(
            &acc,
            &sc,
            &Accept::for_scene(&sc),
            &cam,
            &win,
            &crit,
            cancel,
        )?;
        let (ha, ha_s) = hit_arrays(&sc, &hits, outs);
        Ok((ha, ha_s, ts))
    })?;
    // the trace alone, as before phase 2 joined its worker
    let trace_s = t1.elapsed().as_secs_f64() - ha_s;
    let shape = (win.height(), win.width());
    let (stats, tm) = stats_timings(py, &ha.summary, &ts, &acc, cached, build, trace_s, t_start)?;
    let arrays = arrays_dict(py, ha, &[shape.0, shape.1], outs)?;
    Ok((arrays, stats, tm, shape))
}

/// Number of sub-patches and BVH nodes the scene refines into (builds or
/// reuses the cached accelerator): `(patches, nodes, cached)`.
#[pyfunction]
#[pyo3(signature = (scene, flatness=crate::martin::DEFAULT_FLATNESS))]
fn martin_accel_info(
    py: Python<'_>,
    scene: &PyScene,
    flatness: f64,
) -> PyResult<(usize, usize, bool)> {
    let sc = scene.inner.clone();
    let (acc, cached, _) = py.detach(|| accel_for(&sc, flatness)).map_err(to_py_err)?;
    Ok((acc.patches.len(), acc.nodes.len(), cached))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(martin_intersect, m)?)?;
    m.add_function(wrap_pyfunction!(martin_render, m)?)?;
    m.add_function(wrap_pyfunction!(martin_accel_info, m)?)?;
    Ok(())
}
