//! Certified nearest-root search of a ray in rational Bézier patches by
//! recursive subdivision (the safety net of both intersectors).
//!
//! Newton's method converges from a good start, but on stiff
//! parametrisations (neighbouring weight ratios of 1e3..1e6, C0 creases)
//! its basin can be far smaller than any start a map or a box gives; a
//! solver that then converges to a farther root of the same ray would give
//! a silent wrong answer. This module decides, for one ray and one
//! surface, whether a root lies nearer than a given depth, without relying
//! on a start:
//!
//! * The ray is the intersection of two planes, linear forms `f1`, `f2` of
//!   homogeneous points `(wx, wy, wz, w)`; a patch point lies on the ray
//!   iff both vanish. With positive weights a rational Bézier patch lies in
//!   the convex hull of its control points and the sign of `f_k` over the
//!   patch is that of `sum B_ij w_ij f_k(P_ij)`: if all control values of
//!   `f1` (or of `f2`) have one strict sign, the patch cannot meet the ray.
//! * The depth along the ray of a patch point is a convex combination of
//!   the control points' depths: a patch whose smallest control depth is
//!   beyond the best root so far cannot hold a nearer one.
//! * Otherwise the patch is split in two (de Casteljau at the parameter
//!   midpoint, on the homogeneous net, exact up to rounding) across the
//!   direction in which its control net is longer; the nearer half (by
//!   smallest control depth) is searched first.
//! * A piece whose control net spans less than a caller-given size across
//!   the ray is a leaf: the caller's Newton solver runs from its centre and
//!   must converge inside it (with a margin). A leaf where Newton fails is
//!   split further, down to [`MAX_LEVEL`] halvings.
//!
//! The answer is certified up to those limits: if the search ends without
//! reaching [`MAX_LEVEL`] or [`MAX_NODES`], every part of the patch nearer
//! than the reported root was excluded by the convex-hull tests. If it
//! reaches a limit with the ray still inside a piece's hull and no root
//! found, the outcome is [`Outcome::unresolved`], and the caller reports an
//! explicit failure rather than a farther root.
//!
//! The cost is paid only where a solver failed in front of its accepted
//! hit; scenes on which Newton always converges never build a Bézier net.

use crate::geometry::bezier::BezierNet;
use crate::intersect::newton::OVERLAP;
use glam::DVec4;

/// The control-net measurements of a piece that the search decides on.
trait Piece {
    fn scan<F: RayForms>(&self, f: &F) -> Scan;
    /// The control polygon's L1 lengths along u and v in the ray's plane
    /// coordinates (measured on the first, middle and last lines): which
    /// direction to split.
    fn lengths<F: RayForms>(&self, f: &F) -> (f64, f64);
}

/// Most halvings of one Bézier patch (both directions together; the split
/// direction follows the control net's extent, so all may go to one):
/// beyond ~53 in one direction the piece's parameter centre stops moving
/// (f64), though its net is still split correctly.
pub const MAX_LEVEL: u32 = 96;
/// Most pieces examined per search (each costs one pass over its net).
pub const MAX_NODES: usize = 4096;

/// What [`BezierNet::scan`] measures of a piece: the ranges of `f1`, `f2`
/// and depth.
type Scan = [(f64, f64); 3];

/// The ray, as seen by the search: `f(h) = (f1, f2, depth)` of a
/// homogeneous control point `h`: `f1`, `f2` linear in `h` (two planes
/// through the ray; `f_k(h) / h.w` measures the point's offset from plane
/// k in the units of the caller's [`RaySearch::leaf_size`] and
/// [`RaySearch::hit_size`]: distances for unit normals, footprint units
/// for the renderer's `X - xr Z`), depth the ray parameter or camera depth
/// of the point `h.xyz / h.w`.
pub trait RayForms {
    fn forms(&self, h: DVec4) -> (f64, f64, f64);
}

/// Result of one search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome<R> {
    /// The nearest root found (the caller's solver output) and its depth.
    pub best: Option<(R, f64)>,
    /// Smallest depth bound of the pieces that could be neither excluded
    /// nor solved within the limits (inf if none): a root nearer than
    /// `best` may hide there if this is below `best`'s depth.
    pub unresolved: f64,
    /// Pieces examined.
    pub nodes: usize,
}

impl Piece for BezierNet {
    /// One pass over the control points: ranges of `f1`, `f2` (as
    /// distances) and depth (the split direction is measured only when a
    /// piece is split, [`Piece::lengths`]).
    fn scan<F: RayForms>(&self, f: &F) -> Scan {
        let mut r = [(f64::INFINITY, f64::NEG_INFINITY); 3];
        // the offsets, kept for the hull test (nets up to bicubic)
        let mut ys = [(0.0f64, 0.0f64); SCAN_BUF];
        let kept = self.net.len() <= SCAN_BUF;
        for (k, &h) in self.net.iter().enumerate() {
            // f1, f2 are linear in h; divided by w > 0 they keep their sign
            // and become the control point's distances from the planes
            // (what sizes are measured in: the patch lies in the convex
            // hull of its Euclidean control points)
            let (a, b, d) = f.forms(h);
            // polynomial nets have w = 1: no divisions (one per point
            // otherwise, by the reciprocal)
            let (a, b) = if h.w == 1.0 {
                (a, b)
            } else {
                let iw = 1.0 / h.w;
                (a * iw, b * iw)
            };
            if a.is_nan() || b.is_nan() || d.is_nan() {
                // overflowed control values: f64::min/max would skip them
                // and let the others decide; make the piece undecidable
                return [(f64::NAN, f64::NAN); 3];
            }
            if kept {
                ys[k] = (a, b);
            }
            r[0] = (r[0].0.min(a), r[0].1.max(a));
            r[1] = (r[1].0.min(b), r[1].1.max(b));
            r[2] = (r[2].0.min(d), r[2].1.max(d));
        }
        let boxed = r[0].0 <= 0.0 && r[0].1 >= 0.0 && r[1].0 <= 0.0 && r[1].1 >= 0.0;
        let beside = || {
            if kept {
                beside_offsets(ys[..self.net.len()].iter().copied())
            } else {
                beside_hull(self, f)
            }
        };
        if boxed && beside() {
            // the ray passes beside the hull, though inside its box (the
            // box test's axes are the ray's two planes): report a range
            // that excludes it
            r[0] = (1.0, 1.0);
        }
        r
    }

    fn lengths<F: RayForms>(&self, f: &F) -> (f64, f64) {
        let (p, q) = (self.p, self.q);
        let xy = |i: usize, j: usize| {
            let h = self.at(i, j);
            let (a, b, _) = f.forms(h);
            (a / h.w, b / h.w)
        };
        let l1 = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() + (a.1 - b.1).abs();
        let (mut lu, mut lv) = (0.0f64, 0.0f64);
        for j in [0, q / 2, q] {
            let s: f64 = (0..p).map(|i| l1(xy(i + 1, j), xy(i, j))).sum();
            lu = lu.max(s);
        }
        for i in [0, p / 2, p] {
            let s: f64 = (0..q).map(|j| l1(xy(i, j + 1), xy(i, j))).sum();
            lv = lv.max(s);
        }
        (lu, lv)
    }
}

/// True if the ray (the origin of the `(f1, f2)` plane) lies outside the
/// 2D convex hull of the control points' offsets `y_k = (f1, f2) / w`,
/// i.e. all `y_k` lie in one open half-plane through the origin (first
/// tried along their centroid, then exactly by [`half_plane`]: the exact
/// test saves a third of the search's cost at silhouettes).
fn beside_hull<F: RayForms>(n: &BezierNet, f: &F) -> bool {
    beside_offsets(n.net.iter().map(|&h| {
        let (a, b, _) = f.forms(h);
        (a / h.w, b / h.w)
    }))
}

/// Control points kept by [`Piece::scan`] for [`beside_offsets`] (a
/// bicubic net; larger nets recompute their offsets).
const SCAN_BUF: usize = 16;

/// [`beside_hull`] on the offsets `ys` themselves.
pub(crate) fn beside_offsets<I: Iterator<Item = (f64, f64)> + Clone>(ys: I) -> bool {
    // the centroid, and which open quadrants hold an offset: an offset in
    // each of the four leaves no open half-plane through the origin (any
    // direction g lies in a closed quadrant, and `g . y < 0` on the whole
    // opposite open quadrant), the usual answer for a piece the ray meets
    let (mut c, mut quads) = ((0.0, 0.0), 0u8);
    for y in ys.clone() {
        c = (c.0 + y.0, c.1 + y.1);
        let (px, nx, py, ny) = (y.0 > 0.0, y.0 < 0.0, y.1 > 0.0, y.1 < 0.0);
        quads |= (px && py) as u8
            | ((px && ny) as u8) << 1
            | ((nx && py) as u8) << 2
            | ((nx && ny) as u8) << 3;
    }
    if quads == 15 {
        return false;
    }
    // first along the centroid's direction (no square roots)
    if ys.clone().all(|y| y.0 * c.0 + y.1 * c.1 > 0.0) {
        return true;
    }
    if ys.clone().any(|y| y.0 == 0.0 && y.1 == 0.0) {
        return false;
    }
    half_plane(ys).is_some()
}

/// A unit direction `g` with `g . y > 0` for every (nonzero, finite) `y`
/// of `ys`, if they lie in an open half-plane through the origin: the
/// normalised sum of their directions if it serves (the usual case),
/// else the bisector of the two extreme directions about it (found by a
/// pseudo-angle, no trigonometry), if these are less than pi apart.
fn half_plane<I: Iterator<Item = (f64, f64)> + Clone>(ys: I) -> Option<(f64, f64)> {
    // lengths by plain square roots where the components are bounded
    // (no overflow or harmful underflow: hypot's care costs more here
    // than the rest of the test); a general `y` is scaled by its largest
    // component first
    let unit = |y: (f64, f64)| {
        let m = y.0.abs().max(y.1.abs());
        let (a, b) = (y.0 / m, y.1 / m);
        let l = (a * a + b * b).sqrt();
        (a / l, b / l)
    };
    // the sum of the directions scaled to unit L1 length: inside their
    // cone, as the sum of unit vectors is, without square roots
    let mut g = (0.0f64, 0.0f64);
    for y in ys.clone() {
        let l = y.0.abs() + y.1.abs();
        g = (g.0 + y.0 / l, g.1 + y.1 / l);
    }
    // each term has L1 length 1: |g| is at most the number of points
    let gl = (g.0 * g.0 + g.1 * g.1).sqrt();
    if !(gl > 0.0 && gl.is_finite()) {
        return None;
    }
    let g = (g.0 / gl, g.1 / gl);
    // in g's frame: x along g, y across; pseudo-angle in (-2, 2], monotone
    // in the angle from g
    let pseudo = |x: f64, y: f64| {
        let r = y / (x.abs() + y.abs());
        if x >= 0.0 {
            r
        } else if y >= 0.0 {
            2.0 - r
        } else {
            -2.0 - r
        }
    };
    let mut all = true;
    let (mut lo, mut hi) = ((f64::INFINITY, (0.0, 0.0)), (f64::NEG_INFINITY, (0.0, 0.0)));
    for y in ys {
        let (x, c) = (g.0 * y.0 + g.1 * y.1, g.0 * y.1 - g.1 * y.0);
        all &= x > 0.0;
        let a = pseudo(x, c);
        if !a.is_finite() {
            return None;
        }
        if a < lo.0 {
            lo = (a, y);
        }
        if a > hi.0 {
            hi = (a, y);
        }
    }
    if all {
        return Some(g);
    }
    // extremes less than pi apart: sin(angle from lo to hi) > 0
    let (vl, vh) = (unit(lo.1), unit(hi.1));
    if !(vl.0 * vh.1 - vl.1 * vh.0 > 0.0) {
        return None;
    }
    // the sum of two unit vectors: |b| <= 2
    let b = (vl.0 + vh.0, vl.1 + vh.1);
    let bl = (b.0 * b.0 + b.1 * b.1).sqrt();
    (bl > 0.0).then(|| (b.0 / bl, b.1 / bl))
}

/// What a caller of [`nearest_root`] supplies: the ray's forms, sizes,
/// and its Newton solver.
pub trait RaySearch: RayForms {
    /// The caller's root record.
    type Root: Copy;
    /// Size across the ray (units of `f1`, `f2`) below which a piece is a
    /// leaf: Newton runs from its centre.
    fn leaf_size(&self, depth: f64) -> f64;
    /// Size below which every point of a piece meets the caller's
    /// convergence tolerance: the piece's centre is a root as it is.
    fn hit_size(&self, depth: f64) -> f64;
    /// Depth difference within which two roots count as one (a piece that
    /// touches the root found cannot be pruned otherwise).
    fn same_root(&self, depth: f64) -> f64;
    /// Newton from `(u, v)` (or, if `tiny`, the point at `(u, v)` itself):
    /// the root found, if any, passed through the caller's accept step
    /// (see [`Leaf`]).
    fn solve(&mut self, u: f64, v: f64, piece: &BezierNet, tiny: bool) -> Leaf<Self::Root>;
    /// True if no point of `piece` can be a hit (it lies wholly outside a
    /// trimmed region): the piece is skipped.
    fn excluded(&self, _piece: &BezierNet) -> bool {
        false
    }
    /// True if no point of the parameter rectangle `u x v` can be a hit
    /// (wholly outside a trimmed region); false if unsure.
    fn excluded_uv(&self, _u: (f64, f64), _v: (f64, f64)) -> bool {
        false
    }
    /// True if the search may run Newton on pieces before they reach the
    /// leaf size ([`EARLY`]): a root it finds inside a piece splits the
    /// piece there into corner pieces. Needs [`RaySearch::root_uv`].
    fn early(&self) -> bool {
        false
    }
    /// The `(u, v)` of a root of the caller's solver.
    fn root_uv(&self, _root: &Self::Root) -> Option<(f64, f64)> {
        None
    }
    /// Most pieces to examine ([`MAX_NODES`] unless the caller wants a
    /// cheaper, possibly unresolved, answer).
    fn budget(&self) -> usize {
        MAX_NODES
    }
}

/// What a leaf's solve found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Leaf<R> {
    /// An accepted root, its depth, and whether it lies in the piece
    /// (which is then resolved).
    Root(R, f64, bool),
    /// A root the accept step rejected (outside the kept region), and
    /// whether it lies in the piece: a piece holding only a rejected root
    /// is resolved without a hit; otherwise the search goes on.
    Rejected(R, bool),
    /// No root.
    Failed,
}

impl<R: Copy> Leaf<R> {
    /// `Root` if `accept` passes the root, else `Rejected`; `Failed` for none.
    pub fn accepted(found: Option<(R, f64, bool)>, accept: impl FnOnce(&R) -> bool) -> Leaf<R> {
        match found {
            Some((r, d, inside)) if accept(&r) => Leaf::Root(r, d, inside),
            Some((r, _, inside)) => Leaf::Rejected(r, inside),
            None => Leaf::Failed,
        }
    }
}

/// Search `patches` for the nearest root of the ray of `search` with depth
/// in `(lo, hi)`; pieces whose depth bound is beyond the best root (less
/// [`RaySearch::same_root`]) are pruned.
pub fn nearest_root<'b, S: RaySearch>(
    patches: impl IntoIterator<Item = &'b BezierNet>,
    search: &mut S,
    lo: f64,
    hi: f64,
) -> Outcome<S::Root> {
    let stack = patches
        .into_iter()
        .map(|b| (b.clone(), b.scan(search), 0, false, None, false))
        .collect();
    run(stack, search, lo, hi)
}

/// [`nearest_root`] on the patches of a surface on which a root of the
/// ray is known at `root = (u, v)` (a converged Newton solve): the search
/// certifies that no other root lies nearer than `hi` (or finds the
/// nearest one). The patches containing `root` are split there into up to
/// four pieces that have the root as a corner; such a *corner piece*
/// holds no other point of the ray in front of `hi` if its control
/// points, seen along the ray from the corner, lie in an open half-plane
/// ([`corner_excludes`]); otherwise it is halved, the half with the
/// corner staying a corner piece. So the known root needs no Newton solve
/// and no subdivision down to the leaf size, only around a fold.
pub fn nearest_root_beside<'b, S: RaySearch>(
    patches: impl IntoIterator<Item = &'b BezierNet>,
    search: &mut S,
    lo: f64,
    hi: f64,
    root: (f64, f64),
) -> Outcome<S::Root> {
    nearest_root_around(patches, search, lo, hi, Some(root), None)
}

/// [`nearest_root_beside`] with an optional accepted root `hit` and an
/// optional *rejected* root `rejected = (u, v)` of the ray on this surface
/// (a converged Newton root outside the kept region, which the accept
/// step refused). The patches holding the rejected root are split there
/// into corner pieces too; such a piece holds no kept root if every point
/// of it within the tolerance of the ray lies in a parameter rectangle
/// about the corner that the caller excludes ([`corner_reach`],
/// [`RaySearch::excluded_uv`]); otherwise it is halved, the corner
/// staying with one half, down to the leaf size, where it becomes an
/// ordinary piece. So the search behind a rejected root needs no
/// subdivision down to the trim grid's cells around it.
pub fn nearest_root_around<'b, S: RaySearch>(
    patches: impl IntoIterator<Item = &'b BezierNet>,
    search: &mut S,
    lo: f64,
    hi: f64,
    hit: Option<(f64, f64)>,
    rejected: Option<(f64, f64)>,
) -> Outcome<S::Root> {
    let mut stack: Vec<Item> = patches
        .into_iter()
        .map(|b| (b.clone(), b.scan(search), 0, false, None, false))
        .collect();
    for (root, kind) in [(hit, Corner::Hit), (rejected, Corner::Rejected)] {
        let Some((ur, vr)) = root else { continue };
        let mut next = Vec::with_capacity(stack.len() + 3);
        for it in stack {
            let b = &it.0;
            let inside = b.u.0 <= ur && ur <= b.u.1 && b.v.0 <= vr && vr <= b.v.1;
            if !inside || it.4.is_some() {
                next.push(it);
                continue;
            }
            corner_pieces(b, (ur, vr), kind, 0, search, &mut next);
        }
        stack = next;
    }
    stack.reverse();
    run(stack, search, lo, hi)
}

/// True if `(u, v)` lies in `piece`'s parameter rectangle (edges
/// included).
fn within(piece: &BezierNet, (u, v): (f64, f64)) -> bool {
    piece.u.0 <= u && u <= piece.u.1 && piece.v.0 <= v && v <= piece.v.1
}

/// Call `each` with the up to four pieces of `b` that have `(ur, vr)` (in
/// `b`) as a corner, each with the control index of that corner, until it
/// returns false; true if it never did. A root on an edge of `b` has no
/// piece beyond it (an empty interval, unless the degree in that
/// direction is 0). The two pieces of one u-interval share its cut (bit
/// for bit [`BezierNet::sub`]); pieces are cut as they are asked for.
fn each_corner_net(
    b: &BezierNet,
    (ur, vr): (f64, f64),
    mut each: impl FnMut(BezierNet, (usize, usize)) -> bool,
) -> bool {
    for (u0, u1, ci) in [(b.u.0, ur, b.p), (ur, b.u.1, 0)] {
        if !(u1 > u0) && b.p > 0 {
            continue;
        }
        let half = b.sub_along(true, u0, u1);
        for (v0, v1, cj) in [(b.v.0, vr, b.q), (vr, b.v.1, 0)] {
            if !(v1 > v0) && b.q > 0 {
                continue;
            }
            if !each(half.sub_along(false, v0, v1), (ci, cj)) {
                return false;
            }
        }
    }
    true
}

/// True if each of the pieces of `b` that have `(ur, vr)` (in `b`, a root
/// of the ray) as a corner ([`each_corner_net`]) holds no other ray point
/// in front of `bound` ([`corner_excludes`]).
fn corners_exclude<F: RayForms>(b: &BezierNet, root: (f64, f64), f: &F, bound: f64) -> bool {
    each_corner_net(b, root, |piece, c| corner_excludes(&piece, c, f, bound))
}

/// Push the up to four pieces of `b` that have `(ur, vr)` (inside `b`) as
/// a corner ([`each_corner_net`]), of kind `kind`, at level `level`.
fn corner_pieces<S: RaySearch>(
    b: &BezierNet,
    root: (f64, f64),
    kind: Corner,
    level: u32,
    search: &S,
    out: &mut Vec<Item>,
) {
    each_corner_net(b, root, |piece, (ci, cj)| {
        let sc = piece.scan(search);
        out.push((piece, sc, level, false, Some((ci, cj, kind)), true));
        true
    });
}

/// A piece whose extent across the ray is at most this many leaf sizes
/// gets one Newton solve from its centre before it reaches the leaf size,
/// if the search allows it ([`RaySearch::early`]; once per line of
/// descent): a root found inside it splits it into corner pieces about
/// the root, which spares the subdivision down to the leaf size around a
/// root that is rejected (outside the kept region) or is not the nearest.
pub const EARLY: f64 = 32.0;

/// What the corner of a corner piece is: the accepted hit (a root in
/// front of which the search looks), a root found by the search itself
/// ([`EARLY`]), or a rejected root (a root outside the kept region). The
/// last two become ordinary pieces at the leaf size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Corner {
    Hit,
    Found,
    Rejected,
}

/// The parameter rectangle `((u0, u1), (v0, v1))` of corner piece `piece`
/// about its corner `corner` that holds every point of the piece whose
/// offset from the ray (`f1`, `f2` over `w`) is at most `tol`, if the
/// control points seen from the corner lie in an open half-plane.
///
/// With `y_k` the control points' offsets, `p` the corner and `g` a
/// direction with `s_k = g . (y_k - y_p) > 0` for every other `k`: a point
/// of the piece is `y = sum l_k y_k` with `l_k = w_k B_k / W`, so
/// `sum_{k != p} l_k s_k = g . (y - y_p) <= tol + |y_p|`, and the other
/// points' share `e = sum_{k != p} l_k` is at most `(tol + |y_p|) / s_min`.
/// Then `sum_{k != p} w_k B_k = W e <= w_p e / (1 - e)`, and with
/// `w_min (1 - B_p) <= sum_{k != p} w_k B_k`, `1 - B_p <= r = e w_p /
/// ((1 - e) w_min)`. As `B_p = (1 - s)^p (1 - t)^q` in the piece's local
/// parameters from the corner, `s <= 1 - (1 - s)^p <= 1 - B_p <= r` (for
/// `p >= 1`) and likewise `t <= r`: the point lies within `r` of the
/// piece's extent from the corner, in u and in v (the whole extent along
/// a direction of degree 0). The rectangle is widened by a factor 2
/// against rounding.
pub fn corner_reach<F: RayForms>(
    piece: &BezierNet,
    corner: (usize, usize),
    f: &F,
    tol: f64,
) -> Option<((f64, f64), (f64, f64))> {
    let hp = piece.at(corner.0, corner.1);
    let (a, b, _) = f.forms(hp);
    let yp = (a / hp.w, b / hp.w);
    if !(yp.0.is_finite() && yp.1.is_finite() && hp.w > 0.0 && tol >= 0.0) {
        return None;
    }
    let mut wmin = f64::INFINITY;
    for h in &piece.net {
        if !(h.w > 0.0 && h.w.is_finite()) {
            return None;
        }
        wmin = wmin.min(h.w);
    }
    let cp = corner.0 * (piece.q + 1) + corner.1;
    let dirs = piece
        .net
        .iter()
        .enumerate()
        .filter(move |&(k, _)| k != cp)
        .map(|(_, &h)| {
            let (a, b, _) = f.forms(h);
            (a / h.w - yp.0, b / h.w - yp.1)
        });
    for d in dirs.clone() {
        if !(d.0.is_finite() && d.1.is_finite()) || (d.0 == 0.0 && d.1 == 0.0) {
            return None;
        }
    }
    let g = half_plane(dirs.clone())?;
    let smin = dirs
        .map(|d| g.0 * d.0 + g.1 * d.1)
        .fold(f64::INFINITY, f64::min);
    if !(smin > 0.0) {
        return None;
    }
    let e = (tol + yp.0.hypot(yp.1)) / smin;
    if !(e < 0.5) {
        return None;
    }
    let r = (2.0 * e * hp.w / ((1.0 - e) * wmin)).min(1.0);
    if !(r >= 0.0) {
        return None;
    }
    let side = |lo: f64, hi: f64, deg: usize, at_lo: bool| {
        if deg == 0 || r >= 1.0 {
            (lo, hi)
        } else if at_lo {
            (lo, (lo + r * (hi - lo)).min(hi))
        } else {
            ((hi - r * (hi - lo)).max(lo), hi)
        }
    };
    Some((
        side(piece.u.0, piece.u.1, piece.p, corner.0 == 0),
        side(piece.v.0, piece.v.1, piece.q, corner.1 == 0),
    ))
}

/// A piece on the search's stack: its net, its scan, its level, whether
/// Newton may be skipped (its parent's Newton converged to a root outside
/// the parent, which the children would find again), for a corner
/// piece the control index and kind of its corner, and whether its line
/// of descent had its [`EARLY`] Newton solve.
type Item = (
    BezierNet,
    Scan,
    u32,
    bool,
    Option<(usize, usize, Corner)>,
    bool,
);

/// True if corner piece `piece`, whose control point `corner` is a root
/// of the ray (up to its residual), holds no point of the ray with depth
/// below `bound`. With `y_k` the control points' offsets from the ray
/// (`f1`, `f2` over `w`), `e_k` their depths, and `p` the corner: if every
/// `y_k - y_p` has a positive component `s_k` along one direction `g`, a
/// convex combination on the ray (sum of `l_k y_k` = 0) has
/// `sum l_k s_k = -g . y_p <= |y_p|`, so its depth is at least
/// `e_p - max_k (e_p - e_k)+ / s_k * |y_p|`.
pub fn corner_excludes<F: RayForms>(
    piece: &BezierNet,
    corner: (usize, usize),
    f: &F,
    bound: f64,
) -> bool {
    let hp = piece.at(corner.0, corner.1);
    let (a, b, ep) = f.forms(hp);
    let yp = (a / hp.w, b / hp.w);
    if !(yp.0.is_finite() && yp.1.is_finite() && ep.is_finite()) {
        return false;
    }
    // the offsets of the control points from the corner, and their depths
    let dirs = piece.net.iter().map(|&h| {
        let (a, b, e) = f.forms(h);
        (a / h.w - yp.0, b / h.w - yp.1, e)
    });
    let mut any = false;
    for (x, y, e) in dirs.clone() {
        if !(x.is_finite() && y.is_finite() && e.is_finite()) {
            return false;
        }
        if x == 0.0 && y == 0.0 {
            // on the ray's line through the corner (the corner itself)
            if e < bound {
                return false;
            }
        } else {
            any = true;
        }
    }
    if !any {
        return true;
    }
    let nonzero = dirs
        .clone()
        .filter(|d| d.0 != 0.0 || d.1 != 0.0)
        .map(|d| (d.0, d.1));
    let Some(g) = half_plane(nonzero) else {
        return false;
    };
    let mut r = 0.0f64;
    for (x, y, e) in dirs {
        if x == 0.0 && y == 0.0 {
            continue;
        }
        let sk = g.0 * x + g.1 * y;
        if !(sk > 0.0) {
            return false;
        }
        r = r.max((ep - e).max(0.0) / sk);
    }
    ep - r * yp.0.hypot(yp.1) >= bound
}

/// The search loop of [`nearest_root`] and [`nearest_root_beside`].
fn run<S: RaySearch>(mut stack: Vec<Item>, search: &mut S, lo: f64, hi: f64) -> Outcome<S::Root> {
    let mut out = Outcome {
        best: None,
        unresolved: f64::INFINITY,
        nodes: 0,
    };
    // each piece is scanned once, when it is pushed
    while let Some((piece, scan, level, skip, corner, tried)) = stack.pop() {
        let bound = out.best.map_or(hi, |(_, d)| d - search.same_root(d));
        if out.nodes >= search.budget() {
            let rest = stack.iter().map(|it| it.1[2].0).fold(scan[2].0, f64::min);
            if rest < bound {
                out.unresolved = out.unresolved.min(rest.max(lo));
            }
            break;
        }
        out.nodes += 1;
        let [r1, r2, rd] = scan;
        let finite = r1.0.is_finite() && r1.1.is_finite() && r2.0.is_finite() && r2.1.is_finite();
        if !(finite && rd.0.is_finite() && rd.1.is_finite()) {
            // not representable (overflow): cannot be excluded
            out.unresolved = out.unresolved.min(lo);
            continue;
        }
        if r1.0 > 0.0 || r1.1 < 0.0 || r2.0 > 0.0 || r2.1 < 0.0 {
            continue; // the ray passes beside the hull
        }
        if rd.0 >= bound || rd.1 <= lo {
            continue; // all of it beyond the best root, or before `lo`
        }
        if search.excluded(&piece) {
            continue; // wholly outside the kept region
        }
        let size = (r1.1 - r1.0).max(r2.1 - r2.0);
        let dm = rd.0.max(lo);
        let tiny = size <= search.hit_size(dm);
        let mut child_skip = skip;
        let mut corner = corner;
        let mut tried = tried;
        if let Some((ci, cj, kind @ (Corner::Rejected | Corner::Found))) = corner {
            let gone = if kind == Corner::Rejected {
                // the rejected root's piece: every point of it near the
                // ray lies in a rectangle about the root outside the kept
                // region?
                let tol = 2.0 * search.hit_size(rd.1.max(lo));
                let reach = corner_reach(&piece, (ci, cj), search, tol);
                reach.is_some_and(|(u, v)| search.excluded_uv(u, v))
            } else {
                // a found root's piece: no other ray point in front of `bound`?
                corner_excludes(&piece, (ci, cj), search, bound)
            };
            if gone {
                continue;
            }
            if size <= search.leaf_size(dm) || level >= MAX_LEVEL {
                corner = None; // an ordinary piece from here on
            }
        } else if corner.is_none()
            && !tried
            && !tiny
            && size > search.leaf_size(dm)
            && size <= EARLY * search.leaf_size(dm)
            && level < MAX_LEVEL
            && search.early()
        {
            tried = true;
            let uc = 0.5 * (piece.u.0 + piece.u.1);
            let vc = 0.5 * (piece.v.0 + piece.v.1);
            let at = match search.solve(uc, vc, &piece, false) {
                Leaf::Root(r, d, true) if d > lo => {
                    if d < hi && out.best.is_none_or(|(_, b)| d < b) {
                        out.best = Some((r, d));
                    }
                    search.root_uv(&r).map(|p| (p, Corner::Found))
                }
                Leaf::Rejected(r, true) => search.root_uv(&r).map(|p| (p, Corner::Rejected)),
                _ => None,
            };
            if let Some((p, kind)) = at.filter(|a| within(&piece, a.0)) {
                corner_pieces(&piece, p, kind, level + 1, search, &mut stack);
                continue;
            }
        }
        if let Some((ci, cj, Corner::Hit)) = corner {
            let c = (ci, cj);
            // the known root's piece: no other ray point in front of `bound`?
            if corner_excludes(&piece, c, search, bound) || tiny {
                // (a tiny piece lies within the tolerance of the ray: its
                // points are the known root)
                continue;
            }
            if level >= MAX_LEVEL {
                out.unresolved = out.unresolved.min(dm);
                continue;
            }
        } else if tiny || (!skip && size <= search.leaf_size(dm)) || level >= MAX_LEVEL {
            let uc = 0.5 * (piece.u.0 + piece.u.1);
            let vc = 0.5 * (piece.v.0 + piece.v.1);
            match search.solve(uc, vc, &piece, tiny) {
                Leaf::Root(r, d, inside) => {
                    if d > lo && d < hi && out.best.is_none_or(|(_, b)| d < b) {
                        out.best = Some((r, d));
                    }
                    let bound = out.best.map_or(hi, |(_, d)| d - search.same_root(d));
                    if rd.0 >= bound {
                        continue;
                    }
                    if inside {
                        // One leaf can hold a second root in front of this
                        // one (a ray grazing a silhouette meets the surface
                        // twice within a fraction of a pixel): the pieces
                        // that have the root as a corner must exclude every
                        // other ray point in front of `bound`, or the leaf
                        // is split further (a tiny one is the root itself).
                        // A root in the overlap beside the leaf is tested
                        // as the corner of the leaf grown to hold it (the
                        // grown piece covers the leaf).
                        let alone = tiny
                            || match search.root_uv(&r) {
                                Some(p) if within(&piece, p) => {
                                    corners_exclude(&piece, p, search, bound)
                                }
                                Some(p) => piece
                                    .grown_to(p)
                                    .is_some_and(|g| corners_exclude(&g, p, search, bound)),
                                None => true,
                            };
                        if alone || level >= MAX_LEVEL {
                            continue;
                        }
                    } else {
                        child_skip = true;
                    }
                }
                Leaf::Rejected(_, inside) => {
                    if inside {
                        continue;
                    }
                    child_skip = true;
                }
                Leaf::Failed => child_skip = false,
            }
            if level >= MAX_LEVEL || tiny {
                out.unresolved = out.unresolved.min(dm);
                continue;
            }
        }
        let along_u = if piece.p == 0 {
            false
        } else if piece.q == 0 {
            true
        } else {
            let (eu, ev) = piece.lengths(search);
            eu >= ev
        };
        let (a, b) = piece.split(along_u);
        // the corner stays with the half that holds it
        let (ca, cb) = match corner {
            Some((ci, cj, _)) => {
                let first = if along_u { ci == 0 } else { cj == 0 };
                if first {
                    (corner, None)
                } else {
                    (None, corner)
                }
            }
            None => (None, None),
        };
        let (sa, sb) = (a.scan(search), b.scan(search));
        // the nearer half (smallest control depth) is popped first
        if sa[2].0 <= sb[2].0 {
            stack.push((b, sb, level + 1, child_skip, cb, tried));
            stack.push((a, sa, level + 1, child_skip, ca, tried));
        } else {
            stack.push((a, sa, level + 1, child_skip, ca, tried));
            stack.push((b, sb, level + 1, child_skip, cb, tried));
        }
    }
    // an unresolved piece within `same_root` of the root found holds that root
    if let Some((_, d)) = out.best {
        if out.unresolved >= d - search.same_root(d) {
            out.unresolved = f64::INFINITY;
        }
    }
    out
}

/// True if `(u, v)` lies in `piece`, widened by [`OVERLAP`] of its size on
/// each side (where a leaf's Newton root must land to resolve it).
#[inline]
pub fn in_piece(piece: &BezierNet, u: f64, v: f64) -> bool {
    let (mu, mv) = (
        OVERLAP * (piece.u.1 - piece.u.0),
        OVERLAP * (piece.v.1 - piece.v.0),
    );
    u >= piece.u.0 - mu && u <= piece.u.1 + mu && v >= piece.v.0 - mv && v <= piece.v.1 + mv
}

/// The leaf rule of both intersectors' [`RaySearch::solve`]: Newton from
/// the piece's centre (`newton`: root, depth, resolved); if that does not
/// resolve the piece and the piece is `tiny` (every point of it meets the
/// tolerance), the point at the centre is the root as it is (`point`:
/// root and depth, `None` if out of range).
#[inline]
pub fn leaf_root<R: Copy>(
    newton: Option<(R, f64, bool)>,
    tiny: bool,
    point: impl FnOnce() -> Option<(R, f64)>,
) -> Option<(R, f64, bool)> {
    if !tiny || newton.is_some_and(|r| r.2) {
        return newton;
    }
    let p = point();
    // Newton converged just outside the tiny piece: at a grazing ray the
    // tolerance's tube along the ray holds the piece's centre ahead of the
    // true root; the converged root, at about the same depth (1e-6
    // relative), is the more exact one (two surfaces closer than the
    // tolerance are then told apart by their roots, not by where the
    // search happened to stop)
    if let (Some((r, d, _)), Some((_, dp))) = (newton, p) {
        if (d - dp).abs() <= 1e-6 * dp.abs() {
            return Some((r, d, true));
        }
    }
    p.map(|(r, d)| (r, d, true))
}

impl<R> Outcome<R> {
    /// True if a part nearer than the best root (or any part, without one)
    /// was left unresolved.
    pub fn is_unresolved(&self) -> bool {
        self.unresolved < self.best.as_ref().map_or(f64::INFINITY, |b| b.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The size methods of a test stub's [`RaySearch`]: constant leaf
    /// size, hit size and same-root distance.
    macro_rules! fixed_sizes {
        ($leaf:expr, $hit:expr, $same:expr) => {
            fn leaf_size(&self, _: f64) -> f64 {
                $leaf
            }
            fn hit_size(&self, _: f64) -> f64 {
                $hit
            }
            fn same_root(&self, _: f64) -> f64 {
                $same
            }
        };
    }
    use crate::geometry::surface::fixtures::quarter_cylinder;
    use glam::DVec3;

    /// A ray along -x through (y, z): f1 = Y - y W, f2 = Z - z W, depth = -x.
    struct Down(f64, f64);
    impl RayForms for Down {
        fn forms(&self, h: DVec4) -> (f64, f64, f64) {
            (h.y - self.0 * h.w, h.z - self.1 * h.w, -h.x / h.w)
        }
    }

    #[test]
    fn split_and_sub_keep_the_surface() {
        let s = quarter_cylinder();
        let nets = crate::geometry::bezier::nets(&s);
        let eval = |n: &BezierNet, u: f64, v: f64| {
            // tensor de Casteljau by repeated splitting is overkill: use Bernstein sums
            let bern = |k: usize, deg: usize, t: f64| {
                crate::geometry::knots::binom(deg, k)
                    * t.powi(k as i32)
                    * (1.0 - t).powi((deg - k) as i32)
            };
            let (su, sv) = ((u - n.u.0) / (n.u.1 - n.u.0), (v - n.v.0) / (n.v.1 - n.v.0));
            let mut h = DVec4::ZERO;
            for i in 0..=n.p {
                for j in 0..=n.q {
                    h += n.at(i, j) * bern(i, n.p, su) * bern(j, n.q, sv);
                }
            }
            h.truncate() / h.w
        };
        for bn in &nets {
            let (a, b) = bn.split(true);
            let (c, d) = bn.split(false);
            let sub = bn.sub(
                bn.u.0 + 0.2 * (bn.u.1 - bn.u.0),
                bn.u.0 + 0.7 * (bn.u.1 - bn.u.0),
                bn.v.0 + 0.1 * (bn.v.1 - bn.v.0),
                bn.v.0 + 0.4 * (bn.v.1 - bn.v.0),
            );
            for k in 0..=10 {
                for l in 0..=10 {
                    let u = bn.u.0 + (bn.u.1 - bn.u.0) * k as f64 / 10.0;
                    let v = bn.v.0 + (bn.v.1 - bn.v.0) * l as f64 / 10.0;
                    let want = s.point(u, v);
                    let half = if u <= a.u.1 { &a } else { &b };
                    let halv = if v <= c.v.1 { &c } else { &d };
                    // rounding of a few de Casteljau steps on unit-size data
                    assert!((eval(half, u, v) - want).length() < 1e-13);
                    assert!((eval(halv, u, v) - want).length() < 1e-13);
                    assert!((eval(bn, u, v) - want).length() < 1e-13);
                    if (sub.u.0..=sub.u.1).contains(&u) && (sub.v.0..=sub.v.1).contains(&v) {
                        assert!((eval(&sub, u, v) - want).length() < 1e-13);
                    }
                }
            }
        }
    }

    /// The search for `Down`, with Newton replaced by the leaf centre.
    struct Probe<'a>(Down, &'a crate::geometry::surface::Surface, bool);
    impl RayForms for Probe<'_> {
        fn forms(&self, h: DVec4) -> (f64, f64, f64) {
            self.0.forms(h)
        }
    }
    impl RaySearch for Probe<'_> {
        type Root = DVec3;
        fixed_sizes!(1e-3, 1e-12, 0.0);
        fn solve(&mut self, u: f64, v: f64, _: &BezierNet, _: bool) -> Leaf<DVec3> {
            assert!(self.2, "no leaf expected");
            let p = self.1.point(u, v);
            Leaf::Root(p, -p.x, true)
        }
    }

    #[test]
    fn finds_the_nearest_root_without_a_start() {
        // Quarter of the unit cylinder about the z axis: x = sqrt(1 - y^2)
        // for y, z in [0, 1]. A ray along -x through (y, z) meets it once at
        // depth -x; the search must return that root and exclude rays
        // passing beside it.
        let s = quarter_cylinder();
        let nets = crate::geometry::bezier::nets(&s);
        for &(y, zz) in &[(0.3, 0.2), (0.9, 0.7), (0.999, 0.5)] {
            let o = nearest_root(
                &nets,
                &mut Probe(Down(y, zz), &s, true),
                f64::NEG_INFINITY,
                f64::INFINITY,
            );
            assert!(!o.is_unresolved());
            let (_, d) = o.best.expect("a root");
            // the leaf centre is within the 1e-3 leaf of the ray; its depth
            // within that distance times the slope dx/dy = y / x
            let x = (1.0 - y * y).sqrt();
            assert!(
                (-d - x).abs() < 1e-3 * (1.0 + y / x),
                "{y} {zz}: {d} vs {x}"
            );
        }
        // beside the patch: excluded by hulls alone, no solve called
        let o = nearest_root(
            &nets,
            &mut Probe(Down(1.2, 0.5), &s, false),
            f64::NEG_INFINITY,
            f64::INFINITY,
        );
        assert!(o.best.is_none() && !o.is_unresolved());
    }

    /// A ray lying in a flat patch (z = 0, along x at y = 1/2): every piece
    /// keeps the ray in its hull and the (stub) solver never converges.
    struct InPlane;
    impl RayForms for InPlane {
        fn forms(&self, h: DVec4) -> (f64, f64, f64) {
            (h.z, h.y - 0.5 * h.w, h.x / h.w)
        }
    }
    impl RaySearch for InPlane {
        type Root = ();
        fixed_sizes!(1e-3, 0.0, 0.0);
        fn solve(&mut self, _: f64, _: f64, _: &BezierNet, _: bool) -> Leaf<()> {
            Leaf::Failed
        }
    }

    #[test]
    fn an_undecidable_ray_is_reported_not_dropped() {
        let net = BezierNet {
            p: 1,
            q: 1,
            net: vec![
                DVec4::new(0., 0., 0., 1.),
                DVec4::new(0., 1., 0., 1.),
                DVec4::new(1., 0., 0., 1.),
                DVec4::new(1., 1., 0., 1.),
            ],
            u: (0., 1.),
            v: (0., 1.),
            rational: false,
        };
        let o = nearest_root(
            std::slice::from_ref(&net),
            &mut InPlane,
            f64::NEG_INFINITY,
            f64::INFINITY,
        );
        // the search stops at its limits and says so, from the nearest
        // undecided depth (x = 0 at the patch's edge)
        assert!(o.best.is_none() && o.is_unresolved());
        assert!(o.unresolved <= 1e-6, "{}", o.unresolved);
        assert!(o.nodes <= MAX_NODES);
    }

    /// The parabolic sheet z = x^2 (x = 2u - 1, y = v in [0, 1]) as a
    /// polynomial Bezier net of degree (2, 1), and a ray along +x at
    /// (y, z) = (0.5, 0.25): two roots, x = -0.5 (depth -0.5, u = 0.25)
    /// and x = 0.5 (depth 0.5, u = 0.75).
    fn parabola() -> BezierNet {
        let rows = [(-1.0, 1.0), (0.0, -1.0), (1.0, 1.0)];
        net_2x1(|i, j| DVec3::new(rows[i].0, j as f64, rows[i].1))
    }

    /// A polynomial Bézier net of degree (2, 1) on `[0, 1]^2` with control
    /// point `(i, j)` at `at(i, j)`.
    fn net_2x1(at: impl Fn(usize, usize) -> DVec3) -> BezierNet {
        let net = (0..3)
            .flat_map(|i| (0..2).map(move |j| (i, j)))
            .map(|(i, j)| at(i, j).extend(1.0))
            .collect();
        BezierNet {
            p: 2,
            q: 1,
            net,
            u: (0., 1.),
            v: (0., 1.),
            rational: false,
        }
    }

    /// The ray along +x through (y, z) = (0.5, 0.25), depth = x; its exact
    /// roots on the parabola are its leaf solutions (the one in the piece,
    /// or the nearer to its centre).
    struct AlongX(usize);
    impl RayForms for AlongX {
        fn forms(&self, h: DVec4) -> (f64, f64, f64) {
            (h.y - 0.5 * h.w, h.z - 0.25 * h.w, h.x / h.w)
        }
    }
    impl RaySearch for AlongX {
        type Root = f64;
        fixed_sizes!(1e-3, 1e-12, 1e-9);
        fn solve(&mut self, u: f64, v: f64, piece: &BezierNet, _: bool) -> Leaf<f64> {
            self.0 += 1;
            let ur = if u < 0.5 { 0.25 } else { 0.75 };
            Leaf::Root(2.0 * ur - 1.0, 2.0 * ur - 1.0, in_piece(piece, ur, v))
        }
    }

    #[test]
    fn a_known_root_is_certified_by_its_corner_pieces() {
        let net = parabola();
        // the near root known: nothing nearer, resolved without a solve
        // (the corner pieces' control points lie in a half-plane seen from
        // the root; the other pieces' hulls miss the ray or lie behind)
        let mut s = AlongX(0);
        let o = nearest_root_beside(
            std::slice::from_ref(&net),
            &mut s,
            -10.0,
            -0.5 - 1e-6,
            (0.25, 0.5),
        );
        assert!(o.best.is_none() && !o.is_unresolved(), "{o:?}");
        assert_eq!(s.0, 0, "no Newton solve needed");
        // the far root known: the search must find the near one in front
        let mut s = AlongX(0);
        let o = nearest_root_beside(
            std::slice::from_ref(&net),
            &mut s,
            -10.0,
            0.5 - 1e-6,
            (0.75, 0.5),
        );
        let (r, d) = o.best.expect("the nearer root");
        assert!((r + 0.5).abs() < 1e-12 && (d + 0.5).abs() < 1e-12, "{o:?}");
        assert!(!o.is_unresolved());
    }

    /// [`AlongX`] on a parabola trimmed to `u >= 0.5`: the near root
    /// (u = 0.25) is rejected, the far one (u = 0.75) kept.
    struct TrimmedX(usize);
    impl RayForms for TrimmedX {
        fn forms(&self, h: DVec4) -> (f64, f64, f64) {
            AlongX(0).forms(h)
        }
    }
    impl RaySearch for TrimmedX {
        type Root = f64;
        fixed_sizes!(1e-3, 1e-12, 1e-9);
        fn solve(&mut self, u: f64, v: f64, piece: &BezierNet, _: bool) -> Leaf<f64> {
            self.0 += 1;
            let ur = if u < 0.5 { 0.25 } else { 0.75 };
            let x = 2.0 * ur - 1.0;
            Leaf::accepted(Some((x, x, in_piece(piece, ur, v))), |_| ur >= 0.5)
        }
        fn excluded(&self, piece: &BezierNet) -> bool {
            piece.u.1 < 0.5
        }
        fn excluded_uv(&self, u: (f64, f64), _: (f64, f64)) -> bool {
            u.1 < 0.5
        }
    }

    #[test]
    fn a_rejected_root_is_a_corner_and_the_kept_root_behind_it_is_found() {
        // the corner piece about the near root: its points near the ray
        // lie within a tiny rectangle about (0.25, 0.5)
        let piece = parabola().sub(0.25, 0.4, 0.5, 1.0);
        let ((u0, u1), (v0, v1)) = corner_reach(&piece, (0, 0), &AlongX(0), 1e-12).unwrap();
        // exact data: the bound is rounding plus the 1e-12 tolerance over
        // the smallest control offset (~0.05), times the weights' ratio 1
        assert!(u0 == 0.25 && u1 - 0.25 < 1e-9, "{u0} {u1}");
        assert!(v0 == 0.5 && v1 - 0.5 < 1e-9, "{v0} {v1}");
        // the piece across the vertex surrounds the corner: no rectangle
        let fold = parabola().sub(0.25, 1.0, 0.5, 1.0);
        assert!(corner_reach(&fold, (0, 0), &AlongX(0), 1e-12).is_none());
        // the search behind the rejected root finds the kept one
        for rejected in [None, Some((0.25, 0.5))] {
            let mut s = TrimmedX(0);
            let o = nearest_root_around(
                std::slice::from_ref(&parabola()),
                &mut s,
                -10.0,
                10.0,
                None,
                rejected,
            );
            let (r, d) = o.best.expect("the kept root");
            assert!((r - 0.5).abs() < 1e-12 && (d - 0.5).abs() < 1e-12, "{o:?}");
            assert!(!o.is_unresolved());
        }
    }

    #[test]
    fn corner_test_bounds_the_depth_by_the_residual() {
        // the corner piece [0.25, 0.4] x [0.5, 1] of the parabola, corner
        // at the near root (u = 0.25, v = 0.5, index (0, 0)): seen along
        // the ray its control points lie in a half-plane, so no ray point
        // of it lies in front of the root (depth -0.5) by more than the
        // residual's share (rounding here); a bound behind the root is not
        // certified. The piece [0.25, 1] holds the parabola's vertex, where
        // the ray is tangent (a fold seen along the ray): its control
        // points surround the root, and it is not certified either.
        let piece = parabola().sub(0.25, 0.4, 0.5, 1.0);
        assert!(corner_excludes(&piece, (0, 0), &AlongX(0), -0.5 - 1e-9));
        assert!(!corner_excludes(&piece, (0, 0), &AlongX(0), -0.5 + 1e-3));
        let fold = parabola().sub(0.25, 1.0, 0.5, 1.0);
        assert!(!corner_excludes(&fold, (0, 0), &AlongX(0), -0.5 - 1e-9));
    }

    #[test]
    fn the_exact_hull_test_excludes_a_ray_inside_the_box() {
        // a bilinear patch whose axis box contains the ray (the x axis)
        // but whose hull does not: control offsets (y, z) = (1, -0.1),
        // (-0.1, 1), (1, 1), (0.5, 0.5), all with y + z > 0
        let net = BezierNet {
            p: 1,
            q: 1,
            net: vec![
                DVec4::new(0., 1.0, -0.1, 1.),
                DVec4::new(0., -0.1, 1.0, 1.),
                DVec4::new(1., 1.0, 1.0, 1.),
                DVec4::new(1., 0.5, 0.5, 1.),
            ],
            u: (0., 1.),
            v: (0., 1.),
            rational: false,
        };
        struct Axis;
        impl RayForms for Axis {
            fn forms(&self, h: DVec4) -> (f64, f64, f64) {
                (h.y, h.z, h.x / h.w)
            }
        }
        let r = net.scan(&Axis);
        // the boxes of y and z span -0.1..1 (both contain 0), but every
        // point has y + z > 0: beside the hull, reported as an excluding range
        assert!(r[0].0 > 0.0, "{r:?}");
    }

    /// The parabola sheet `(u, u^2, v)` and a ray in the plane `z = 1/2`
    /// along the line `y = m x + b` that meets it twice, at `u = u0 -+
    /// r` (tangent point `u0`, `m = 2 u0`, `b = r^2 - u0^2`), the smaller
    /// `u` first. Its stub solver plays a Newton that converges to the
    /// farther root whenever that root lies in the piece (`overlap`: in
    /// the piece widened by [`OVERLAP`], as the real solvers' roots may,
    /// which then report the piece resolved).
    struct Chord {
        u0: f64,
        r: f64,
        overlap: bool,
    }
    impl Chord {
        fn m(&self) -> f64 {
            2.0 * self.u0
        }
        fn depth(&self, x: f64, y: f64) -> f64 {
            (x + self.m() * y) / self.m().hypot(1.0)
        }
        fn root(&self, u: f64) -> Leaf<(f64, f64)> {
            Leaf::Root((u, 0.5), self.depth(u, u * u), true)
        }
    }
    impl RayForms for Chord {
        fn forms(&self, h: DVec4) -> (f64, f64, f64) {
            let (m, b) = (self.m(), self.r * self.r - self.u0 * self.u0);
            let f2 = (h.y - m * h.x - b * h.w) / m.hypot(1.0);
            (h.z - 0.5 * h.w, f2, self.depth(h.x / h.w, h.y / h.w))
        }
    }
    impl RaySearch for Chord {
        type Root = (f64, f64);
        fixed_sizes!(1e-3, 1e-12, 0.0);
        fn solve(&mut self, _: f64, _: f64, pc: &BezierNet, _: bool) -> Leaf<(f64, f64)> {
            let inside = |u: f64| pc.u.0 <= u && u <= pc.u.1 && pc.v.0 <= 0.5 && 0.5 <= pc.v.1;
            let (near, far) = (self.u0 - self.r, self.u0 + self.r);
            if inside(far) || (self.overlap && in_piece(pc, far, 0.5)) {
                self.root(far)
            } else if inside(near) {
                self.root(near)
            } else {
                Leaf::Failed
            }
        }
        fn root_uv(&self, r: &(f64, f64)) -> Option<(f64, f64)> {
            Some(*r)
        }
    }

    #[test]
    fn a_leaf_holding_two_roots_yields_the_nearer() {
        let sheet = parabola_sheet();
        // roots 2e-4 apart in u: both in every piece of the 1e-3 leaf size
        // about them (its parabola deviates from the chord by ~w^2/4 over a
        // piece of width w), and off the dyadic split points
        let ray = Chord {
            u0: 0.3141,
            r: 1e-4,
            overlap: false,
        };
        // the nearer root exactly (the stub returns it exactly)
        assert_eq!(nearest_u(&sheet, ray), 0.3141 - 1e-4);
    }

    /// The `u` of the nearest root the search finds for `ray` on `sheet`
    /// (which it must resolve).
    fn nearest_u(sheet: &BezierNet, mut ray: Chord) -> f64 {
        let o = nearest_root(
            std::slice::from_ref(sheet),
            &mut ray,
            f64::NEG_INFINITY,
            f64::INFINITY,
        );
        assert!(!o.is_unresolved());
        o.best.expect("a root").0 .0
    }

    #[test]
    fn a_root_beside_a_leaf_does_not_hide_a_nearer_one_in_it() {
        let sheet = parabola_sheet();
        // the split point 5/16 (a piece border from u-width 1/16 down)
        // lies between the roots: the leaf left of it holds the nearer root
        // (5e-5 inside) while its Newton converges to the farther one, 1.5e-4
        // beyond its border, in its overlap (a quarter of its width, at
        // least 2.4e-4 at the leaf size)
        let ray = Chord {
            u0: 0.3125 + 5e-5,
            r: 1e-4,
            overlap: true,
        };
        assert_eq!(nearest_u(&sheet, ray), 0.3125 + 5e-5 - 1e-4);
    }

    /// `(u, u^2, v)` on `[0, 1]^2`: degree 2 in u, 1 in v.
    fn parabola_sheet() -> BezierNet {
        let rows = [(0.0, 0.0), (0.5, 0.0), (1.0, 1.0)];
        net_2x1(|i, j| DVec3::new(rows[i].0, rows[i].1, j as f64))
    }

    #[test]
    fn a_grown_piece_continues_its_surface() {
        // a middle piece of each patch of a rational surface, grown back
        // to its patch's corners, is the patch again: the same points
        let s = quarter_cylinder();
        for bn in crate::geometry::bezier::nets(&s) {
            let at = |f: f64, g: f64| {
                (
                    bn.u.0 + f * (bn.u.1 - bn.u.0),
                    bn.v.0 + g * (bn.v.1 - bn.v.0),
                )
            };
            let (a, b) = (at(0.3, 0.4), at(0.6, 0.7));
            let mid = bn.sub(a.0, b.0, a.1, b.1);
            let g = mid
                .grown_to(at(0.0, 1.0))
                .and_then(|g| g.grown_to(at(1.0, 0.0)))
                .expect("positive weights");
            assert_eq!((g.u, g.v), (bn.u, bn.v));
            for (x, y) in g.net.iter().zip(&bn.net) {
                // de Casteljau continued 2.5x beyond a piece on unit-size
                // data: rounding grows with the continuation's factors
                // (at most ~3^degree), far below 1e-12
                assert!((*x - *y).abs().max_element() < 1e-12, "{x} vs {y}");
            }
        }
    }
}
