//! The ray's frame: two planes through the ray and its direction, and the
//! map of a homogeneous control net into it.
//!
//! With unit normals `N1`, `N2` orthogonal to the unit direction `d`, a
//! homogeneous point `h = (w P, w)` maps to
//!
//! ```text
//! (x, y, z, w) = (N1 . wP + d1 w,  N2 . wP + d2 w,  d . wP - (d . o) w,  w)
//! ```
//!
//! a linear map of homogeneous coordinates. So the image of a rational
//! Bézier net is again a Bézier net, of the same surface seen from the
//! ray: `x / w` and `y / w` are a point's signed distances from the two
//! planes, `z / w` its distance along the ray. `x(u, v)` and `y(u, v)` are
//! polynomials (Efremov et al. 2005: no division by the weight), and the
//! ray's hits are exactly their common zeros where `w > 0`. The 2D net
//! `(x_ij, y_ij)` is Nishita's *distance space*.

use crate::geometry::bezier::BezierNet;
use crate::intersect::newton::planes::{Criteria, Planes};
use glam::{DVec3, DVec4};

/// One ray, as the clipping sees it.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub o: DVec3,
    pub d: DVec3,
    pub pl: Planes,
    /// Tolerance: a point within `tol(t)` of the ray (scene units) at
    /// distance `t` along it is on the ray.
    pub tol_abs: f64,
    pub tol_depth: f64,
    /// `forward . d` (the tolerance grows with the camera depth).
    pub fwd: f64,
}

impl Frame {
    /// The frame of the ray `o + t d` (`d` unit) under the criteria `c`.
    pub fn new(o: DVec3, d: DVec3, c: &Criteria) -> Frame {
        Frame {
            o,
            d,
            pl: Planes::new(o, d),
            tol_abs: c.tol_abs,
            tol_depth: c.tol_depth,
            fwd: c.forward.dot(d),
        }
    }

    /// The tolerance at distance `t` along the ray.
    #[inline]
    pub fn tol(&self, t: f64) -> f64 {
        self.tol_abs + self.tol_depth * (t * self.fwd).max(0.0)
    }

    /// The image of the homogeneous point `h` in the ray's frame.
    #[inline]
    pub fn map(&self, h: DVec4) -> DVec4 {
        let x = h.truncate();
        DVec4::new(
            self.pl.n1.dot(x) + self.pl.d1 * h.w,
            self.pl.n2.dot(x) + self.pl.d2 * h.w,
            self.d.dot(x) - self.d.dot(self.o) * h.w,
            h.w,
        )
    }

    /// The net `b` in the ray's frame (same degrees and rectangle).
    pub fn net(&self, b: &BezierNet) -> BezierNet {
        BezierNet {
            net: b.net.iter().map(|&h| self.map(h)).collect(),
            ..*b
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_frame_measures_distances_from_the_ray_and_along_it() {
        let c = Criteria {
            tol_abs: 1e-9,
            tol_depth: 0.0,
            forward: DVec3::ZERO,
            max_iter: 16,
            t_min: 0.0,
            t_max: f64::INFINITY,
        };
        let o = DVec3::new(1.0, 2.0, 3.0);
        let d = DVec3::new(1.0, -2.0, 0.5).normalize();
        let f = Frame::new(o, d, &c);
        // a point 3 along the ray and 0.5 off it, weight 2
        let side = d.any_orthonormal_vector();
        let p = o + 3.0 * d + 0.5 * side;
        let m = f.map((2.0 * p).extend(2.0));
        let (x, y, z) = (m.x / m.w, m.y / m.w, m.z / m.w);
        // exact up to a few roundings of unit-size values
        assert!((x.hypot(y) - 0.5).abs() < 1e-14);
        assert!((z - 3.0).abs() < 1e-14);
    }
}
