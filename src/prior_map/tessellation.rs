//! Tessellation of the camera-space surfaces per knot span, with a density
//! from the projected second differences, and projection of the triangles
//! into the image (near-plane clipping).

use super::{MAX_LEAVES, MAX_SEG, MAX_SPLITS, TARGET_ERR_PX};
use crate::geometry::surface::{BasisAt, Surface};
use glam::DVec3;

#[derive(Clone, Copy)]
pub(super) struct Vert {
    pub(super) p: DVec3,
    pub(super) u: f64,
    pub(super) v: f64,
}

/// A projected triangle ready for rasterization. Attributes are stored
/// pre-divided for perspective-correct interpolation: `a = 1/z`,
/// `(au, av, az) = (u/z, v/z, 1)` for perspective, `a = 1`,
/// `(au, av, az) = (u, v, z)` for orthographic.
#[derive(Clone, Copy)]
pub(super) struct ScreenTri {
    pub(super) x: [f64; 3],
    pub(super) y: [f64; 3],
    pub(super) a: [f64; 3],
    pub(super) au: [f64; 3],
    pub(super) av: [f64; 3],
    pub(super) az: [f64; 3],
    pub(super) surf: i32,
    pub(super) orient: i8,
    /// The span's standard-form maps: (u, v) are interpolated in their
    /// uniform variables (in which the triangle is close to the surface)
    /// and mapped back per fragment.
    pub(super) rp: [Reparam; 2],
    /// The pixels whose centres its bounding box holds, in image
    /// coordinates: columns `bb[0]..=bb[1]`, rows `bb[2]..=bb[3]` (empty
    /// if a bound is below its start).
    pub(super) bb: [i32; 4],
}

impl ScreenTri {
    /// [`ScreenTri::bb`] of the vertices `x`, `y`.
    pub(super) fn pixel_bounds(x: &[f64; 3], y: &[f64; 3]) -> [i32; 4] {
        let minx = x[0].min(x[1]).min(x[2]);
        let maxx = x[0].max(x[1]).max(x[2]);
        let miny = y[0].min(y[1]).min(y[2]);
        let maxy = y[0].max(y[1]).max(y[2]);
        // saturating casts: the image is far smaller than i32's range
        [
            (minx - 0.5).ceil() as i32,
            (maxx - 0.5).floor() as i32,
            (miny - 0.5).ceil() as i32,
            (maxy - 0.5).floor() as i32,
        ]
    }

    /// The columns and rows `[j0, j1, i0, i1]` (inclusive) of the pixels of
    /// a `w` x `h` image whose centres the bounds `bb`
    /// ([`ScreenTri::pixel_bounds`]) hold; `None` if there are none (the
    /// triangle covers no pixel of the image, so it is never rasterized).
    pub(super) fn in_image(bb: [i32; 4], w: usize, h: usize) -> Option<[usize; 4]> {
        let [j0, j1, i0, i1] = bb.map(i64::from);
        let (j0, j1) = (j0.max(0), j1.min(w as i64 - 1));
        let (i0, i1) = (i0.max(0), i1.min(h as i64 - 1));
        (j0 <= j1 && i0 <= i1).then(|| [j0, j1, i0, i1].map(|x| x as usize))
    }
}

/// Everything the tessellator needs of the camera.
#[derive(Clone, Copy)]
pub(super) struct View {
    pub(super) persp: bool,
    pub(super) ex: f64,
    pub(super) ey: f64,
    pub(super) w: f64,
    pub(super) h: f64,
    /// Clip plane depth.
    pub(super) zn: f64,
    pub(super) far: f64,
    /// Frustum widening for culling (projection-plane units).
    pub(super) pad: f64,
}

impl View {
    #[inline]
    pub(super) fn screen(&self, p: DVec3) -> (f64, f64) {
        let (x, y) = if self.persp {
            (p.x / p.z, p.y / p.z)
        } else {
            (p.x, p.y)
        };
        (
            (x / self.ex + 1.0) * 0.5 * self.w,
            (1.0 - y / self.ey) * 0.5 * self.h,
        )
    }

    /// True if the points are all outside one plane of the (widened) frustum.
    pub(super) fn culled(&self, pts: impl Iterator<Item = DVec3> + Clone) -> bool {
        let all = |f: &dyn Fn(DVec3) -> bool| pts.clone().all(f);
        if all(&|p| p.z < self.zn) || all(&|p| p.z > self.far) {
            return true;
        }
        let (ex, ey) = (self.ex + self.pad, self.ey + self.pad);
        if self.persp {
            all(&|p| p.x > ex * p.z)
                || all(&|p| p.x < -ex * p.z)
                || all(&|p| p.y > ey * p.z)
                || all(&|p| p.y < -ey * p.z)
        } else {
            all(&|p| p.x > ex) || all(&|p| p.x < -ex) || all(&|p| p.y > ey) || all(&|p| p.y < -ey)
        }
    }
}

/// Distinct knot spans `(span index, t0, t1)` of a knot vector's domain.
pub(super) fn spans(knots: &[f64], p: usize, n: usize) -> Vec<(usize, f64, f64)> {
    (p..n)
        .filter(|&i| knots[i] < knots[i + 1])
        .map(|i| (i, knots[i], knots[i + 1]))
        .collect()
}

pub(super) struct SpanJob {
    pub(super) surf: usize,
    pub(super) su: (usize, f64, f64),
    pub(super) sv: (usize, f64, f64),
}

/// Result of tessellating one span rectangle.
pub(super) struct SpanTris {
    pub(super) tris: Vec<ScreenTri>,
    pub(super) err: f64,
    pub(super) culled: bool,
    /// For a span in view that kept no triangle (none of its triangles
    /// holds a pixel centre: a surface smaller than the pixel spacing, or
    /// a sliver between rows of centres), the bounding box
    /// `[x0, x1, y0, y1]` of its vertices' images (pixel coordinates).
    pub(super) orphan: Option<[f64; 4]>,
}

/// Where a span's tessellation places its vertices: `t = a + (b - a) *
/// phi(x)` for `x` uniform in [0, 1], with the Moebius map
/// `phi(x) = rho x / ((1 - x) + rho x)`.
///
/// A rational span whose end weights differ by a large factor (weights
/// `w_i c^i`, a Moebius reparametrisation of the same shape) crowds the
/// whole surface into a tiny part of the span, where a uniform grid cannot
/// see it. Substituting `t = phi(x)` turns a rational Bezier segment's
/// weights `w_i` into `w_i rho^i`; `rho = (W(a) / W(b))^(1/p)` (`W` the
/// denominator at the span ends, the end weights of the span's Bezier form)
/// makes the end weights equal: the standard form, in which the segment is
/// evenly parametrised (Farin, *NURBS*, ch. 13). The shape is unchanged; only
/// where the vertices go changes, and they carry their exact parameters.
/// Polynomial surfaces and equal end weights give `rho = 1`, the identity.
#[derive(Clone, Copy, Debug)]
pub(super) struct Reparam {
    pub(super) a: f64,
    pub(super) b: f64,
    pub(super) rho: f64,
}

impl Reparam {
    pub(super) fn identity(a: f64, b: f64) -> Self {
        Reparam { a, b, rho: 1.0 }
    }

    /// From the denominators at the span's two ends (geometric means over
    /// the other direction's ends), for degree `p`.
    pub(super) fn from_weights(a: f64, b: f64, w_a: f64, w_b: f64, p: usize) -> Self {
        let rho = (w_a / w_b).powf(1.0 / p.max(1) as f64);
        // Ratios near 1 gain nothing; non-finite ones (never for valid
        // weights) fall back to the identity.
        if rho.is_finite() && rho > 0.0 && (rho.ln()).abs() > 0.05 {
            Reparam { a, b, rho }
        } else {
            Self::identity(a, b)
        }
    }

    /// The parameter at `x` in [0, 1] (exactly `a` and `b` at the ends).
    #[inline]
    pub(super) fn at(&self, x: f64) -> f64 {
        if x <= 0.0 {
            return self.a;
        }
        if x >= 1.0 {
            return self.b;
        }
        let f = if self.rho == 1.0 {
            x
        } else {
            self.rho * x / ((1.0 - x) + self.rho * x)
        };
        self.a + (self.b - self.a) * f
    }

    /// Inverse of [`Reparam::at`].
    #[inline]
    pub(super) fn inv(&self, t: f64) -> f64 {
        let f = ((t - self.a) / (self.b - self.a)).clamp(0.0, 1.0);
        if self.rho == 1.0 {
            f
        } else {
            f / (self.rho + f * (1.0 - self.rho))
        }
    }

    /// The variable interpolated across a triangle: the parameter itself for
    /// the identity (no rounding added), else the uniform variable.
    #[inline]
    pub(super) fn enc(&self, t: f64) -> f64 {
        if self.rho == 1.0 {
            t
        } else {
            self.inv(t)
        }
    }

    /// Inverse of [`Reparam::enc`].
    #[inline]
    pub(super) fn dec(&self, x: f64) -> f64 {
        if self.rho == 1.0 {
            x
        } else {
            self.at(x)
        }
    }

    /// The parameter halfway between `t0` and `t1` in the uniform variable.
    #[inline]
    pub(super) fn mid(&self, t0: f64, t1: f64) -> f64 {
        if self.rho == 1.0 {
            0.5 * (t0 + t1)
        } else {
            self.at(0.5 * (self.inv(t0) + self.inv(t1)))
        }
    }
}

/// The standard-form maps of one span rectangle (identities for polynomial
/// surfaces).
pub(super) fn span_reparam(s: &Surface, u0: f64, u1: f64, v0: f64, v1: f64) -> (Reparam, Reparam) {
    if !s.needs_weights() {
        return (Reparam::identity(u0, u1), Reparam::identity(v0, v1));
    }
    let (p, q) = s.degree();
    let net = s.homogeneous();
    let w = |u: f64, v: f64| s.net_d1(net, u, v).0.w;
    let (w00, w10, w01, w11) = (w(u0, v0), w(u1, v0), w(u0, v1), w(u1, v1));
    (
        Reparam::from_weights(u0, u1, (w00 * w01).sqrt(), (w10 * w11).sqrt(), p),
        Reparam::from_weights(v0, v1, (w00 * w10).sqrt(), (w01 * w11).sqrt(), q),
    )
}

pub(super) fn tessellate_span(s: &Surface, id: i32, job: &SpanJob, view: &View) -> SpanTris {
    let (p, q) = s.degree();
    let (_, nv) = s.size();
    let (isu, u0, u1) = job.su;
    let (isv, v0, v1) = job.sv;
    let pts = s.points();
    let sub = (isu - p..=isu).flat_map(move |a| (isv - q..=isv).map(move |b| pts[a * nv + b]));
    if view.culled(sub) {
        return SpanTris {
            tris: Vec::new(),
            err: 0.0,
            culled: true,
            orphan: None,
        };
    }
    let (ru, rv) = span_reparam(s, u0, u1, v0, v1);
    // Density from sampled second differences of the projected surface.
    let m = (p.max(q) + 1).clamp(4, 8);
    let mut grid = [[(0.0f64, 0.0f64); 9]; 9];
    let mut crosses_near = false;
    let bv: Vec<BasisAt> = (0..=m)
        .map(|b| s.basis_v(rv.at(b as f64 / m as f64)))
        .collect();
    for (a, row) in grid.iter_mut().enumerate().take(m + 1) {
        let bu = s.basis_u(ru.at(a as f64 / m as f64));
        for (b, g) in row.iter_mut().enumerate().take(m + 1) {
            let c = s.point_at(&bu, &bv[b]);
            if !(c.z > view.zn) {
                crosses_near = true;
            }
            *g = view.screen(c);
        }
    }
    let (nu, nvs, err) = if crosses_near {
        // Projected curvature is unbounded near the eye plane: use a fixed
        // fine density; the clipped part is never seen anyway.
        (16, 16, 0.0)
    } else {
        let d2 = |a: (f64, f64), b: (f64, f64), c: (f64, f64)| {
            (a.0 - 2.0 * b.0 + c.0).hypot(a.1 - 2.0 * b.1 + c.1)
        };
        let (mut du2, mut dv2, mut duv) = (0.0f64, 0.0f64, 0.0f64);
        for a in 0..=m {
            for b in 0..=m {
                if a >= 1 && a < m {
                    du2 = du2.max(d2(grid[a - 1][b], grid[a][b], grid[a + 1][b]));
                }
                if b >= 1 && b < m {
                    dv2 = dv2.max(d2(grid[a][b - 1], grid[a][b], grid[a][b + 1]));
                }
                if a < m && b < m {
                    let (g00, g10, g01, g11) = (
                        grid[a][b],
                        grid[a + 1][b],
                        grid[a][b + 1],
                        grid[a + 1][b + 1],
                    );
                    duv = duv
                        .max((g00.0 - g10.0 - g01.0 + g11.0).hypot(g00.1 - g10.1 - g01.1 + g11.1));
                }
            }
        }
        // Differences of a grid of step 1/m: second derivative ~ diff * m^2.
        let mm = (m * m) as f64;
        let (du2, dv2, duv) = (du2 * mm, dv2 * mm, duv * mm);
        let seg = |d: f64| {
            let n = (d / (8.0 * TARGET_ERR_PX)).sqrt().ceil();
            if n.is_finite() {
                (n as usize).clamp(1, MAX_SEG)
            } else {
                MAX_SEG
            }
        };
        // Half the budget for each direction's own curvature, the twist
        // term shared between them.
        let nu = seg(2.0 * (du2 + duv));
        let nv = seg(2.0 * (dv2 + duv));
        let (fu, fv) = (nu as f64, nv as f64);
        let err = du2 / (8.0 * fu * fu) + dv2 / (8.0 * fv * fv) + duv / (4.0 * fu * fv);
        (nu, nv, err)
    };
    // The grid's vertices and, for the adaptive test of each cell (see
    // [`split_cell`]), the midpoints of its edges and its centre: with
    // `fine`, row 2a holds u_a and row 2a + 1 the cell's midpoint
    // `mid(u_a, u_a+1)` (columns likewise), so that neighbouring cells
    // share their edge midpoints and every row and column shares its basis
    // functions. Bit for bit the points `split_cell` evaluates itself.
    let fine = !crosses_near;
    let us = grid_params(&ru, nu, fine);
    let vs = grid_params(&rv, nvs, fine);
    let bv: Vec<BasisAt> = vs.iter().map(|&v| s.basis_v(v)).collect();
    let nc = vs.len();
    let mut verts = Vec::with_capacity(us.len() * nc);
    for &u in &us {
        let bu = s.basis_u(u);
        for (&v, bv) in vs.iter().zip(&bv) {
            verts.push(Vert {
                p: s.point_at(&bu, bv),
                u,
                v,
            });
        }
    }
    let mut tris = Vec::with_capacity(2 * nu * nvs);
    let at = |a: usize, b: usize| verts[a * nc + b];
    let mut ad = Adapt {
        leaves: 0,
        refined: false,
        worst: 0.0,
    };
    for a in 0..nu {
        for b in 0..nvs {
            if crosses_near {
                let c = [at(a, b), at(a + 1, b), at(a, b + 1), at(a + 1, b + 1)];
                emit(&[c[0], c[1], c[3]], id, view, (&ru, &rv), &mut tris);
                emit(&[c[0], c[3], c[2]], id, view, (&ru, &rv), &mut tris);
            } else {
                let (i, j) = (2 * a, 2 * b);
                let c = [at(i, j), at(i + 2, j), at(i, j + 2), at(i + 2, j + 2)];
                // (um, v0), (um, v1), (u0, vm), (u1, vm), (um, vm)
                let e = [
                    at(i + 1, j),
                    at(i + 1, j + 2),
                    at(i, j + 1),
                    at(i + 2, j + 1),
                    at(i + 1, j + 1),
                ];
                split_with(s, id, view, (&ru, &rv), c, e, 0, &mut ad, &mut tris);
            }
        }
    }
    // Where the uniform estimate was proven wrong by measurement (a cell
    // had to be split), the span's error is the measured one of its leaves
    // (at least the target: the measurement samples 5 points per cell).
    let err = if ad.refined {
        ad.worst.max(TARGET_ERR_PX)
    } else {
        err
    };
    // No pixel centre shows the span: the map has no layer of it anywhere
    // (the render then certifies the pixels about its image, see
    // `Geometry::orphan_mask`).
    let orphan = (tris.is_empty() && !crosses_near).then(|| {
        verts.iter().fold(
            [
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ],
            |r, v| {
                let (x, y) = view.screen(v.p);
                [r[0].min(x), r[1].max(x), r[2].min(y), r[3].max(y)]
            },
        )
    });
    SpanTris {
        tris,
        err,
        culled: false,
        orphan,
    }
}

/// State of the adaptive refinement of one span.
pub(super) struct Adapt {
    pub(super) leaves: usize,
    pub(super) refined: bool,
    /// Largest measured deviation (pixels) of an emitted leaf.
    pub(super) worst: f64,
}

/// Emit one grid cell (corners `c` = (u0,v0), (u1,v0), (u0,v1), (u1,v1)),
/// split first where the uniform density estimate was wrong.
///
/// The estimate samples the span on a uniform grid, which cannot see a
/// parametrisation crowded into a tiny part of the span (rational surfaces
/// with Moebius-like weights, e.g. neighbouring weight ratios of 1e3..1e6:
/// the whole surface can sit within 1e-6 of one end). Here the surface is
/// evaluated at the midpoints of the cell's u and v edges and its centre;
/// if one projects farther than [`TARGET_ERR_PX`] from the midpoint of the
/// projected corners, the cell is halved across the direction that
/// deviates more (both if both do), up to [`MAX_SPLITS`] levels and
/// [`MAX_LEAVES`] leaves per span. Split cells leave T-junctions: their
/// sub-pixel cracks are covered by the silhouette margin, like any other
/// map gap. Deterministic (no data-dependent parallelism).
#[allow(clippy::too_many_arguments)]
pub(super) fn split_cell(
    s: &Surface,
    id: i32,
    view: &View,
    rp: (&Reparam, &Reparam),
    c: [Vert; 4],
    depth: u32,
    ad: &mut Adapt,
    out: &mut Vec<ScreenTri>,
) {
    let (u0, u1, v0, v1) = (c[0].u, c[1].u, c[0].v, c[2].v);
    let (um, vm) = (rp.0.mid(u0, u1), rp.1.mid(v0, v1));
    let vert = |u: f64, v: f64| Vert {
        p: s.point(u, v),
        u,
        v,
    };
    let e = [
        vert(um, v0),
        vert(um, v1),
        vert(u0, vm),
        vert(u1, vm),
        vert(um, vm),
    ];
    split_with(s, id, view, rp, c, e, depth, ad, out);
}

/// The parameters of a span's `n` uniform segments in `r`'s variable
/// (`n + 1` values), with each segment's midpoint ([`Reparam::mid`])
/// between its ends if `mids` (`2 n + 1` values).
fn grid_params(r: &Reparam, n: usize, mids: bool) -> Vec<f64> {
    let t: Vec<f64> = (0..=n).map(|a| r.at(a as f64 / n as f64)).collect();
    if !mids {
        return t;
    }
    let mut out = Vec::with_capacity(2 * n + 1);
    for w in t.windows(2) {
        out.push(w[0]);
        out.push(r.mid(w[0], w[1]));
    }
    out.push(t[n]);
    out
}

/// [`split_cell`] with the cell's edge midpoints and centre `e` =
/// (um, v0), (um, v1), (u0, vm), (u1, vm), (um, vm) already evaluated.
#[allow(clippy::too_many_arguments)]
fn split_with(
    s: &Surface,
    id: i32,
    view: &View,
    rp: (&Reparam, &Reparam),
    c: [Vert; 4],
    e: [Vert; 5],
    depth: u32,
    ad: &mut Adapt,
    out: &mut Vec<ScreenTri>,
) {
    let sc = |v: &Vert| view.screen(v.p);
    let dev = |m: &Vert, a: &Vert, b: &Vert| {
        let (pm, pa, pb) = (sc(m), sc(a), sc(b));
        (pm.0 - 0.5 * (pa.0 + pb.0)).hypot(pm.1 - 0.5 * (pa.1 + pb.1))
    };
    let (u0, u1, v0, v1) = (c[0].u, c[1].u, c[0].v, c[2].v);
    let (um, vm) = (e[0].u, e[2].v);
    let [eu0, eu1, ev0, ev1, mid] = e;
    let all_front = [&eu0, &eu1, &ev0, &ev1, &mid]
        .iter()
        .all(|v| v.p.z > view.zn)
        && c.iter().all(|v| v.p.z > view.zn);
    let (du, dv, dc) = if all_front {
        let du = dev(&eu0, &c[0], &c[1]).max(dev(&eu1, &c[2], &c[3]));
        let dv = dev(&ev0, &c[0], &c[2]).max(dev(&ev1, &c[1], &c[3]));
        let dc = dev(&mid, &c[0], &c[3]).max(dev(&mid, &c[1], &c[2]));
        (du, dv, dc)
    } else {
        (0.0, 0.0, 0.0)
    };
    // Split across the direction(s) whose edges deviate; a deviation of the
    // centre alone (twist) splits both. Splitting only where needed keeps
    // a parametrisation crowded in one direction from refining the other.
    let ok_u = um > u0 && um < u1;
    let ok_v = vm > v0 && vm < v1;
    let mut need_u = du.is_finite() && du > TARGET_ERR_PX && ok_u;
    let mut need_v = dv.is_finite() && dv > TARGET_ERR_PX && ok_v;
    if !need_u && !need_v && dc.is_finite() && dc > TARGET_ERR_PX {
        need_u = ok_u;
        need_v = ok_v;
    }
    if (need_u || need_v) && depth < MAX_SPLITS && ad.leaves < MAX_LEAVES {
        ad.refined = true;
        let (split_u, split_v) = (need_u, need_v);
        if split_u && split_v {
            split_cell(s, id, view, rp, [c[0], eu0, ev0, mid], depth + 1, ad, out);
            split_cell(s, id, view, rp, [eu0, c[1], mid, ev1], depth + 1, ad, out);
            split_cell(s, id, view, rp, [ev0, mid, c[2], eu1], depth + 1, ad, out);
            split_cell(s, id, view, rp, [mid, ev1, eu1, c[3]], depth + 1, ad, out);
        } else if split_u {
            split_cell(s, id, view, rp, [c[0], eu0, c[2], eu1], depth + 1, ad, out);
            split_cell(s, id, view, rp, [eu0, c[1], eu1, c[3]], depth + 1, ad, out);
        } else {
            split_cell(s, id, view, rp, [c[0], c[1], ev0, ev1], depth + 1, ad, out);
            split_cell(s, id, view, rp, [ev0, ev1, c[2], c[3]], depth + 1, ad, out);
        }
        return;
    }
    ad.leaves += 1;
    if du.is_finite() && dv.is_finite() && dc.is_finite() {
        ad.worst = ad.worst.max(du).max(dv).max(dc);
    }
    emit(&[c[0], c[1], c[3]], id, view, rp, out);
    emit(&[c[0], c[3], c[2]], id, view, rp, out);
}

pub(super) fn lerp(a: Vert, b: Vert, t: f64) -> Vert {
    Vert {
        p: a.p + (b.p - a.p) * t,
        u: a.u + (b.u - a.u) * t,
        v: a.v + (b.v - a.v) * t,
    }
}

/// Clip a camera-space triangle at `z >= zn` and emit its projection.
pub(super) fn emit(
    t: &[Vert; 3],
    id: i32,
    view: &View,
    rp: (&Reparam, &Reparam),
    out: &mut Vec<ScreenTri>,
) {
    let inside = |v: &Vert| v.p.z >= view.zn;
    let n_in = t.iter().filter(|v| inside(v)).count();
    if n_in == 0 {
        return;
    }
    if n_in == 3 {
        project(t, id, view, rp, out);
        return;
    }
    // Sutherland-Hodgman against one plane: at most 4 vertices.
    let mut poly = [t[0]; 4];
    let mut k = 0;
    for i in 0..3 {
        let (a, b) = (t[i], t[(i + 1) % 3]);
        if inside(&a) {
            poly[k] = a;
            k += 1;
        }
        if inside(&a) != inside(&b) {
            let s = (view.zn - a.p.z) / (b.p.z - a.p.z);
            let mut c = lerp(a, b, s);
            c.p.z = view.zn;
            poly[k] = c;
            k += 1;
        }
    }
    for i in 1..k - 1 {
        project(&[poly[0], poly[i], poly[i + 1]], id, view, rp, out);
    }
}

pub(super) fn project(
    t: &[Vert; 3],
    id: i32,
    view: &View,
    rp: (&Reparam, &Reparam),
    out: &mut Vec<ScreenTri>,
) {
    let (mut x, mut y) = ([0.0; 3], [0.0; 3]);
    for (k, v) in t.iter().enumerate() {
        (x[k], y[k]) = view.screen(v.p);
    }
    // A triangle that covers no pixel of the image would never be
    // rasterized (nor binned), so it is not kept (most triangles of a
    // surface tessellated finer than its pixels).
    let bb = ScreenTri::pixel_bounds(&x, &y);
    if ScreenTri::in_image(bb, view.w as usize, view.h as usize).is_none() {
        return;
    }
    let area = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]);
    if !(area.abs() > 0.0) || !area.is_finite() {
        return;
    }
    let mut st = ScreenTri {
        x,
        y,
        a: [0.0; 3],
        au: [0.0; 3],
        av: [0.0; 3],
        az: [0.0; 3],
        surf: id,
        // Triangles come in the (u, v) orientation of the domain.
        orient: if area > 0.0 { 1 } else { -1 },
        rp: [*rp.0, *rp.1],
        bb,
    };
    for (k, v) in t.iter().enumerate() {
        let (eu, ev) = (rp.0.enc(v.u), rp.1.enc(v.v));
        if view.persp {
            let iz = 1.0 / v.p.z;
            st.a[k] = iz;
            st.au[k] = eu * iz;
            st.av[k] = ev * iz;
            st.az[k] = 1.0;
        } else {
            st.a[k] = 1.0;
            st.au[k] = eu;
            st.av[k] = ev;
            st.az[k] = v.p.z;
        }
    }
    if area < 0.0 {
        // Make the orientation positive so that shared edges run opposite ways.
        st.x.swap(1, 2);
        st.y.swap(1, 2);
        st.a.swap(1, 2);
        st.au.swap(1, 2);
        st.av.swap(1, 2);
        st.az.swap(1, 2);
    }
    out.push(st);
}
