//! Coherent starts: within a fixed run of pixels of one image row, a
//! pixel's own layer (or borrowed candidate) of the surface and sheet that
//! its left neighbours converged on starts from the extrapolation of their
//! roots: quadratic from three, `3 (r[j-1] - r[j-2]) + r[j-3]` (error
//! third order in the pixel step), or linear from two, `2 r[j-1] -
//! r[j-2]` (second order, like the Jacobian-predicted step), instead of
//! the map's start (error up to the tessellation's, 0.25 px). At
//! `tol_px = 1e-7` Newton then needs one step where the map's start needs
//! two.
//!
//! Safety: the extrapolated start is used only when it lies within a few
//! of the neighbours' parameter steps of the map's start (the same root:
//! not across a seam, a crease or a jump of the neighbours to another
//! part of the sheet), and its root only when it converges, passes the
//! accept step and lies within `jump` of the candidate's map depth (the
//! candidate's own layer). Otherwise the candidate is solved from the
//! map's start as before, so no hit is lost and no farther root is taken.
//!
//! Determinism: the runs are [`SEG`] columns aligned to the image (a
//! window starting inside a run solves the run's pixels before its first
//! column too, and discards them), each solved left to right by one
//! thread, so the output does not depend on the thread count or on the
//! window.

use super::pixel::{Acc, Ctx};
use crate::intersect::hit::Status;
use crate::prior_map::{Candidate, LAYERS};

/// Columns per run of coherent starts (aligned to the image: a run starts
/// at a column divisible by `SEG`). The first pixels of a run have no or
/// a linear prediction: longer runs mean fewer of them (16 -> 64 columns:
/// 3 to 7 % fewer Newton iterations on the bench scenes), at the cost of
/// up to `SEG - 1` extra pixels per row for a window that starts inside a
/// run (none for the distributed engine's tiles, 256 columns by default).
pub(super) const SEG: usize = 64;

/// How far (in the neighbours' parameter steps) the extrapolated start may
/// lie from the map's start.
const MAX_STEPS_FROM_MAP: f64 = 3.0;

/// A converged root of a pixel's best hit and the candidate it came from.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Root {
    pub(super) surface: i32,
    pub(super) orient: i8,
    pub(super) u: f64,
    pub(super) v: f64,
    /// Camera depth of the root (tells apart two layers of one surface
    /// and sheet, as on a torus).
    pub(super) depth: f64,
}

/// Most roots kept per pixel: the best hit and each own layer.
const ROOTS: usize = LAYERS + 1;

/// Roots of one pixel: its best hit's first, then those of its own layers
/// that converged on their own layer (behind the hit).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Roots {
    n: usize,
    r: [Root; ROOTS],
}

impl Roots {
    /// Add a root (ignored when full).
    #[inline]
    pub(super) fn add(&mut self, r: Root) {
        if self.n < ROOTS {
            self.r[self.n] = r;
            self.n += 1;
        }
    }

    /// The roots held.
    #[inline]
    pub(super) fn all(&self) -> &[Root] {
        &self.r[..self.n]
    }
}

/// The roots of the last three pixels of the current run (a ring:
/// `prev[head]` the nearest).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Trail {
    prev: [Roots; 3],
    head: usize,
}

impl Trail {
    /// Record the next pixel's roots.
    #[inline]
    pub(super) fn push(&mut self, r: &Roots) {
        self.head = (self.head + 1) % 3;
        let slot = &mut self.prev[self.head];
        slot.n = r.n;
        slot.r[..r.n].copy_from_slice(r.all());
    }

    /// The roots of the pixel `k` (0, 1, 2) places to the left.
    #[inline]
    fn back(&self, k: usize) -> &Roots {
        &self.prev[(self.head + 3 - k) % 3]
    }

    /// The extrapolated start for candidate `c` on a surface of domain
    /// widths `(wu, wv)`, if the two previous pixels converged on its
    /// surface and sheet (the root nearest in depth to the candidate's,
    /// of each pixel) and the start is close to the map's.
    #[inline]
    pub(super) fn predict(&self, c: &Candidate, wu: f64, wv: f64) -> Option<(f64, f64)> {
        let pick = |rs: &Roots| {
            let mut best: Option<Root> = None;
            for r in rs.all() {
                if r.surface == c.surface
                    && r.orient == c.orient
                    && best.is_none_or(|b| (r.depth - c.depth).abs() < (b.depth - c.depth).abs())
                {
                    best = Some(*r);
                }
            }
            best
        };
        let (Some(a), Some(b)) = (pick(self.back(0)), pick(self.back(1))) else {
            return None;
        };
        let (du, dv) = (a.u - b.u, a.v - b.v);
        let (pu, pv) = match pick(self.back(2)) {
            // quadratic: error third order in the pixel step
            Some(z) => (3.0 * (a.u - b.u) + z.u, 3.0 * (a.v - b.v) + z.v),
            // linear: second order
            None => (a.u + du, a.v + dv),
        };
        let step = (du.abs() / wu).max(dv.abs() / wv);
        let off = ((pu - c.u).abs() / wu).max((pv - c.v).abs() / wv);
        (off <= MAX_STEPS_FROM_MAP * step && pu.is_finite() && pv.is_finite()).then_some((pu, pv))
    }
}

impl Ctx<'_> {
    /// Solve candidate `c` (an own layer or a borrowed one) from the
    /// coherent start `(u, v)`; true if its root was taken (converged,
    /// accepted, on the candidate's layer).
    /// On false the caller solves `c` from the map's start.
    #[inline]
    pub(super) fn try_coherent(
        &self,
        c: &Candidate,
        (u, v): (f64, f64),
        xr: f64,
        yr: f64,
        acc: &mut Acc,
        tag: u8,
    ) -> bool {
        let start = Candidate { u, v, ..*c };
        let o = self.newton(&start, xr, yr);
        let own = o.status == Status::Converged
            && (o.depth - c.depth).abs() <= self.jump(c.depth)
            && self
                .accept
                .root(c.surface as usize, o.u, o.v, o.t, o.residual)
                .is_some();
        if own {
            self.take(c, o, xr, yr, acc, tag);
        } else {
            acc.iters = acc.iters.saturating_add(o.iterations);
        }
        own
    }
}
