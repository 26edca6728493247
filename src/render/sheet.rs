//! Which sheet of a fold a Bézier piece lies on, from the exact Bernstein
//! form of its projection's Jacobian.
//!
//! With `H = (x, y, z)` of a piece's homogeneous camera-space points
//! (perspective; `(x, y, w)` orthographic) the image point is
//! `(H_1 / H_3, H_2 / H_3)`, and the Jacobian of that map is
//! `det(H, H_u, H_v) / H_3^3`. The weights cancel: `det(H, H_u, H_v)` is a
//! polynomial of degree `(3p - 1, 3q - 1)` whatever the weights, and its
//! Bernstein coefficients are found exactly (up to rounding) from the
//! control net. Where every coefficient has one sign, so does the
//! Jacobian over the whole piece (in front of the eye, `H_3 > 0`): the
//! piece lies on one sheet. The coefficients of a half are those of the
//! polynomial split at its midpoint, so a piece's halves inherit the
//! proof's data instead of recomputing it, and they converge to the
//! polynomial as the pieces shrink: only pieces that straddle the fold
//! stay unproven.

use crate::geometry::bezier::BezierNet;
use crate::geometry::knots::{binom, NB};
use glam::DVec3;

/// The Bernstein coefficients of `det(H, H_u, H_v) / (p q)` over one
/// piece, row-major `(du + 1) x (dv + 1)`, with the bound that decides
/// their sign against rounding.
#[derive(Debug, Clone)]
pub(super) struct Jacobian {
    du: usize,
    dv: usize,
    c: Vec<f64>,
    /// Coefficients within this of zero prove no sign: 1e-9 of the
    /// piece's largest possible term (`max |H| max |ΔuH| max |ΔvH|` over
    /// the span the piece came from; a coefficient is a convex
    /// combination of such terms, its rounding error below 1e-13 of it).
    margin: f64,
    /// `+1` or `-1` where every coefficient lies beyond `margin` with
    /// that sign, else 0.
    sign: i8,
}

/// Row `n` of Pascal's triangle as floats (`n < 3 NB`;
/// [`binom`] is exact there: every entry is below 2^53).
fn pascal(n: usize) -> [f64; 3 * NB] {
    let mut row = [0.0f64; 3 * NB];
    for (k, x) in row.iter_mut().enumerate().take(n + 1) {
        *x = binom(n, k);
    }
    row
}

impl Jacobian {
    /// Of Bézier piece `net` (its own parameters `[0, 1]^2`), for a
    /// perspective (`persp`) or orthographic camera. `None` for degree 0
    /// in a direction (no sheet to speak of) or a non-finite coordinate.
    ///
    /// The products are formed on scaled Bernstein coefficients
    /// (`C(m, i) b_i`, the coefficients in `u^i (1 - u)^(m - i)`), for
    /// which the coefficient of a product is the plain sum of products of
    /// the factors' coefficients; the result is unscaled at the end.
    pub(super) fn of_net(net: &BezierNet, persp: bool) -> Option<Jacobian> {
        // the common degrees with constant loop bounds (the same
        // operations in the same order as the general case)
        match (net.p, net.q) {
            (3, 3) => Jacobian::of_net_pq(net, persp, 3, 3),
            (2, 2) => Jacobian::of_net_pq(net, persp, 2, 2),
            (p, q) => Jacobian::of_net_pq(net, persp, p, q),
        }
    }

    /// [`Jacobian::of_net`] of a net of degree `(p, q)`.
    #[inline(always)]
    fn of_net_pq(net: &BezierNet, persp: bool, p: usize, q: usize) -> Option<Jacobian> {
        if p == 0 || q == 0 || p >= NB || q >= NB {
            return None;
        }
        let h = |i: usize, j: usize| {
            let c = net.at(i, j);
            DVec3::new(c.x, c.y, if persp { c.z } else { c.w })
        };
        let (bp, bq, bp1, bq1) = (pascal(p), pascal(q), pascal(p - 1), pascal(q - 1));
        // H_u / p: degree (p - 1, q); H_v / q: degree (p, q - 1); scaled
        let mut hu = vec![DVec3::ZERO; p * (q + 1)];
        let mut hv = vec![DVec3::ZERO; (p + 1) * q];
        let mut hs = vec![DVec3::ZERO; (p + 1) * (q + 1)];
        let (mut mu, mut mv, mut mh) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..=p {
            for j in 0..=q {
                let a = h(i, j);
                mh = mh.max(a.length());
                hs[i * (q + 1) + j] = bp[i] * bq[j] * a;
                if i < p {
                    let d = h(i + 1, j) - a;
                    mu = mu.max(d.length());
                    hu[i * (q + 1) + j] = bp1[i] * bq[j] * d;
                }
                if j < q {
                    let d = h(i, j + 1) - a;
                    mv = mv.max(d.length());
                    hv[i * q + j] = bp[i] * bq1[j] * d;
                }
            }
        }
        let scale = mh * mu * mv;
        if !scale.is_finite() {
            return None;
        }
        // C = H_u x H_v, degree (2p - 1, 2q - 1), scaled
        let (cu, cv) = (2 * p - 1, 2 * q - 1);
        let mut cross = vec![DVec3::ZERO; (cu + 1) * (cv + 1)];
        for i in 0..p {
            for j in 0..=q {
                let a = hu[i * (q + 1) + j];
                for k in 0..=p {
                    let row = &mut cross[(i + k) * (cv + 1) + j..];
                    for l in 0..q {
                        row[l] += a.cross(hv[k * q + l]);
                    }
                }
            }
        }
        // D = H . C, degree (3p - 1, 3q - 1), scaled, then unscaled
        let (du, dv) = (3 * p - 1, 3 * q - 1);
        let mut c = vec![0.0f64; (du + 1) * (dv + 1)];
        for i in 0..=p {
            for j in 0..=q {
                let a = hs[i * (q + 1) + j];
                for k in 0..=cu {
                    let row = &mut c[(i + k) * (dv + 1) + j..];
                    let src = &cross[k * (cv + 1)..(k + 1) * (cv + 1)];
                    for (r, b) in row.iter_mut().zip(src) {
                        *r += a.dot(*b);
                    }
                }
            }
        }
        let (bu, bv) = (pascal(du), pascal(dv));
        for a in 0..=du {
            for b in 0..=dv {
                c[a * (dv + 1) + b] /= bu[a] * bv[b];
            }
        }
        Some(Jacobian::with(du, dv, c, 1e-9 * scale))
    }

    fn with(du: usize, dv: usize, c: Vec<f64>, margin: f64) -> Jacobian {
        let sign = if c.iter().all(|&x| x > margin) {
            1
        } else if c.iter().all(|&x| x < -margin) {
            -1
        } else {
            0
        };
        Jacobian {
            du,
            dv,
            c,
            margin,
            sign,
        }
    }

    /// `+1` or `-1` if the Jacobian provably has that sign over the whole
    /// piece, else 0.
    #[inline]
    pub(super) fn sign(&self) -> i8 {
        self.sign
    }

    /// The Jacobian of the piece's first (`second` false) or second half,
    /// split at the parameter midpoint along u (`along_u`) or v, as
    /// [`BezierNet::split`] splits its net.
    pub(super) fn half(&self, along_u: bool, second: bool) -> Jacobian {
        // the common degrees (bicubic and biquadratic pieces) with constant
        // loop bounds, the same operations in the same order
        match (self.du, self.dv) {
            (8, 8) => self.half_of(along_u, second, 8, 8),
            (5, 5) => self.half_of(along_u, second, 5, 5),
            (du, dv) => self.half_of(along_u, second, du, dv),
        }
    }

    /// [`Jacobian::half`] for coefficients of degree `(du, dv)`.
    #[inline(always)]
    fn half_of(&self, along_u: bool, second: bool, du: usize, dv: usize) -> Jacobian {
        let mut out = vec![0.0f64; self.c.len()];
        let (deg, lines, stride, step) = if along_u {
            (du, dv + 1, 1, dv + 1)
        } else {
            (dv, du + 1, dv + 1, 1)
        };
        let mut tmp = [0.0f64; 3 * NB];
        for line in 0..lines {
            let base = line * stride;
            let t = &mut tmp[..=deg];
            for (k, x) in t.iter_mut().enumerate() {
                *x = self.c[base + k * step];
            }
            // de Casteljau at 1/2: the first half takes the first entry of
            // each row of the triangle, the second the last
            for r in 0..=deg {
                let k = if second { deg - r } else { r };
                out[base + k * step] = if second { t[deg - r] } else { t[0] };
                for m in 0..deg - r {
                    t[m] = 0.5 * (t[m] + t[m + 1]);
                }
            }
        }
        Jacobian::with(du, dv, out, self.margin)
    }

    /// Its value at `(s, t)` of the piece's own parameters (tests).
    #[cfg(test)]
    fn at(&self, s: f64, t: f64) -> f64 {
        let b = |d: usize, k: usize, x: f64| {
            pascal(d)[k] * x.powi(k as i32) * (1.0 - x).powi((d - k) as i32)
        };
        let mut sum = 0.0;
        for a in 0..=self.du {
            for c in 0..=self.dv {
                sum += self.c[a * (self.dv + 1) + c] * b(self.du, a, s) * b(self.dv, c, t);
            }
        }
        sum
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use glam::DVec4;

    /// `H`, `H_u` and `H_v` of a Bézier net at `(s, t)` in `[0, 1]^2`.
    pub(in crate::render) fn h_and_partials(
        n: &BezierNet,
        persp: bool,
        s: f64,
        t: f64,
    ) -> [DVec3; 3] {
        let bern = |d: usize, x: f64| -> (Vec<f64>, Vec<f64>) {
            let b = |k: usize, m: usize, x: f64| {
                if k > m {
                    0.0
                } else {
                    pascal(m)[k] * x.powi(k as i32) * (1.0 - x).powi((m - k) as i32)
                }
            };
            let val = (0..=d).map(|k| b(k, d, x)).collect();
            let der = (0..=d)
                .map(|k| {
                    let lo = if k > 0 { b(k - 1, d - 1, x) } else { 0.0 };
                    d as f64 * (lo - b(k, d - 1, x))
                })
                .collect();
            (val, der)
        };
        let ((bu, du), (bv, dv)) = (bern(n.p, s), bern(n.q, t));
        let mut out = [DVec3::ZERO; 3];
        for i in 0..=n.p {
            for j in 0..=n.q {
                let c = n.at(i, j);
                let h = DVec3::new(c.x, c.y, if persp { c.z } else { c.w });
                out[0] += bu[i] * bv[j] * h;
                out[1] += du[i] * bv[j] * h;
                out[2] += bu[i] * dv[j] * h;
            }
        }
        out
    }

    /// A random piece in front of the eye of degree `(p, q)`, bent by
    /// `bend` in depth (curved enough for many to hold a fold), rational
    /// with weights in `[0.5, 1.5)` if asked, mirrored (the other sheet)
    /// if asked.
    pub(in crate::render) fn piece(
        rnd: &mut impl FnMut() -> f64,
        (p, q): (usize, usize),
        bend: f64,
        rational: bool,
        mirror: bool,
    ) -> BezierNet {
        let mut net = Vec::new();
        for i in 0..=p {
            for j in 0..=q {
                let (a, b) = (i as f64 / p as f64 - 0.5, j as f64 / q as f64 - 0.5);
                let a = if mirror { -a } else { a };
                let w = if rational { 1.0 + 0.5 * rnd() } else { 1.0 };
                let pt = DVec3::new(a + 0.1 * rnd(), b + 0.1 * rnd(), 3.0 + bend * rnd());
                net.push(DVec4::new(pt.x * w, pt.y * w, pt.z * w, w));
            }
        }
        BezierNet {
            p,
            q,
            net,
            u: (0.0, 1.0),
            v: (0.0, 1.0),
            rational,
        }
    }

    #[test]
    fn the_bernstein_form_is_the_determinant_and_halves_are_the_halves_nets() {
        // The polynomial of the coefficients equals det(H, H_u, H_v) / (p q)
        // at every sampled point, and the coefficients of a half equal the
        // Jacobian computed afresh from the half's net: both exact
        // identities up to rounding (1e-12 of the largest term; the sums
        // hold at most a few hundred terms of relative error 1e-16).
        let mut uniform = crate::geometry::surface::fixtures::uniform();
        let mut rnd = move || uniform() * 2.0 - 1.0;
        for case in 0..200 {
            let deg = [(1, 1), (2, 2), (3, 3), (2, 3), (1, 3)][case % 5];
            let persp = case % 4 != 0;
            let n = piece(&mut rnd, deg, 0.8, case % 3 == 0, case % 2 == 1);
            let jac = Jacobian::of_net(&n, persp).expect("degree >= 1");
            let tol = 1e-12 * jac.margin / 1e-9;
            for a in 0..=6 {
                for b in 0..=6 {
                    let (s, t) = (a as f64 / 6.0, b as f64 / 6.0);
                    let [h, hu, hv] = h_and_partials(&n, persp, s, t);
                    let det = h.dot(hu.cross(hv)) / (n.p * n.q) as f64;
                    assert!(
                        (jac.at(s, t) - det).abs() <= tol,
                        "case {case} at ({s}, {t})"
                    );
                }
            }
            for along_u in [true, false] {
                let (l, r) = n.split(along_u);
                for (second, half) in [(false, l), (true, r)] {
                    let fresh = Jacobian::of_net(&half, persp).expect("degree >= 1");
                    let split = jac.half(along_u, second);
                    // in the half's own parameter, which runs twice as fast
                    // in the split direction, the derivative there is half
                    // the parent's: the fresh coefficients are half the split
                    for (x, y) in fresh.c.iter().zip(&split.c) {
                        assert!(
                            (x - 0.5 * y).abs() <= tol,
                            "case {case} half {along_u} {second}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_proven_sign_is_the_projections_jacobian_sign_everywhere() {
        // Wherever a piece (or a half, split down four levels) proves a
        // sign, the Jacobian of the projection (H_x / H_3, H_y / H_3),
        // from the net's partial derivatives on a 9 x 9 grid of the piece,
        // has it; both signs and both answers occur.
        let mut uniform = crate::geometry::surface::fixtures::uniform();
        let mut rnd = move || uniform() * 2.0 - 1.0;
        let (mut signed, mut unsure, mut both) = (0, 0, [0usize; 2]);
        for case in 0..300 {
            let deg = if case % 3 == 0 { (2, 2) } else { (3, 3) };
            let persp = case % 5 != 0;
            let bend = 0.5 + 2.0 * (case % 7) as f64 / 6.0;
            let n = piece(&mut rnd, deg, bend, case % 4 == 0, case % 2 == 1);
            let mut pieces = vec![(n.clone(), Jacobian::of_net(&n, persp).expect("deg"))];
            for level in 0..4 {
                let mut next = Vec::new();
                for (n, jac) in &pieces {
                    if jac.sign() == 0 {
                        unsure += 1;
                    } else {
                        signed += 1;
                        both[(jac.sign() > 0) as usize] += 1;
                        for a in 0..9 {
                            for b in 0..9 {
                                let (s, t) = (a as f64 / 8.0, b as f64 / 8.0);
                                let [h, hu, hv] = h_and_partials(n, persp, s, t);
                                let f = |h: DVec3, d: DVec3| {
                                    (
                                        (d.x * h.z - h.x * d.z) / (h.z * h.z),
                                        (d.y * h.z - h.y * d.z) / (h.z * h.z),
                                    )
                                };
                                let ((xu, yu), (xv, yv)) = (f(h, hu), f(h, hv));
                                assert!(h.z > 0.0);
                                let jx = (xu * yv - xv * yu).signum();
                                assert_eq!(jx, jac.sign() as f64, "case {case} level {level}");
                            }
                        }
                    }
                    let along_u = level % 2 == 0;
                    let (a, b) = n.split(along_u);
                    next.push((a, jac.half(along_u, false)));
                    next.push((b, jac.half(along_u, true)));
                }
                pieces = next;
            }
        }
        assert!(
            signed > 2000 && unsure > 150 && both[0] > 1000 && both[1] > 1000,
            "{signed} {unsure} {both:?}"
        );
    }
}
