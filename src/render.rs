//! Orchestration of the prior-map renderer: camera-space nets, stage 1
//! (the map, [`crate::prior_map`]), stage 2 (Newton per pixel over the
//! map's candidates, [`crate::newton`]), rayon over tiles, cancellation
//! between tiles. Output is one [`Hit`] per pixel, row-major; world
//! positions and normals are phase 2 ([`crate::hit::hit_geometry`]).
//!
//! Per pixel:
//! * candidates are the map's layers, nearest first; an empty pixel within
//!   the silhouette margin of covered pixels takes the candidates of its
//!   nearest covered neighbours (one ring of Chebyshev distance at a time);
//! * each candidate is refined; the nearest accepted hit wins. After a hit,
//!   candidates whose map depth lies beyond the hit's depth by more than
//!   [`DEPTH_SLACK`] (relative) plus a few pixel footprints are farther
//!   layers (e.g. the back of a closed surface) and are skipped;
//! * the reported status of a miss is that of its nearest candidate.
//!
//! Determinism: every pixel's result depends only on the map and the
//! pixel, never on the schedule, so output is bitwise identical for any
//! thread count.

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::hit::{Hit, Status};
use crate::newton::{solve, Params, ProjCtrl, Refine};
use crate::prior_map::{self, Candidate, Encoding, Layers, PriorMap, LAYERS, TILE};
use crate::scene::Scene;
use crate::surface::Surface;
use glam::{DVec3, DVec4};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Relative depth slack when deciding whether a later candidate could
/// still be nearer than an accepted hit.
pub const DEPTH_SLACK: f64 = 0.02;
/// Largest `max_iter` accepted (iterations are reported as uint8).
pub const MAX_ITER_LIMIT: i64 = 255;

/// Options of a render.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    pub encoding: Encoding,
    pub tol_px: f64,
    pub max_iter: u32,
    pub refine: Refine,
    /// Private benchmark switch: push polynomial surfaces through the
    /// rational (homogeneous, weights = 1) path.
    pub force_rational: bool,
}

impl Options {
    /// Validated options.
    pub fn try_new(
        encoding: Encoding,
        tol_px: f64,
        max_iter: i64,
        refine: Refine,
        force_rational: bool,
    ) -> Result<Self> {
        if !(tol_px.is_finite() && tol_px > 0.0) {
            return Err(Error::invalid(
                "tol_px",
                format!("must be finite and > 0, got {tol_px}"),
            ));
        }
        if !(1..=MAX_ITER_LIMIT).contains(&max_iter) {
            return Err(Error::invalid(
                "max_iter",
                format!("must be in [1, {MAX_ITER_LIMIT}], got {max_iter}"),
            ));
        }
        Ok(Self {
            encoding,
            tol_px,
            max_iter: max_iter as u32,
            refine,
            force_rational,
        })
    }
}

/// Counters of a render beyond the per-status counts.
#[derive(Debug, Clone, Copy, Default)]
pub struct Stats {
    /// Hits at pixels the map left empty (found through the silhouette margin).
    pub silhouette_recovered: usize,
    /// Pixels the margin search gave candidates to.
    pub silhouette_tried: usize,
    /// Hits won by a candidate other than the map's nearest.
    pub second_candidate_hits: usize,
    pub margin_px: usize,
    pub err_px: f64,
    pub triangles: usize,
    pub spans: usize,
    pub culled_spans: usize,
    pub map_s: f64,
    pub refine_s: f64,
}

/// Hits (row-major) and statistics.
#[derive(Debug, Clone)]
pub struct Output {
    pub hits: Vec<Hit>,
    pub stats: Stats,
}

/// A camera-space net: polynomial points or homogeneous points.
enum Net<'a> {
    Poly(&'a [DVec3]),
    Rat(&'a [DVec4]),
}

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
    let map = prior_map::build(&cam, camera, encoding, cancel)?;
    Ok((map, cam))
}

/// Candidates for an empty pixel: those of the nearest covered pixels
/// within `margin` (Chebyshev rings), distinct surfaces, in scan order.
fn margin_seeds(map: &PriorMap, i: usize, j: usize) -> Layers {
    let mut out = [Candidate::NONE; LAYERS];
    let mut n = 0;
    let (h, w) = (map.height as isize, map.width as isize);
    let (i, j) = (i as isize, j as isize);
    for r in 1..=map.margin as isize {
        for di in -r..=r {
            let ii = i + di;
            if ii < 0 || ii >= h {
                continue;
            }
            let step = if di == -r || di == r { 1 } else { 2 * r };
            let mut dj = -r;
            while dj <= r {
                let jj = j + dj;
                dj += step;
                if jj < 0 || jj >= w {
                    continue;
                }
                for c in map.at(ii as usize, jj as usize) {
                    if c.surface < 0 {
                        break;
                    }
                    if n < LAYERS && out[..n].iter().all(|o| o.surface != c.surface) {
                        out[n] = *c;
                        n += 1;
                    }
                }
            }
        }
        if n > 0 {
            break;
        }
    }
    out
}

struct Ctx<'a> {
    cam: &'a [Surface],
    nets: Vec<Net<'a>>,
    camera: &'a Camera,
    prm: Params,
    map: &'a PriorMap,
}

#[derive(Default, Clone, Copy)]
struct TileCount {
    recovered: usize,
    tried: usize,
    second: usize,
}

#[inline]
fn run<T: ProjCtrl>(
    persp: bool,
    s: &Surface,
    net: &[T],
    xr: f64,
    yr: f64,
    c: &Candidate,
    prm: &Params,
) -> crate::newton::Solve {
    if persp {
        solve::<T, true>(s, net, xr, yr, c.u, c.v, prm)
    } else {
        solve::<T, false>(s, net, xr, yr, c.u, c.v, prm)
    }
}

impl Ctx<'_> {
    fn pixel(&self, i: usize, j: usize, count: &mut TileCount) -> Hit {
        let mut cands = *self.map.at(i, j);
        let from_margin = cands[0].surface < 0;
        if from_margin {
            cands = margin_seeds(self.map, i, j);
            if cands[0].surface < 0 {
                return Hit::miss(Status::NoSeed, 0);
            }
            count.tried += 1;
        }
        let (xr, yr) = self.camera.plane_point(i, j);
        let persp = self.camera.is_perspective();
        let mut best: Option<(Hit, f64, usize)> = None;
        let mut first_fail: Option<(Status, f64)> = None;
        let mut iters = 0u32;
        for (k, c) in cands.iter().enumerate() {
            if c.surface < 0 {
                break;
            }
            if let Some((_, z, _)) = best {
                if !from_margin {
                    let foot = if persp { z * self.prm.pixel } else { self.prm.pixel };
                    let slack = DEPTH_SLACK * z.abs() + 4.0 * (self.map.margin as f64 + 1.0) * foot;
                    if c.depth > z + slack {
                        break;
                    }
                }
            }
            let sid = c.surface as usize;
            let s = &self.cam[sid];
            let o = match self.nets[sid] {
                Net::Poly(n) => run(persp, s, n, xr, yr, c, &self.prm),
                Net::Rat(n) => run(persp, s, n, xr, yr, c, &self.prm),
            };
            iters += o.iterations;
            if o.status == Status::Converged {
                let nearer = best.is_none_or(|(b, _, _)| o.t < b.t);
                if nearer {
                    best = Some((
                        Hit {
                            t: o.t,
                            surface: c.surface,
                            u: o.u,
                            v: o.v,
                            iterations: 0,
                            status: Status::Converged,
                            residual: o.residual_px,
                        },
                        o.depth,
                        k,
                    ));
                }
            } else if first_fail.is_none() {
                first_fail = Some((o.status, o.residual_px));
            }
        }
        match best {
            Some((mut h, _, k)) => {
                h.iterations = iters;
                if from_margin {
                    count.recovered += 1;
                } else if k > 0 {
                    count.second += 1;
                }
                h
            }
            None => {
                let (st, res) = first_fail.unwrap_or((Status::NoSeed, f64::NAN));
                let mut h = Hit::miss(st, iters);
                h.residual = res;
                h
            }
        }
    }
}

/// Render a scene: one hit per pixel (row-major). `cancel` is checked
/// between tiles; when set, the render stops with [`Error::Interrupted`].
pub fn render(
    scene: &Scene,
    camera: &Camera,
    opts: &Options,
    cancel: &AtomicBool,
) -> Result<Output> {
    let t0 = Instant::now();
    let (map, cam) = prior_map(scene, camera, opts.encoding, cancel)?;
    let map_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let forced: Vec<Option<Vec<DVec4>>> = cam
        .iter()
        .map(|s| {
            (opts.force_rational && !s.needs_weights())
                .then(|| s.points().iter().map(|p| p.extend(1.0)).collect())
        })
        .collect();
    let nets = cam
        .iter()
        .zip(&forced)
        .map(|(s, f)| match f {
            Some(h) => Net::Rat(h),
            None if s.needs_weights() => Net::Rat(s.homogeneous()),
            None => Net::Poly(s.points()),
        })
        .collect();
    let ctx = Ctx {
        cam: &cam,
        nets,
        camera,
        prm: Params {
            tol_px: opts.tol_px,
            max_iter: opts.max_iter,
            pixel: camera.pixel_size(),
            refine: opts.refine,
            near: camera.near,
            far: camera.far,
        },
        map: &map,
    };
    let (w, h) = (camera.width, camera.height);
    let (tx, ty) = (w.div_ceil(TILE), h.div_ceil(TILE));
    let tiles: Vec<Option<(Vec<Hit>, TileCount)>> = (0..tx * ty)
        .into_par_iter()
        .map(|b| {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            let (x0, y0) = ((b % tx) * TILE, (b / tx) * TILE);
            let (x1, y1) = ((x0 + TILE).min(w), (y0 + TILE).min(h));
            let mut c = TileCount::default();
            let mut out = Vec::with_capacity((x1 - x0) * (y1 - y0));
            for i in y0..y1 {
                for j in x0..x1 {
                    out.push(ctx.pixel(i, j, &mut c));
                }
            }
            Some((out, c))
        })
        .collect();
    let mut hits = vec![Hit::miss(Status::NoSeed, 0); w * h];
    let mut stats = Stats {
        margin_px: map.margin,
        err_px: map.err_px,
        triangles: map.triangles,
        spans: map.spans,
        culled_spans: map.culled_spans,
        map_s,
        ..Default::default()
    };
    for (b, tile) in tiles.into_iter().enumerate() {
        let (out, c) = tile.ok_or(Error::Interrupted)?;
        stats.silhouette_recovered += c.recovered;
        stats.silhouette_tried += c.tried;
        stats.second_candidate_hits += c.second;
        let (x0, y0) = ((b % tx) * TILE, (b / tx) * TILE);
        let (x1, y1) = ((x0 + TILE).min(w), (y0 + TILE).min(h));
        let tw = x1 - x0;
        for i in y0..y1 {
            hits[i * w + x0..i * w + x1].copy_from_slice(&out[(i - y0) * tw..(i - y0 + 1) * tw]);
        }
    }
    stats.refine_s = t1.elapsed().as_secs_f64();
    Ok(Output { hits, stats })
}
