//! Bindings of Bézier clipping: arbitrary rays (`clip_intersect`, the
//! nearest hit or every hit) and camera rays (`clip_render`). The Bézier
//! patches and their BVH are built once per scene and cached (weakly keyed
//! by the Rust scene, so they die with it).

use super::martin::{criteria, parse_outputs, positive, ray_batch, scene_diameter};
use super::result::{arrays_dict, hit_arrays, hit_stats};
use super::run::{run_cancellable, threads_arg, window_arg};
use super::scene::{PyCamera, PyScene};
use super::to_py_err;
use crate::bezier_clip::{trace, trace_all, trace_window, ClipAccel, ClipStats};
use crate::error::{Error, Result};
use crate::intersect::accept::Accept;
use crate::intersect::hit::{Hit, HitSummary};
use crate::scene::Scene;
use numpy::{IntoPyArray, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::{Arc, Mutex, Weak};
use std::time::Instant;

type CacheEntry = (Weak<Scene>, Arc<ClipAccel>);
static CACHE: Mutex<Vec<CacheEntry>> = Mutex::new(Vec::new());

/// The cached patches and BVH of `scene`, or new ones:
/// `(accel, cached, build_seconds)`.
fn accel_for(scene: &Arc<Scene>) -> Result<(Arc<ClipAccel>, bool, f64)> {
    {
        let mut c = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        c.retain(|(w, _)| w.strong_count() > 0);
        for (w, a) in c.iter() {
            if std::ptr::eq(w.as_ptr(), Arc::as_ptr(scene)) {
                return Ok((a.clone(), true, 0.0));
            }
        }
    }
    let t0 = Instant::now();
    let acc = Arc::new(ClipAccel::build(scene)?);
    let dt = t0.elapsed().as_secs_f64();
    let mut c = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    c.push((Arc::downgrade(scene), acc.clone()));
    Ok((acc, false, dt))
}

#[allow(clippy::too_many_arguments)]
fn stats_timings<'py>(
    py: Python<'py>,
    summary: &HitSummary,
    st: &ClipStats,
    acc: &ClipAccel,
    cached: bool,
    build: f64,
    trace_s: f64,
    t_start: Instant,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let stats = hit_stats(py, summary)?;
    stats.set_item("bvh_cached", cached)?;
    stats.set_item("patches", acc.patches.len())?;
    stats.set_item("bvh_nodes", acc.nodes.len())?;
    stats.set_item("certified", 0)?;
    stats.set_item("z_fighting", st.z_fighting)?;
    stats.set_item("clip_pieces", st.pieces)?;
    let tm = PyDict::new(py);
    tm.set_item("build", build)?;
    tm.set_item("trace", trace_s)?;
    tm.set_item("total", t_start.elapsed().as_secs_f64())?;
    Ok((stats, tm))
}

/// Arbitrary rays. Returns `(arrays, stats, timings)`. With `all_hits`,
/// `arrays` holds every hit: flat `t`, `surface`, `uv`, `error_bound`
/// (sorted by t per ray), the CSR `offsets` (n + 1) and per ray `status`
/// and `iterations`; the stats count rays as for the nearest hit (a ray
/// with hits is converged).
#[pyfunction]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
#[pyo3(signature = (scene, origins, directions, tol=None, max_iter=16, t_max=f64::INFINITY, t_min=None, outputs=None, all_hits=false, threads=None))]
fn clip_intersect<'py>(
    py: Python<'py>,
    scene: &PyScene,
    origins: PyReadonlyArray2<'py, f64>,
    directions: PyReadonlyArray2<'py, f64>,
    tol: Option<f64>,
    max_iter: i64,
    t_max: f64,
    t_min: Option<f64>,
    outputs: Option<Vec<String>>,
    all_hits: bool,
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
    let (acc, cached, build) = py.detach(|| accel_for(&sc)).map_err(to_py_err)?;
    let t1 = Instant::now();
    let accept = Accept::for_scene(&sc);
    if !all_hits {
        let (ha, ha_s, st) = run_cancellable(py, threads_arg(threads)?, |cancel| {
            let (hits, st) = trace(&acc, &sc, &accept, &o, &d, &crit, cancel)?;
            let (ha, ha_s) = hit_arrays(&sc, &hits, outs);
            Ok((ha, ha_s, st))
        })?;
        // the trace alone, as before phase 2 joined its worker
        let trace_s = t1.elapsed().as_secs_f64() - ha_s;
        let n = ha.summary.rays;
        let (stats, tm) =
            stats_timings(py, &ha.summary, &st, &acc, cached, build, trace_s, t_start)?;
        let arrays = arrays_dict(py, ha, &[n], outs)?;
        return Ok((arrays, stats, tm));
    }
    let (all, st) = run_cancellable(py, threads_arg(threads)?, |cancel| {
        trace_all(&acc, &sc, &accept, &o, &d, &crit, cancel)
    })?;
    let trace_s = t1.elapsed().as_secs_f64();
    // per ray, its nearest hit (or miss), for the usual counts
    let per_ray: Vec<Hit> = (0..all.status.len())
        .map(
            |i| match all.roots[all.offsets[i]..all.offsets[i + 1]].first() {
                Some(r) if all.status[i] == crate::intersect::hit::Status::Converged => Hit {
                    t: r.t,
                    surface: r.surface as i32,
                    u: r.u,
                    v: r.v,
                    iterations: all.iterations[i],
                    status: all.status[i],
                    residual: r.residual,
                },
                _ => Hit::miss(all.status[i], all.iterations[i]),
            },
        )
        .collect();
    let a = PyDict::new(py);
    let r = &all.roots;
    a.set_item(
        "t",
        r.iter().map(|x| x.t).collect::<Vec<_>>().into_pyarray(py),
    )?;
    a.set_item(
        "surface",
        r.iter()
            .map(|x| x.surface as i32)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    let uv = numpy::ndarray::Array2::from_shape_vec(
        (r.len(), 2),
        r.iter().flat_map(|x| [x.u, x.v]).collect(),
    )
    .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    a.set_item("uv", uv.into_pyarray(py))?;
    a.set_item(
        "error_bound",
        r.iter()
            .map(|x| x.bound)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    a.set_item(
        "residual",
        r.iter()
            .map(|x| x.residual)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    a.set_item(
        "offsets",
        all.offsets
            .iter()
            .map(|&x| x as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    a.set_item(
        "status",
        all.status
            .iter()
            .map(|&s| s as u8)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    let summary = HitSummary::of(&per_ray);
    let (stats, tm) = stats_timings(py, &summary, &st, &acc, cached, build, trace_s, t_start)?;
    Ok((a, stats, tm))
}

/// Camera rays (exactly those of `CameraData.rays()`), the tolerance in
/// pixels as for `martin_render`. Returns `(arrays, stats, timings, (H,
/// W))`, or the window's.
#[pyfunction]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
#[pyo3(signature = (scene, camera, tol_px=1e-3, max_iter=16, t_max=f64::INFINITY, outputs=None, threads=None, window=None))]
fn clip_render<'py>(
    py: Python<'py>,
    scene: &PyScene,
    camera: &PyCamera,
    tol_px: f64,
    max_iter: i64,
    t_max: f64,
    outputs: Option<Vec<String>>,
    threads: Option<i64>,
    window: Option<(i64, i64, i64, i64)>,
) -> PyResult<(
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
    (usize, usize),
)> {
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
    let mut crit = criteria(
        tol_abs,
        tol_depth,
        cam.forward,
        max_iter,
        t_min,
        t_far.max(t_min * 2.0),
    )?;
    // a floor for pieces straddling the eye plane, where the perspective
    // tolerance vanishes: f64 resolution of the scene
    crit.tol_abs = crit.tol_abs.max(1e-15 * scene_diameter(&sc));
    let outs = parse_outputs(outputs)?;
    let (acc, cached, build) = py.detach(|| accel_for(&sc)).map_err(to_py_err)?;
    let t1 = Instant::now();
    let (ha, ha_s, st) = run_cancellable(py, threads_arg(threads)?, |cancel| {
        let (hits, st) = trace_window(
            &acc,
            &sc,
            &Accept::for_scene(&sc),
            &cam,
            &win,
            &crit,
            cancel,
        )?;
        let (ha, ha_s) = hit_arrays(&sc, &hits, outs);
        Ok((ha, ha_s, st))
    })?;
    // the trace alone, as before phase 2 joined its worker
    let trace_s = t1.elapsed().as_secs_f64() - ha_s;
    let shape = (win.height(), win.width());
    let (stats, tm) = stats_timings(py, &ha.summary, &st, &acc, cached, build, trace_s, t_start)?;
    let arrays = arrays_dict(py, ha, &[shape.0, shape.1], outs)?;
    Ok((arrays, stats, tm, shape))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(clip_intersect, m)?)?;
    m.add_function(wrap_pyfunction!(clip_render, m)?)?;
    Ok(())
}
