//! Ray traversal: BVH near to far, Newton from each hit sub-patch's seeds,
//! nearest accepted hit kept (it prunes the rest of the traversal).

use super::bvh::{slab, MAX_DEPTH};
use super::newton::{solve, solve_from, Criteria, Planes};
use super::Accel;
use crate::camera::Camera;
use crate::hit::{Hit, Status};
use crate::scene::Scene;
use glam::DVec3;
use rayon::prelude::*;

/// Rays per parallel work item.
const CHUNK: usize = 256;
/// Failed sub-patches remembered per ray for the second chance.
const MAX_FAILED: usize = 8;

/// Keep the `MAX_FAILED` failed sub-patches with the nearest box entries
/// (ties by index: deterministic).
fn remember(failed: &mut [(usize, f64); MAX_FAILED], n: &mut usize, pi: usize, entry: f64) {
    if *n < MAX_FAILED {
        failed[*n] = (pi, entry);
        *n += 1;
        return;
    }
    let (k, worst) =
        failed
            .iter()
            .enumerate()
            .fold((0, (0usize, f64::NEG_INFINITY)), |acc, (k, f)| {
                if f.1 > acc.1 .1 {
                    (k, *f)
                } else {
                    acc
                }
            });
    if entry < worst.1 {
        failed[k] = (pi, entry);
    }
}

/// Intersect one ray `o + t d` (`d` unit) with the scene.
pub fn trace_ray(acc: &Accel, scene: &Scene, o: DVec3, d: DVec3, c: &Criteria) -> Hit {
    let nodes = &acc.nodes;
    if nodes.is_empty() {
        return Hit::miss(Status::NoSeed, 0);
    }
    let surfs = scene.surfaces();
    let inv = d.recip();
    let pl = Planes::new(o, d);
    let mut best = Hit::miss(Status::NoSeed, 0);
    let mut best_t = c.t_max;
    let mut first_fail: Option<(Status, f64)> = None;
    let mut iters = 0u32;
    let mut stack = [(0u32, 0.0f64); MAX_DEPTH + 8];
    // Sub-patches whose seeds all failed, nearest box entries kept.
    let mut failed = [(0usize, f64::INFINITY); MAX_FAILED];
    let mut n_failed = 0usize;
    let mut sp = 0usize;
    if let Some(t0) = slab(nodes[0].lo, nodes[0].hi, o, inv, best_t) {
        stack[0] = (0, t0);
        sp = 1;
    }
    while sp > 0 {
        sp -= 1;
        let (ni, tn) = stack[sp];
        if tn > best_t {
            continue;
        }
        let node = &nodes[ni as usize];
        if node.count > 0 {
            let (a, b) = (node.start as usize, (node.start + node.count) as usize);
            for (pi, patch) in acc.patches[a..b].iter().enumerate() {
                let Some(entry) = slab(patch.lo, patch.hi, o, inv, best_t) else {
                    continue;
                };
                let mut found = false;
                let s = &surfs[patch.surface as usize];
                // Seeds: the interval's centre; for leaves on the domain
                // border, then the midpoint of each border edge (tried only
                // if the previous seed failed).
                let uc = 0.5 * (patch.u0 + patch.u1);
                let vc = 0.5 * (patch.v0 + patch.v1);
                let seeds = [
                    (true, uc, vc),
                    (patch.border & 1 != 0, patch.u0, vc),
                    (patch.border & 2 != 0, patch.u1, vc),
                    (patch.border & 4 != 0, uc, patch.v0),
                    (patch.border & 8 != 0, uc, patch.v1),
                ];
                for &(on, u, v) in &seeds {
                    if !on {
                        continue;
                    }
                    let r = solve(s, patch, o, d, &pl, u, v, c);
                    iters += r.iterations;
                    if r.status == Status::Converged {
                        if r.t < best_t {
                            best_t = r.t;
                            best = r.to_hit(patch.surface as i32);
                        }
                        found = true;
                        break;
                    }
                    if first_fail.is_none() {
                        first_fail = Some((r.status, r.residual));
                    }
                }
                if !found {
                    remember(&mut failed, &mut n_failed, a + pi, entry);
                }
            }
        } else {
            let (l, r) = (ni + 1, node.start);
            let tl = slab(nodes[l as usize].lo, nodes[l as usize].hi, o, inv, best_t);
            let tr = slab(nodes[r as usize].lo, nodes[r as usize].hi, o, inv, best_t);
            // push the far child first, so the near one is popped first
            match (tl, tr) {
                (Some(a), Some(b)) => {
                    let (near, far) = if a <= b {
                        ((l, a), (r, b))
                    } else {
                        ((r, b), (l, a))
                    };
                    stack[sp] = far;
                    stack[sp + 1] = near;
                    sp += 2;
                }
                (Some(a), None) => {
                    stack[sp] = (l, a);
                    sp += 1;
                }
                (None, Some(b)) => {
                    stack[sp] = (r, b);
                    sp += 1;
                }
                (None, None) => {}
            }
        }
    }
    // Second chance: a sub-patch in front of the accepted hit whose seeds
    // all failed may hold the nearest root (a start outside Newton's basin,
    // e.g. with a crowded rational parametrisation, or at a C0 crease);
    // reporting the farther hit would then be a silent wrong answer. Such
    // sub-patches are retried from a 3 x 3 grid of starts.
    for &(pi, entry) in &failed[..n_failed] {
        if entry >= best_t {
            continue;
        }
        let patch = &acc.patches[pi];
        let s = &surfs[patch.surface as usize];
        'grid: for a in 0..3 {
            for b in 0..3 {
                if a == 1 && b == 1 {
                    continue; // the centre was tried
                }
                let u = patch.u0
                    + (patch.u1 - patch.u0) * (0.5 * a as f64 + 0.0) * 0.9
                    + 0.05 * (patch.u1 - patch.u0);
                let v = patch.v0
                    + (patch.v1 - patch.v0) * (0.5 * b as f64 + 0.0) * 0.9
                    + 0.05 * (patch.v1 - patch.v0);
                let r = solve_from(s, patch, o, d, &pl, u, v, c, true);
                iters = iters.saturating_add(r.iterations);
                if r.status == Status::Converged {
                    if r.t < best_t {
                        best_t = r.t;
                        best = r.to_hit(patch.surface as i32);
                    }
                    break 'grid;
                }
            }
        }
    }
    if !best.is_hit() {
        if let Some((st, res)) = first_fail {
            best = Hit::miss(st, 0);
            best.residual = res;
        }
    }
    best.iterations = iters;
    best
}

/// Intersect a batch of rays (`dirs` unit), in parallel over chunks; the
/// result does not depend on the thread count (every ray is independent).
pub fn trace(
    acc: &Accel,
    scene: &Scene,
    origins: &[DVec3],
    dirs: &[DVec3],
    c: &Criteria,
) -> Vec<Hit> {
    let n = origins.len().min(dirs.len());
    let mut out = vec![Hit::miss(Status::NoSeed, 0); n];
    out.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(ci, chunk)| {
            for (k, h) in chunk.iter_mut().enumerate() {
                let i = ci * CHUNK + k;
                *h = trace_ray(acc, scene, origins[i], dirs[i], c);
            }
        });
    out
}

/// Intersect every pixel ray of `cam` (row-major, the rays of
/// `Camera::ray`, i.e. exactly those of `Camera.rays()`). Hits closer than
/// the camera's near plane (depth along `forward` below `near`) are
/// rejected like hits at `t <= t_min`.
pub fn trace_camera(acc: &Accel, scene: &Scene, cam: &Camera, c: &Criteria) -> Vec<Hit> {
    let (w, h) = (cam.width, cam.height);
    let mut out = vec![Hit::miss(Status::NoSeed, 0); w * h];
    out.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(ci, chunk)| {
            for (k, hit) in chunk.iter_mut().enumerate() {
                let idx = ci * CHUNK + k;
                let (o, d) = cam.ray(idx / w, idx % w);
                // the near clipping plane: depth along forward >= near
                let mut cr = *c;
                cr.t_min = c.t_min.max(cam.near / d.dot(cam.forward));
                *hit = trace_ray(acc, scene, o, d, &cr);
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::Surface;
    use std::sync::Arc;

    /// Bilinear square [-1, 1]^2 at z = 0 and a bicubic bump above it.
    fn scene() -> Scene {
        let sq = Surface::try_new(
            vec![
                DVec3::new(-1., -1., 0.),
                DVec3::new(-1., 1., 0.),
                DVec3::new(1., -1., 0.),
                DVec3::new(1., 1., 0.),
            ],
            2,
            2,
            vec![0., 0., 1., 1.],
            vec![0., 0., 1., 1.],
            1,
            1,
            None,
        )
        .unwrap();
        Scene::new(vec![Arc::new(sq)])
    }

    #[test]
    fn plane_hits_at_exact_depth_and_misses_outside() {
        let sc = scene();
        let acc = Accel::build(&sc, 1e-3).unwrap();
        let c = Criteria {
            tol_abs: 1e-12,
            tol_depth: 0.0,
            forward: DVec3::ZERO,
            max_iter: 16,
            t_min: 1e-9,
            t_max: f64::INFINITY,
        };
        let d = DVec3::new(0.1, -0.2, -1.0).normalize();
        let o = DVec3::new(0.3, 0.4, 2.0);
        let h = trace_ray(&acc, &sc, o, d, &c);
        assert!(h.is_hit());
        // exact: t = 2 / |d.z|; tol 1e-12 off the ray, ~1e-12 along it
        assert!((h.t - 2.0 / d.z.abs()).abs() < 1e-11);
        let p = o + d * h.t;
        assert!((h.u - (p.x + 1.0) / 2.0).abs() < 1e-11 && (h.v - (p.y + 1.0) / 2.0).abs() < 1e-11);
        // outside the square, or pointing away, or beyond t_max: no hit
        assert!(!trace_ray(&acc, &sc, DVec3::new(3.0, 0.0, 2.0), d, &c).is_hit());
        assert!(!trace_ray(&acc, &sc, o, -d, &c).is_hit());
        let c2 = Criteria { t_max: 1.0, ..c };
        assert!(!trace_ray(&acc, &sc, o, d, &c2).is_hit());
    }
}
