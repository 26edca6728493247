//! Stage 2 of Sisojevs & Glazs: Newton's method in the projection plane.
//!
//! The net is the camera-space net of a surface (control points mapped by
//! `Camera::to_camera`). Its projected homogeneous coordinates are
//! `(x, y, w) = sum w_ij (Pc.x, Pc.y, Pc.z) N N` (perspective: the depth is
//! the projected weight) or `sum w_ij (Pc.x, Pc.y, 1) N N` (orthographic).
//! A polynomial net is `DVec3` (no weight arithmetic at all), a rational
//! one is `DVec4` `(w Pc, w)`; [`ProjCtrl`] reads `(x, y, w)` off either.
//!
//! Two systems ([`Solver`]):
//! * [`Solver::Cramer`]: the paper's 3x3 homogeneous system (eq. 24) solved
//!   by Cramer's rule (eqs. 19-22). Rows are scaled to unit max-norm first
//!   (the solution is invariant under row scaling; scaling keeps the
//!   determinants in range and the singularity test meaningful).
//! * [`Solver::Newton2x2`]: the non-homogeneous Newton on `S_proj - R`, with
//!   the paper's derivatives `dSx/du = (x_u - Sx w_u) / w` (eqs. 15-18).
//!
//! Iterations evaluate at the new (u, v) with a span search
//! (`Surface::net_d1`), so they cross knot-span borders freely.
//!
//! Robustness policy:
//! * Step limiting: a step longer than [`MAX_STEP`] of the domain (in either
//!   direction, relative to its width) is scaled down to that length
//!   (damping of wild jumps at grazing angles, where the determinant is
//!   nearly singular).
//! * Domain: an iterate outside the domain is clamped onto its boundary; if
//!   the next step from the boundary leaves the domain again, the root lies
//!   outside and the candidate fails as `LeftDomain`.
//! * Singular or non-finite systems fail as `Diverged`; so does a residual
//!   above [`DIVERGED_PX`].
//! * Convergence: the projection-plane residual `|S_proj - (Xr, Yr)|` in
//!   pixels is `<= tol_px`, or the step has stalled at machine precision
//!   with a residual below [`STALL_ACCEPT_PX`].
//! * Acceptance: `w > 0` and depth `>= near` (else `BehindEye`), `t <= far`
//!   (else `BeyondFar`).

use super::kernel::Eval;
use super::{cramer2, det3, wrap_or_clamp, Solve, Solver};
use crate::geometry::surface::{Ctrl, Surface};
use crate::intersect::accept::range_status;
use crate::intersect::hit::Status;
use glam::{DVec3, DVec4};

/// Longest step, as a fraction of the domain width in u or v.
pub const MAX_STEP: f64 = 0.25;
/// Residual (pixels) above which the iteration is declared divergent.
pub const DIVERGED_PX: f64 = 1e9;
/// Largest residual (pixels) accepted when the step stalls at machine precision.
pub const STALL_ACCEPT_PX: f64 = 1e-4;

/// Projected homogeneous coordinates of a camera-space net value.
pub trait ProjCtrl: Ctrl {
    /// `(x, y, w)` of a value (`is_value`) or of a derivative.
    fn xyw<const PERSP: bool>(self, is_value: bool) -> DVec3;
    /// Camera depth of a value.
    fn depth(self) -> f64;
}

impl ProjCtrl for DVec3 {
    #[inline(always)]
    fn xyw<const PERSP: bool>(self, is_value: bool) -> DVec3 {
        if PERSP {
            self
        } else {
            // w = sum 1 * N N = 1: derivatives of w vanish.
            DVec3::new(self.x, self.y, if is_value { 1.0 } else { 0.0 })
        }
    }
    #[inline(always)]
    fn depth(self) -> f64 {
        self.z
    }
}

impl ProjCtrl for DVec4 {
    #[inline(always)]
    fn xyw<const PERSP: bool>(self, _is_value: bool) -> DVec3 {
        if PERSP {
            self.truncate()
        } else {
            DVec3::new(self.x, self.y, self.w)
        }
    }
    #[inline(always)]
    fn depth(self) -> f64 {
        self.z / self.w
    }
}

/// Closed directions of a surface: an iterate leaving the domain across a
/// seam re-enters from the other side instead of being clamped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Wrap {
    pub u: bool,
    pub v: bool,
}

impl Wrap {
    /// Detect closed directions: clamped knots and coinciding boundary
    /// rows (points and weights, to 1e-12 of the net's extent).
    pub fn detect(s: &Surface) -> Wrap {
        let (p, q) = s.degree();
        let (nu, nv) = s.size();
        let clamped = |k: &[f64], d: usize, n: usize| {
            k[..=d].iter().all(|&x| x == k[0]) && k[n..=n + d].iter().all(|&x| x == k[n])
        };
        let (lo, hi) = s.control_bounds();
        let tol = 1e-12 * (hi - lo).abs().max_element().max(f64::MIN_POSITIVE);
        let pts = s.points();
        let w = s.weights();
        let same = |a: usize, b: usize| {
            (pts[a] - pts[b]).abs().max_element() <= tol
                && w.is_none_or(|w| (w[a] - w[b]).abs() <= 1e-12 * w[a].abs())
        };
        Wrap {
            u: clamped(s.knots_u().knots(), p, nu) && (0..nv).all(|j| same(j, (nu - 1) * nv + j)),
            v: clamped(s.knots_v().knots(), q, nv)
                && (0..nu).all(|i| same(i * nv, i * nv + nv - 1)),
        }
    }
}

/// Parameters of one Newton run.
#[derive(Debug, Clone, Copy)]
pub struct Params {
    pub tol_px: f64,
    pub max_iter: u32,
    /// Pixel size in projection-plane units.
    pub pixel: f64,
    pub solver: Solver,
    pub near: f64,
    pub far: f64,
    /// Farthest fold (pixels, first-order estimate) a start on the wrong
    /// sheet is moved across.
    pub fold_px: f64,
}

/// Most step halvings when an iterate crosses a fold.
pub const MAX_HALVINGS: u32 = 6;
/// Most fold crossings of a start found on the wrong sheet.
pub const MAX_CROSSINGS: u32 = 3;

/// Newton from `(u0, v0)` on the camera-space surface `s` (net `net`) towards the
/// projection-plane point `(xr, yr)`.
///
/// `sheet` (+1, -1, or 0 for none) is the required sign of the projected
/// Jacobian determinant `det d(Sx, Sy)/d(u, v)`: the sheet of the fold the
/// start came from. Once an iterate is on that sheet, a step that would
/// cross the fold (silhouette) onto the other sheet is halved until it
/// stays; a point converged on the other sheet is rejected (`Diverged`),
/// since it belongs to another layer of the map. Without this, Newton near
/// a silhouette readily jumps to the far side of the surface.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn solve<T: ProjCtrl, E: Eval<T>, const PERSP: bool>(
    s: &Surface,
    net: &E,
    xr: f64,
    yr: f64,
    u0: f64,
    v0: f64,
    sheet: i8,
    wrap: Wrap,
    prm: &Params,
) -> Solve {
    let ((ua, ub), (va, vb)) = s.domain();
    let (wu, wv) = (ub - ua, vb - va);
    let (mut u, mut v) = (u0.clamp(ua, ub), v0.clamp(va, vb));
    let mut it = 0u32;
    let mut clamped = false;
    let mut on_sheet = sheet == 0;
    let mut halvings = 0u32;
    let mut crossings = 0u32;
    let mut hist = [f64::INFINITY; 8];
    let (mut pu0, mut pv0, mut lu, mut lv) = (u, v, 0.0f64, 0.0f64);
    let inv_pix = 1.0 / prm.pixel;
    let fail = Solve::fail;
    loop {
        let e = Proj::at::<PERSP, E>(net, u, v);
        let (ex, ey) = (e.sx - xr, e.sy - yr);
        let res = (ex * ex + ey * ey).sqrt() * inv_pix;
        if !(res <= DIVERGED_PX) {
            return fail(u, v, it, Status::Diverged, res);
        }
        if sheet != 0 {
            let jd = e.jac_det();
            let right = if sheet > 0 { jd > 0.0 } else { jd < 0.0 };
            if on_sheet && !right {
                // the last step crossed the fold: halve it
                halvings += 1;
                if halvings > MAX_HALVINGS || it >= prm.max_iter {
                    return fail(u, v, it, Status::Diverged, res);
                }
                lu *= 0.5;
                lv *= 0.5;
                u = pu0 + lu;
                v = pv0 + lv;
                it += 1;
                continue;
            }
            if right {
                on_sheet = true;
            } else if crossings < MAX_CROSSINGS && it < prm.max_iter {
                crossings += 1;
                let Some((su, sv)) = e.fold_step::<PERSP, E>(s, net, u, v, jd, inv_pix, prm) else {
                    return fail(u, v, it, Status::Diverged, res);
                };
                u = wrap_or_clamp(u + su, ua, ub, wrap.u);
                v = wrap_or_clamp(v + sv, va, vb, wrap.v);
                it += 1;
                continue;
            } else if res <= prm.tol_px {
                // Converged, but on the other sheet of a fold.
                return fail(u, v, it, Status::Diverged, res);
            }
        }
        if res <= prm.tol_px {
            return e.finish::<PERSP>(u, v, it, res, prm);
        }
        // Stagnation: Newton from a start in its basin at least halves the
        // residual every four steps (quadratically, or linearly near a fold).
        if it >= 6 && res > 0.5 * hist[(it as usize - 4) % 8] {
            return fail(u, v, it, Status::Diverged, res);
        }
        hist[it as usize % 8] = res;
        if it >= prm.max_iter {
            return fail(u, v, it, Status::MaxIter, res);
        }
        let (du, dv) = e.step(prm.solver, xr, yr);
        if !(du.is_finite() && dv.is_finite()) {
            return fail(u, v, it, Status::Diverged, res);
        }
        let (du, dv) = limit_step(du, dv, wu, wv);
        it += 1;
        let stalled = du.abs() <= 4.0 * f64::EPSILON * u.abs().max(wu)
            && dv.abs() <= 4.0 * f64::EPSILON * v.abs().max(wv);
        if stalled {
            if res <= STALL_ACCEPT_PX {
                return e.finish::<PERSP>(u, v, it, res, prm);
            }
            return fail(u, v, it, Status::Diverged, res);
        }
        let (nu, nv) = (u + du, v + dv);
        let cu = wrap_or_clamp(nu, ua, ub, wrap.u);
        let cv = wrap_or_clamp(nv, va, vb, wrap.v);
        if (cu != nu && !wrap.u) || (cv != nv && !wrap.v) {
            if clamped {
                return fail(cu, cv, it, Status::LeftDomain, res);
            }
            clamped = true;
        } else {
            clamped = false;
        }
        pu0 = u;
        pv0 = v;
        lu = cu - u;
        lv = cv - v;
        u = cu;
        v = cv;
    }
}

/// Scale a step `(du, dv)` longer than [`MAX_STEP`] of the domain widths
/// `(wu, wv)` down to that length.
#[inline(always)]
fn limit_step(du: f64, dv: f64, wu: f64, wv: f64) -> (f64, f64) {
    let f = (du.abs() / wu).max(dv.abs() / wv);
    if f > MAX_STEP {
        let k = MAX_STEP / f;
        (du * k, dv * k)
    } else {
        (du, dv)
    }
}

/// The projected value and first derivatives of a net at one (u, v):
/// `(x, y, w)` and its partials, and the projected point `(sx, sy)`.
#[derive(Clone, Copy)]
struct Proj<T> {
    value: T,
    p: DVec3,
    pu: DVec3,
    pv: DVec3,
    sx: f64,
    sy: f64,
}

impl<T: ProjCtrl> Proj<T> {
    #[inline(always)]
    fn at<const PERSP: bool, E: Eval<T>>(net: &E, u: f64, v: f64) -> Self {
        let (d0, d_u, d_v) = net.d1(u, v);
        let p = d0.xyw::<PERSP>(true);
        let pu = d_u.xyw::<PERSP>(false);
        let pv = d_v.xyw::<PERSP>(false);
        Proj {
            value: d0,
            p,
            pu,
            pv,
            sx: p.x / p.z,
            sy: p.y / p.z,
        }
    }

    /// `w^2 det d(Sx, Sy)/d(u, v)`: its sign tells the sheet of a fold.
    #[inline(always)]
    fn jac_det(&self) -> f64 {
        let (p, q, sx, sy) = (self.pu, self.pv, self.sx, self.sy);
        (p.x - sx * p.z) * (q.y - sy * q.z) - (q.x - sx * q.z) * (p.y - sy * p.z)
    }

    /// The Newton step `(du, dv)` towards the pixel `(xr, yr)`.
    #[inline(always)]
    fn step(&self, solver: Solver, xr: f64, yr: f64) -> (f64, f64) {
        let (p, pu, pv, sx, sy) = (self.p, self.pu, self.pv, self.sx, self.sy);
        match solver {
            Solver::Cramer => {
                // Rows (x_u, x_v, Xr | x), (y_u, y_v, Yr | y), (w_u, w_v, 1 | w),
                // each scaled by the inverse of its largest coefficient.
                let s1 = 1.0 / pu.x.abs().max(pv.x.abs()).max(xr.abs());
                let s2 = 1.0 / pu.y.abs().max(pv.y.abs()).max(yr.abs());
                let s3 = 1.0 / pu.z.abs().max(pv.z.abs()).max(1.0);
                let sc = DVec3::new(s1, s2, s3);
                let cu = pu * sc;
                let cv = pv * sc;
                let cr = DVec3::new(xr, yr, 1.0) * sc;
                let rhs = p * sc;
                let m = det3(cu, cv, cr);
                let mu = det3(rhs, cv, cr);
                let mv = det3(cu, rhs, cr);
                (-mu / m, -mv / m)
            }
            Solver::Newton2x2 => {
                let iw = 1.0 / p.z;
                let j11 = (pu.x - sx * pu.z) * iw;
                let j12 = (pv.x - sx * pv.z) * iw;
                let j21 = (pu.y - sy * pu.z) * iw;
                let j22 = (pv.y - sy * pv.z) * iw;
                let (f1, f2) = (sx - xr, sy - yr);
                let (du, dv, _) = cramer2(j11, j12, j21, j22, f1, f2);
                (du, dv)
            }
        }
    }

    /// The start lies across a fold from its triangle's sheet
    /// (tessellation error at a silhouette): the step over the fold line
    /// `jd = 0`, twice the linear estimate of the distance to it (gradient
    /// of `jd` by forward differences), limited; `None` if the fold is
    /// farther than `fold_px` pixels or the step is not finite.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn fold_step<const PERSP: bool, E: Eval<T>>(
        &self,
        s: &Surface,
        net: &E,
        u: f64,
        v: f64,
        jd: f64,
        inv_pix: f64,
        prm: &Params,
    ) -> Option<(f64, f64)> {
        let ((ua, ub), (va, vb)) = s.domain();
        let (wu, wv) = (ub - ua, vb - va);
        let jd_at = |uu: f64, vv: f64| Self::at::<PERSP, E>(net, uu, vv).jac_det();
        let (hu, hv) = (1e-7 * wu, 1e-7 * wv);
        let ue = if u + hu <= ub { hu } else { -hu };
        let ve = if v + hv <= vb { hv } else { -hv };
        let gu = (jd_at(u + ue, v) - jd) / ue;
        let gv = (jd_at(u, v + ve) - jd) / ve;
        let g2 = gu * gu + gv * gv;
        let k = -2.0 * jd / g2;
        let (su, sv) = (k * gu, k * gv);
        if !(su.is_finite() && sv.is_finite()) {
            return None;
        }
        // Only a fold within a few pixels is worth crossing (the start is
        // that close to its true point).
        let (p, pu, pv, sx, sy) = (self.p, self.pu, self.pv, self.sx, self.sy);
        let iw = 1.0 / p.z;
        let su_px = (pu.x - sx * pu.z).hypot(pu.y - sy * pu.z) * iw.abs() * inv_pix;
        let sv_px = (pv.x - sx * pv.z).hypot(pv.y - sy * pv.z) * iw.abs() * inv_pix;
        if su_px * su.abs() + sv_px * sv.abs() > prm.fold_px {
            return None;
        }
        Some(limit_step(su, sv, wu, wv))
    }

    /// Accept or reject the converged point `(u, v)` (the accept step's
    /// range check: in front of the near plane, not beyond far).
    #[inline(always)]
    fn finish<const PERSP: bool>(&self, u: f64, v: f64, it: u32, res: f64, prm: &Params) -> Solve {
        let depth = self.value.depth();
        let (sx, sy) = (self.sx, self.sy);
        let t = if PERSP {
            depth * (sx * sx + sy * sy + 1.0).sqrt()
        } else {
            depth
        };
        let status = range_status(self.p.z > 0.0 && depth >= prm.near && t > 0.0, t, prm.far);
        Solve {
            u,
            v,
            iterations: it,
            status,
            residual: res,
            depth,
            t: if status == Status::Converged {
                t
            } else {
                f64::INFINITY
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::knots::NB;
    use crate::intersect::newton::kernel::Spline;

    /// A bilinear patch z = 2 in camera space, x, y in [-1, 1]: the ray
    /// through (Xr, Yr) hits (2 Xr, 2 Yr, 2) at u = (2 Xr + 1) / 2.
    fn plane() -> Surface {
        let pts = vec![
            DVec3::new(-1., -1., 2.),
            DVec3::new(-1., 1., 2.),
            DVec3::new(1., -1., 2.),
            DVec3::new(1., 1., 2.),
        ];
        Surface::try_new(
            pts,
            2,
            2,
            vec![0., 0., 1., 1.],
            vec![0., 0., 1., 1.],
            1,
            1,
            None,
        )
        .unwrap()
    }

    fn prm(solver: Solver) -> Params {
        Params {
            tol_px: 1e-9,
            max_iter: 16,
            pixel: 1e-3,
            solver,
            near: 0.0,
            far: f64::INFINITY,
            fold_px: 8.0,
        }
    }

    #[test]
    fn both_solvers_find_the_plane_hit() {
        let s = plane();
        for r in [Solver::Cramer, Solver::Newton2x2] {
            let o = solve::<DVec3, _, true>(
                &s,
                &Spline {
                    s: &s,
                    net: s.points(),
                },
                0.1,
                -0.2,
                0.5,
                0.5,
                0,
                Wrap::default(),
                &prm(r),
            );
            assert_eq!(o.status, Status::Converged);
            // The plane is linear: u = (2 Xr + 1) / 2 exactly, up to rounding.
            assert!((o.u - 0.6).abs() < 1e-12 && (o.v - 0.3).abs() < 1e-12);
            assert!((o.depth - 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn net_d1_matches_net_derivs() {
        let k = vec![0., 0., 0., 0., 0.2, 0.5, 0.5, 1., 1., 1., 1.];
        let pts: Vec<DVec3> = (0..49)
            .map(|i| DVec3::new((i / 7) as f64, (i % 7) as f64, ((i * 37) % 11) as f64 * 0.1))
            .collect();
        let s = Surface::try_new(pts, 7, 7, k.clone(), k, 3, 3, None).unwrap();
        let mut d = [[DVec3::ZERO; NB]; NB];
        for &(u, v) in &[(0.0, 0.0), (0.1, 0.7), (0.5, 0.5), (0.77, 1.0), (1.0, 0.33)] {
            s.net_derivs(s.points(), u, v, 1, 1, &mut d);
            let (a, b, c) = s.net_d1(s.points(), u, v);
            // two evaluation orders of the same sums: rounding only
            assert!((a - d[0][0]).length() < 1e-12);
            assert!((b - d[1][0]).length() < 1e-11);
            assert!((c - d[0][1]).length() < 1e-11);
        }
    }

    #[test]
    fn outside_the_patch_leaves_the_domain() {
        let s = plane();
        let o = solve::<DVec3, _, true>(
            &s,
            &Spline {
                s: &s,
                net: s.points(),
            },
            0.9,
            0.0,
            0.5,
            0.5,
            0,
            Wrap::default(),
            &prm(Solver::Cramer),
        );
        assert_eq!(o.status, Status::LeftDomain);
    }
}
