//! Clipping one patch against one ray: every root of the patch in the
//! ray's range, or the nearest one (the [`Sink`] decides).
//!
//! A piece (the patch, then parts of it) goes through these tests, in
//! order, each pass:
//!
//! 1. **Exclusion.** If all control points lie more than half the
//!    tolerance on one side of one of the two planes, the ray (widened by
//!    that band) passes beside the piece's convex hull. A piece
//!    whose control depths all lie beyond the sink's bound (the nearest
//!    root so far, or `t_max`) or before `t_min`, or which lies wholly
//!    outside a trim, is dropped too.
//! 2. **On the ray.** If every control point lies within the tolerance of
//!    the ray, every point of the piece does: its centre is a root, and
//!    the extent of its hull bounds the error. This ends multiple roots
//!    (a tangent ray) as well as simple ones, on an interval of guaranteed
//!    size in scene units.
//! 3. **Newton where it is safe.** Once a piece holds at most one root
//!    ([`super::hull::one_root`]), Newton's method runs once from its
//!    centre; a root it converges to inside the piece is *the* root of the
//!    piece, which is then done. Otherwise clipping goes on.
//! 4. **Clipping.** Both directions are clipped against the hull of the
//!    distance control polygon ([`super::hull::clip`]), with the band of
//!    half the tolerance, and the piece is restricted to the result by de
//!    Casteljau.
//!
//! The band makes a ray that passes within rounding of a surface (a
//! tangent ray, which f64 cannot make exactly tangent) meet it, and it
//! cannot make the clipping refine forever: a piece that meets the band
//! lies within the tolerance as soon as its own distance range is below
//! half the tolerance, the scale at which every piece ends.
//! 5. **Subdivision.** If a pass keeps more than [`KEEP`] of both
//!    directions, the piece is split in half across the direction in which
//!    its distance control polygon is longer; the nearer half goes first.
//!
//! A piece whose hull extent falls below a tenth of `sqrt(tol scale)`
//! (`scale` the patch's hull extent; at least `4 tol`, at most a quarter
//! of the same-root distance `1e-9 t + 1e3 tol`) without either ending is
//! one root: it
//! surrounds a multiple root (a tangent ray, whose band of points within
//! the tolerance may run across the parametrisation and would otherwise
//! take pieces as narrow as the tolerance all along it); minimum-norm
//! Gauss-Newton steps finish it (`Clipper::singular_root`); if they
//! reach no point within the tolerance inside the piece widened by a
//! quarter (its hull met the band, its surface does not: on a piece this
//! small the distance is all but linear, so its minimum is found), the
//! piece holds no root (counted as a near miss).
//!
//! A direction narrower than f64 can split ([`too_narrow`]) is no longer
//! clipped or split; a piece narrow in both is a root as it is (its hull
//! extent is its error bound). A ray that examines more than
//! [`MAX_PIECES`] pieces leaves the rest *unresolved*.

use super::frame::Frame;
use super::hull::{clip, one_root};
use crate::geometry::bezier::BezierNet;
use crate::geometry::surface::Surface;
use crate::intersect::accept::{same_root, Accept};
use crate::intersect::hit::Status;
use crate::intersect::newton::planes::{solve, Criteria, Region};
use crate::intersect::newton::Solve;

/// A pass that keeps more than this fraction of both directions is
/// followed by a split (Nishita et al.: 20 % must go).
pub const KEEP: f64 = 0.8;
/// Most pieces one ray examines (all patches together).
pub const MAX_PIECES: u32 = 1 << 16;
/// Most Newton steps of the polish of a grazing root (residual from `tol`
/// to `tol cos`: quadratic convergence needs one or two).
pub const POLISH_ITER: u32 = 4;

/// One root of a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Root {
    /// Distance along the ray.
    pub t: f64,
    pub surface: u32,
    pub u: f64,
    pub v: f64,
    /// Distance of the surface point from the ray (scene units).
    pub residual: f64,
    /// Bound on the distance between the reported point and the
    /// intersection (scene units): the extent of the hull of the last
    /// piece, after a Newton finish at most `residual / |cos|` of the
    /// angle between ray and normal (first order).
    pub bound: f64,
    /// The parameter rectangle `(u0, u1, v0, v1)` of the piece it came
    /// from (roots of touching pieces are one root).
    pub piece: [f64; 4],
}

/// Where a ray's roots go, and how far it still needs them.
pub trait Sink {
    /// Pieces of surface `surface` whose nearest control depth is beyond
    /// this are dropped.
    fn bound(&self, surface: u32) -> f64;
    /// No piece of any surface beyond this is needed (boxes entered
    /// farther are skipped).
    fn reach(&self) -> f64;
    /// An accepted root.
    fn push(&mut self, r: Root);
}

/// The state one ray's clipping shares across its patches.
pub struct Clipper<'a> {
    pub frame: &'a Frame,
    pub c: &'a Criteria,
    pub accept: Accept<'a>,
    /// Newton iterations spent.
    pub iterations: u32,
    /// Pieces examined.
    pub pieces: u32,
    /// Smallest depth of a part left undecided (inf if none).
    pub unresolved: f64,
    /// Small pieces around a near tangency whose surface stayed beyond
    /// the tolerance.
    pub near_misses: u32,
}

/// A piece: its net in the ray's frame, and whether Newton was tried on
/// it or an ancestor.
struct Piece {
    net: BezierNet,
    tried: bool,
}

/// What one scan of a piece measures: ranges of `x / w`, `y / w`, `z / w`
/// over its control points (`None`: not finite).
fn scan(n: &BezierNet) -> Option<[(f64, f64); 3]> {
    let mut r = [(f64::INFINITY, f64::NEG_INFINITY); 3];
    for h in &n.net {
        let v = [h.x / h.w, h.y / h.w, h.z / h.w];
        for k in 0..3 {
            if !v[k].is_finite() || !(h.w > 0.0) {
                return None;
            }
            r[k] = (r[k].0.min(v[k]), r[k].1.max(v[k]));
        }
    }
    Some(r)
}

/// True if the interval `(a, b)` is too narrow to split in f64.
#[inline]
pub fn too_narrow(a: f64, b: f64) -> bool {
    !(b - a > 8.0 * f64::EPSILON * a.abs().max(b.abs()).max(f64::MIN_POSITIVE))
}

/// The L1 length of the distance control polygon along u (`along_u`) or
/// v, on the piece's two edges in that direction.
fn polygon_length(n: &BezierNet, along_u: bool) -> f64 {
    let (p, q) = (n.p, n.q);
    let d = |a: glam::DVec4, b: glam::DVec4| {
        (a.x / a.w - b.x / b.w).abs() + (a.y / a.w - b.y / b.w).abs()
    };
    let mut s = 0.0;
    if along_u {
        for j in [0, q] {
            s += (0..p).map(|i| d(n.at(i + 1, j), n.at(i, j))).sum::<f64>();
        }
    } else {
        for i in [0, p] {
            s += (0..q).map(|j| d(n.at(i, j + 1), n.at(i, j))).sum::<f64>();
        }
    }
    s
}

impl Clipper<'_> {
    /// Clip `patch` (surface `sid`'s Bézier patch `s`, its net already in
    /// the ray's frame) and pass its roots to `sink`.
    pub fn patch(&mut self, sid: usize, s: &Surface, patch: &BezierNet, sink: &mut impl Sink) {
        // the patch's own hull extent: the scale of its curvature
        let scale = scan(patch).map_or(0.0, |[x, y, z]| {
            (x.1 - x.0).hypot(y.1 - y.0).hypot(z.1 - z.0)
        });
        let mut stack = vec![Piece {
            net: patch.clone(),
            tried: false,
        }];
        while let Some(mut pc) = stack.pop() {
            loop {
                self.pieces += 1;
                let Some([rx, ry, rz]) = scan(&pc.net) else {
                    // not representable: cannot be excluded
                    self.unresolved = self.unresolved.min(self.c.t_min);
                    break;
                };
                let tol = self.frame.tol(rz.0.max(self.c.t_min));
                let tau = 0.5 * tol;
                if rx.0 > tau || rx.1 < -tau || ry.0 > tau || ry.1 < -tau {
                    break; // the ray (and its band) passes beside the hull
                }
                if rz.0 > sink.bound(sid as u32) || rz.1 <= self.c.t_min {
                    break; // beyond the nearest root, or before t_min
                }
                if self.accept.excludes(sid, pc.net.u, pc.net.v) {
                    break; // wholly outside the kept region
                }
                if self.pieces > MAX_PIECES {
                    self.unresolved = self.unresolved.min(rz.0.max(self.c.t_min));
                    break;
                }
                let extent = (rx.1 - rx.0).hypot(ry.1 - ry.0).hypot(rz.1 - rz.0);
                let off = rx.0.abs().max(rx.1.abs()).hypot(ry.0.abs().max(ry.1.abs()));
                if off <= tol {
                    self.point_root(sid, s, &pc.net, extent, sink);
                    break;
                }
                if !pc.tried && one_root(&pc.net) {
                    pc.tried = true;
                    if let Some(done) = self.newton(sid, s, &pc.net, extent, sink) {
                        if done {
                            break;
                        }
                    }
                }
                let (nu, nv) = (
                    too_narrow(pc.net.u.0, pc.net.u.1),
                    too_narrow(pc.net.v.0, pc.net.v.1),
                );
                if extent <= self.singular_size(rz.0.max(self.c.t_min), scale) {
                    // a piece this small that neither lies within the
                    // tolerance nor holds one provable root surrounds a
                    // multiple root (a tangency, a fold): one root, if a
                    // point within the tolerance is reached near it
                    if !self.singular_root(sid, s, &pc.net, extent, sink) {
                        // its hull met the band, its surface does not: the
                        // distance's minimum over the piece (Gauss-Newton,
                        // clamped to the widened piece, on which the
                        // distance is all but linear) stays above the
                        // tolerance
                        self.near_misses += 1;
                    }
                    break;
                }
                if nu && nv {
                    self.point_root(sid, s, &pc.net, extent, sink);
                    break;
                }
                let cu = if nu {
                    Some((0.0, 1.0))
                } else {
                    clip(&pc.net, true, tau)
                };
                let cv = if nv {
                    Some((0.0, 1.0))
                } else {
                    clip(&pc.net, false, tau)
                };
                let (Some(cu), Some(cv)) = (cu, cv) else {
                    break; // the hull misses the axis: no root
                };
                let (ku, kv) = (cu.1 - cu.0, cv.1 - cv.0);
                if (nu || ku > KEEP) && (nv || kv > KEEP) {
                    let along_u = if nu || nv {
                        nv
                    } else {
                        polygon_length(&pc.net, true) >= polygon_length(&pc.net, false)
                    };
                    let (a, b) = pc.net.split(along_u);
                    let near_first = |n: &BezierNet| scan(n).map_or(f64::NEG_INFINITY, |r| r[2].0);
                    let (da, db) = (near_first(&a), near_first(&b));
                    let (first, second) = if da <= db { (a, b) } else { (b, a) };
                    stack.push(Piece {
                        net: second,
                        tried: pc.tried,
                    });
                    stack.push(Piece {
                        net: first,
                        tried: pc.tried,
                    });
                    break;
                }
                pc.net = restrict(&pc.net, cu, cv);
            }
        }
    }

    /// The centre of a piece as a root (it lies within the tolerance of the
    /// ray, or the piece cannot be split further).
    fn point_root(
        &mut self,
        sid: usize,
        s: &Surface,
        n: &BezierNet,
        extent: f64,
        sink: &mut impl Sink,
    ) {
        let (u, v) = (0.5 * (n.u.0 + n.u.1), 0.5 * (n.v.0 + n.v.1));
        let p = s.point(u, v);
        let f = self.frame;
        let t = f.d.dot(p - f.o);
        let residual = (f.pl.n1.dot(p) + f.pl.d1).hypot(f.pl.n2.dot(p) + f.pl.d2);
        self.offer(sid, n, u, v, t, residual, extent, sink);
    }

    /// Newton from the centre of a piece that holds at most one root:
    /// `Some(true)` if the piece is done (its root found, or out of
    /// range), `Some(false)`/`None` to go on clipping.
    fn newton(
        &mut self,
        sid: usize,
        s: &Surface,
        n: &BezierNet,
        extent: f64,
        sink: &mut impl Sink,
    ) -> Option<bool> {
        let (u, v) = (0.5 * (n.u.0 + n.u.1), 0.5 * (n.v.0 + n.v.1));
        let region = Region {
            u0: n.u.0,
            u1: n.u.1,
            v0: n.v.0,
            v1: n.v.1,
            span_u: s.knots_u().find_span(u) as u32,
            span_v: s.knots_v().find_span(v) as u32,
            collapsed: false,
        };
        let f = self.frame;
        let mut r = solve(s, &region, f.o, f.d, &f.pl, u, v, self.c);
        self.iterations = self.iterations.saturating_add(r.iterations);
        let within = |r: &Solve| r.u >= n.u.0 && r.u <= n.u.1 && r.v >= n.v.0 && r.v <= n.v.1;
        let inside = within(&r);
        match r.status {
            Status::Converged if inside => {
                let mut nrm = s.normal(r.u, r.v);
                let mut cos = nrm.dot(f.d).abs();
                // The tolerance is a distance from the ray; along a ray
                // at incidence `cos` it leaves `t` off by up to
                // `residual / cos`. A grazing root is polished further,
                // to a residual of `tol cos`, so that `t` too is within
                // `tol` (a few more steps at most: Newton converges
                // quadratically there). Kept only if it converges in the
                // piece; else the first root stands. The residual itself
                // is known only to the rounding of the plane equations at
                // the point's coordinates (`floor`: a scene placed 1e6
                // away), which bounds the polish from below.
                let floor = 4.0 * f64::EPSILON * (f.o.abs().max_element() + r.t.abs());
                if r.residual > (self.c.tol_abs * cos).max(floor) {
                    let mut c = *self.c;
                    c.tol_abs = (c.tol_abs * cos).max(floor);
                    c.tol_depth *= cos;
                    c.max_iter = POLISH_ITER;
                    let p = solve(s, &region, f.o, f.d, &f.pl, r.u, r.v, &c);
                    self.iterations = self.iterations.saturating_add(p.iterations);
                    if p.status == Status::Converged && within(&p) {
                        r = p;
                        nrm = s.normal(r.u, r.v);
                        cos = nrm.dot(f.d).abs();
                    }
                }
                let bound = if cos > 0.0 {
                    (r.residual / cos).min(extent)
                } else {
                    extent
                };
                self.offer(sid, n, r.u, r.v, r.t, r.residual, bound, sink);
                Some(true)
            }
            // the piece's one root lies out of the ray's range
            Status::BehindEye | Status::BeyondFar if inside => Some(true),
            _ => Some(false),
        }
    }

    /// Pieces of a hull extent below this (scene units) at depth `t`, on
    /// a patch of hull extent `scale`, end as one root: a tenth of
    /// `sqrt(tol scale)`, the length of the band within `tol` of a ray
    /// tangent to a surface curved on the patch's scale (so a tangency
    /// costs tens of pieces, not one per tolerance along the band), at
    /// least 4 `tol`, and at most a quarter of the same-root distance (so
    /// that the roots such a piece merges are one root by that rule too).
    #[inline]
    fn singular_size(&self, t: f64, scale: f64) -> f64 {
        let tol = self.frame.tol(t);
        (0.1 * (tol * scale).sqrt())
            .max(4.0 * tol)
            .min(0.25 * self.same_root(t))
    }

    /// The root of a small piece around a multiple root. Newton's 2x2
    /// system is nearly singular there (a tangent ray: the surface's
    /// tangent plane holds the ray), so its steps run off along the
    /// tangent; instead, minimum-norm Gauss-Newton steps (Levenberg-
    /// Marquardt with a tiny damping) move only across the ray, to a point
    /// within the tolerance, inside the piece widened by a quarter on each
    /// side. Its bound covers the widened piece (twice the hull extent).
    /// False if no such point is reached.
    fn singular_root(
        &mut self,
        sid: usize,
        s: &Surface,
        n: &BezierNet,
        extent: f64,
        sink: &mut impl Sink,
    ) -> bool {
        use crate::geometry::knots::NB;
        let f = self.frame;
        let (mu, mv) = (0.25 * (n.u.1 - n.u.0), 0.25 * (n.v.1 - n.v.0));
        let ((du0, du1), (dv0, dv1)) = s.domain();
        let (ru0, ru1) = ((n.u.0 - mu).max(du0), (n.u.1 + mu).min(du1));
        let (rv0, rv1) = ((n.v.0 - mv).max(dv0), (n.v.1 + mv).min(dv1));
        let (mut u, mut v) = (0.5 * (n.u.0 + n.u.1), 0.5 * (n.v.0 + n.v.1));
        let mut d = [[glam::DVec3::ZERO; NB]; NB];
        for it in 0..=self.c.max_iter {
            s.derivs(u, v, 1, &mut d);
            let (p, su, sv) = (d[0][0], d[1][0], d[0][1]);
            let (f1, f2) = (f.pl.n1.dot(p) + f.pl.d1, f.pl.n2.dot(p) + f.pl.d2);
            let res = f1.hypot(f2);
            let t = f.d.dot(p - f.o);
            if res <= f.tol(t) {
                self.iterations = self.iterations.saturating_add(it);
                self.offer(sid, n, u, v, t, res, 2.0 * extent, sink);
                return true;
            }
            if it == self.c.max_iter {
                break;
            }
            // J = [n1.su n1.sv; n2.su n2.sv]; step = -(J^T J + l I)^-1 J^T F
            let (a, b, c, e) = (
                f.pl.n1.dot(su),
                f.pl.n1.dot(sv),
                f.pl.n2.dot(su),
                f.pl.n2.dot(sv),
            );
            let (g11, g12, g22) = (a * a + c * c, a * b + c * e, b * b + e * e);
            let lam = 1e-12 * (g11 + g22);
            let (r1, r2) = (a * f1 + c * f2, b * f1 + e * f2);
            let det = (g11 + lam) * (g22 + lam) - g12 * g12;
            if !(det > 0.0 && det.is_finite()) {
                break;
            }
            let du = -((g22 + lam) * r1 - g12 * r2) / det;
            let dv = -((g11 + lam) * r2 - g12 * r1) / det;
            u = (u + du).clamp(ru0, ru1);
            v = (v + dv).clamp(rv0, rv1);
            if !(u.is_finite() && v.is_finite()) {
                break;
            }
        }
        self.iterations = self.iterations.saturating_add(self.c.max_iter);
        false
    }

    /// A root at `(u, v)`, `t`: in range and through the accept step.
    #[allow(clippy::too_many_arguments)]
    fn offer(
        &mut self,
        sid: usize,
        n: &BezierNet,
        u: f64,
        v: f64,
        t: f64,
        residual: f64,
        bound: f64,
        sink: &mut impl Sink,
    ) {
        if !(t > self.c.t_min && t <= self.c.t_max) {
            return;
        }
        if self.accept.root(sid, u, v, t, residual).is_none() {
            return;
        }
        sink.push(Root {
            t,
            surface: sid as u32,
            u,
            v,
            residual,
            bound,
            piece: [n.u.0, n.u.1, n.v.0, n.v.1],
        });
    }

    /// The same-root distance of the certified search (`1e-9 t + 1e3
    /// tol`): the cap of the size at which a piece ends as a multiple root.
    pub fn same_root(&self, t: f64) -> f64 {
        same_root(t, self.frame.tol(t), 1.0)
    }

    /// Two roots of the ray closer than this along it (beyond their error
    /// bounds) are one point: `1e-9 t + 4 tol`, rounding of t and a few
    /// tolerances (tighter than the certified search's same-root rule,
    /// whose `1e3 tol` would merge the two sides of a thin shell at a
    /// coarse tolerance).
    pub fn same_point(&self, t: f64) -> f64 {
        1e-9 * t.abs() + 4.0 * self.frame.tol(t)
    }
}

/// The piece `n` restricted to the fractions `cu` of its u range and `cv`
/// of its v range, with its rectangle.
fn restrict(n: &BezierNet, cu: (f64, f64), cv: (f64, f64)) -> BezierNet {
    let mut r = n.sub_fractions(cu, cv);
    let lerp = |(a, b): (f64, f64), s: f64| {
        if s <= 0.0 {
            a
        } else if s >= 1.0 {
            b
        } else {
            a + (b - a) * s
        }
    };
    r.u = (lerp(n.u, cu.0), lerp(n.u, cu.1));
    r.v = (lerp(n.v, cv.0), lerp(n.v, cv.1));
    r
}
