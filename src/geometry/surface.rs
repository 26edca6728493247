//! NURBS surfaces: validation, evaluation and derivatives
//! (The NURBS Book, A3.5/A3.6 for the homogeneous net, A4.4 for rational
//! derivatives).
//!
//! "Pay only for what you use": a polynomial surface never touches weights
//! (it evaluates a 3-component net), and a single-span direction skips the
//! span search. Nothing allocates per evaluated point.

use crate::error::{Error, Result};
use crate::geometry::knots::{binom, KnotVector, MAX_ORDER, NB};
use glam::{DVec3, DVec4};
use std::ops::{Add, Mul};

/// Arithmetic needed of a control point type (3-D polynomial or 4-D homogeneous).
pub trait Ctrl:
    Copy + Default + Add<Output = Self> + Mul<f64, Output = Self> + Send + Sync
{
    /// The components as four lanes (a point's fourth lane 0): how the
    /// Newton kernels store control points and sum them lane by lane.
    fn lanes(self) -> [f64; 4];
    /// The value of [`Ctrl::lanes`] `l` (the fourth lane of a point dropped).
    fn from_lanes(l: [f64; 4]) -> Self;
}
impl Ctrl for DVec3 {
    #[inline(always)]
    fn lanes(self) -> [f64; 4] {
        [self.x, self.y, self.z, 0.0]
    }
    #[inline(always)]
    fn from_lanes(l: [f64; 4]) -> Self {
        DVec3::new(l[0], l[1], l[2])
    }
}
impl Ctrl for DVec4 {
    #[inline(always)]
    fn lanes(self) -> [f64; 4] {
        self.to_array()
    }
    #[inline(always)]
    fn from_lanes(l: [f64; 4]) -> Self {
        DVec4::from_array(l)
    }
}

/// One parameter value's knot span and non-vanishing basis functions.
#[derive(Debug, Clone, Copy)]
pub struct BasisAt {
    span: usize,
    n: [f64; NB],
}

impl BasisAt {
    /// The knot span.
    #[inline(always)]
    pub(crate) fn span(&self) -> usize {
        self.span
    }

    /// The non-vanishing basis functions (degree + 1 of them first).
    #[inline(always)]
    pub(crate) fn values(&self) -> &[f64] {
        &self.n
    }
}

#[inline]
fn basis_at(k: &KnotVector, t: f64) -> BasisAt {
    let span = k.find_span(t);
    let mut n = [0.0; NB];
    k.basis(span, t, &mut n);
    BasisAt { span, n }
}

/// A table of mixed partial derivatives: `d[k][l] = ∂^{k+l}/∂u^k∂v^l`.
pub type DerivTable<T> = [[T; NB]; NB];

/// A validated NURBS (or B-spline) surface.
///
/// Control points are stored row-major: point `(i, j)` (i along u, j along v)
/// is at index `i * n_v + j`.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    ku: KnotVector,
    kv: KnotVector,
    points: Vec<DVec3>,
    weights: Option<Vec<f64>>,
    /// Homogeneous control points `(w P, w)`; empty for polynomial surfaces.
    hom: Vec<DVec4>,
    /// Diameter of the control net's bounding box (scale for degeneracy tests).
    diam: f64,
}

impl Surface {
    /// Build a surface from `n_u * n_v` control points (row-major), knot
    /// vectors, degrees and optional weights.
    ///
    /// All-ones weights are kept as given (the surface reports itself
    /// rational only if `weights` is `Some`), but evaluation of a surface
    /// whose weights are all equal takes the polynomial path, since it is
    /// the same surface.
    #[allow(clippy::too_many_arguments)]
    pub fn try_new(
        points: Vec<DVec3>,
        n_u: usize,
        n_v: usize,
        knots_u: Vec<f64>,
        knots_v: Vec<f64>,
        degree_u: usize,
        degree_v: usize,
        weights: Option<Vec<f64>>,
    ) -> Result<Self> {
        if points.len() != n_u * n_v {
            return Err(Error::invalid(
                "points",
                format!(
                    "expected {n_u} x {n_v} = {} points, got {}",
                    n_u * n_v,
                    points.len()
                ),
            ));
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(Error::invalid(
                "points",
                format!(
                    "point ({}, {}) is not finite: {:?}",
                    i / n_v.max(1),
                    i % n_v.max(1),
                    points[i]
                ),
            ));
        }
        let ku = KnotVector::try_new(knots_u, degree_u, n_u, "knots_u")?;
        let kv = KnotVector::try_new(knots_v, degree_v, n_v, "knots_v")?;
        if let Some(w) = &weights {
            if w.len() != n_u * n_v {
                return Err(Error::invalid(
                    "weights",
                    format!(
                        "expected {n_u} x {n_v} = {} weights, got {}",
                        n_u * n_v,
                        w.len()
                    ),
                ));
            }
            if let Some(i) = w.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(Error::invalid(
                    "weights",
                    format!(
                        "weights must be finite and > 0, weight ({}, {}) is {}",
                        i / n_v,
                        i % n_v,
                        w[i]
                    ),
                ));
            }
        }
        Ok(Self::from_parts(points, ku, kv, weights))
    }

    /// Assemble a surface from parts already known to be valid (used by
    /// Bézier decomposition): finite points, validated knot vectors whose
    /// sizes match, positive weights.
    pub(crate) fn from_parts(
        points: Vec<DVec3>,
        ku: KnotVector,
        kv: KnotVector,
        weights: Option<Vec<f64>>,
    ) -> Self {
        let hom = match &weights {
            Some(w) if w.iter().any(|&x| x != w[0]) => points
                .iter()
                .zip(w)
                .map(|(p, &wi)| DVec4::new(p.x * wi, p.y * wi, p.z * wi, wi))
                .collect(),
            _ => Vec::new(),
        };
        let (lo, hi) = points.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let diam = (hi - lo).length().max(f64::MIN_POSITIVE);
        Self {
            ku,
            kv,
            points,
            weights,
            hom,
            diam,
        }
    }

    /// Knot vector along u.
    pub fn knots_u(&self) -> &KnotVector {
        &self.ku
    }
    /// Knot vector along v.
    pub fn knots_v(&self) -> &KnotVector {
        &self.kv
    }
    /// Degrees (p, q).
    pub fn degree(&self) -> (usize, usize) {
        (self.ku.degree(), self.kv.degree())
    }
    /// Control net size (n_u, n_v).
    pub fn size(&self) -> (usize, usize) {
        (self.ku.n(), self.kv.n())
    }
    /// Control points, row-major.
    pub fn points(&self) -> &[DVec3] {
        &self.points
    }
    /// Weights as given, `None` for a polynomial surface.
    pub fn weights(&self) -> Option<&[f64]> {
        self.weights.as_deref()
    }
    /// True if weights were given.
    pub fn is_rational(&self) -> bool {
        self.weights.is_some()
    }
    /// True if evaluation needs the homogeneous (weighted) path, i.e. the
    /// weights are not all equal.
    pub fn needs_weights(&self) -> bool {
        !self.hom.is_empty()
    }
    /// Homogeneous control points (empty when `needs_weights()` is false).
    pub fn homogeneous(&self) -> &[DVec4] {
        &self.hom
    }
    /// Domain `((u0, u1), (v0, v1))`.
    pub fn domain(&self) -> ((f64, f64), (f64, f64)) {
        (self.ku.domain(), self.kv.domain())
    }
    /// Whether `(u, v)` is inside the closed domain.
    #[inline]
    pub fn in_domain(&self, u: f64, v: f64) -> bool {
        let ((u0, u1), (v0, v1)) = self.domain();
        u >= u0 && u <= u1 && v >= v0 && v <= v1
    }

    /// Axis-aligned bounds of the control net (contain the surface, by the
    /// convex-hull property, since weights are positive).
    pub fn control_bounds(&self) -> (DVec3, DVec3) {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for p in &self.points {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        (lo, hi)
    }

    /// A copy with every control point mapped by `f` (same knots, weights).
    /// Affine maps keep the surface exact (NURBS are affinely invariant).
    pub fn map_points(&self, f: impl Fn(DVec3) -> DVec3) -> Surface {
        let points: Vec<DVec3> = self.points.iter().map(|&p| f(p)).collect();
        Surface::from_parts(
            points,
            self.ku.clone(),
            self.kv.clone(),
            self.weights.clone(),
        )
    }

    /// Mixed partial derivatives of the net `ctrl` (polynomial points or
    /// homogeneous points) up to `du` in u and `dv` in v (A3.6, extended to
    /// the full rectangle). `du, dv <= MAX_ORDER`.
    #[inline]
    pub fn net_derivs<T: Ctrl>(
        &self,
        ctrl: &[T],
        u: f64,
        v: f64,
        du: usize,
        dv: usize,
        out: &mut DerivTable<T>,
    ) {
        let (p, q) = self.degree();
        let nv = self.kv.n();
        let su = self.ku.find_span(u);
        let sv = self.kv.find_span(v);
        let mut nu = [[0.0; NB]; NB];
        let mut nvb = [[0.0; NB]; NB];
        self.ku.ders_basis(su, u, du, &mut nu);
        self.kv.ders_basis(sv, v, dv, &mut nvb);
        let mut temp = [T::default(); NB];
        for k in 0..=du {
            for (s, t) in temp.iter_mut().enumerate().take(q + 1) {
                let mut acc = T::default();
                let col = sv - q + s;
                for r in 0..=p {
                    acc = acc + ctrl[(su - p + r) * nv + col] * nu[k][r];
                }
                *t = acc;
            }
            for l in 0..=dv {
                let mut acc = T::default();
                for (s, t) in temp.iter().enumerate().take(q + 1) {
                    acc = acc + *t * nvb[l][s];
                }
                out[k][l] = acc;
            }
        }
    }

    /// Value and first partial derivatives `(S, S_u, S_v)` of the net `ctrl`
    /// (polynomial points or homogeneous points) at `(u, v)` in the known
    /// knot spans `(su, sv)`: the first-order special case of
    /// [`Surface::net_derivs`] that Newton iterations need, on a few stack
    /// vectors only (no derivative tables).
    #[inline(always)]
    pub fn net_d1_in_span<T: Ctrl>(
        &self,
        ctrl: &[T],
        su: usize,
        sv: usize,
        u: f64,
        v: f64,
    ) -> (T, T, T) {
        let (p, q) = self.degree();
        let nv = self.kv.n();
        let (mut nu, mut du) = ([0.0f64; NB], [0.0f64; NB]);
        let (mut nvb, mut dvb) = ([0.0f64; NB], [0.0f64; NB]);
        crate::geometry::knots::basis_d1(self.ku.knots(), su, u, p, &mut nu, &mut du);
        crate::geometry::knots::basis_d1(self.kv.knots(), sv, v, q, &mut nvb, &mut dvb);
        let (mut s0, mut s_u, mut s_v) = (T::default(), T::default(), T::default());
        for r in 0..=p {
            let start = (su - p + r) * nv + sv - q;
            let (mut t0, mut t1) = (T::default(), T::default());
            for (c, &pt) in ctrl[start..=start + q].iter().enumerate() {
                t0 = t0 + pt * nvb[c];
                t1 = t1 + pt * dvb[c];
            }
            s0 = s0 + t0 * nu[r];
            s_u = s_u + t0 * du[r];
            s_v = s_v + t1 * nu[r];
        }
        (s0, s_u, s_v)
    }

    /// Value and first partial derivatives `(S, S_u, S_v)` of the net
    /// `ctrl` at `(u, v)`: span search (skipped for a single span), then
    /// [`Surface::net_d1_in_span`].
    #[inline(always)]
    pub fn net_d1<T: Ctrl>(&self, ctrl: &[T], u: f64, v: f64) -> (T, T, T) {
        let su = self.ku.find_span(u);
        let sv = self.kv.find_span(v);
        self.net_d1_in_span(ctrl, su, sv, u, v)
    }

    /// The point S(u, v). `(u, v)` must lie in the domain (not checked here).
    ///
    /// Point-only path: basis functions by A2.2 (no derivative table), the
    /// 3-component net for polynomial surfaces, the homogeneous one only
    /// when weights differ. Degrees 1 to 3 in each direction take the
    /// unrolled path of [`crate::geometry::unrolled`] (bit for bit the
    /// same point); others [`Surface::point_at`].
    #[inline]
    pub fn point(&self, u: f64, v: f64) -> DVec3 {
        crate::geometry::unrolled::point(self, u, v)
    }

    /// The span and basis functions of `u`, for [`Surface::point_at`].
    #[inline]
    pub fn basis_u(&self, u: f64) -> BasisAt {
        basis_at(&self.ku, u)
    }

    /// The span and basis functions of `v`, for [`Surface::point_at`].
    #[inline]
    pub fn basis_v(&self, v: f64) -> BasisAt {
        basis_at(&self.kv, v)
    }

    /// The point at the parameters whose bases are `bu` (from
    /// [`Surface::basis_u`]) and `bv` ([`Surface::basis_v`]): bit for bit
    /// [`Surface::point`], so that a grid of points can share the bases of
    /// its rows and columns.
    #[inline]
    pub fn point_at(&self, bu: &BasisAt, bv: &BasisAt) -> DVec3 {
        crate::geometry::unrolled::point_at(self, bu, bv)
            .unwrap_or_else(|| self.point_general(bu, bv))
    }

    /// [`Surface::point_at`] for any degree (loops over the degree).
    #[inline]
    pub(crate) fn point_general(&self, bu: &BasisAt, bv: &BasisAt) -> DVec3 {
        if self.hom.is_empty() {
            self.net_point(&self.points, bu, bv)
        } else {
            let h = self.net_point(&self.hom, bu, bv);
            h.truncate() / h.w
        }
    }

    /// `Σ N_i(u) N_j(v) ctrl_ij` (same summation order as [`Surface::net_derivs`]).
    #[inline]
    fn net_point<T: Ctrl>(&self, ctrl: &[T], bu: &BasisAt, bv: &BasisAt) -> T {
        let (p, q) = self.degree();
        let nv = self.kv.n();
        let (su, sv) = (bu.span, bv.span);
        let mut acc = T::default();
        for (s, &nvs) in bv.n.iter().enumerate().take(q + 1) {
            let col = sv - q + s;
            let mut t = T::default();
            for (r, &nur) in bu.n.iter().enumerate().take(p + 1) {
                t = t + ctrl[(su - p + r) * nv + col] * nur;
            }
            acc = acc + t * nvs;
        }
        acc
    }

    /// Derivatives `out[k][l] = ∂^{k+l}S/∂u^k∂v^l` for all `k, l <= order`
    /// (A3.6 and, for rational surfaces, A4.4).
    pub fn derivs(&self, u: f64, v: f64, order: usize, out: &mut DerivTable<DVec3>) {
        let order = order.min(MAX_ORDER);
        if self.hom.is_empty() {
            self.net_derivs(&self.points, u, v, order, order, out);
            return;
        }
        let mut h = [[DVec4::ZERO; NB]; NB];
        self.net_derivs(&self.hom, u, v, order, order, &mut h);
        rational_derivs(&h, order, out);
    }

    /// Unit normal `Su x Sv / |Su x Sv|`; at degenerate points (collapsed
    /// edges, poles) the limit normal approached from the domain interior,
    /// from higher derivatives. Never NaN; returns zero only for a surface
    /// that is degenerate on a whole neighbourhood (e.g. a point).
    pub fn normal(&self, u: f64, v: f64) -> DVec3 {
        let (spu, spv) = (self.ku.find_span(u), self.kv.find_span(v));
        let (s_u, s_v) = if self.hom.is_empty() {
            let (_, a, b) = self.net_d1_in_span(&self.points, spu, spv, u, v);
            (a, b)
        } else {
            // quotient rule; the common factor 1/w does not change the direction
            let (h, hu, hv) = self.net_d1_in_span(&self.hom, spu, spv, u, v);
            let p = h.truncate() / h.w;
            (hu.truncate() - p * hu.w, hv.truncate() - p * hv.w)
        };
        let n = s_u.cross(s_v);
        let ((u0, u1), (v0, v1)) = self.domain();
        let (su, sv) = (u1 - u0, v1 - v0);
        let diam = self.diam;
        // In parameters normalised to the unit square, derivatives scale
        // like the net's diameter; a cross product below 1e-10 diam^2 is
        // rounding noise of a degenerate point.
        let thresh = 1e-10 * diam * diam;
        if (n * (su * sv)).length() > thresh {
            return n.normalize();
        }
        // Taylor series of Su and Sv along the direction (a, b) into the
        // domain interior; the first non-vanishing coefficient of their
        // cross product is the limit normal.
        const K: usize = 4;
        let mut d = [[DVec3::ZERO; NB]; NB];
        self.derivs(u, v, K, &mut d);
        let a = (0.5 * (u0 + u1) - u) / su;
        let b = (0.5 * (v0 + v1) - v) / sv;
        let (a, b) = if a == 0.0 && b == 0.0 {
            (1.0, 1.0)
        } else {
            (a, b)
        };
        // coefficients (normalised units): X_m = (1/m!) (a d_u + b d_v)^m X
        let dd = |k: usize, l: usize| d[k][l] * (su.powi(k as i32) * sv.powi(l as i32));
        let series = |base_u: usize, base_v: usize| {
            let mut c = [DVec3::ZERO; K];
            let mut fact = 1.0;
            for (m, cm) in c.iter_mut().enumerate() {
                if m > 0 {
                    fact *= m as f64;
                }
                let mut acc = DVec3::ZERO;
                for i in 0..=m {
                    let coef = binom(m, i) * a.powi(i as i32) * b.powi((m - i) as i32);
                    if base_u + i <= K && base_v + m - i <= K {
                        acc += dd(base_u + i, base_v + m - i) * coef;
                    }
                }
                *cm = acc / fact;
            }
            c
        };
        let cu = series(1, 0);
        let cv = series(0, 1);
        for nord in 1..K {
            let mut c = DVec3::ZERO;
            for i in 0..=nord {
                c += cu[i].cross(cv[nord - i]);
            }
            if c.length() > thresh {
                return c.normalize();
            }
        }
        // Last resort: the normal slightly inside the domain.
        let (uu, vv) = (u + a * su * 1e-6, v + b * sv * 1e-6);
        self.derivs(uu.clamp(u0, u1), vv.clamp(v0, v1), 1, &mut d);
        let n2 = d[1][0].cross(d[0][1]);
        if n2.length() > 0.0 && n2.is_finite() {
            n2.normalize()
        } else {
            DVec3::ZERO
        }
    }
}

/// A4.4: derivatives of the rational surface from those of its homogeneous
/// net `h` (xyz = weighted point, w = weight), for all `k, l <= order`.
#[inline]
pub fn rational_derivs(h: &DerivTable<DVec4>, order: usize, out: &mut DerivTable<DVec3>) {
    let w0 = h[0][0].w;
    for k in 0..=order {
        for l in 0..=order {
            let mut v = h[k][l].truncate();
            for j in 1..=l {
                v -= out[k][l - j] * (binom(l, j) * h[0][j].w);
            }
            for i in 1..=k {
                v -= out[k - i][l] * (binom(k, i) * h[i][0].w);
                let mut v2 = DVec3::ZERO;
                for j in 1..=l {
                    v2 += out[k - i][l - j] * (binom(l, j) * h[i][j].w);
                }
                v -= v2 * binom(k, i);
            }
            out[k][l] = v / w0;
        }
    }
}

/// Small exact surfaces shared by the unit tests of several modules, and
/// their deterministic random numbers.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::*;

    /// Uniform numbers in `[0, 1)` from a xorshift64 generator with the
    /// tests' fixed seed (the same sequence on every run and machine).
    pub(crate) fn uniform() -> impl FnMut() -> f64 {
        let mut x = 0x2545_f491_4f6c_dd1du64;
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Quarter of a unit cylinder as a rational quadratic: |S_xy| = 1 exactly.
    pub(crate) fn quarter_cylinder() -> Surface {
        let w = std::f64::consts::FRAC_1_SQRT_2;
        let pts = vec![
            DVec3::new(1., 0., 0.),
            DVec3::new(1., 0., 1.),
            DVec3::new(1., 1., 0.),
            DVec3::new(1., 1., 1.),
            DVec3::new(0., 1., 0.),
            DVec3::new(0., 1., 1.),
        ];
        Surface::try_new(
            pts,
            3,
            2,
            vec![0., 0., 0., 1., 1., 1.],
            vec![0., 0., 1., 1.],
            2,
            1,
            Some(vec![1., 1., w, w, 1., 1.]),
        )
        .unwrap()
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::quarter_cylinder;
    use super::*;

    #[test]
    fn rational_circle_has_unit_radius() {
        let s = quarter_cylinder();
        for i in 0..=50 {
            let p = s.point(i as f64 / 50.0, 0.3);
            let r = (p.x * p.x + p.y * p.y).sqrt();
            assert!((r - 1.0).abs() < 1e-15, "r = {r}");
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let s = quarter_cylinder();
        let mut d = [[DVec3::ZERO; NB]; NB];
        let (u, v, h) = (0.37, 0.61, 1e-6);
        s.derivs(u, v, 1, &mut d);
        let fd_u = (s.point(u + h, v) - s.point(u - h, v)) / (2.0 * h);
        // Central differences have O(h^2 |S'''|) error, ~1e-12 here; 1e-8 leaves room for rounding (~eps/h).
        assert!((fd_u - d[1][0]).length() < 1e-8);
        let n = s.normal(u, v);
        let p = s.point(u, v);
        // cylinder normal is radial
        assert!(
            (n.truncate().normalize() - p.truncate().normalize()).length() < 1e-12
                || (n.truncate().normalize() + p.truncate().normalize()).length() < 1e-12
        );
    }
}
