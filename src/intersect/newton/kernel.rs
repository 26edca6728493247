//! Evaluation kernels of a camera-space net for Newton: value and first
//! partial derivatives `(S, S_u, S_v)` at one `(u, v)`, in one pass.
//!
//! * [`Spline`]: the B-spline net itself (span search, basis functions
//!   A2.3 up to the first derivative, tensor sum), any degree.
//! * [`Bez`]: the same surface as its Bézier patches (one per non-empty
//!   span pair, built once per render, [`Patches`]), monomorphised on the
//!   degrees `P, Q <= 3` so that the Bernstein basis is closed-form and the
//!   tensor sum is unrolled. The same polynomial pieces, so the same
//!   surface: only the rounding differs.
//!
//! A span search puts `u` in the span `[b_k, b_{k+1})` (the last span at
//! the domain's end), as `KnotVector::find_span` does.

use super::projection::ProjCtrl;
use crate::geometry::insert::bezier_patches;
use crate::geometry::surface::{Ctrl, Surface};
use glam::{DVec3, DVec4};

/// Value and first partial derivatives of a net at `(u, v)`.
pub trait Eval<T: Ctrl> {
    fn d1(&self, u: f64, v: f64) -> (T, T, T);
}

/// An evaluator and its twin for CPUs with AVX2: the same values (bit
/// for bit, wherever they are not NaN), computed with wider registers
/// where that pays.
pub trait Widen<T: Ctrl>: Eval<T> {
    /// The AVX2 twin.
    type Wide: Eval<T>;
    /// # Safety
    /// The twin may use AVX2 instructions: the CPU must support AVX2.
    unsafe fn wide(&self) -> Self::Wide;
}

/// The B-spline net of a surface.
#[derive(Clone, Copy)]
pub struct Spline<'a, T> {
    pub s: &'a Surface,
    pub net: &'a [T],
}

impl<T: Ctrl> Eval<T> for Spline<'_, T> {
    #[inline(always)]
    fn d1(&self, u: f64, v: f64) -> (T, T, T) {
        self.s.net_d1(self.net, u, v)
    }
}

impl<T: Ctrl> Widen<T> for Spline<'_, T> {
    // (its own: the span search and basis functions dominate)
    type Wide = Self;
    #[inline(always)]
    unsafe fn wide(&self) -> Self {
        *self
    }
}

/// A control point's four lanes ([`Ctrl::lanes`]), 32-byte aligned: a
/// point never straddles a cache line, and the AVX2 kernel loads it with
/// one aligned load.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(32))]
struct Lanes([f64; 4]);

// what `tensor_avx2`'s aligned loads rely on
const _: () = assert!(std::mem::size_of::<Lanes>() == 32 && std::mem::align_of::<Lanes>() == 32);

/// Largest degree with a monomorphised Bézier kernel.
pub const MAX_KERNEL_DEGREE: usize = 3;

/// A surface's Bézier patches: breakpoints in u and v, and per patch
/// (u-major, `patch = a * (bv.len() - 1) + b`) its `(p + 1) x (q + 1)`
/// net, row-major.
#[derive(Debug, Clone)]
pub struct Patches<T> {
    pub p: usize,
    pub q: usize,
    bu: Vec<f64>,
    bv: Vec<f64>,
    /// `1 / (b_{k+1} - b_k)` per span.
    iu: Vec<f64>,
    iv: Vec<f64>,
    /// The nets' points as four aligned lanes ([`Ctrl::lanes`]), which the
    /// kernel's tensor sum loads whole.
    nets: Vec<Lanes>,
    hulls: Hulls,
    _ctrl: std::marker::PhantomData<T>,
    /// Unit normal of the plane that holds every control point (within
    /// 1e-9 of the net's extent), if there is one: a ray not in that plane
    /// meets the surface at most once.
    plane: Option<DVec3>,
}

/// Per patch, its projection-plane rectangle `[x0, x1, y0, y1]` (the whole
/// plane if a control point is not in front of the eye) and its smallest
/// control depth: what [`Patches::misses`] tests first.
#[derive(Debug, Clone)]
pub struct Hulls {
    rects: Vec<[f64; 4]>,
    zmin: Vec<f64>,
}

impl<T: ProjCtrl> Patches<T> {
    /// The patches of `s` (camera space; a perspective camera if `persp`),
    /// with its homogeneous points turned into `T` by `conv`; `None` above
    /// [`MAX_KERNEL_DEGREE`].
    pub fn build(s: &Surface, persp: bool, conv: impl Fn(DVec4) -> T) -> Option<Self> {
        let (p, q) = s.degree();
        if p == 0 || q == 0 || p > MAX_KERNEL_DEGREE || q > MAX_KERNEL_DEGREE {
            return None;
        }
        let patches = bezier_patches(s);
        let mut bu = vec![patches.first()?.u.0];
        let mut bv = vec![patches[0].v.0];
        for b in &patches {
            if b.u.0 == bu[0] {
                bv.push(b.v.1);
            }
            if b.v.0 == bv[0] {
                bu.push(b.u.1);
            }
        }
        if (bu.len() - 1) * (bv.len() - 1) != patches.len() {
            return None;
        }
        let inv = |b: &[f64]| b.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect();
        let nets = patches
            .iter()
            .flat_map(|b| b.net.iter().map(|&h| Lanes(conv(h).lanes())))
            .collect();
        let mut out = Patches {
            p,
            q,
            iu: inv(&bu),
            iv: inv(&bv),
            bu,
            bv,
            nets,
            hulls: Hulls {
                rects: Vec::new(),
                zmin: Vec::new(),
            },
            plane: None,
            _ctrl: std::marker::PhantomData,
        };
        out.hulls = out.hulls(persp);
        out.plane = plane_of(s);
        Some(out)
    }
}

impl<T: ProjCtrl> Patches<T> {
    /// The net of patch `k`.
    #[inline]
    fn net(&self, k: usize) -> impl Iterator<Item = T> + '_ {
        let n = (self.p + 1) * (self.q + 1);
        self.nets[k * n..(k + 1) * n]
            .iter()
            .map(|l| T::from_lanes(l.0))
    }

    /// Rectangles and smallest depths of the patches (perspective camera
    /// if `persp`).
    fn hulls(&self, persp: bool) -> Hulls {
        let all = [
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
        ];
        let n = self.nets.len() / ((self.p + 1) * (self.q + 1));
        let (mut rects, mut zmin) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for k in 0..n {
            let mut r = [
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ];
            let mut z = f64::INFINITY;
            for h in self.net(k) {
                let e = if persp {
                    h.xyw::<true>(true)
                } else {
                    h.xyw::<false>(true)
                };
                let (x, y) = (e.x / e.z, e.y / e.z);
                r = [r[0].min(x), r[1].max(x), r[2].min(y), r[3].max(y)];
                z = z.min(h.depth());
                if !(e.z > 0.0) {
                    r = all;
                }
            }
            rects.push(if r.iter().any(|v| v.is_nan()) { all } else { r });
            zmin.push(if z.is_nan() { f64::NEG_INFINITY } else { z });
        }
        Hulls { rects, zmin }
    }

    /// True if the pixel ray through `(xr, yr)` provably meets the surface
    /// nowhere at a camera depth below `zmax`: every patch has its image
    /// rectangle off the pixel, its smallest control depth at or beyond
    /// `zmax`, or all control values of one of the ray's two plane forms
    /// (`x - xr w`, `y - yr w` of the projected homogeneous point) of one
    /// strict sign. Weights are positive, so a patch lies in the convex
    /// hull of its control points and the forms' signs bound the patch's.
    pub fn misses(&self, persp: bool, xr: f64, yr: f64, zmax: f64) -> bool {
        self.misses_but(persp, xr, yr, zmax, |_, _| false)
    }

    /// [`Patches::misses`], where also every patch whose parameter
    /// rectangle `(u0, u1), (v0, v1)` `gone` says is wholly trimmed away
    /// is excluded.
    pub fn misses_but(
        &self,
        persp: bool,
        xr: f64,
        yr: f64,
        zmax: f64,
        gone: impl Fn((f64, f64), (f64, f64)) -> bool,
    ) -> bool {
        let hulls = &self.hulls;
        let nv = self.bv.len() - 1;
        hulls
            .rects
            .iter()
            .zip(&hulls.zmin)
            .enumerate()
            .all(|(k, (r, &z))| {
                if !(r[0] <= xr && xr <= r[1] && r[2] <= yr && yr <= r[3]) || z >= zmax {
                    return true;
                }
                let (a, b) = (k / nv, k % nv);
                if gone((self.bu[a], self.bu[a + 1]), (self.bv[b], self.bv[b + 1])) {
                    return true;
                }
                let (mut lo1, mut hi1, mut lo2, mut hi2) = (
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                );
                for h in self.net(k) {
                    let e = if persp {
                        h.xyw::<true>(true)
                    } else {
                        h.xyw::<false>(true)
                    };
                    let (a, b) = (e.x - xr * e.z, e.y - yr * e.z);
                    if a.is_nan() || b.is_nan() {
                        // overflowed control values: not excluded
                        return false;
                    }
                    lo1 = lo1.min(a);
                    hi1 = hi1.max(a);
                    lo2 = lo2.min(b);
                    hi2 = hi2.max(b);
                }
                lo1 > 0.0 || hi1 < 0.0 || lo2 > 0.0 || hi2 < 0.0
            })
    }
}

impl Patches<DVec3> {
    /// Polynomial patches (the homogeneous weight is 1).
    pub fn poly(s: &Surface, persp: bool) -> Option<Self> {
        Self::build(s, persp, |h| h.truncate())
    }
}

impl Patches<DVec4> {
    /// Homogeneous patches `(w P, w)`.
    pub fn rational(s: &Surface, persp: bool) -> Option<Self> {
        Self::build(s, persp, |h| h)
    }
}

/// The unit normal of the plane through every control point of `s`
/// (within 1e-9 of the net's extent), if they are coplanar; the plane is
/// taken through the net's corners (three of them not collinear).
fn plane_of(s: &Surface) -> Option<DVec3> {
    let (nu, nv) = s.size();
    let pts = s.points();
    let c = [pts[0], pts[nv - 1], pts[(nu - 1) * nv], pts[nu * nv - 1]];
    let (lo, hi) = s.control_bounds();
    let ext = (hi - lo).length();
    if !(ext > 0.0) {
        return None;
    }
    let n = [(1, 2, 0), (1, 3, 0), (2, 3, 0), (1, 3, 2)]
        .iter()
        .map(|&(a, b, o)| (c[a] - c[o]).cross(c[b] - c[o]))
        .max_by(|a, b| a.length().total_cmp(&b.length()))?;
    let len = n.length();
    if !(len > 1e-6 * ext * ext) {
        return None;
    }
    let n = n / len;
    pts.iter()
        .all(|&p| n.dot(p - c[0]).abs() <= 1e-9 * ext)
        .then_some(n)
}

impl<T> Patches<T> {
    /// True if the surface is planar and the ray along `dir()` (unit) is
    /// not within 1e-6 (radians) of its plane: the ray meets it at most
    /// once. `dir` is called only for a planar surface (a converged solve
    /// asks this of every surface, and most are curved).
    #[inline]
    pub fn single_root(&self, dir: impl FnOnce() -> DVec3) -> bool {
        self.plane.is_some_and(|n| n.dot(dir()).abs() > 1e-6)
    }
}

/// Span of `t` among the breakpoints `b` (at least two).
#[inline(always)]
fn span(b: &[f64], t: f64) -> usize {
    let n = b.len() - 1;
    if n == 1 {
        return 0;
    }
    // the last k with b[k] <= t, at most n - 1
    let k = b[1..n].partition_point(|&x| x <= t);
    k.min(n - 1)
}

/// Bernstein basis of degree `D <= 3` at `s` and its derivative in `s`.
#[inline(always)]
fn bernstein<const D: usize>(s: f64) -> ([f64; 4], [f64; 4]) {
    let r = 1.0 - s;
    match D {
        1 => ([r, s, 0.0, 0.0], [-1.0, 1.0, 0.0, 0.0]),
        2 => (
            [r * r, 2.0 * r * s, s * s, 0.0],
            [-2.0 * r, 2.0 * (r - s), 2.0 * s, 0.0],
        ),
        _ => {
            let (r2, s2, rs) = (r * r, s * s, r * s);
            (
                [r2 * r, 3.0 * r2 * s, 3.0 * rs * s, s2 * s],
                [
                    -3.0 * r2,
                    3.0 * (r2 - 2.0 * rs),
                    3.0 * (2.0 * rs - s2),
                    3.0 * s2,
                ],
            )
        }
    }
}

/// The Bézier kernel of degrees `(P, Q)` over a surface's patches.
#[derive(Clone, Copy)]
pub struct Bez<'a, T, const P: usize, const Q: usize>(pub &'a Patches<T>);

impl<T: Ctrl, const P: usize, const Q: usize> Bez<'_, T, P, Q> {
    /// The patch that holds `(u, v)`, its Bernstein bases in u and v and
    /// their derivatives (in `u` and `v`, not in the patch variables).
    #[inline(always)]
    fn basis(&self, u: f64, v: f64) -> (&[Lanes], [[f64; 4]; 4]) {
        let n = self.0;
        let a = span(&n.bu, u);
        let b = span(&n.bv, v);
        let s = (u - n.bu[a]) * n.iu[a];
        let t = (v - n.bv[b]) * n.iv[b];
        let (nu, mut du) = bernstein::<P>(s);
        let (nv, mut dv) = bernstein::<Q>(t);
        for x in du.iter_mut() {
            *x *= n.iu[a];
        }
        for x in dv.iter_mut() {
            *x *= n.iv[b];
        }
        let stride = (P + 1) * (Q + 1);
        let k = (a * (n.bv.len() - 1) + b) * stride;
        (&n.nets[k..k + stride], [nu, du, nv, dv])
    }
}

impl<T: Ctrl, const P: usize, const Q: usize> Eval<T> for Bez<'_, T, P, Q> {
    #[inline(always)]
    fn d1(&self, u: f64, v: f64) -> (T, T, T) {
        let (net, [nu, du, nv, dv]) = self.basis(u, v);
        // The tensor sum lane by lane: per component the same products and
        // sums in the same order as `T`'s own arithmetic (so bit for bit
        // its result).
        let (mut s0, mut s_u, mut s_v) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
        for r in 0..=P {
            let row = &net[r * (Q + 1)..(r + 1) * (Q + 1)];
            let (mut t0, mut t1) = ([0.0f64; 4], [0.0f64; 4]);
            for c in 0..=Q {
                let x = row[c].0;
                for l in 0..4 {
                    t0[l] += x[l] * nv[c];
                    t1[l] += x[l] * dv[c];
                }
            }
            for l in 0..4 {
                s0[l] += t0[l] * nu[r];
                s_u[l] += t0[l] * du[r];
                s_v[l] += t1[l] * nu[r];
            }
        }
        (T::from_lanes(s0), T::from_lanes(s_u), T::from_lanes(s_v))
    }
}

/// The Bézier kernel `Bez` with its tensor sum in 256-bit AVX registers,
/// all four lanes of a control point in one (in the builds measured, LLVM
/// packed the portable sum at most two lanes wide). The same IEEE products
/// and sums in the same order per lane, with no fused multiply-add, so bit
/// for bit [`Bez::d1`]'s result (NaN payloads aside). Built by
/// [`Widen::wide`] only.
#[cfg(target_arch = "x86_64")]
pub struct BezAvx2<'a, T, const P: usize, const Q: usize>(Bez<'a, T, P, Q>);

#[cfg(target_arch = "x86_64")]
impl<'a, T: Ctrl, const P: usize, const Q: usize> Widen<T> for Bez<'a, T, P, Q> {
    type Wide = BezAvx2<'a, T, P, Q>;
    #[inline(always)]
    unsafe fn wide(&self) -> BezAvx2<'a, T, P, Q> {
        BezAvx2(*self)
    }
}

#[cfg(not(target_arch = "x86_64"))]
impl<T: Ctrl, const P: usize, const Q: usize> Widen<T> for Bez<'_, T, P, Q> {
    type Wide = Self;
    #[inline(always)]
    unsafe fn wide(&self) -> Self {
        *self
    }
}

#[cfg(target_arch = "x86_64")]
impl<T: Ctrl, const P: usize, const Q: usize> Eval<T> for BezAvx2<'_, T, P, Q> {
    #[inline(always)]
    fn d1(&self, u: f64, v: f64) -> (T, T, T) {
        let (net, b) = self.0.basis(u, v);
        // SAFETY: a `BezAvx2` is made only by `Widen::wide`, whose
        // contract is that the CPU supports AVX2.
        let [s0, s_u, s_v] = unsafe { tensor_avx2::<P, Q>(net, &b) };
        (T::from_lanes(s0), T::from_lanes(s_u), T::from_lanes(s_v))
    }
}

/// [`Bez::d1`]'s tensor sum of the `(P + 1) x (Q + 1)` points `net` with
/// the bases `[nu, du, nv, dv]`, four lanes per instruction.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn tensor_avx2<const P: usize, const Q: usize>(
    net: &[Lanes],
    b: &[[f64; 4]; 4],
) -> [[f64; 4]; 3] {
    use std::arch::x86_64::*;
    let [nu, du, nv, dv] = b;
    let z = _mm256_setzero_pd();
    let (mut s0, mut s_u, mut s_v) = (z, z, z);
    for r in 0..=P {
        let (mut t0, mut t1) = (z, z);
        for c in 0..=Q {
            // SAFETY: the checked index yields a whole `Lanes`: four f64
            // at a 32-byte aligned address (asserted above), what an
            // aligned 256-bit load reads.
            let x = unsafe { _mm256_load_pd(net[r * (Q + 1) + c].0.as_ptr()) };
            t0 = _mm256_add_pd(t0, _mm256_mul_pd(x, _mm256_set1_pd(nv[c])));
            t1 = _mm256_add_pd(t1, _mm256_mul_pd(x, _mm256_set1_pd(dv[c])));
        }
        s0 = _mm256_add_pd(s0, _mm256_mul_pd(t0, _mm256_set1_pd(nu[r])));
        s_u = _mm256_add_pd(s_u, _mm256_mul_pd(t0, _mm256_set1_pd(du[r])));
        s_v = _mm256_add_pd(s_v, _mm256_mul_pd(t1, _mm256_set1_pd(nu[r])));
    }
    let mut out = [[0.0f64; 4]; 3];
    // SAFETY: each destination is four f64 (unaligned stores).
    unsafe {
        _mm256_storeu_pd(out[0].as_mut_ptr(), s0);
        _mm256_storeu_pd(out[1].as_mut_ptr(), s_u);
        _mm256_storeu_pd(out[2].as_mut_ptr(), s_v);
    }
    out
}

/// Call `$f` with the evaluator of net `$net` (a `&Patches<T>` or
/// `None`, with the fallback `Spline { s: $s, net: $spline }`),
/// monomorphised on its degrees.
#[macro_export]
macro_rules! with_kernel {
    ($kern:expr, $s:expr, $spline:expr, |$e:ident| $body:expr) => {{
        use $crate::intersect::newton::kernel::{Bez, Spline};
        match $kern {
            Some(k) => match (k.p, k.q) {
                (1, 1) => {
                    let $e = &Bez::<_, 1, 1>(k);
                    $body
                }
                (1, 2) => {
                    let $e = &Bez::<_, 1, 2>(k);
                    $body
                }
                (1, 3) => {
                    let $e = &Bez::<_, 1, 3>(k);
                    $body
                }
                (2, 1) => {
                    let $e = &Bez::<_, 2, 1>(k);
                    $body
                }
                (2, 2) => {
                    let $e = &Bez::<_, 2, 2>(k);
                    $body
                }
                (2, 3) => {
                    let $e = &Bez::<_, 2, 3>(k);
                    $body
                }
                (3, 1) => {
                    let $e = &Bez::<_, 3, 1>(k);
                    $body
                }
                (3, 2) => {
                    let $e = &Bez::<_, 3, 2>(k);
                    $body
                }
                _ => {
                    let $e = &Bez::<_, 3, 3>(k);
                    $body
                }
            },
            None => {
                let $e = &Spline {
                    s: $s,
                    net: $spline,
                };
                $body
            }
        }
    }};
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bicubic x biquadratic surface with interior knots (one double),
    /// rational or with its weights dropped.
    fn net_3x2(rational: bool) -> Surface {
        let (nu, nv) = (7, 5);
        let mut pts = Vec::new();
        let mut w = Vec::new();
        for i in 0..nu {
            for j in 0..nv {
                let (x, y) = (i as f64, j as f64);
                pts.push(DVec3::new(
                    x,
                    y,
                    (x * 1.3).sin() + (y * 0.7).cos() * x + 4.0,
                ));
                w.push(1.0 + 0.5 * ((i * 7 + j * 3) % 5) as f64);
            }
        }
        let ku = vec![0., 0., 0., 0., 0.2, 0.5, 0.5, 1., 1., 1., 1.];
        let kv = vec![0., 0., 0., 0.4, 0.7, 1., 1., 1.];
        Surface::try_new(pts, nu, nv, ku, kv, 3, 2, rational.then_some(w)).unwrap()
    }

    /// The Bézier kernel reproduces the B-spline net's value and
    /// derivatives to rounding, including at the breakpoints.
    #[test]
    fn bezier_kernel_matches_the_spline_net() {
        for rational in [false, true] {
            let s = net_3x2(rational);
            let h: Vec<DVec4> = if rational {
                s.homogeneous().to_vec()
            } else {
                s.points().iter().map(|p| p.extend(1.0)).collect()
            };
            let k = Patches::rational(&s, true).unwrap();
            let e = Bez::<DVec4, 3, 2>(&k);
            let sp = Spline { s: &s, net: &h[..] };
            for &u in &[0.0, 0.1, 0.2, 0.35, 0.5, 0.77, 1.0] {
                for &v in &[0.0, 0.3, 0.4, 0.7, 0.9, 1.0] {
                    let (a0, a1, a2) = e.d1(u, v);
                    let (b0, b1, b2) = sp.d1(u, v);
                    // two evaluation orders of the same polynomials: rounding only
                    assert!((a0 - b0).length() < 1e-11, "{u} {v}");
                    assert!((a1 - b1).length() < 1e-9, "{u} {v}");
                    assert!((a2 - b2).length() < 1e-9, "{u} {v}");
                }
            }
        }
    }

    /// The AVX2 twin of the Bézier kernel gives bit for bit its values
    /// (the same products and sums per lane), polynomial (`DVec3`, its
    /// fourth lane padding) and rational, at breakpoints and inside
    /// patches.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_kernel_is_bitwise_the_portable_one() {
        if !std::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: the twin is never used here, nothing to compare");
            return;
        }
        let bits =
            |t: (DVec4, DVec4, DVec4)| [t.0, t.1, t.2].map(|x| x.to_array().map(f64::to_bits));
        let bits3 =
            |t: (DVec3, DVec3, DVec3)| [t.0, t.1, t.2].map(|x| x.to_array().map(f64::to_bits));
        for rational in [false, true] {
            let s = net_3x2(rational);
            let k = Patches::rational(&s, true).unwrap();
            let e = Bez::<DVec4, 3, 2>(&k);
            // SAFETY: AVX2 was detected above.
            let wide = unsafe { e.wide() };
            let k3 = Patches::poly(&s, true).unwrap();
            let e3 = Bez::<DVec3, 3, 2>(&k3);
            // SAFETY: as above.
            let wide3 = unsafe { e3.wide() };
            for a in 0..=40 {
                for b in 0..=40 {
                    let (u, v) = (a as f64 / 40.0, b as f64 / 40.0);
                    assert_eq!(bits(e.d1(u, v)), bits(wide.d1(u, v)), "{u} {v}");
                    assert_eq!(bits3(e3.d1(u, v)), bits3(wide3.d1(u, v)), "{u} {v}");
                }
            }
        }
    }

    #[test]
    fn span_search_matches_half_open_spans() {
        let b = [0.0, 0.25, 0.5, 1.0];
        assert_eq!(span(&b, 0.0), 0);
        assert_eq!(span(&b, 0.25), 1);
        assert_eq!(span(&b, 0.49), 1);
        assert_eq!(span(&b, 0.5), 2);
        assert_eq!(span(&b, 1.0), 2);
        assert_eq!(span(&[0.0, 1.0], 1.0), 0);
    }
}
