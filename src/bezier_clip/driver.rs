//! Clipping one patch against one ray: every root of the patch in the
//! ray's range, or the nearest one (the [`Sink`] decides).
//!
//! A piece (the patch, then parts of it) goes through these tests, in
//! order, each pass:
//!
//! 1. **Exclusion.** If all control values of `x`, or of `y`, have one
//!    strict sign, the ray passes beside the piece's convex hull. A piece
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
//!    distance control polygon ([`super::hull::clip`]) and the piece is
//!    restricted to the result by de Casteljau.
//! 5. **Subdivision.** If a pass keeps more than [`KEEP`] of both
//!    directions, the piece is split in half across the direction in which
//!    its distance control polygon is longer; the nearer half goes first.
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

/// A pass that keeps more than this fraction of both directions is
/// followed by a split (Nishita et al.: 20 % must go).
pub const KEEP: f64 = 0.8;
/// Most pieces one ray examines (all patches together).
pub const MAX_PIECES: u32 = 1 << 16;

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
                if rx.0 > 0.0 || rx.1 < 0.0 || ry.0 > 0.0 || ry.1 < 0.0 {
                    break; // the ray passes beside the hull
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
                if off <= self.frame.tol(rz.0.max(self.c.t_min)) {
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
                if nu && nv {
                    self.point_root(sid, s, &pc.net, extent, sink);
                    break;
                }
                let cu = if nu {
                    Some((0.0, 1.0))
                } else {
                    clip(&pc.net, true)
                };
                let cv = if nv {
                    Some((0.0, 1.0))
                } else {
                    clip(&pc.net, false)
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
        self.offer(sid, u, v, t, residual, extent, sink);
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
        let r = solve(s, &region, f.o, f.d, &f.pl, u, v, self.c);
        self.iterations = self.iterations.saturating_add(r.iterations);
        let inside = r.u >= n.u.0 && r.u <= n.u.1 && r.v >= n.v.0 && r.v <= n.v.1;
        match r.status {
            Status::Converged if inside => {
                let nrm = s.normal(r.u, r.v);
                let cos = nrm.dot(f.d).abs();
                let bound = if cos > 0.0 {
                    (r.residual / cos).min(extent)
                } else {
                    extent
                };
                self.offer(sid, r.u, r.v, r.t, r.residual, bound, sink);
                Some(true)
            }
            // the piece's one root lies out of the ray's range
            Status::BehindEye | Status::BeyondFar if inside => Some(true),
            _ => Some(false),
        }
    }

    /// A root at `(u, v)`, `t`: in range and through the accept step.
    #[allow(clippy::too_many_arguments)]
    fn offer(
        &mut self,
        sid: usize,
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
        });
    }

    /// Two roots of the ray within this distance along it are one root.
    pub fn same_root(&self, t: f64) -> f64 {
        same_root(t, self.frame.tol(t), 1.0)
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
