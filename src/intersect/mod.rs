//! Layer 2, intersection: what every intersector shares.
//!
//! * [`hit`]: the per-ray result ([`Hit`], [`Status`]), the output flags
//!   and phase 2 (positions and normals of the final hits only);
//! * [`accept`]: the one accept step every root passes before it becomes a
//!   hit, and the nearest-hit bookkeeping of a ray;
//! * [`newton`]: one Newton core, with the paper's projection-plane
//!   problem (3x3 Cramer or 2x2) and the baseline's two-plane problem;
//! * [`certified`]: the certified subdivision search, the safety net of
//!   both intersectors;
//! * [`Intersector`]: the contract of an intersector of arbitrary rays.

pub mod accept;
pub mod batch;
pub mod certified;
pub mod hit;
pub mod newton;

pub use hit::{Hit, Outputs, Status};

use glam::DVec3;

/// A ray `origin + t direction`, `direction` of unit length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: DVec3,
    pub direction: DVec3,
}

/// The contract of an intersector of arbitrary rays (Martin's BVH,
/// [`crate::martin::Martin`], and Bézier clipping,
/// [`crate::bezier_clip::BezierClip`]): the nearest accepted hit of `ray` with
/// `t_min < t <= t_max`, or a miss whose [`Status`] says why. Every root
/// an implementation finds passes through [`accept`] first.
pub trait Intersector: Sync {
    /// The nearest hit of one ray.
    fn nearest(&self, ray: &Ray, t_min: f64, t_max: f64) -> Hit;
}
