//! Bézier clipping (Nishita, Sederberg and Kakimoto 1990), in the robust
//! form of Efremov, Havran and Seidel 2005: the third intersector. It
//! needs no start value and finds every intersection along a ray.
//!
//! * [`frame`]: the ray as two planes and a direction; a patch's
//!   homogeneous net mapped into that frame is its distance-space net.
//! * [`hull`]: the convex-hull clip of a distance control polygon, and the
//!   test that a piece holds at most one root.
//! * [`driver`]: clipping one patch: exclusion, clipping, subdivision,
//!   Newton where it is safe, termination on a guaranteed size.
//! * [`mod@trace`]: one ray: the BVH of the scene's Bézier patches (the
//!   baseline's BVH, [`crate::martin::bvh`]), the nearest root pruning the
//!   rest, or every root merged where they are one.
//!
//! Every root passes [`crate::intersect::accept::Accept::root`], so trims
//! apply; patches and pieces wholly outside a trim are skipped.

pub mod driver;
pub mod frame;
pub mod hull;
pub mod trace;

use crate::camera::{Camera, Window};
use crate::error::{Error, Result};
use crate::geometry::bezier::{nets, BezierNet};
use crate::geometry::trim::RectClass;
use crate::intersect::accept::Accept;
use crate::intersect::batch::{par_rays, pixel_ray};
use crate::intersect::hit::{Hit, Status};
use crate::intersect::newton::planes::Criteria;
use crate::intersect::{Intersector, Ray};
use crate::martin::bvh::{self, Node};
use crate::scene::Scene;
use driver::Root;
use glam::DVec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// Rays per parallel work item.
const CHUNK: usize = 128;

/// One Bézier patch of a surface, with its box.
#[derive(Debug, Clone)]
pub struct ClipPatch {
    pub surface: u32,
    pub net: BezierNet,
    pub lo: DVec3,
    pub hi: DVec3,
}

/// The scene's Bézier patches (one per knot-span rectangle, in BVH leaf
/// order) and the BVH over their control-point boxes.
#[derive(Debug, Clone)]
pub struct ClipAccel {
    pub patches: Vec<ClipPatch>,
    pub nodes: Vec<Node>,
}

impl ClipAccel {
    /// Decompose every surface of `scene` into rational Bézier patches
    /// (knot insertion), drop those wholly outside a trim, and build the BVH.
    pub fn build(scene: &Scene) -> Result<ClipAccel> {
        if scene.len() > u32::MAX as usize {
            return Err(Error::invalid("scene", "too many surfaces"));
        }
        let (slo, shi) = scene.control_bounds();
        let diam = (shi - slo).length();
        let diam = if diam.is_finite() { diam } else { 0.0 };
        let per: Vec<Vec<ClipPatch>> = scene
            .surfaces()
            .par_iter()
            .enumerate()
            .map(|(i, s)| {
                nets(s)
                    .into_iter()
                    .filter(|b| {
                        scene.trim(i).is_none_or(|t| {
                            t.classify_rect(b.u.0, b.u.1, b.v.0, b.v.1) != RectClass::Out
                        })
                    })
                    .map(|b| {
                        let (mut lo, mut hi) =
                            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
                        for h in &b.net {
                            let p = h.truncate() / h.w;
                            lo = lo.min(p);
                            hi = hi.max(p);
                        }
                        // against rounding, as the baseline's boxes
                        let pad = 1e-9 * diam + 1e-7 * (hi - lo).length();
                        ClipPatch {
                            surface: i as u32,
                            net: b,
                            lo: lo - DVec3::splat(pad),
                            hi: hi + DVec3::splat(pad),
                        }
                    })
                    .collect()
            })
            .collect();
        let all: Vec<ClipPatch> = per.into_iter().flatten().collect();
        if all.len() > u32::MAX as usize / 2 {
            return Err(Error::invalid("scene", "too many Bézier patches"));
        }
        let boxes: Vec<_> = all.iter().map(|p| (p.lo, p.hi)).collect();
        let (nodes, order) = bvh::build(&boxes);
        let patches = order.iter().map(|&i| all[i as usize].clone()).collect();
        Ok(ClipAccel { patches, nodes })
    }
}

/// Bézier clipping as an [`Intersector`].
pub struct BezierClip<'a> {
    pub accel: &'a ClipAccel,
    pub scene: &'a Scene,
    pub criteria: Criteria,
}

impl Intersector for BezierClip<'_> {
    fn nearest(&self, ray: &Ray, t_min: f64, t_max: f64) -> Hit {
        let c = Criteria {
            t_min,
            t_max,
            ..self.criteria
        };
        let acc = Accept::for_scene(self.scene);
        trace::nearest(self.accel, self.scene, &acc, ray.origin, ray.direction, &c).0
    }
}

/// Per-batch counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ClipStats {
    /// Pieces examined, all rays together.
    pub pieces: u64,
    /// Rays on which two surfaces met within the z-fighting distance.
    pub z_fighting: usize,
}

impl ClipStats {
    fn add(&mut self, i: trace::RayInfo) {
        self.pieces += i.pieces as u64;
        self.z_fighting += i.z_fight as usize;
    }
}

/// Every hit of a batch of rays, CSR style: ray `i` owns
/// `roots[offsets[i]..offsets[i + 1]]`, sorted by t.
#[derive(Debug, Clone, Default)]
pub struct AllHits {
    pub offsets: Vec<usize>,
    pub roots: Vec<Root>,
    /// Per ray: `Converged` (hits), `NoSeed` (none), `Unresolved`.
    pub status: Vec<Status>,
    /// Per ray: Newton iterations.
    pub iterations: Vec<u32>,
}

/// One ray's hits, status and Newton iterations.
type RayHits = (Vec<Root>, Status, u32);

/// Sum chunk counters in chunk order; `Interrupted` if one was cancelled.
fn sum(parts: &[Option<ClipStats>]) -> Result<ClipStats> {
    let mut all = ClipStats::default();
    for p in parts {
        let p = p.ok_or(Error::Interrupted)?;
        all.pieces += p.pieces;
        all.z_fighting += p.z_fighting;
    }
    Ok(all)
}

/// The nearest hit of every ray (`dirs` unit), in parallel over chunks;
/// independent of the thread count. `cancel` is checked between chunks.
pub fn trace(
    acc: &ClipAccel,
    scene: &Scene,
    accept: &Accept,
    origins: &[DVec3],
    dirs: &[DVec3],
    c: &Criteria,
    cancel: &AtomicBool,
) -> Result<(Vec<Hit>, ClipStats)> {
    let n = origins.len().min(dirs.len());
    let (out, st) = par_rays(n, CHUNK, cancel, |i, st: &mut ClipStats| {
        let (hit, info) = trace::nearest(acc, scene, accept, origins[i], dirs[i], c);
        st.add(info);
        hit
    });
    Ok((out, sum(&st)?))
}

/// Every hit of every ray (see [`trace::all`]).
pub fn trace_all(
    acc: &ClipAccel,
    scene: &Scene,
    accept: &Accept,
    origins: &[DVec3],
    dirs: &[DVec3],
    c: &Criteria,
    cancel: &AtomicBool,
) -> Result<(AllHits, ClipStats)> {
    let n = origins.len().min(dirs.len());
    let idx: Vec<usize> = (0..n).collect();
    let parts: Vec<Option<(Vec<RayHits>, ClipStats)>> = idx
        .par_chunks(CHUNK)
        .map(|chunk| {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            let mut st = ClipStats::default();
            let rays = chunk
                .iter()
                .map(|&i| {
                    let (r, s, info, it) = trace::all(acc, scene, accept, origins[i], dirs[i], c);
                    st.add(info);
                    (r, s, it)
                })
                .collect();
            Some((rays, st))
        })
        .collect();
    let mut out = AllHits {
        offsets: vec![0],
        ..AllHits::default()
    };
    let mut stats = Vec::with_capacity(parts.len());
    for p in parts {
        let Some((rays, st)) = p else {
            return Err(Error::Interrupted);
        };
        stats.push(Some(st));
        for (r, s, it) in rays {
            out.roots.extend(r);
            out.offsets.push(out.roots.len());
            out.status.push(s);
            out.iterations.push(it);
        }
    }
    Ok((out, sum(&stats)?))
}

/// The nearest hit of every pixel ray of `win` (row-major over the
/// window; the rays of `Camera::ray`, exactly those of `Camera.rays()`);
/// hits nearer than the camera's near plane are rejected like hits at
/// `t <= t_min`.
pub fn trace_window(
    acc: &ClipAccel,
    scene: &Scene,
    accept: &Accept,
    cam: &Camera,
    win: &Window,
    c: &Criteria,
    cancel: &AtomicBool,
) -> Result<(Vec<Hit>, ClipStats)> {
    let (out, st) = par_rays(win.len(), CHUNK, cancel, |k, st: &mut ClipStats| {
        let (o, d, cr) = pixel_ray(cam, win, k, c);
        let (hit, info) = trace::nearest(acc, scene, accept, o, d, &cr);
        st.add(info);
        hit
    });
    Ok((out, sum(&st)?))
}

#[cfg(test)]
mod tests;
