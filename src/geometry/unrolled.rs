//! The bodies of [`Surface::point`] and [`Surface::point_at`]: for the
//! common degrees (1 to 3 in each direction) the degree is a compile-time
//! constant, so that the basis functions (A2.2) and the tensor sum unroll
//! onto registers: no 16-wide stack arrays to zero, no loop counters. The
//! same operations in the same order as the general path
//! (`Surface::point_general` on the bases of `u` and `v`), hence the same
//! point bit for bit; other degrees take that path.

use crate::geometry::surface::{BasisAt, Ctrl, Surface};
use glam::DVec3;

/// Largest degree with an unrolled path.
const MAX_UNROLLED: usize = 3;

/// A2.2 for degree `P` (<= 3): the `P + 1` non-vanishing basis functions
/// at `t` in span `span`, as `knots::basis_funs` computes them.
#[inline(always)]
fn basis<const P: usize>(knots: &[f64], span: usize, t: f64) -> [f64; MAX_UNROLLED + 1] {
    let mut n = [0.0f64; MAX_UNROLLED + 1];
    let mut left = [0.0f64; MAX_UNROLLED + 1];
    let mut right = [0.0f64; MAX_UNROLLED + 1];
    n[0] = 1.0;
    for j in 1..=P {
        left[j] = t - knots[span + 1 - j];
        right[j] = knots[span + j] - t;
        let mut saved = 0.0;
        for r in 0..j {
            let temp = n[r] / (right[r + 1] + left[j - r]);
            n[r] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        n[j] = saved;
    }
    n
}

/// `Σ_s N_s(v) Σ_r N_r(u) ctrl_rs` for degrees `(P, Q)`, summed in the
/// order of `Surface::point` (each partial sum starting from zero).
#[inline(always)]
fn net<T: Ctrl, const P: usize, const Q: usize>(s: &Surface, ctrl: &[T], u: f64, v: f64) -> T {
    let (ku, kv) = (s.knots_u(), s.knots_v());
    let su = ku.find_span(u);
    let sv = kv.find_span(v);
    let bu = basis::<P>(ku.knots(), su, u);
    let bv = basis::<Q>(kv.knots(), sv, v);
    sum::<T, P, Q>(ctrl, kv.n(), (su, &bu), (sv, &bv))
}

/// The tensor sum of [`net`] on given spans and basis functions (`nv`
/// control points per row).
#[inline(always)]
fn sum<T: Ctrl, const P: usize, const Q: usize>(
    ctrl: &[T],
    nv: usize,
    (su, bu): (usize, &[f64]),
    (sv, bv): (usize, &[f64]),
) -> T {
    let mut acc = T::default();
    for (c, &nvs) in bv.iter().enumerate().take(Q + 1) {
        let col = sv - Q + c;
        let mut t = T::default();
        for (r, &nur) in bu.iter().enumerate().take(P + 1) {
            t = t + ctrl[(su - P + r) * nv + col] * nur;
        }
        acc = acc + t * nvs;
    }
    acc
}

#[inline(always)]
fn point_pq<const P: usize, const Q: usize>(s: &Surface, u: f64, v: f64) -> DVec3 {
    let hom = s.homogeneous();
    if hom.is_empty() {
        net::<DVec3, P, Q>(s, s.points(), u, v)
    } else {
        let h = net::<_, P, Q>(s, hom, u, v);
        h.truncate() / h.w
    }
}

/// `$f::<P, Q>($args)` for the degrees `$pq = (P, Q)` in 1..=3 each, else
/// `$other`: the one place where a degree pair picks its unrolled body.
macro_rules! by_degree {
    ($pq:expr, $f:ident($($a:expr),*), $other:expr) => {
        match $pq {
            (1, 1) => $f::<1, 1>($($a),*),
            (1, 2) => $f::<1, 2>($($a),*),
            (1, 3) => $f::<1, 3>($($a),*),
            (2, 1) => $f::<2, 1>($($a),*),
            (2, 2) => $f::<2, 2>($($a),*),
            (2, 3) => $f::<2, 3>($($a),*),
            (3, 1) => $f::<3, 1>($($a),*),
            (3, 2) => $f::<3, 2>($($a),*),
            (3, 3) => $f::<3, 3>($($a),*),
            _ => $other,
        }
    };
}

/// S(u, v) (what [`Surface::point`] returns); `(u, v)` must lie in the domain.
#[inline]
pub fn point(s: &Surface, u: f64, v: f64) -> DVec3 {
    by_degree!(
        s.degree(),
        point_pq(s, u, v),
        s.point_general(&s.basis_u(u), &s.basis_v(v))
    )
}

#[inline(always)]
fn point_at_pq<const P: usize, const Q: usize>(s: &Surface, bu: &BasisAt, bv: &BasisAt) -> DVec3 {
    let nv = s.knots_v().n();
    let (u, v) = ((bu.span(), bu.values()), (bv.span(), bv.values()));
    let hom = s.homogeneous();
    if hom.is_empty() {
        sum::<DVec3, P, Q>(s.points(), nv, u, v)
    } else {
        let h = sum::<_, P, Q>(hom, nv, u, v);
        h.truncate() / h.w
    }
}

/// [`Surface::point_at`] for degrees 1 to 3 in each direction (the same
/// sum, unrolled); `None` for other degrees.
#[inline]
pub fn point_at(s: &Surface, bu: &BasisAt, bv: &BasisAt) -> Option<DVec3> {
    Some(by_degree!(s.degree(), point_at_pq(s, bu, bv), return None))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The general path, any degree.
    fn general(s: &Surface, u: f64, v: f64) -> DVec3 {
        s.point_general(&s.basis_u(u), &s.basis_v(v))
    }

    /// A surface of degrees (p, q) on an irregular net with repeated
    /// interior knots, rational or not.
    fn surface(p: usize, q: usize, rational: bool) -> Surface {
        let (nu, nv) = (p + 4, q + 3);
        let knots = |deg: usize, n: usize| {
            let mut k = vec![-0.3; deg + 1];
            for i in 1..n - deg {
                // a double knot (degree >= 2), uneven spans elsewhere
                let x = -0.3 + 1.7 * ((i as f64).powf(1.3) / ((n - deg) as f64).powf(1.3));
                k.push(if i == 2 && deg >= 2 {
                    k[k.len() - 1]
                } else {
                    x
                });
            }
            k.extend(vec![1.4; deg + 1]);
            k
        };
        let pts = (0..nu * nv)
            .map(|i| {
                let f = i as f64;
                DVec3::new(
                    (f * 0.77).sin() * 3.0,
                    (f * 1.31).cos() + f * 0.1,
                    f.sqrt() - 2.0,
                )
            })
            .collect();
        let w = rational.then(|| (0..nu * nv).map(|i| 0.5 + (i % 5) as f64 * 0.3).collect());
        Surface::try_new(pts, nu, nv, knots(p, nu), knots(q, nv), p, q, w).unwrap()
    }

    #[test]
    fn unrolled_points_are_the_general_path_bit_for_bit() {
        for p in 1..=4 {
            for q in 1..=4 {
                for rational in [false, true] {
                    let s = surface(p, q, rational);
                    let ((u0, u1), (v0, v1)) = s.domain();
                    // the ends, knots, and irrational fractions in between
                    for i in 0..=97 {
                        for j in 0..=89 {
                            let u = if i == 97 {
                                u1
                            } else {
                                u0 + (u1 - u0) * (i as f64 / 97.0)
                            };
                            let v = if j == 89 {
                                v1
                            } else {
                                v0 + (v1 - v0) * (j as f64 / 89.0)
                            };
                            let (a, b) = (point(&s, u, v), general(&s, u, v));
                            // and the unrolled sum on given bases
                            let c = s.point_at(&s.basis_u(u), &s.basis_v(v));
                            for x in [a, c] {
                                assert_eq!(
                                    x.to_array().map(f64::to_bits),
                                    b.to_array().map(f64::to_bits),
                                    "degrees ({p}, {q}), rational {rational}, at ({u}, {v})"
                                );
                            }
                        }
                    }
                    let k = s.knots_u().knots()[p + 2];
                    assert_eq!(point(&s, k, v0), general(&s, k, v0));
                }
            }
        }
    }
}
