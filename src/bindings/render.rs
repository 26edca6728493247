//! Bindings of the prior-map renderer ([`crate::render`]), the map itself
//! and PNG encoding. Long work runs on a scoped worker thread with the GIL
//! released; the calling thread polls for signals every 20 ms and cancels
//! the worker (checked between tiles) on Ctrl-C.

use super::result::{arrays_dict, hit_arrays, hit_stats};
use super::run::{run_cancellable, threads_arg, window_arg};
use super::scene::{PyCamera, PyScene};
use super::to_py_err;
use crate::camera::{Camera, Projection};
use crate::error::Error;
use crate::intersect::accept::Accept;
use crate::intersect::hit::Outputs;
use crate::intersect::newton::Solver;
use crate::prior_map::{rgb8_image, Encoding, LAYERS};
use crate::render::{self, Options, Prepared};
use crate::scene::Scene;
use numpy::ndarray::{Array2, Array3, Array4};
use numpy::{IntoPyArray, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex, Weak};
use std::time::Instant;

type RenderTuple<'py> = (
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
    (usize, usize),
);

/// Prepared renders of recent window renders (tiles), newest last, so that
/// the windows of one camera share one map geometry (the tessellation of
/// the whole camera, the same for each of them). Weakly keyed by the scene
/// (an entry dies with it), then by the camera's exact bits and the
/// encoding; at most [`PREPARED_KEEP`] entries.
type PreparedEntry = (Weak<Scene>, Vec<u64>, Encoding, Arc<Prepared>);
static PREPARED: Mutex<Vec<PreparedEntry>> = Mutex::new(Vec::new());
/// Cameras whose prepared data is kept per process.
const PREPARED_KEEP: usize = 2;

/// Every field of a camera, as bits (`-0.0` and `0.0` differ).
fn camera_bits(c: &Camera) -> Vec<u64> {
    let (tag, a, b) = match c.projection {
        Projection::Perspective { tan_x, tan_y } => (0, tan_x, tan_y),
        Projection::Orthographic { half_w, half_h } => (1, half_w, half_h),
    };
    let mut k: Vec<u64> = [c.eye, c.right, c.up, c.forward]
        .iter()
        .flat_map(|v| v.to_array())
        .chain([a, b, c.near, c.far])
        .map(f64::to_bits)
        .collect();
    k.extend([tag, c.width as u64, c.height as u64]);
    k
}

/// The prepared render of `(scene, camera, encoding)`, cached or new.
/// Returns `(prepared, cached, seconds spent preparing)`.
fn prepared_for(
    scene: &Arc<Scene>,
    camera: &Camera,
    encoding: Encoding,
    cancel: &AtomicBool,
) -> crate::Result<(Arc<Prepared>, bool, f64)> {
    let key = camera_bits(camera);
    let find = |c: &mut Vec<PreparedEntry>| {
        c.retain(|(w, _, _, _)| w.strong_count() > 0);
        let at = c.iter().position(|(w, k, e, _)| {
            std::ptr::eq(w.as_ptr(), Arc::as_ptr(scene)) && *k == key && *e == encoding
        })?;
        let entry = c.remove(at);
        let prep = entry.3.clone();
        c.push(entry); // most recently used last
        Some(prep)
    };
    if let Some(p) = find(&mut PREPARED.lock().unwrap_or_else(|e| e.into_inner())) {
        return Ok((p, true, 0.0));
    }
    let t0 = Instant::now();
    let prep = Arc::new(render::prepare(scene, camera, encoding, cancel)?);
    let dt = t0.elapsed().as_secs_f64();
    let mut c = PREPARED.lock().unwrap_or_else(|e| e.into_inner());
    if find(&mut c).is_none() {
        c.push((Arc::downgrade(scene), key, encoding, prep.clone()));
        if c.len() > PREPARED_KEEP {
            c.remove(0);
        }
    }
    Ok((prep, false, dt))
}

/// Render with the prior-values map. Returns `(arrays, stats, timings, (H, W))`,
/// the layout of `martin_render`; with `window = (x0, y0, x1, y1)` only
/// those pixels (`[x0, x1) x [y0, y1)`), arrays of shape `(y1 - y0, x1 - x0)`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (scene, camera, encoding="float", tol_px=1e-7, max_iter=16, solver="cramer", outputs=vec![], threads=None, force_rational=false, window=None))]
fn render_prior_map<'py>(
    py: Python<'py>,
    scene: PyRef<'py, PyScene>,
    camera: PyRef<'py, PyCamera>,
    encoding: &str,
    tol_px: f64,
    max_iter: i64,
    solver: &str,
    outputs: Vec<String>,
    threads: Option<i64>,
    force_rational: bool,
    window: Option<(i64, i64, i64, i64)>,
) -> PyResult<RenderTuple<'py>> {
    let t0 = Instant::now();
    let enc = Encoding::parse(encoding).map_err(to_py_err)?;
    let solver = Solver::parse(solver).map_err(to_py_err)?;
    let opts =
        Options::try_new(enc, tol_px, max_iter, solver, force_rational).map_err(to_py_err)?;
    let outputs = Outputs::parse(&outputs).map_err(to_py_err)?;
    let threads = threads_arg(threads)?;
    let sc = scene.inner.clone();
    let cam = camera.inner;
    let win = window_arg(&cam, window)?;
    // A window (a tile) reuses the map geometry of its camera, prepared by
    // an earlier window of the same scene and camera (see `prepared_for`);
    // a whole image prepares its own.
    // Phase 2 (the output arrays) runs in the same worker and pool.
    let (out, map_cached, ha, ha_s) = run_cancellable(py, threads, |cancel| {
        let (o, cached) = if window.is_none() {
            let o = render::render_window(&sc, &cam, &win, &opts, &Accept::for_scene(&sc), cancel)?;
            (o, false)
        } else {
            let (prep, cached, prep_s) = prepared_for(&sc, &cam, enc, cancel)?;
            let mut o =
                render::render_prepared(&prep, &win, &opts, &Accept::for_scene(&sc), cancel)?;
            o.stats.map_s = prep_s;
            (o, cached)
        };
        let (ha, ha_s) = hit_arrays(&sc, &o.hits, outputs);
        Ok((o, cached, ha, ha_s))
    })?;
    let tg = Instant::now();
    let shape = (win.height(), win.width());
    let st = hit_stats(py, &ha.summary)?;
    let arrays = arrays_dict(py, ha, &[shape.0, shape.1], outputs)?;
    let geometry_s = ha_s + tg.elapsed().as_secs_f64();
    let s = &out.stats;
    st.set_item("silhouette_recovered", s.silhouette_recovered)?;
    st.set_item("silhouette_tried", s.silhouette_tried)?;
    st.set_item("second_candidate_hits", s.second_candidate_hits)?;
    st.set_item("z_fighting", s.z_fighting)?;
    st.set_item("rescued", s.rescued)?;
    st.set_item("certified", s.certified)?;
    st.set_item("lost", s.lost)?;
    st.set_item("margin_px", s.margin_px)?;
    st.set_item("tessellation_error_px", s.err_px)?;
    st.set_item("triangles", s.triangles)?;
    st.set_item("spans", s.spans)?;
    st.set_item("culled_spans", s.culled_spans)?;
    st.set_item("layers", LAYERS)?;
    st.set_item("map_cached", map_cached)?;
    let tm = PyDict::new(py);
    tm.set_item("map", s.map_s)?;
    tm.set_item("newton", s.newton_s)?;
    tm.set_item("geometry", geometry_s)?;
    tm.set_item("total", t0.elapsed().as_secs_f64())?;
    Ok((arrays, st, tm, shape))
}

/// The prior-values map as arrays (all layers), or the paper's RGB image.
#[pyfunction]
#[pyo3(signature = (scene, camera, encoding="float", threads=None))]
fn prior_map<'py>(
    py: Python<'py>,
    scene: PyRef<'py, PyScene>,
    camera: PyRef<'py, PyCamera>,
    encoding: &str,
    threads: Option<i64>,
) -> PyResult<Bound<'py, PyDict>> {
    let enc = Encoding::parse(encoding).map_err(to_py_err)?;
    let threads = threads_arg(threads)?;
    let sc = scene.inner.clone();
    let cam = camera.inner;
    let (map, cs) = run_cancellable(py, threads, |cancel| {
        render::prior_map(&sc, &cam, enc, cancel)
    })?;
    let (h, w) = (cam.height, cam.width);
    let d = PyDict::new(py);
    let mut surf = Array3::<i32>::zeros((h, w, LAYERS));
    let mut uv = Array4::<f64>::zeros((h, w, LAYERS, 2));
    let mut depth = Array3::<f64>::zeros((h, w, LAYERS));
    for i in 0..h {
        for j in 0..w {
            for (k, c) in map.at(i, j).iter().enumerate() {
                surf[[i, j, k]] = c.surface;
                uv[[i, j, k, 0]] = c.u;
                uv[[i, j, k, 1]] = c.v;
                depth[[i, j, k]] = c.depth;
            }
        }
    }
    let s0 = Array2::from_shape_fn((h, w), |(i, j)| surf[[i, j, 0]]);
    let d0 = Array2::from_shape_fn((h, w), |(i, j)| depth[[i, j, 0]]);
    let uv0 = Array3::from_shape_fn((h, w, 2), |(i, j, k)| uv[[i, j, 0, k]]);
    d.set_item("surface", s0.into_pyarray(py))?;
    d.set_item("uv0", uv0.into_pyarray(py))?;
    d.set_item("depth", d0.into_pyarray(py))?;
    d.set_item("surface_layers", surf.into_pyarray(py))?;
    d.set_item("uv0_layers", uv.into_pyarray(py))?;
    d.set_item("depth_layers", depth.into_pyarray(py))?;
    d.set_item("margin_px", map.margin)?;
    d.set_item("tessellation_error_px", map.err_px)?;
    d.set_item("triangles", map.triangles)?;
    d.set_item("spans", map.spans)?;
    d.set_item("culled_spans", map.culled_spans)?;
    if enc == Encoding::Rgb8 {
        let img = Array3::from_shape_vec((h, w, 3), rgb8_image(&map, &cs))
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        d.set_item("image", img.into_pyarray(py))?;
    }
    Ok(d)
}

/// Encode an (H, W), (H, W, 3) or (H, W, 4) uint8 array as PNG bytes.
#[pyfunction]
fn encode_png<'py>(
    py: Python<'py>,
    image: PyReadonlyArrayDyn<'py, u8>,
) -> PyResult<Bound<'py, PyBytes>> {
    let shape = image.shape().to_vec();
    let (h, w, c) = match shape.as_slice() {
        [h, w] => (*h, *w, 1),
        [h, w, c] => (*h, *w, *c),
        _ => {
            return Err(to_py_err(Error::invalid(
                "image",
                format!("must be (H, W) or (H, W, C), got shape {shape:?}"),
            )))
        }
    };
    let data: Vec<u8> = image.as_array().iter().copied().collect();
    let bytes = py
        .detach(|| crate::image::encode_png(&data, w, h, c))
        .map_err(to_py_err)?;
    Ok(PyBytes::new(py, &bytes))
}

/// Private: refine one start `(u0, v0)` on surface `surface` at pixel
/// (i, j). Returns `(u, v, iterations, status, residual_px, t)`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (scene, camera, i, j, surface, u0, v0, sheet=0, tol_px=1e-7, max_iter=16, solver="cramer"))]
fn _newton_solve(
    scene: PyRef<'_, PyScene>,
    camera: PyRef<'_, PyCamera>,
    i: usize,
    j: usize,
    surface: usize,
    u0: f64,
    v0: f64,
    sheet: i8,
    tol_px: f64,
    max_iter: i64,
    solver: &str,
) -> PyResult<(f64, f64, u32, u8, f64, f64)> {
    let solver = Solver::parse(solver).map_err(to_py_err)?;
    let opts =
        Options::try_new(Encoding::Float, tol_px, max_iter, solver, false).map_err(to_py_err)?;
    let cam = camera.inner;
    let s = scene
        .inner
        .surfaces()
        .get(surface)
        .ok_or_else(|| to_py_err(Error::invalid("surface", format!("no surface {surface}"))))?;
    if i >= cam.height || j >= cam.width {
        return Err(to_py_err(Error::invalid("i", "pixel outside the image")));
    }
    let o = render::solve_one(s, &cam, i, j, u0, v0, sheet, &opts);
    Ok((o.u, o.v, o.iterations, o.status as u8, o.residual, o.t))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(render_prior_map, m)?)?;
    m.add_function(wrap_pyfunction!(prior_map, m)?)?;
    m.add_function(wrap_pyfunction!(encode_png, m)?)?;
    m.add_function(wrap_pyfunction!(_newton_solve, m)?)?;
    m.add("PRIOR_MAP_LAYERS", LAYERS)?;
    Ok(())
}
