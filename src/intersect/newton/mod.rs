//! One Newton core for both intersectors.
//!
//! Both solve `F(u, v) = 0` for a point of a surface on a ray, where `F`
//! is two scalar forms that vanish on the ray, by Newton steps from a
//! start, and report the same [`Solve`] with the same [`Status`]es. They
//! share the linear algebra of a step ([`cramer2`], [`det3`]), the domain
//! rule ([`wrap_or_clamp`]) and the range check of the accept step
//! ([`crate::intersect::accept::range_status`]). The problems differ:
//!
//! * [`projection`]: the paper's stage 2 — the ray is a pixel of the
//!   projection plane, `F` the projected point minus the pixel, with the
//!   paper's 3x3 homogeneous system by Cramer's rule or the 2x2
//!   non-homogeneous variant ([`Solver`]); residuals in pixels.
//! * [`planes`]: the baseline (Martin et al. 2000) — the ray as two
//!   planes, `F` the point's distances from them, the 2x2 system by
//!   Cramer's rule; residuals in scene units.

pub mod kernel;
pub mod planes;
pub mod projection;

use crate::intersect::hit::Status;
use glam::DVec3;

/// How far (u, v) may leave a sub-patch's interval, as a fraction of the
/// interval's width on each side. Martin et al. reject an iterate as soon
/// as it leaves the sub-patch; the root is then left to the neighbour
/// whose box the ray also crosses. Without overlap a root on (or rounding
/// past) the shared edge of two sub-patches can be rejected by both: the
/// cracks at sub-patch borders. Iterates are also projected onto the
/// surface's domain (beyond it, the span polynomials continue into a
/// different surface, whose roots Newton would otherwise find, as seen at
/// the seams of closed surfaces). The certified search's leaves use the
/// same margin ([`crate::intersect::certified::in_piece`]). The value was
/// chosen by measurement: see [`crate::method`], Measurements.
pub const OVERLAP: f64 = 0.25;

/// Which Newton system the projection-plane problem solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Solver {
    /// 3x3 homogeneous system, Cramer's rule (the paper).
    Cramer,
    /// Non-homogeneous 2x2 Newton (for comparison).
    Newton2x2,
}

impl Solver {
    /// Parse `"cramer"` or `"newton2x2"`.
    pub fn parse(s: &str) -> crate::Result<Self> {
        match s {
            "cramer" => Ok(Solver::Cramer),
            "newton2x2" => Ok(Solver::Newton2x2),
            _ => Err(crate::Error::invalid(
                "solver",
                format!("must be 'cramer' or 'newton2x2', got {s:?}"),
            )),
        }
    }
}

/// Outcome of one Newton run, for either problem.
#[derive(Debug, Clone, Copy)]
pub struct Solve {
    pub u: f64,
    pub v: f64,
    /// Newton steps taken (a start that meets the tolerance costs 0).
    pub iterations: u32,
    pub status: Status,
    /// Final residual: pixels (projection plane) or scene units (planes).
    pub residual: f64,
    /// Depth of the final iterate: camera depth (projection plane) or the
    /// distance along the ray (planes).
    pub depth: f64,
    /// Distance along the ray; `inf` unless converged.
    pub t: f64,
}

impl Solve {
    /// A failed run ending at `(u, v)`.
    #[inline]
    pub fn fail(u: f64, v: f64, iterations: u32, status: Status, residual: f64) -> Solve {
        Solve {
            u,
            v,
            iterations,
            status,
            residual,
            depth: f64::NAN,
            t: f64::INFINITY,
        }
    }
}

/// One Newton step of a 2x2 system `J (du, dv) = -F` by Cramer's rule,
/// `J = [j11 j12; j21 j22]`, `F = (f1, f2)`: `(du, dv, det J)`. A singular
/// or non-finite `J` gives non-finite steps (the caller's test).
#[inline(always)]
pub fn cramer2(j11: f64, j12: f64, j21: f64, j22: f64, f1: f64, f2: f64) -> (f64, f64, f64) {
    let det = j11 * j22 - j12 * j21;
    (
        -(f1 * j22 - j12 * f2) / det,
        -(j11 * f2 - f1 * j21) / det,
        det,
    )
}

/// The determinant of the 3x3 matrix with columns `a`, `b`, `c`.
#[inline(always)]
pub fn det3(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    a.dot(b.cross(c))
}

/// Bring `t` into `[a, b]`: periodically for a closed direction, else by clamping.
#[inline]
pub fn wrap_or_clamp(t: f64, a: f64, b: f64, wrap: bool) -> f64 {
    if wrap && !(a..=b).contains(&t) && t.is_finite() {
        (a + (t - a).rem_euclid(b - a)).clamp(a, b)
    } else {
        t.clamp(a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cramer2_solves_a_2x2_system() {
        // J = [2 1; 1 3], F = (-5, -10): J x = -F has x = (1, 3)
        let (du, dv, det) = cramer2(2.0, 1.0, 1.0, 3.0, -5.0, -10.0);
        assert_eq!(det, 5.0);
        assert_eq!((du, dv), (1.0, 3.0));
        assert!(!cramer2(1.0, 2.0, 2.0, 4.0, 1.0, 1.0).0.is_finite());
    }

    #[test]
    fn wrap_or_clamp_wraps_closed_directions_only() {
        assert_eq!(wrap_or_clamp(1.25, 0.0, 1.0, true), 0.25);
        assert_eq!(wrap_or_clamp(-0.25, 0.0, 1.0, true), 0.75);
        assert_eq!(wrap_or_clamp(1.25, 0.0, 1.0, false), 1.0);
        assert_eq!(wrap_or_clamp(f64::INFINITY, 0.0, 1.0, true), 1.0);
    }
}
