//! One parallel driver for a batch of independent rays, shared by the
//! intersectors that trace ray by ray (Martin, Bézier clipping).

use super::hit::{Hit, Status};
use super::newton::planes::Criteria;
use crate::camera::{Camera, Window};
use glam::DVec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// The hits of rays `0..n`, `ray(i, counters)` tracing ray `i`, in
/// parallel over chunks of `chunk` rays, each with its own counters. Every
/// ray is independent, so the hits do not depend on the thread count. A
/// chunk started after `cancel` was set is `None` in the counters (the
/// caller reports `Interrupted`).
pub fn par_rays<St, F>(
    n: usize,
    chunk: usize,
    cancel: &AtomicBool,
    ray: F,
) -> (Vec<Hit>, Vec<Option<St>>)
where
    St: Default + Send,
    F: Fn(usize, &mut St) -> Hit + Sync,
{
    let mut out = vec![Hit::miss(Status::NoSeed, 0); n];
    let st = out
        .par_chunks_mut(chunk)
        .enumerate()
        .map(|(ci, hits)| {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            let mut st = St::default();
            for (k, h) in hits.iter_mut().enumerate() {
                *h = ray(ci * chunk + k, &mut st);
            }
            Some(st)
        })
        .collect();
    (out, st)
}

/// The ray of the `k`-th pixel of `win` (row-major over the window; the
/// rays of `Camera::ray`, exactly those of `Camera.rays()`) and its
/// criteria: hits nearer than the camera's near plane (depth along
/// `forward` below `near`) are rejected like hits at `t <= t_min`.
pub fn pixel_ray(cam: &Camera, win: &Window, k: usize, c: &Criteria) -> (DVec3, DVec3, Criteria) {
    let (i, j) = win.pixel(k);
    let (o, d) = cam.ray(i, j);
    let mut cr = *c;
    cr.t_min = c.t_min.max(cam.near / d.dot(cam.forward));
    (o, d, cr)
}
