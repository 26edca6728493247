//! The one rational Bézier-net type and its de Casteljau operations.
//!
//! A [`BezierNet`] is one Bézier patch of a surface in homogeneous form
//! `(w P, w)`, row-major `(p + 1) x (q + 1)`, with the parameter rectangle
//! of the original surface that it covers. Knot insertion produces them
//! ([`crate::geometry::insert::bezier_patches`]), the certified search
//! ([`crate::intersect::certified`]) splits them, and Martin's flattening
//! ([`crate::martin::flatten`]) cuts them into sub-patches. All splitting
//! goes through one de Casteljau routine ([`restrict_line`]); splitting at
//! the midpoint is its exact special case ([`BezierNet::split`]).

use crate::geometry::knots::{KnotVector, NB};
use crate::geometry::surface::Surface;
use glam::{DVec3, DVec4};

/// A rational Bézier patch: homogeneous control net `(w P, w)`, row-major
/// `(p + 1) x (q + 1)`, and the parameter rectangle it covers.
#[derive(Debug, Clone, PartialEq)]
pub struct BezierNet {
    pub p: usize,
    pub q: usize,
    pub net: Vec<DVec4>,
    pub u: (f64, f64),
    pub v: (f64, f64),
    /// The surface it came from carries weights (polynomial nets have
    /// `w = 1` everywhere and come back without weights).
    pub rational: bool,
}

/// Keep the part `[t0, t1]` (fractions of `[0, 1]`) of the Bézier control
/// polygon `b[..=deg]`, by de Casteljau: the left part of a split at `t1`,
/// then the right part of that at `t0 / t1`. The same steps extrapolate:
/// with `t0 < 0` or `t1 > 1` (`t1 > 0`) they give the polygon of the
/// polynomial continued over `[t0, t1]` (the blossom is affine in each
/// argument, whatever its value).
pub fn restrict_line(b: &mut [DVec4; NB], deg: usize, t0: f64, t1: f64) {
    // the common degrees with their loops unrolled (the same operations
    // in the same order, so bit for bit the general loop's result)
    match deg {
        1 => restrict_deg::<1>(b, t0, t1),
        2 => restrict_deg::<2>(b, t0, t1),
        3 => restrict_deg::<3>(b, t0, t1),
        _ => restrict_any(b, deg, t0, t1),
    }
}

/// [`restrict_line`] of degree `D`.
#[inline(always)]
fn restrict_deg<const D: usize>(b: &mut [DVec4; NB], t0: f64, t1: f64) {
    restrict_any(b, D, t0, t1)
}

/// [`restrict_line`] of any degree.
#[inline(always)]
fn restrict_any(b: &mut [DVec4; NB], deg: usize, t0: f64, t1: f64) {
    if t1 != 1.0 {
        for k in 1..=deg {
            for i in (k..=deg).rev() {
                b[i] = b[i - 1] * (1.0 - t1) + b[i] * t1;
            }
        }
    }
    if t0 != 0.0 {
        let t = t0 / t1;
        for k in 1..=deg {
            for i in 0..=deg - k {
                b[i] = b[i] * (1.0 - t) + b[i + 1] * t;
            }
        }
    }
}

impl BezierNet {
    /// Control point `(i, j)`.
    #[inline]
    pub fn at(&self, i: usize, j: usize) -> DVec4 {
        self.net[i * (self.q + 1) + j]
    }

    /// Index of control point `k` on line `line` of the direction
    /// `along_u` (lines run along u for `along_u`, along v otherwise).
    #[inline]
    fn line_index(&self, along_u: bool, line: usize, k: usize) -> usize {
        if along_u {
            k * (self.q + 1) + line
        } else {
            line * (self.q + 1) + k
        }
    }

    /// (degree, number of lines) of direction `along_u`.
    #[inline]
    fn lines(&self, along_u: bool) -> (usize, usize) {
        if along_u {
            (self.p, self.q + 1)
        } else {
            (self.q, self.p + 1)
        }
    }

    /// The patch as a [`Surface`] (Euclidean points `h.xyz / h.w`).
    pub fn to_surface(&self) -> Surface {
        let (points, weights): (Vec<DVec3>, _) = if self.rational {
            (
                self.net.iter().map(|h| h.truncate() / h.w).collect(),
                Some(self.net.iter().map(|h| h.w).collect()),
            )
        } else {
            (self.net.iter().map(|h| h.truncate()).collect(), None)
        };
        let ku = KnotVector::bezier(self.u.0, self.u.1, self.p);
        let kv = KnotVector::bezier(self.v.0, self.v.1, self.q);
        Surface::from_parts(points, ku, kv, weights)
    }

    /// The net formed from the patch's Euclidean control points and weights
    /// (`(P w, w)` with `P = h.xyz / h.w`), as [`Surface::homogeneous`]
    /// forms it: what the ray searches use.
    pub fn rehomogenised(mut self) -> BezierNet {
        if self.rational {
            for h in &mut self.net {
                let w = h.w;
                *h = (h.truncate() / w * w).extend(w);
            }
        }
        self
    }

    /// Split at the parameter midpoint along u (`along_u`) or v.
    pub fn split(&self, along_u: bool) -> (BezierNet, BezierNet) {
        let (deg, lines) = self.lines(along_u);
        let mut a = self.net.clone();
        let mut b = self.net.clone();
        let mut tmp = [DVec4::ZERO; NB];
        for line in 0..lines {
            for (k, t) in tmp.iter_mut().enumerate().take(deg + 1) {
                *t = self.net[self.line_index(along_u, line, k)];
            }
            // de Casteljau at 1/2: the left half gets the first entry of
            // each row of the triangle, the right half the last (reversed)
            for r in 0..=deg {
                a[self.line_index(along_u, line, r)] = tmp[0];
                b[self.line_index(along_u, line, deg - r)] = tmp[deg - r];
                for k in 0..deg - r {
                    tmp[k] = 0.5 * (tmp[k] + tmp[k + 1]);
                }
            }
        }
        let (mut left, mut right) = (self.clone_shape(), self.clone_shape());
        left.net = a;
        right.net = b;
        if along_u {
            let um = 0.5 * (self.u.0 + self.u.1);
            left.u.1 = um;
            right.u.0 = um;
        } else {
            let vm = 0.5 * (self.v.0 + self.v.1);
            left.v.1 = vm;
            right.v.0 = vm;
        }
        (left, right)
    }

    fn clone_shape(&self) -> BezierNet {
        BezierNet {
            net: Vec::new(),
            ..*self
        }
    }

    /// The piece covering `[u0, u1] x [v0, v1]` (inside the patch's
    /// rectangle), by de Casteljau splits at the interval ends.
    pub fn sub(&self, u0: f64, u1: f64, v0: f64, v1: f64) -> BezierNet {
        let mut n = self.clone();
        n.cut(true, u0, u1);
        n.cut(false, v0, v1);
        n
    }

    /// [`BezierNet::sub`] in one direction (`along_u`: `[t0, t1]` of u,
    /// else of v); `sub(u0, u1, v0, v1)` is bit for bit
    /// `sub_along(true, u0, u1).sub_along(false, v0, v1)`, so pieces that
    /// share a u-interval can share its cut.
    pub fn sub_along(&self, along_u: bool, t0: f64, t1: f64) -> BezierNet {
        let mut n = self.clone();
        n.cut(along_u, t0, t1);
        n
    }

    /// The net of the patch's polynomial continued over the smallest
    /// rectangle that holds its own and `(u, v)`, by de Casteljau
    /// extrapolation; `None` if a weight of it is not positive or a
    /// coordinate not finite (the continuation leaves the positive
    /// weights that the hull tests need).
    pub fn grown_to(&self, (u, v): (f64, f64)) -> Option<BezierNet> {
        let frac = |(t0, t1): (f64, f64), x: f64| {
            let w = t1 - t0;
            (w > 0.0).then(|| (((x - t0) / w).min(0.0), ((x - t0) / w).max(1.0)))
        };
        let (fu, fv) = (frac(self.u, u)?, frac(self.v, v)?);
        let mut n = self.clone();
        n.restrict(true, fu.0, fu.1);
        n.restrict(false, fv.0, fv.1);
        n.u = (self.u.0.min(u), self.u.1.max(u));
        n.v = (self.v.0.min(v), self.v.1.max(v));
        n.net
            .iter()
            .all(|h| h.w > 0.0 && h.is_finite())
            .then_some(n)
    }

    /// The piece covering the fractions `fu` of the u range and `fv` of
    /// the v range (each within `[0, 1]`); its rectangle is left as it is.
    pub fn sub_fractions(&self, fu: (f64, f64), fv: (f64, f64)) -> BezierNet {
        let mut n = self.clone();
        n.restrict(true, fu.0, fu.1);
        n.restrict(false, fv.0, fv.1);
        n
    }

    /// Restrict one direction to the fractions `[sa, sb]` of its range
    /// (the rectangle is not changed); fractions beyond `[0, 1]` continue
    /// the polynomial ([`restrict_line`]).
    fn restrict(&mut self, along_u: bool, sa: f64, sb: f64) {
        if sa == 0.0 && sb == 1.0 {
            return;
        }
        let (deg, lines) = self.lines(along_u);
        let mut tmp = [DVec4::ZERO; NB];
        for line in 0..lines {
            for (k, t) in tmp.iter_mut().enumerate().take(deg + 1) {
                *t = self.net[self.line_index(along_u, line, k)];
            }
            restrict_line(&mut tmp, deg, sa, sb);
            for k in 0..=deg {
                let i = self.line_index(along_u, line, k);
                self.net[i] = tmp[k];
            }
        }
    }

    /// Restrict one direction to the parameter interval `[a, b]`.
    fn cut(&mut self, along_u: bool, a: f64, b: f64) {
        let (t0, t1) = if along_u { self.u } else { self.v };
        if !(t1 > t0) {
            return;
        }
        let (sa, sb) = (
            ((a - t0) / (t1 - t0)).clamp(0.0, 1.0),
            ((b - t0) / (t1 - t0)).clamp(0.0, 1.0),
        );
        if sa <= 0.0 && sb >= 1.0 {
            return;
        }
        self.restrict(along_u, sa, sb);
        if along_u {
            self.u = (a.max(t0), b.min(t1));
        } else {
            self.v = (a.max(t0), b.min(t1));
        }
    }
}

/// The net of `nets` (u-major, as [`nets`] returns them) whose rectangle
/// contains `(u, v)`, by binary search in each direction.
pub fn locate(nets: &[BezierNet], u: f64, v: f64) -> Option<&BezierNet> {
    let first = nets.first()?;
    let nv = nets.iter().take_while(|b| b.u == first.u).count();
    let nu = nets.len() / nv;
    // first index in 0..n for which `below` is false
    let first_not = |n: usize, below: &dyn Fn(usize) -> bool| {
        let (mut a, mut b) = (0usize, n);
        while a < b {
            let m = (a + b) / 2;
            if below(m) {
                a = m + 1;
            } else {
                b = m;
            }
        }
        a
    };
    let i = first_not(nu, &|i| nets[i * nv].u.1 < u);
    let j = first_not(nv, &|j| nets[j].v.1 < v);
    let b = nets.get(i.min(nu - 1) * nv + j.min(nv - 1))?;
    (b.u.0 <= u && u <= b.u.1 && b.v.0 <= v && v <= b.v.1).then_some(b)
}

/// The Bézier nets of every span of `s` as the ray searches use them
/// ([`BezierNet::rehomogenised`]), u-major.
pub fn nets(s: &Surface) -> Vec<BezierNet> {
    crate::geometry::insert::bezier_patches(s)
        .into_iter()
        .map(BezierNet::rehomogenised)
        .collect()
}
