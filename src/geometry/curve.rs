//! 2D NURBS curves in a surface's (u, v) parameter domain: the trim curves.
//!
//! Validation as for surfaces (finite points, a valid knot vector for the
//! degree and point count, positive finite weights); evaluation and
//! derivatives (The NURBS Book A3.2 on the homogeneous net, A4.2 for the
//! rational derivatives); Bézier decomposition by knot insertion.

use crate::error::{Error, Result};
use crate::geometry::knots::{binom, KnotVector, MAX_ORDER, NB};
use glam::{DVec2, DVec3, DVec4};

/// A validated 2D NURBS (or B-spline) curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    knots: KnotVector,
    points: Vec<DVec2>,
    weights: Option<Vec<f64>>,
    /// Homogeneous control points `(w u, w v, w)`.
    hom: Vec<DVec3>,
}

impl Curve {
    /// Build a curve from its control points, knots, degree and optional weights.
    pub fn try_new(
        points: Vec<DVec2>,
        knots: Vec<f64>,
        degree: usize,
        weights: Option<Vec<f64>>,
    ) -> Result<Self> {
        let n = points.len();
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(Error::invalid(
                "points",
                format!("point {i} is not finite: {:?}", points[i]),
            ));
        }
        let knots = KnotVector::try_new(knots, degree, n, "knots")?;
        if let Some(w) = &weights {
            if w.len() != n {
                return Err(Error::invalid(
                    "weights",
                    format!("expected {n} weights, got {}", w.len()),
                ));
            }
            if let Some(i) = w.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(Error::invalid(
                    "weights",
                    format!("weights must be finite and > 0, weight {i} is {}", w[i]),
                ));
            }
        }
        // equal weights are the polynomial curve (as for surfaces): no
        // weight arithmetic, which would underflow for tiny weights
        let hom = match &weights {
            Some(w) if w.iter().any(|&x| x != w[0]) => points
                .iter()
                .zip(w)
                .map(|(p, &wi)| DVec3::new(p.x * wi, p.y * wi, wi))
                .collect(),
            _ => points.iter().map(|p| p.extend(1.0)).collect(),
        };
        Ok(Curve {
            knots,
            points,
            weights,
            hom,
        })
    }

    /// A polyline as a degree-1 curve through `points` (knots 0, 0, 1, ...,
    /// n - 2, n - 2, scaled to [0, 1]): exactly the polyline.
    pub fn polyline(points: Vec<DVec2>) -> Result<Self> {
        let n = points.len();
        if n < 2 {
            return Err(Error::invalid(
                "points",
                format!("a polyline needs at least 2 points, got {n}"),
            ));
        }
        let m = (n - 1) as f64;
        let mut k = vec![0.0];
        k.extend((0..n).map(|i| i as f64 / m));
        k.push(1.0);
        Curve::try_new(points, k, 1, None)
    }

    /// Knot vector.
    pub fn knots(&self) -> &KnotVector {
        &self.knots
    }
    /// Degree.
    pub fn degree(&self) -> usize {
        self.knots.degree()
    }
    /// Control points.
    pub fn points(&self) -> &[DVec2] {
        &self.points
    }
    /// Weights, if rational.
    pub fn weights(&self) -> Option<&[f64]> {
        self.weights.as_deref()
    }
    /// Parameter domain `[t0, t1]`.
    pub fn domain(&self) -> (f64, f64) {
        self.knots.domain()
    }

    /// The point C(t); `t` is clamped to the domain.
    pub fn point(&self, t: f64) -> DVec2 {
        self.derivs(t, 0)[0]
    }

    /// C(t) and its derivatives up to `order` (at most [`MAX_ORDER`]):
    /// element `k` is the k-th derivative. `t` is clamped to the domain.
    pub fn derivs(&self, t: f64, order: usize) -> [DVec2; NB] {
        let order = order.min(MAX_ORDER);
        let (a, b) = self.domain();
        let t = t.clamp(a, b);
        let p = self.degree();
        let span = self.knots.find_span(t);
        let mut nd = [[0.0; NB]; NB];
        self.knots.ders_basis(span, t, order.min(p), &mut nd);
        let mut h = [DVec3::ZERO; NB];
        for (k, hk) in h.iter_mut().enumerate().take(order.min(p) + 1) {
            for j in 0..=p {
                *hk += self.hom[span - p + j] * nd[k][j];
            }
        }
        // A4.2: C^(k) = (A^(k) - sum_{i=1..k} binom(k, i) w^(i) C^(k-i)) / w
        let mut out = [DVec2::ZERO; NB];
        for k in 0..=order {
            let mut v = h[k].truncate();
            for i in 1..=k {
                v -= out[k - i] * (binom(k, i) * h[i].z);
            }
            out[k] = v / h[0].z;
        }
        out
    }

    /// The homogeneous Bézier pieces `(w u, w v, w)` of the curve over its
    /// domain, in order, each of `degree + 1` points, with their parameter
    /// intervals (Bézier decomposition by knot insertion).
    pub fn bezier_pieces(&self) -> Vec<(Vec<DVec3>, (f64, f64))> {
        let h4: Vec<DVec4> = self
            .hom
            .iter()
            .map(|h| DVec4::new(h.x, h.y, 0.0, h.z))
            .collect();
        crate::geometry::insert::bezier_segments(&h4, self.knots.knots(), self.degree())
            .into_iter()
            .map(|(pts, iv)| (pts.iter().map(|h| DVec3::new(h.x, h.y, h.w)).collect(), iv))
            .collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A circle of centre `c` and radius `r` as an exact rational quadratic
    /// with 9 points (4 quarters), counter-clockwise or clockwise (shared with
    /// the trim tests).
    pub(crate) fn circle(c: DVec2, r: f64, ccw: bool) -> Curve {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let y = if ccw { 1.0 } else { -1.0 };
        let pts = [
            (1., 0.),
            (1., 1.),
            (0., 1.),
            (-1., 1.),
            (-1., 0.),
            (-1., -1.),
            (0., -1.),
            (1., -1.),
            (1., 0.),
        ]
        .iter()
        .map(|&(a, b)| c + DVec2::new(a, b * y) * r)
        .collect();
        let w = vec![1., s, 1., s, 1., s, 1., s, 1.];
        let k = vec![0., 0., 0., 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1., 1., 1.];
        Curve::try_new(pts, k, 2, Some(w)).unwrap()
    }

    #[test]
    fn circle_is_exact_and_its_pieces_match() {
        let c = circle(DVec2::new(0.3, 0.4), 0.2, true);
        for i in 0..=100 {
            let t = i as f64 / 100.0;
            let d = c.derivs(t, 1);
            // exact rational circle: radius to rounding
            assert!(((d[0] - DVec2::new(0.3, 0.4)).length() - 0.2).abs() < 1e-15);
            // the tangent is perpendicular to the radius
            assert!((d[0] - DVec2::new(0.3, 0.4)).dot(d[1]).abs() < 1e-12);
        }
        let pieces = c.bezier_pieces();
        assert_eq!(pieces.len(), 4);
        for (h, (a, b)) in &pieces {
            // the piece's ends are the curve's points at its interval ends
            let e0 = h[0].truncate() / h[0].z;
            let e1 = h[2].truncate() / h[2].z;
            assert!((e0 - c.point(*a)).length() < 1e-15);
            assert!((e1 - c.point(*b)).length() < 1e-15);
        }
    }

    #[test]
    fn validation_names_the_argument() {
        let p = vec![DVec2::ZERO, DVec2::X];
        let e = Curve::try_new(p.clone(), vec![0., 0., 1., 1.], 1, Some(vec![1., 0.]));
        assert!(e.unwrap_err().to_string().starts_with("weights"));
        let e = Curve::try_new(p.clone(), vec![0., 1., 0., 1.], 1, None);
        assert!(e.unwrap_err().to_string().starts_with("knots"));
        let e = Curve::try_new(vec![DVec2::NAN, DVec2::X], vec![0., 0., 1., 1.], 1, None);
        assert!(e.unwrap_err().to_string().starts_with("points"));
        assert!(Curve::polyline(vec![DVec2::X]).is_err());
    }
}
