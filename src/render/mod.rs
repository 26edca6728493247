//! Orchestration of the prior-map renderer: camera-space nets, stage 1
//! (the map, [`crate::prior_map`]), stage 2 (Newton per pixel over the
//! map's candidates, [`crate::intersect::newton`]), rayon over tiles, cancellation
//! between tiles. Output is one [`Hit`] per pixel, row-major; world
//! positions and normals are phase 2 ([`crate::intersect::hit::HitArrays`]).
//!
//! Per pixel:
//! * candidates are the map's layers, nearest first; an empty pixel within
//!   the silhouette margin of covered pixels takes the candidates of its
//!   nearest covered neighbours (one ring of Chebyshev distance at a time);
//! * Newton runs from each candidate; the nearest accepted hit wins. After a hit,
//!   candidates whose map depth lies beyond the hit's depth by more than
//!   [`DEPTH_SLACK`] (relative) plus a few pixel footprints are farther
//!   layers (e.g. the back of a closed surface) and are skipped;
//! * the reported status of a miss is that of its nearest candidate.
//!
//! Determinism: every pixel's result depends only on the map and the
//! pixel, never on the schedule, so output is bitwise identical for any
//! thread count.

mod candidates;
mod coherent;
mod hull_tree;
mod options;
mod pixel;
mod rescue;
mod sheet;
mod stats;
mod surface_grid;

pub use options::*;
pub use stats::{Output, Stats};

use crate::camera::{Camera, Window};
use crate::error::{Error, Result};
use crate::geometry::surface::Surface;
use crate::intersect::accept::Accept;
use crate::intersect::hit::{Hit, Status};
use crate::intersect::newton::kernel::{Patches, Spline};
use crate::intersect::newton::projection::{Params, Wrap};
use crate::intersect::newton::Solve;
use crate::prior_map::{self, Candidate, Encoding, PriorMap};
use crate::scene::Scene;
use candidates::{near_coverage, row_uniform, signature};
use coherent::{Trail, SEG};
use glam::DVec4;
use pixel::{run, Ctx, Net, SpanNets};
use rayon::prelude::*;
use stats::TileCount;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;
use std::time::Instant;
use surface_grid::SurfaceGrid;

/// Camera-space copies of the scene's surfaces (`Camera::to_camera` is affine,
/// so the copies are exact).
pub fn camera_space(scene: &Scene, camera: &Camera) -> Vec<Surface> {
    scene
        .surfaces()
        .par_iter()
        .map(|s| s.map_points(|p| camera.to_camera(p)))
        .collect()
}

/// Build the prior-values map of a scene.
pub fn prior_map(
    scene: &Scene,
    camera: &Camera,
    encoding: Encoding,
    cancel: &AtomicBool,
) -> Result<(PriorMap, Vec<Surface>)> {
    let cam = camera_space(scene, camera);
    let map = prior_map::build(&cam, camera, encoding, scene.trims(), cancel)?;
    Ok((map, cam))
}

/// Solver one start on one (world-space) surface at pixel (i, j), outside
/// any render (for tests and diagnostics).
#[allow(clippy::too_many_arguments)]
pub fn solve_one(
    s: &Surface,
    camera: &Camera,
    i: usize,
    j: usize,
    u0: f64,
    v0: f64,
    sheet: i8,
    opts: &Options,
) -> Solve {
    let cs = s.map_points(|p| camera.to_camera(p));
    let prm = opts.params(camera, 8.0);
    let (xr, yr) = camera.plane_point(i, j);
    let c = Candidate {
        surface: 0,
        u: u0,
        v: v0,
        depth: 0.0,
        orient: -sheet,
    };
    let persp = camera.is_perspective();
    let wrap = Wrap::detect(&cs);
    if cs.needs_weights() {
        let e = Spline {
            s: &cs,
            net: cs.homogeneous(),
        };
        run(persp, &cs, &e, xr, yr, &c, wrap, &prm)
    } else {
        let e = Spline {
            s: &cs,
            net: cs.points(),
        };
        run(persp, &cs, &e, xr, yr, &c, wrap, &prm)
    }
}

/// Render a scene: one hit per pixel (row-major). `cancel` is checked
/// between tiles; when set, the render stops with [`Error::Interrupted`].
pub fn render(
    scene: &Scene,
    camera: &Camera,
    opts: &Options,
    accept: &Accept,
    cancel: &AtomicBool,
) -> Result<Output> {
    render_window(scene, camera, &Window::full(camera), opts, accept, cancel)
}

/// Render the pixels of `win` only: one hit per window pixel (row-major),
/// bitwise identical to the same pixels of [`render`]. The map is that of
/// the whole camera (the same tessellation, margin and culling); only the
/// window's rows and columns plus a halo of `margin` pixels are
/// rasterized, which is all that a pixel's candidates, signatures and
/// coverage look at. The counters of `stats` are those of the window's
/// pixels; `triangles`, `spans`, `culled_spans`, `margin_px` and `err_px`
/// those of the whole camera's map.
pub fn render_window(
    scene: &Scene,
    camera: &Camera,
    win: &Window,
    opts: &Options,
    accept: &Accept,
    cancel: &AtomicBool,
) -> Result<Output> {
    let t0 = Instant::now();
    let prep = prepare(scene, camera, opts.encoding, cancel)?;
    let map_s = t0.elapsed().as_secs_f64();
    let mut out = render_prepared(&prep, win, opts, accept, cancel)?;
    out.stats.map_s = map_s;
    Ok(out)
}

/// What a render of one camera prepares before any pixel: the camera-space
/// surfaces and the prior map's geometry (tessellation, projection,
/// binning: stage 1 up to rasterization). The same for every window of
/// the camera, so that the windows (tiles) of one camera can share it.
pub struct Prepared {
    camera: Camera,
    cam: Vec<Surface>,
    geom: prior_map::Geometry,
}

impl Prepared {
    /// The camera it was prepared for.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The map encoding it was prepared for.
    pub fn encoding(&self) -> Encoding {
        self.geom.encoding()
    }
}

/// Prepare the render of `camera` (see [`Prepared`]). `cancel` is checked
/// between spans.
pub fn prepare(
    scene: &Scene,
    camera: &Camera,
    encoding: Encoding,
    cancel: &AtomicBool,
) -> Result<Prepared> {
    let cam = camera_space(scene, camera);
    let geom = prior_map::prepare(&cam, camera, encoding, scene.trims(), cancel)?;
    Ok(Prepared {
        camera: *camera,
        cam,
        geom,
    })
}

/// [`render_window`] from prepared data (`opts.encoding` must be the
/// prepared one). `stats.map_s` is left at 0: the caller knows what the
/// preparation cost.
pub fn render_prepared(
    prep: &Prepared,
    win: &Window,
    opts: &Options,
    accept: &Accept,
    cancel: &AtomicBool,
) -> Result<Output> {
    if opts.encoding != prep.encoding() {
        return Err(Error::invalid(
            "encoding",
            "differs from the encoding the render was prepared for",
        ));
    }
    let (camera, cam, geom) = (&prep.camera, &prep.cam, &prep.geom);
    let t1 = Instant::now();
    let forced: Vec<Option<Vec<DVec4>>> = cam
        .iter()
        .map(|s| {
            (opts.force_rational && !s.needs_weights())
                .then(|| s.points().iter().map(|p| p.extend(1.0)).collect())
        })
        .collect();
    // Bézier patches of each camera-space net for the monomorphised Newton
    // kernels (degrees up to 3; others keep the B-spline net).
    let persp = camera.is_perspective();
    let nets: Vec<Net> = cam
        .par_iter()
        .zip(&forced)
        .map(|(s, f)| match f {
            Some(h) => Net::Rat(h, Patches::rational(s, persp)),
            None if s.needs_weights() => Net::Rat(s.homogeneous(), Patches::rational(s, persp)),
            None => Net::Poly(s.points(), Patches::poly(s, persp)),
        })
        .collect();
    let wraps: Vec<Wrap> = cam.iter().map(Wrap::detect).collect();
    let bez: Vec<OnceLock<SpanNets>> = cam.iter().map(|_| OnceLock::new()).collect();
    let grid = OnceLock::new();
    let shared = Shared {
        accept: *accept,
        cam,
        nets: &nets,
        camera,
        prm: opts.params(camera, 2.0 * (geom.margin as f64 + 1.0)),
        wraps: &wraps,
        bez: &bez,
        grid: &grid,
    };
    let (w, h) = (camera.width, camera.height);
    let m = geom.margin;
    // Runs of coherent starts are aligned to the image: a window starting
    // inside a run also solves the run's pixels before its first column.
    let xs = win.x0 - win.x0 % SEG;
    // Those columns plus `margin` on each side (clipped to the image).
    let cols = (xs.saturating_sub(m), (win.x1 + m).min(w));
    // The map's rows ry0..ry1 and the columns `cols`.
    let region = |ry0: usize, ry1: usize| {
        let layers = geom.region(cam, ry0, ry1, cols.0, cols.1);
        let orphan = geom.orphan_mask(ry0, ry1, cols.0, cols.1);
        (geom.map_region(layers, cols.1 - cols.0, ry1 - ry0), orphan)
    };
    // Memory: with a halo of at most MAX_HALO rows, each band of TILE rows
    // rasterizes its own rows of the map plus `margin` rows above and
    // below (all that a pixel's candidates, signatures and coverage look
    // at), so the map never exists at full size and peak memory is the
    // hit records plus the requested outputs. A wider halo (a huge
    // tessellation error) would re-rasterize most of the image per band:
    // the window's map is built once instead. Both give bitwise the same
    // hits (`Geometry::region`).
    let full = (m > MAX_HALO).then(|| {
        let (ry0, ry1) = (win.y0.saturating_sub(m), (win.y1 + m).min(h));
        BandMap::new(region(ry0, ry1), ry0, cols.0, true)
    });
    // Bands of TILE rows x the window's width, solved in place. Each
    // pixel's result depends only on the map and the pixel, so the
    // schedule (and the window) cannot change the output.
    let ww = win.width();
    let mut hits = vec![Hit::miss(Status::NoSeed, 0); win.len()];
    let counts: Vec<Option<Vec<TileCount>>> = hits
        .par_chunks_mut(TILE * ww)
        .enumerate()
        .map(|(b, rows)| {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            let y0 = win.y0 + b * TILE;
            let local;
            let band = match &full {
                Some(f) => f,
                None => {
                    let y1 = y0 + rows.len() / ww;
                    let (ry0, ry1) = (y0.saturating_sub(m), (y1 + m).min(h));
                    local = BandMap::new(region(ry0, ry1), ry0, cols.0, false);
                    &local
                }
            };
            let cx = shared.ctx(band);
            // The band's rows in parallel too: a pixel depends on the map
            // and on its row's trail only, so rows are independent, and
            // the work of a band (most of it at silhouettes) is shared out
            // finer than bands. The counters are integers, summed in row
            // order below.
            let per_row: Vec<TileCount> = rows
                .par_chunks_mut(ww)
                .enumerate()
                .map(|(r, row)| {
                    let mut c = TileCount::default();
                    // pixels left of the window only seed its first run
                    // (not counted)
                    let mut outside = TileCount::default();
                    let mut trail = Trail::default();
                    for gj in xs..win.x1 {
                        if gj % SEG == 0 {
                            trail = Trail::default();
                        }
                        if gj < win.x0 {
                            cx.pixel(y0 + r, gj, &mut outside, &mut trail);
                        } else {
                            row[gj - win.x0] = cx.pixel(y0 + r, gj, &mut c, &mut trail);
                        }
                    }
                    c
                })
                .collect();
            Some(per_row)
        })
        .collect();
    let mut stats = Stats {
        margin_px: geom.margin,
        err_px: geom.err_px,
        triangles: geom.triangles,
        spans: geom.spans,
        culled_spans: geom.culled_spans,
        ..Default::default()
    };
    for band in counts {
        for c in &band.ok_or(Error::Interrupted)? {
            stats.add(c);
        }
    }
    stats.newton_s = t1.elapsed().as_secs_f64();
    Ok(Output { hits, stats })
}

/// What every band of a render shares.
struct Shared<'a> {
    accept: Accept<'a>,
    cam: &'a [Surface],
    nets: &'a [Net<'a>],
    camera: &'a Camera,
    prm: Params,
    wraps: &'a [Wrap],
    bez: &'a [OnceLock<SpanNets>],
    grid: &'a OnceLock<SurfaceGrid>,
}

impl<'a> Shared<'a> {
    /// The context of the pixels of `band`.
    fn ctx(&self, band: &'a BandMap) -> Ctx<'a> {
        Ctx {
            accept: self.accept,
            cam: self.cam,
            nets: self.nets,
            camera: self.camera,
            prm: self.prm,
            map: &band.map,
            oi: band.oi,
            oj: band.oj,
            sig: &band.sig,
            uniform: &band.uniform,
            near: &band.near,
            orphan: band.orphan.as_deref(),
            front: &band.front,
            wraps: self.wraps,
            bez: self.bez,
            grid: self.grid,
        }
    }
}

/// A band's rows of the map (or the window's whole map), with each
/// pixel's candidate signature and whether it lies near the coverage.
struct BandMap {
    map: PriorMap,
    /// Image row and column of the map's pixel (0, 0).
    oi: usize,
    oj: usize,
    sig: Vec<u64>,
    /// Per pixel, whether its row is uniform within the margin.
    uniform: Vec<bool>,
    near: Vec<bool>,
    /// Per pixel, whether it lies about the image of a span that no pixel
    /// centre shows (`Geometry::orphan_mask`; `None`: the scene has none).
    orphan: Option<Vec<bool>>,
    /// Per pixel, the smallest depth of the layers of its 3x3 block
    /// (infinite if none).
    front: Vec<f64>,
}

impl BandMap {
    /// The map whose pixel (0, 0) is image pixel `(oi, oj)` (signatures in
    /// parallel if `par`).
    fn new(
        (map, orphan): (PriorMap, Option<Vec<bool>>),
        oi: usize,
        oj: usize,
        par: bool,
    ) -> BandMap {
        let sig: Vec<u64> = if par {
            map.layers.par_iter().map(signature).collect()
        } else {
            map.layers.iter().map(signature).collect()
        };
        let mut near = near_coverage(&map);
        // pixels about a span no centre shows are looked at too
        if let Some(o) = &orphan {
            for (n, &o) in near.iter_mut().zip(o) {
                *n |= o;
            }
        }
        let uniform = row_uniform(&map, &sig);
        let front = block_front(&map);
        BandMap {
            map,
            oi,
            oj,
            sig,
            uniform,
            near,
            orphan,
            front,
        }
    }
}

/// Per pixel of `map`, the smallest depth of the layers of its 3x3 block
/// (infinite if none): a minimum filter, along rows and then columns.
fn block_front(map: &PriorMap) -> Vec<f64> {
    let w = map.width;
    let own: Vec<f64> = map
        .layers
        .iter()
        .map(|l| l.iter().map(|c| c.depth).fold(f64::INFINITY, f64::min))
        .collect();
    let n = own.len();
    let mut rows = own.clone();
    if w > 1 {
        for (o, r) in rows.chunks_exact_mut(w).zip(own.chunks_exact(w)) {
            for (x, &a) in o[1..].iter_mut().zip(&r[..w - 1]) {
                *x = x.min(a);
            }
            for (x, &a) in o[..w - 1].iter_mut().zip(&r[1..]) {
                *x = x.min(a);
            }
        }
    }
    let mut out = rows.clone();
    if n > w {
        for (x, &a) in out[w..].iter_mut().zip(&rows[..n - w]) {
            *x = x.min(a);
        }
        for (x, &a) in out[..n - w].iter_mut().zip(&rows[w..]) {
            *x = x.min(a);
        }
    }
    out
}

#[cfg(test)]
pub(crate) mod tests;
