//! The baseline: Martin, Cohen, Fish and Shirley, *Practical ray tracing of
//! trimmed NURBS surfaces* (Journal of Graphics Tools 5(1), 2000). Trims
//! are tested by the accept step ([`crate::intersect::accept`]) on every
//! converged root; sub-patches wholly outside a kept region leave the BVH,
//! those across its edge are quartered first (up to
//! [`flatten::MAX_TRIM_SPLITS`] times, where a quarter lies wholly
//! outside), and those wholly inside skip the test.
//!
//! * [`flatten`]: every surface is refined by knot insertion into flat
//!   sub-patches, each with a box from its refined control points, its
//!   parameter interval and seeds. Our reading of Martin's thesis on
//!   border leaves: a leaf whose interval touches the border of the
//!   surface's domain also gets a seed at the midpoint of each such border
//!   edge, tried (in the order u0, u1, v0, v1 edge) only when Newton from
//!   the interval centre fails; a root on or near the domain border (where
//!   the surface ends and Newton's iterates are projected back onto the
//!   domain) is then approached from the side where it lies.
//! * [`bvh`]: a binned-SAH BVH over all sub-patches of the scene.
//! * Newton's method with the ray as two planes: [`crate::intersect::newton::planes`].
//! * [`mod@trace`]: near-to-far traversal, nearest accepted hit kept.
//!
//! It also intersects arbitrary rays (shadows, reflections), which the
//! camera-bound prior-values map cannot.

pub mod bvh;

pub mod flatten;
pub mod trace;

use crate::error::{Error, Result};
use crate::geometry::bezier::BezierNet;
use crate::intersect::accept::Accept;
use crate::intersect::{Hit, Intersector, Ray};
use crate::scene::Scene;
use bvh::Node;
use flatten::SubPatch;
use rayon::prelude::*;
use std::sync::OnceLock;

pub use crate::intersect::newton::planes::Criteria;
pub use trace::{
    trace, trace_camera, trace_ray, trace_ray_info, trace_window, RayInfo, TraceStats,
};

/// Default flatness: the largest chord deviation of a sub-patch, relative
/// to the diameter of its surface's control net.
pub const DEFAULT_FLATNESS: f64 = 1e-3;

/// The acceleration structure of one scene: sub-patches in leaf order and
/// the flat BVH nodes over them.
#[derive(Debug, Clone)]
pub struct Accel {
    pub patches: Vec<SubPatch>,
    pub nodes: Vec<Node>,
    pub flatness: f64,
    /// Per surface, its Bézier nets for the certified second chance
    /// ([`crate::intersect::certified`]), built on first use only.
    pub nets: Vec<OnceLock<Vec<BezierNet>>>,
}

impl Accel {
    /// The Bézier nets of surface `i` (built once, on first use).
    pub fn nets_of(&self, scene: &Scene, i: usize) -> &[BezierNet] {
        self.nets[i].get_or_init(|| crate::geometry::bezier::nets(&scene.surfaces()[i]))
    }
}

/// The baseline as an [`Intersector`]: a scene, its acceleration
/// structure and the convergence criteria of its rays.
pub struct Martin<'a> {
    pub accel: &'a Accel,
    pub scene: &'a Scene,
    pub criteria: Criteria,
}

impl Intersector for Martin<'_> {
    fn nearest(&self, ray: &Ray, t_min: f64, t_max: f64) -> Hit {
        let c = Criteria {
            t_min,
            t_max,
            ..self.criteria
        };
        trace_ray_info(
            self.accel,
            self.scene,
            &Accept::for_scene(self.scene),
            ray.origin,
            ray.direction,
            &c,
        )
        .0
    }
}

impl Accel {
    /// Flatten every surface of `scene` into sub-patches and build the BVH.
    pub fn build(scene: &Scene, flatness: f64) -> Result<Accel> {
        if !(flatness.is_finite() && flatness > 0.0) {
            return Err(Error::invalid(
                "flatness",
                format!("must be finite and > 0, got {flatness}"),
            ));
        }
        if scene.len() > u32::MAX as usize {
            return Err(Error::invalid("scene", "too many surfaces"));
        }
        let per: Vec<Vec<SubPatch>> = scene
            .surfaces()
            .par_iter()
            .enumerate()
            .map(|(i, s)| {
                let mut v = Vec::new();
                // sub-patches wholly outside the kept region leave the
                // BVH; wholly inside, their roots skip the trim test
                flatten::subdivide(s, i as u32, flatness, scene.trim(i), &mut v)?;
                Ok(v)
            })
            .collect::<Result<_>>()?;
        let all: Vec<SubPatch> = per.into_iter().flatten().collect();
        if all.len() > u32::MAX as usize / 2 {
            return Err(Error::invalid("flatness", "too many sub-patches"));
        }
        let boxes: Vec<_> = all.iter().map(|p| (p.lo, p.hi)).collect();
        let (nodes, order) = bvh::build(&boxes);
        let patches = order.iter().map(|&i| all[i as usize]).collect();
        Ok(Accel {
            patches,
            nodes,
            flatness,
            nets: (0..scene.len()).map(|_| OnceLock::new()).collect(),
        })
    }
}

#[cfg(test)]
mod tests;
