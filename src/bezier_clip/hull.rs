//! Clipping against the convex hull of a distance control polygon
//! (Nishita, Sederberg and Kakimoto 1990), and the test that a piece holds
//! at most one root.
//!
//! A linear form `e = a x + b y` of the distance-space net (see
//! [`super::frame`]) is a polynomial Bézier function `e(u, v)` with
//! control values `e_ij`, and it vanishes at every root. Seen along u, the
//! points `(i / p, e_ij)` form a control polygon whose convex hull contains
//! the graph of `e` over the piece; where the hull does not meet `e = 0`,
//! no root can lie. [`interval`] finds the part of `[0, 1]` where it does.
//! Nishita's form for clipping in u is the distance from the line through
//! the origin along the v edges of the net (so that `e` varies mostly with
//! u); [`clip`] uses it, with the plane distances `x` and `y` themselves
//! when that line degenerates (a collapsed net).

use crate::geometry::bezier::BezierNet;
use glam::DVec2;

/// Widening of a clipped interval on each side (fraction of the piece),
/// against rounding in the control values: a root on the interval's end
/// stays inside.
pub const SLACK: f64 = 1e-9;

/// The part `[a, b]` of `[0, 1]` where the convex hull of the points
/// `(k / m, lo[k])` and `(k / m, hi[k])`, `k = 0..=m`, meets the band
/// `|e| <= band`; `None` where it does not. (The hull meets the band in a
/// convex set whose extent along the axis is reached at a point inside the
/// band or where a segment between two points crosses one of its edges.)
pub fn interval(lo: &[f64], hi: &[f64], band: f64) -> Option<(f64, f64)> {
    let m = lo.len().saturating_sub(1);
    if m == 0 {
        return (lo[0] <= band && hi[0] >= -band).then_some((0.0, 1.0));
    }
    let s = |k: usize| k as f64 / m as f64;
    let (mut a, mut b) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..=m {
        if lo[k] <= band && hi[k] >= -band {
            a = a.min(s(k));
            b = b.max(s(k));
        }
    }
    let levels: &[f64] = if band > 0.0 { &[band, -band] } else { &[0.0] };
    for k in 0..m {
        for l in k + 1..=m {
            for e1 in [lo[k], hi[k]] {
                for e2 in [lo[l], hi[l]] {
                    for &lv in levels {
                        let (f1, f2) = (e1 - lv, e2 - lv);
                        if (f1 < 0.0 && f2 > 0.0) || (f1 > 0.0 && f2 < 0.0) {
                            let c = s(k) + (s(l) - s(k)) * (f1 / (f1 - f2));
                            a = a.min(c);
                            b = b.max(c);
                        }
                    }
                }
            }
        }
    }
    (a <= b).then(|| ((a - SLACK).max(0.0), (b + SLACK).min(1.0)))
}

/// The distance-space point `(x, y)` of control point `(i, j)`.
#[inline]
fn xy(n: &BezierNet, i: usize, j: usize) -> DVec2 {
    let h = n.at(i, j);
    DVec2::new(h.x, h.y)
}

/// The interval of the form `e` over the piece along u (`along_u`) or v,
/// against the band `|e| <= band`.
fn form_interval(
    n: &BezierNet,
    along_u: bool,
    band: f64,
    e: impl Fn(DVec2) -> f64,
) -> Option<(f64, f64)> {
    let (m, k) = if along_u { (n.p, n.q) } else { (n.q, n.p) };
    let mut lo = [f64::INFINITY; crate::geometry::knots::NB];
    let mut hi = [f64::NEG_INFINITY; crate::geometry::knots::NB];
    for a in 0..=m {
        for b in 0..=k {
            let (i, j) = if along_u { (a, b) } else { (b, a) };
            let x = e(xy(n, i, j));
            if x.is_nan() {
                return Some((0.0, 1.0)); // undecidable: keep everything
            }
            lo[a] = lo[a].min(x);
            hi[a] = hi[a].max(x);
        }
    }
    interval(&lo[..=m], &hi[..=m], band)
}

/// Clip the piece `n` (a net in the ray's frame) along u (`along_u`) or
/// v: the fractions `[a, b]` of that direction that may hold a point
/// within `tau` (scene units) of the ray, or `None` if none can. The forms
/// are homogeneous, `e = W dist`, so the band is `tau` times the largest
/// control weight.
pub fn clip(n: &BezierNet, along_u: bool, tau: f64) -> Option<(f64, f64)> {
    let band = tau * n.net.iter().fold(0.0f64, |m, h| m.max(h.w));
    let (p, q) = (n.p, n.q);
    // the net's edges across the clipping direction
    let l = if along_u {
        (xy(n, 0, q) - xy(n, 0, 0)) + (xy(n, p, q) - xy(n, p, 0))
    } else {
        (xy(n, p, 0) - xy(n, 0, 0)) + (xy(n, p, q) - xy(n, 0, q))
    };
    let len = l.length();
    if len > 0.0 && len.is_finite() {
        let l = l / len;
        form_interval(n, along_u, band, |z| l.perp_dot(z))
    } else {
        let a = form_interval(n, along_u, band, |z| z.x)?;
        let b = form_interval(n, along_u, band, |z| z.y)?;
        let (lo, hi) = (a.0.max(b.0), a.1.min(b.1));
        (lo <= hi).then_some((lo, hi))
    }
}

/// The two extreme vectors of `vs` (smallest and largest angle about
/// their sum `r`), if they all lie strictly on the side of `r`: the cone
/// they span (of aperture below pi) holds them all. Angles are compared by
/// their tangents about `r`, monotone on that side.
fn extremes(vs: impl Iterator<Item = DVec2> + Clone) -> Option<(DVec2, DVec2)> {
    let r: DVec2 = vs.clone().fold(DVec2::ZERO, |a, b| a + b);
    let (mut lo, mut hi) = (
        (f64::INFINITY, DVec2::ZERO),
        (f64::NEG_INFINITY, DVec2::ZERO),
    );
    for v in vs {
        let c = r.dot(v);
        if !(c > 0.0) {
            return None;
        }
        let t = r.perp_dot(v) / c;
        if t < lo.0 {
            lo = (t, v);
        }
        if t > hi.0 {
            hi = (t, v);
        }
    }
    Some((lo.1, hi.1))
}

/// True if the piece `n` holds at most one root: the u hodograph's control
/// vectors and the v hodograph's lie in two cones, every vector of the
/// first turned the same way (by less than pi) from every vector of the
/// second. Then `F(q) - F(p) = du A + dv B` with `A`, `B` in the two cones
/// (mean values of the hodographs along the segment pq), which are never
/// parallel, so the map `(u, v) -> (x, y)` is one to one on the piece.
/// The cross product is bilinear, so the sign holds on the cones if it
/// holds (with a relative margin against rounding) on their four pairs of
/// extreme vectors.
pub fn one_root(n: &BezierNet) -> bool {
    let (p, q) = (n.p, n.q);
    if p == 0 || q == 0 {
        return false;
    }
    let du = (0..p).flat_map(|i| (0..=q).map(move |j| (i, j)));
    let dv = (0..=p).flat_map(|i| (0..q).map(move |j| (i, j)));
    let a = extremes(du.map(|(i, j)| xy(n, i + 1, j) - xy(n, i, j)));
    let b = extremes(dv.map(|(i, j)| xy(n, i, j + 1) - xy(n, i, j)));
    let (Some((a0, a1)), Some((b0, b1))) = (a, b) else {
        return false;
    };
    const M: f64 = 1e-9;
    let sign = |x: DVec2, y: DVec2| {
        let c = x.perp_dot(y);
        let m = M * x.length() * y.length();
        if c > m {
            1
        } else if c < -m {
            -1
        } else {
            0
        }
    };
    let s = [sign(a0, b0), sign(a0, b1), sign(a1, b0), sign(a1, b1)];
    s[0] != 0 && s.iter().all(|&x| x == s[0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec4;

    #[test]
    fn the_hull_interval_brackets_the_zero_crossing() {
        // a line from -1 to 3 crosses zero at 1/4 (widened by SLACK)
        let (a, b) = interval(&[-1.0, 3.0], &[-1.0, 3.0], 0.0).unwrap();
        assert!((a - 0.25).abs() < 2e-9 && (b - 0.25).abs() < 2e-9);
        // the triangle (0, -1), (1/2, 1), (1, -1) crosses it on [1/4, 3/4]
        let (a, b) = interval(&[-1.0, 1.0, -1.0], &[-1.0, 1.0, -1.0], 0.0).unwrap();
        assert!((a - 0.25).abs() < 2e-9 && (b - 0.75).abs() < 2e-9);
        // all above zero: nothing
        assert!(interval(&[1.0, 0.5, 2.0], &[1.5, 0.7, 2.0], 0.0).is_none());
        // ... unless the band reaches it: the column at 1/2 is 0.5 away
        assert!(interval(&[1.0, 0.5, 2.0], &[1.5, 0.7, 2.0], 0.6).is_some());
        // a band of 1 around the line from -1 to 3 is [0, 1/2]
        let (a, b) = interval(&[-1.0, 3.0], &[-1.0, 3.0], 1.0).unwrap();
        assert!(a == 0.0 && (b - 0.5).abs() < 2e-9);
        // a column through zero keeps its abscissa
        let (a, b) = interval(&[1.0, -1.0, 1.0], &[2.0, 1.0, 2.0], 0.0).unwrap();
        assert!(a > 0.2 && a < 0.5 && b > 0.5 && b < 0.8);
    }

    fn bilinear(c: [[f64; 2]; 4]) -> BezierNet {
        BezierNet {
            p: 1,
            q: 1,
            net: c.iter().map(|p| DVec4::new(p[0], p[1], 0.0, 1.0)).collect(),
            u: (0.0, 1.0),
            v: (0.0, 1.0),
            rational: false,
        }
    }

    #[test]
    fn a_flat_piece_clips_to_its_root_and_is_one_to_one() {
        // (x, y) = (u - 0.3, v - 0.6): the root is (0.3, 0.6), exactly
        let n = bilinear([[-0.3, -0.6], [-0.3, 0.4], [0.7, -0.6], [0.7, 0.4]]);
        let (a, b) = clip(&n, true, 0.0).unwrap();
        assert!((a - 0.3).abs() < 1e-8 && (b - 0.3).abs() < 1e-8);
        let (a, b) = clip(&n, false, 0.0).unwrap();
        assert!((a - 0.6).abs() < 1e-8 && (b - 0.6).abs() < 1e-8);
        assert!(one_root(&n));
        // folded: x = u - 0.5 on both v edges, y runs forward then back
        let f = bilinear([[-0.5, 0.0], [-0.5, 1.0], [0.5, 1.0], [0.5, 0.0]]);
        assert!(!one_root(&f));
    }
}
