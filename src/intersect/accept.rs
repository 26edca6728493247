//! The one accept step: every root a solver finds (Newton from a map
//! candidate, from a sub-patch seed, or from the certified search) passes
//! through [`Accept::root`] before it becomes a [`Hit`], and every
//! intersector detects z-fighting with [`z_fights`].
//!
//! A root is a hit if it lies in the ray's valid range ([`range_status`])
//! and passes the scene's [`HitTest`] (none for untrimmed scenes, which
//! then pay one predictable branch). A rejected root is not a hit: the
//! caller goes on to its next start, candidate or sub-patch, exactly as
//! after a solver failure, so a root behind a rejected one is still found.

use super::hit::{Hit, Status};
use crate::geometry::trim::RectClass;
use crate::scene::Scene;

/// Two hits on different surfaces closer than this (relative to t) are
/// counted as z-fighting: which one wins is decided by rounding.
pub const Z_FIGHT_REL: f64 = 1e-6;

/// A test a root inside the surface's domain must also pass to be a hit
/// (the place of a trim test).
pub trait HitTest: Sync {
    /// True if the point `(u, v)` of surface `surface` is part of the scene.
    fn keeps(&self, surface: usize, u: f64, v: f64) -> bool;
    /// True if no point of the rectangle `[u0, u1] x [v0, v1]` of surface
    /// `surface` is kept (a search may skip it); false if unsure.
    fn excludes(&self, _surface: usize, _u: (f64, f64), _v: (f64, f64)) -> bool {
        false
    }
    /// True if surface `surface` has a test (some of its points may be
    /// rejected).
    fn tests(&self, _surface: usize) -> bool {
        true
    }
}

/// A scene's trims are its hit test: a root outside the kept region of a
/// trimmed surface is not a hit.
impl HitTest for Scene {
    #[inline]
    fn keeps(&self, surface: usize, u: f64, v: f64) -> bool {
        self.trim(surface).is_none_or(|t| t.contains(u, v))
    }
    fn excludes(&self, surface: usize, u: (f64, f64), v: (f64, f64)) -> bool {
        self.trim(surface)
            .is_some_and(|t| t.classify_rect(u.0, u.1, v.0, v.1) == RectClass::Out)
    }
    fn tests(&self, surface: usize) -> bool {
        self.trim(surface).is_some()
    }
}

/// The accept step of one render or batch of rays.
#[derive(Clone, Copy, Default)]
pub struct Accept<'a> {
    test: Option<&'a dyn HitTest>,
}

impl<'a> Accept<'a> {
    /// Every root in range is a hit.
    pub const ALL: Accept<'static> = Accept { test: None };

    /// Roots must also pass `test`.
    pub fn with_test(test: &'a dyn HitTest) -> Self {
        Accept { test: Some(test) }
    }

    /// The accept step of `scene`: its trims, if it has any (an untrimmed
    /// scene pays nothing for them).
    pub fn for_scene(scene: &'a Scene) -> Self {
        if scene.is_trimmed() {
            Accept::with_test(scene)
        } else {
            Accept::ALL
        }
    }

    /// True if no point of the rectangle `u x v` of `surface` can be a hit.
    #[inline]
    pub fn excludes(&self, surface: usize, u: (f64, f64), v: (f64, f64)) -> bool {
        self.test.is_some_and(|t| t.excludes(surface, u, v))
    }

    /// True if roots on `surface` may be rejected (it is trimmed).
    #[inline]
    pub fn tests(&self, surface: usize) -> bool {
        self.test.is_some_and(|t| t.tests(surface))
    }

    /// The hit of a converged root on `surface` at `(u, v)`, distance `t`
    /// along the ray and final `residual`, or `None` if the root is
    /// rejected (the caller continues its search).
    #[inline]
    pub fn root(&self, surface: usize, u: f64, v: f64, t: f64, residual: f64) -> Option<Hit> {
        match self.test {
            Some(test) if !test.keeps(surface, u, v) => None,
            _ => Some(Hit {
                t,
                surface: surface as i32,
                u,
                v,
                iterations: 0,
                status: Status::Converged,
                residual,
            }),
        }
    }
}

/// Status of a converged point by where it lies along the ray: in front
/// of the eye or origin (`in_front`), and not beyond `t_max`.
#[inline]
pub fn range_status(in_front: bool, t: f64, t_max: f64) -> Status {
    if !in_front {
        Status::BehindEye
    } else if t > t_max {
        Status::BeyondFar
    } else {
        Status::Converged
    }
}

/// True if a hit at `t` on `surface` lies within [`Z_FIGHT_REL`] of the
/// nearest hit so far, on another surface.
#[inline]
pub fn z_fights(best: &Hit, surface: i32, t: f64) -> bool {
    best.is_hit() && best.surface != surface && (t - best.t).abs() <= Z_FIGHT_REL * t.max(best.t)
}

/// Depth difference within which two roots of one ray count as one:
/// `1e-9` relative plus `1e3` times the solver's tolerance `tol` (in
/// units of `unit`: pixels times the footprint for the prior map, scene
/// units times 1 for Martin).
#[inline]
pub fn same_root(depth: f64, tol: f64, unit: f64) -> f64 {
    1e-9 * depth.abs() + 1e3 * tol * unit
}

#[cfg(test)]
mod tests {
    use super::*;

    struct LeftHalf;
    impl HitTest for LeftHalf {
        fn keeps(&self, _: usize, u: f64, _: f64) -> bool {
            u < 0.5
        }
    }

    #[test]
    fn a_hit_test_rejects_roots_and_all_keeps_them() {
        let a = Accept::with_test(&LeftHalf);
        assert!(a.root(0, 0.25, 0.5, 1.0, 0.0).is_some());
        assert!(a.root(0, 0.75, 0.5, 1.0, 0.0).is_none());
        let h = Accept::ALL.root(3, 0.75, 0.5, 2.0, 1e-9).unwrap();
        assert!(h.is_hit() && h.surface == 3 && h.t == 2.0);
    }

    #[test]
    fn range_and_z_fighting() {
        assert_eq!(range_status(false, 1.0, 2.0), Status::BehindEye);
        assert_eq!(range_status(true, 3.0, 2.0), Status::BeyondFar);
        assert_eq!(range_status(true, 1.0, 2.0), Status::Converged);
        let h = Accept::ALL.root(0, 0.0, 0.0, 1.0, 0.0).unwrap();
        // 5e-7 relative apart: within 1e-6, on another surface only
        assert!(z_fights(&h, 1, 1.0 + 5e-7));
        assert!(!z_fights(&h, 0, 1.0 + 5e-7));
        assert!(!z_fights(&h, 1, 1.0 + 2e-6));
        assert!(!z_fights(&Hit::miss(Status::NoSeed, 0), 1, 1.0));
    }
}
