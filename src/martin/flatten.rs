//! Flatness-driven refinement of a surface into sub-patches (Martin et al.
//! 2000, section 3.1).
//!
//! Martin et al. refine every knot interval of a surface by a number of
//! inserted knots computed from a curvature estimate of the control net,
//! so that every span of the refined surface is nearly flat; each span is
//! then a leaf of the bounding-volume hierarchy, bounded by (p+1)(q+1)
//! refined control points (convex-hull property, weights > 0).
//!
//! Which control points: the B-spline control points acting on a span
//! also act on its p neighbours in each direction, so their hull covers
//! about (p+1) x (p+1) sub-patches, and rays cross many boxes each (measured: see
//! [`crate::method`], Measurements). We therefore bound each
//! span by its *Bézier* control points (the refined net with every knot
//! raised to full multiplicity), which bound that span alone: the same convex-hull argument, with boxes that
//! overlap only at shared edges.
//!
//! Our curvature estimate: in a span's normalised parameter s in [0, 1], a
//! degree-p polynomial segment has |C''(s)| <= p (p-1) M, where M is the
//! largest second difference `|P[k+1] - 2 P[k] + P[k-1]|` of the (Euclidean)
//! control points that act on the span (exact for Bézier control points,
//! a proxy for B-spline ones). Splitting the span into n equal pieces, the
//! chord deviation of each piece is at most (1/8) (1/n)^2 p (p-1) M (the
//! classical bound for linear interpolation), so we take
//! n = ceil(sqrt(p (p-1) M / (8 eps))), eps = `flatness` x diameter of the
//! surface's control net, capped at [`MAX_SPLITS`].
//!
//! Inserting those knots into the whole net and then decomposing it into
//! Bézier form gives each sub-patch's Bézier net; we compute the same nets
//! locally instead: every Bézier patch of the original surface
//! ([`crate::geometry::insert::bezier_patches`]) is cut by de Casteljau
//! subdivision (in homogeneous coordinates) into the pieces of its span
//! (faster than global insertion: see [`crate::method`], Measurements). This runs at build time only: the
//! Newton iteration evaluates the *original* surface; the sub-patches
//! only supply boxes, intervals and seeds.

use crate::error::Result;
use crate::geometry::bezier::BezierNet;
use crate::geometry::knots::NB;
use crate::geometry::surface::Surface;
use crate::geometry::trim::{RectClass, Trim};
use crate::intersect::newton::planes::Region;
use glam::DVec3;

/// Largest number of pieces a knot interval is split into, per direction.
pub const MAX_SPLITS: usize = 32;

/// Most sub-patches one uniform piece may be cut into by the adaptive
/// refinement (see `emit`).
pub const MAX_ADAPTIVE: usize = 256;
/// Most halvings of one piece per direction by the adaptive refinement.
pub const MAX_HALVINGS: u32 = 40;
/// Most quarterings of a sub-patch of a trimmed surface that straddles
/// the edge of its kept region (`leaf`).
pub const MAX_TRIM_SPLITS: u32 = 3;

/// Flag of [`SubPatch::border`]: the sub-patch has an edge collapsed to a
/// point (a pole, as on a sphere of revolution).
pub const COLLAPSED: u8 = 16;
/// Flag of [`SubPatch::border`]: the sub-patch lies wholly inside its
/// surface's kept region (trimmed surfaces), so its roots skip the trim test.
pub const KEPT: u8 = 32;

/// True if one of the four edges of the Bézier net (row-major, (p+1) x
/// (q+1)) collapses to a point within `eps`.
fn has_collapsed_edge(net: &[DVec3], p: usize, q: usize, eps: f64) -> bool {
    let nv = q + 1;
    let at = |i: usize, j: usize| net[i * nv + j];
    let edge = |pts: &mut dyn Iterator<Item = DVec3>| {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for x in pts {
            lo = lo.min(x);
            hi = hi.max(x);
        }
        (hi - lo).max_element() <= eps
    };
    edge(&mut (0..=q).map(|j| at(0, j)))
        || edge(&mut (0..=q).map(|j| at(p, j)))
        || edge(&mut (0..=p).map(|i| at(i, 0)))
        || edge(&mut (0..=p).map(|i| at(i, q)))
}

/// One sub-patch: a span of the refined surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubPatch {
    /// Surface index in the scene.
    pub surface: u32,
    /// Knot span of the *original* surface that contains this sub-patch
    /// (so that evaluation needs no span search while it stays inside).
    pub span_u: u32,
    pub span_v: u32,
    /// Parameter interval.
    pub u0: f64,
    pub u1: f64,
    pub v0: f64,
    pub v1: f64,
    /// Bounding box of the refined control points (slightly enlarged).
    pub lo: DVec3,
    pub hi: DVec3,
    /// Which edges lie on the surface's domain border: bit 0 = u0, 1 = u1,
    /// 2 = v0, 3 = v1; bit 5 ([`KEPT`]): wholly inside the kept region of a
    /// trimmed surface; bit 4 ([`COLLAPSED`]): an edge of the sub-patch
    /// collapses to a point (a pole).
    pub border: u8,
    /// Unit normal of the refined control net's mean plane, and `slope`:
    /// 1.5 x the largest tangent of a control-polygon edge's angle to that
    /// plane. The patch's tangents lie in the cone of its control edges
    /// (hodograph; for rational patches up to the weights' variation, hence
    /// the 1.5), so along a ray steeper than `slope` to the plane the
    /// height difference is monotone: the ray crosses the sub-patch at most
    /// once. (0, 0, 0) and infinity if degenerate.
    pub normal: [f32; 3],
    pub slope: f32,
}

impl SubPatch {
    /// The region a Newton run on this sub-patch belongs to.
    #[inline]
    pub fn region(&self) -> Region {
        Region {
            u0: self.u0,
            u1: self.u1,
            v0: self.v0,
            v1: self.v1,
            span_u: self.span_u,
            span_v: self.span_v,
            collapsed: self.border & COLLAPSED != 0,
        }
    }

    /// True if the unit direction `d` crosses this sub-patch at most once
    /// (see [`SubPatch::slope`]).
    #[inline]
    pub fn single_crossing(&self, d: DVec3) -> bool {
        let n = DVec3::new(
            self.normal[0] as f64,
            self.normal[1] as f64,
            self.normal[2] as f64,
        );
        let dn = d.dot(n).abs();
        let tan = dn / (1.0 - dn * dn).max(1e-300).sqrt();
        tan > self.slope as f64
    }
}

/// Pieces per non-empty span along u of the row-major Euclidean net.
fn splits_u(
    pts: &[DVec3],
    nu: usize,
    nv: usize,
    knots: &[f64],
    p: usize,
    eps: f64,
) -> Vec<(usize, usize)> {
    // (span index, pieces) for every non-empty span
    let mut out = Vec::new();
    for s in p..nu {
        if !(knots[s + 1] > knots[s]) {
            continue;
        }
        let mut m: f64 = 0.0;
        if p >= 2 {
            for r in (s + 1 - p)..s {
                for j in 0..nv {
                    let d2 = pts[(r + 1) * nv + j] - pts[r * nv + j] * 2.0 + pts[(r - 1) * nv + j];
                    m = m.max(d2.length());
                }
            }
        }
        let bound = (p * p.saturating_sub(1)) as f64 * m;
        let n = if bound > 0.0 && eps > 0.0 {
            let x = (bound / (8.0 * eps)).sqrt().ceil();
            if x.is_finite() {
                (x as usize).clamp(1, MAX_SPLITS)
            } else {
                MAX_SPLITS
            }
        } else {
            1
        };
        out.push((s, n));
    }
    out
}

/// One span's homogeneous Bézier net and what a sub-patch of it needs.
struct Span<'a> {
    net: &'a BezierNet,
    p: usize,
    q: usize,
    u: (f64, f64),
    v: (f64, f64),
    span_u: u32,
    span_v: u32,
    domain: ((f64, f64), (f64, f64)),
    diam: f64,
    eps: f64,
    id: u32,
    /// The kept region of a trimmed surface (`leaf`).
    trim: Option<&'a Trim>,
}

/// A piece of a span: fractions of its u and v ranges, and whether it
/// touches the span's ends (exact knot values there).
#[derive(Clone, Copy)]
struct Cell {
    u: (f64, f64),
    v: (f64, f64),
    first_u: bool,
    last_u: bool,
    first_v: bool,
    last_v: bool,
}

/// Largest second difference of a Euclidean Bézier net along u and along v.
fn second_differences(e: &[DVec3], p: usize, q: usize) -> (f64, f64) {
    let nq = q + 1;
    let (mut mu, mut mv) = (0.0f64, 0.0f64);
    for i in 0..=p {
        for j in 0..=q {
            if i >= 1 && i < p {
                mu = mu.max(
                    (e[(i + 1) * nq + j] - e[i * nq + j] * 2.0 + e[(i - 1) * nq + j]).length(),
                );
            }
            if j >= 1 && j < q {
                mv = mv.max((e[i * nq + j + 1] - e[i * nq + j] * 2.0 + e[i * nq + j - 1]).length());
            }
        }
    }
    (mu, mv)
}

/// Emit the sub-patch `c` of `sp`, halved first while its own Bézier net
/// is far from flat.
///
/// The uniform piece counts come from the span's net, which cannot see a
/// parametrisation crowded into a tiny part of the span (rational
/// surfaces with Moebius-like weights, neighbouring weight ratios of
/// 1e3..1e6: the whole surface within 1e-6 of one end). A piece whose own
/// net bound `p (p-1) M / 8` exceeds 4 `eps` (4: slack over the proxy
/// used for the counts, so that ordinary surfaces keep their uniform
/// pieces) is halved across the offending direction(s), up to
/// [`MAX_HALVINGS`] levels and [`MAX_ADAPTIVE`] pieces.
fn emit(sp: &Span, c: Cell, depth: u32, budget: &mut usize, out: &mut Vec<SubPatch>) {
    let (p, q) = (sp.p, sp.q);
    let (np, nq) = (p + 1, q + 1);
    let e = euclidean(sp, &c);
    let pts = &e[..np * nq];
    let (mu, mv) = second_differences(pts, p, q);
    let lim = 4.0 * 8.0 * sp.eps;
    let need_u = p >= 2 && (p * (p - 1)) as f64 * mu > lim && c.u.1 - c.u.0 > 1e-15;
    let need_v = q >= 2 && (q * (q - 1)) as f64 * mv > lim && c.v.1 - c.v.0 > 1e-15;
    if (need_u || need_v)
        && depth < MAX_HALVINGS
        && *budget >= 4
        && pts.iter().all(|x| x.is_finite())
    {
        *budget -= if need_u && need_v { 3 } else { 1 };
        let um = 0.5 * (c.u.0 + c.u.1);
        let vm = 0.5 * (c.v.0 + c.v.1);
        let halves_u = if need_u {
            vec![
                Cell {
                    u: (c.u.0, um),
                    last_u: false,
                    ..c
                },
                Cell {
                    u: (um, c.u.1),
                    first_u: false,
                    ..c
                },
            ]
        } else {
            vec![c]
        };
        for h in halves_u {
            if need_v {
                emit(
                    sp,
                    Cell {
                        v: (h.v.0, vm),
                        last_v: false,
                        ..h
                    },
                    depth + 1,
                    budget,
                    out,
                );
                emit(
                    sp,
                    Cell {
                        v: (vm, h.v.1),
                        first_v: false,
                        ..h
                    },
                    depth + 1,
                    budget,
                    out,
                );
            } else {
                emit(sp, h, depth + 1, budget, out);
            }
        }
        return;
    }
    leaf(sp, c, pts, 0, out);
}

/// The Euclidean control points of cell `c`'s Bézier net, cut from the
/// span's by de Casteljau (row-major, the first `(p + 1) (q + 1)`).
fn euclidean(sp: &Span, c: &Cell) -> [DVec3; NB * NB] {
    let cell = sp.net.sub_fractions(c.u, c.v);
    let mut e = [DVec3::ZERO; NB * NB];
    for (x, h) in e.iter_mut().zip(&cell.net) {
        *x = h.truncate() / h.w;
    }
    e
}

/// The cell's parameter interval `((u0, u1), (v0, v1))` in `sp` (exact
/// knot values at the span's ends).
fn interval(sp: &Span, c: &Cell) -> ((f64, f64), (f64, f64)) {
    let ((a0, a1), (b0, b1)) = (sp.u, sp.v);
    let u0 = if c.first_u {
        a0
    } else {
        a0 + (a1 - a0) * c.u.0
    };
    let u1 = if c.last_u { a1 } else { a0 + (a1 - a0) * c.u.1 };
    let v0 = if c.first_v {
        b0
    } else {
        b0 + (b1 - b0) * c.v.0
    };
    let v1 = if c.last_v { b1 } else { b0 + (b1 - b0) * c.v.1 };
    ((u0, u1), (v0, v1))
}

/// The four quarters of cell `c`.
fn quarters(c: &Cell) -> [Cell; 4] {
    let um = 0.5 * (c.u.0 + c.u.1);
    let vm = 0.5 * (c.v.0 + c.v.1);
    let q = |u, first_u, last_u, v, first_v, last_v| Cell {
        u,
        v,
        first_u,
        last_u,
        first_v,
        last_v,
    };
    [
        q((c.u.0, um), c.first_u, false, (c.v.0, vm), c.first_v, false),
        q((c.u.0, um), c.first_u, false, (vm, c.v.1), false, c.last_v),
        q((um, c.u.1), false, c.last_u, (c.v.0, vm), c.first_v, false),
        q((um, c.u.1), false, c.last_u, (vm, c.v.1), false, c.last_v),
    ]
}

/// Push the flat sub-patch `c` of `sp` (Euclidean net `pts`). On a trimmed
/// surface, a sub-patch wholly outside the kept region is dropped, one
/// wholly inside is marked [`KEPT`], and one across the region's edge is
/// quartered (`level` times so far, up to [`MAX_TRIM_SPLITS`]) so that its
/// parts outside leave the BVH: a ray through a hole then enters no box
/// of the surface around it, instead of solving Newton onto a root the
/// trims reject.
fn leaf(sp: &Span, c: Cell, pts: &[DVec3], level: u32, out: &mut Vec<SubPatch>) {
    let ((u0, u1), (v0, v1)) = interval(sp, &c);
    let mut kept = false;
    if let Some(t) = sp.trim {
        match t.classify_rect(u0, u1, v0, v1) {
            RectClass::Out => return,
            RectClass::In => kept = true,
            RectClass::Mixed if level < MAX_TRIM_SPLITS && pts.iter().all(|x| x.is_finite()) => {
                // quartered only if a quarter lies wholly outside (else the
                // split would only add boxes)
                let quarters = quarters(&c);
                let class = |q: &Cell| {
                    let ((a0, a1), (b0, b1)) = interval(sp, q);
                    t.classify_rect(a0, a1, b0, b1)
                };
                if quarters.iter().any(|q| class(q) == RectClass::Out) {
                    for q in quarters {
                        leaf(sp, q, &euclidean(sp, &q)[..pts.len()], level + 1, out);
                    }
                    return;
                }
            }
            RectClass::Mixed => {}
        }
    }
    let (p, q) = (sp.p, sp.q);
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for x in pts {
        lo = lo.min(*x);
        hi = hi.max(*x);
    }
    let collapsed = has_collapsed_edge(pts, p, q, 1e-12 * sp.diam);
    let (normal, slope) = slope_bound(pts, p, q);
    // Enlarge by a small margin: rounding of the subdivided control points
    // (~1e-16 relative) must never cut the surface off, and flat boxes
    // (planar patches) must keep a non-zero thickness.
    let pad = 1e-9 * sp.diam + 1e-7 * (hi - lo).length();
    lo -= DVec3::splat(pad);
    hi += DVec3::splat(pad);
    let ((du0, du1), (dv0, dv1)) = sp.domain;
    let mut border = 0u8;
    if u0 <= du0 {
        border |= 1;
    }
    if u1 >= du1 {
        border |= 2;
    }
    if v0 <= dv0 {
        border |= 4;
    }
    if v1 >= dv1 {
        border |= 8;
    }
    if collapsed {
        border |= COLLAPSED;
    }
    if kept {
        border |= KEPT;
    }
    out.push(SubPatch {
        surface: sp.id,
        span_u: sp.span_u,
        span_v: sp.span_v,
        u0,
        u1,
        v0,
        v1,
        lo,
        hi,
        border,
        normal,
        slope,
    });
}

/// [`SubPatch::normal`] and [`SubPatch::slope`] of the Euclidean control
/// net `pts` ((p+1) x (q+1)).
fn slope_bound(pts: &[DVec3], p: usize, q: usize) -> ([f32; 3], f32) {
    let nq = q + 1;
    let at = |i: usize, j: usize| pts[i * nq + j];
    // mean plane: normal from the diagonals
    let n = (at(p, q) - at(0, 0)).cross(at(0, q) - at(p, 0));
    let len = n.length();
    if !(len > 0.0) || !len.is_finite() {
        return ([0.0; 3], f32::INFINITY);
    }
    let n = n / len;
    let mut tan = 0.0f64;
    let mut edge = |a: DVec3, b: DVec3| {
        let e = b - a;
        let h = e.dot(n).abs();
        let t = (e - n * e.dot(n)).length();
        if h > 0.0 {
            tan = tan.max(if t > 0.0 { h / t } else { f64::INFINITY });
        }
    };
    for i in 0..=p {
        for j in 0..=q {
            if i < p {
                edge(at(i, j), at(i + 1, j));
            }
            if j < q {
                edge(at(i, j), at(i, j + 1));
            }
        }
    }
    ([n.x as f32, n.y as f32, n.z as f32], (1.5 * tan) as f32)
}

/// Flatten `surf` (index `id` in its scene) into flat sub-patches, appended
/// to `out`. `flatness` is relative to the diameter of the control net.
///
/// `trim`, the kept region of a trimmed surface: sub-patches wholly
/// outside it are left out, those wholly inside are marked [`KEPT`], and
/// those across its edge are refined further (see `leaf`).
pub fn subdivide(
    surf: &Surface,
    id: u32,
    flatness: f64,
    trim: Option<&Trim>,
    out: &mut Vec<SubPatch>,
) -> Result<()> {
    let (p, q) = surf.degree();
    let (nu, nv) = surf.size();
    let pts = surf.points();
    let (blo, bhi) = surf.control_bounds();
    let diam = (bhi - blo).length();
    let eps = flatness * diam;
    let ku = surf.knots_u().knots();
    let kv = surf.knots_v().knots();

    // Pieces per span in u, from the rows of the net; in v from its columns.
    let su = splits_u(pts, nu, nv, ku, p, eps);
    let pts_t: Vec<DVec3> = {
        let mut t = Vec::with_capacity(pts.len());
        for j in 0..nv {
            for i in 0..nu {
                t.push(pts[i * nv + j]);
            }
        }
        t
    };
    let sv = splits_u(&pts_t, nv, nu, kv, q, eps);
    // pieces per original span index (1 where not listed)
    let mut pu = vec![1usize; nu + 1];
    for &(s, n) in &su {
        pu[s] = n;
    }
    let mut pv = vec![1usize; nv + 1];
    for &(s, n) in &sv {
        pv[s] = n;
    }
    let ((du0, du1), (dv0, dv1)) = surf.domain();
    let oku = surf.knots_u();
    let okv = surf.knots_v();
    for bp in crate::geometry::bezier::nets(surf) {
        let ((a0, a1), (b0, b1)) = (bp.u, bp.v);
        let span_u = oku.find_span(0.5 * (a0 + a1));
        let span_v = okv.find_span(0.5 * (b0 + b1));
        let (nu_p, nv_p) = (pu[span_u], pv[span_v]);
        for iu in 0..nu_p {
            let (s0, s1) = (iu as f64 / nu_p as f64, (iu + 1) as f64 / nu_p as f64);
            for jv in 0..nv_p {
                let (t0, t1) = (jv as f64 / nv_p as f64, (jv + 1) as f64 / nv_p as f64);
                let cell = Cell {
                    u: (s0, s1),
                    v: (t0, t1),
                    first_u: iu == 0,
                    last_u: iu + 1 == nu_p,
                    first_v: jv == 0,
                    last_v: jv + 1 == nv_p,
                };
                let span = Span {
                    net: &bp,
                    p,
                    q,
                    u: (a0, a1),
                    v: (b0, b1),
                    span_u: span_u as u32,
                    span_v: span_v as u32,
                    domain: ((du0, du1), (dv0, dv1)),
                    diam,
                    eps,
                    id,
                    trim,
                };
                let mut budget = MAX_ADAPTIVE;
                emit(&span, cell, 0, &mut budget, out);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::geometry::surface::fixtures::quarter_cylinder as quarter;

    #[test]
    fn boxes_contain_their_sub_patch() {
        let s = quarter();
        let mut v = Vec::new();
        subdivide(&s, 0, 1e-3, None, &mut v).unwrap();
        assert!(v.len() > 1, "a curved surface must be split");
        for sp in &v {
            for i in 0..=10 {
                for j in 0..=10 {
                    let u = sp.u0 + (sp.u1 - sp.u0) * i as f64 / 10.0;
                    let w = sp.v0 + (sp.v1 - sp.v0) * j as f64 / 10.0;
                    let p = s.point(u, w);
                    assert!(p.cmpge(sp.lo).all() && p.cmple(sp.hi).all());
                }
            }
        }
        // the sub-patch intervals tile the domain
        let area: f64 = v.iter().map(|p| (p.u1 - p.u0) * (p.v1 - p.v0)).sum();
        assert!((area - 1.0).abs() < 1e-12);
    }
}
