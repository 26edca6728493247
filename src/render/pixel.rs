//! One pixel of stage 2: Newton from each candidate, the accept step, the
//! nearest hit kept ([`Acc`]).

use super::candidates::{borrowed, differs};
use super::coherent::{Root, Roots, Trail};
use super::hull_tree::HullTree;
use super::options::{BORROWED_BEHIND_FOOT, DEPTH_SLACK, JUMP_REL};
use super::stats::TileCount;
use super::surface_grid::SurfaceGrid;
use crate::camera::Camera;
use crate::geometry::surface::Surface;
use crate::intersect::accept::{same_root, z_fights, Accept};
use crate::intersect::hit::{Hit, Status};
use crate::intersect::newton::kernel::{Eval, Patches, Widen};
use crate::intersect::newton::projection::{solve, Params, ProjCtrl, Wrap};
use crate::intersect::newton::Solve;
use crate::prior_map::{Candidate, PriorMap};
use crate::with_kernel;
use glam::{DVec3, DVec4};
use std::sync::OnceLock;

/// A surface's camera-space Bézier nets (held by the image-space tree of
/// their hulls, whose roots they are, with their smallest control depths)
/// and their image rectangles.
pub(super) struct SpanNets {
    pub(super) rects: Vec<[f64; 4]>,
    pub(super) tree: HullTree,
}

/// A camera-space net: polynomial points or homogeneous points, with its
/// Bézier patches for the monomorphised kernels (`None`: degree above 3).
pub(super) enum Net<'a> {
    Poly(&'a [DVec3], Option<Patches<DVec3>>),
    Rat(&'a [DVec4], Option<Patches<DVec4>>),
}

/// What the pixels of one band see: the render's shared data and the
/// band's part of the map.
pub(super) struct Ctx<'a> {
    /// The accept step every root passes.
    pub(super) accept: Accept<'a>,
    pub(super) cam: &'a [Surface],
    pub(super) nets: &'a [Net<'a>],
    pub(super) camera: &'a Camera,
    pub(super) prm: Params,
    pub(super) map: &'a PriorMap,
    /// Image row and column of the map's pixel (0, 0).
    pub(super) oi: usize,
    pub(super) oj: usize,
    pub(super) sig: &'a [u64],
    /// Per pixel, whether its row is uniform within the margin
    /// ([`super::candidates::row_uniform`]).
    pub(super) uniform: &'a [bool],
    /// Pixels within the margin of a covered pixel (others are NoSeed at once).
    pub(super) near: &'a [bool],
    /// Pixels about the image of a span that no pixel centre shows
    /// (`None`: the scene has no such span).
    pub(super) orphan: Option<&'a [bool]>,
    /// Per pixel, the smallest depth of the layers of its 3x3 block
    /// (infinite if none).
    pub(super) front: &'a [f64],
    pub(super) wraps: &'a [Wrap],
    /// Per surface, its camera-space Bézier nets for the certified search,
    /// built on first use (shared by all tiles).
    pub(super) bez: &'a [OnceLock<SpanNets>],
    /// The surfaces binned by their image rectangles, built on the first
    /// certified pixel (shared by all tiles).
    pub(super) grid: &'a OnceLock<SurfaceGrid>,
}

/// Newton from candidate `c` (see [`solve`]); on an x86-64 CPU with AVX2
/// (detected at run time), the same code compiled for AVX2.
#[inline]
#[allow(clippy::too_many_arguments)]
pub(super) fn run<T: ProjCtrl, E: Widen<T>>(
    persp: bool,
    s: &Surface,
    net: &E,
    xr: f64,
    yr: f64,
    c: &Candidate,
    wrap: Wrap,
    prm: &Params,
) -> Solve {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (detected just above), which is
        // all that `run_avx2` (and the AVX2 twin it takes) requires. (Its
        // result is bitwise the portable one: the same IEEE operations in
        // the same order, never contracted into an FMA.)
        return unsafe { run_avx2(persp, s, net, xr, yr, c, wrap, prm) };
    }
    run_portable(persp, s, net, xr, yr, c, wrap, prm)
}

/// [`run`] compiled with AVX2 enabled (wider registers for the kernels'
/// four-component sums).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn run_avx2<T: ProjCtrl, E: Widen<T>>(
    persp: bool,
    s: &Surface,
    net: &E,
    xr: f64,
    yr: f64,
    c: &Candidate,
    wrap: Wrap,
    prm: &Params,
) -> Solve {
    // SAFETY: this function's caller detected AVX2.
    let wide = unsafe { net.wide() };
    run_portable(persp, s, &wide, xr, yr, c, wrap, prm)
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn run_portable<T: ProjCtrl, E: Eval<T>>(
    persp: bool,
    s: &Surface,
    net: &E,
    xr: f64,
    yr: f64,
    c: &Candidate,
    wrap: Wrap,
    prm: &Params,
) -> Solve {
    if persp {
        solve::<T, E, true>(s, net, xr, yr, c.u, c.v, -c.orient, wrap, prm)
    } else {
        solve::<T, E, false>(s, net, xr, yr, c.u, c.v, -c.orient, wrap, prm)
    }
}

impl Ctx<'_> {
    /// One pixel footprint (camera-space length) at depth `z`.
    #[inline]
    pub(super) fn foot(&self, z: f64) -> f64 {
        if self.camera.is_perspective() {
            z.abs() * self.prm.pixel
        } else {
            self.prm.pixel
        }
    }

    /// Depth difference within which two fragments may be the same layer:
    /// [`DEPTH_SLACK`] relative, plus a few pixel footprints per margin pixel.
    #[inline]
    pub(super) fn slack(&self, z: f64) -> f64 {
        DEPTH_SLACK * z.abs() + 4.0 * (self.map.margin as f64 + 1.0) * self.foot(z)
    }

    /// Depth difference beyond which a converged root is not the
    /// candidate's own (a jump to another layer), and a failed candidate
    /// lies in front of an accepted hit: [`JUMP_REL`] relative plus two
    /// pixel footprints. Tighter than [`Ctx::slack`]: a false alarm costs
    /// one certified search, a missed one a wrong root.
    #[inline]
    pub(super) fn jump(&self, z: f64) -> f64 {
        JUMP_REL * z.abs() + 2.0 * self.foot(z)
    }

    /// Newton–Cramer from candidate `c` towards the projection-plane point
    /// `(xr, yr)`, on the candidate's camera-space net.
    #[inline]
    pub(super) fn newton(&self, c: &Candidate, xr: f64, yr: f64) -> Solve {
        self.newton_with(c, xr, yr, &self.prm)
    }

    /// [`Ctx::newton`] with other parameters.
    #[inline]
    fn newton_with(&self, c: &Candidate, xr: f64, yr: f64, prm: &Params) -> Solve {
        let sid = c.surface as usize;
        let s = &self.cam[sid];
        let persp = self.camera.is_perspective();
        let w = self.wraps[sid];
        match &self.nets[sid] {
            Net::Poly(n, k) => {
                with_kernel!(k.as_ref(), s, n, |e| run(persp, s, e, xr, yr, c, w, prm))
            }
            Net::Rat(n, k) => {
                with_kernel!(k.as_ref(), s, n, |e| run(persp, s, e, xr, yr, c, w, prm))
            }
        }
    }

    /// True if the ray through `(xr, yr)` provably meets candidate `c`'s
    /// surface nowhere nearer than the accepted hit (convex hulls of its
    /// Bézier patches, [`Patches::misses`]; surfaces above degree 3 are
    /// never excluded): its solve could neither hit nor hide a nearer root.
    #[inline]
    pub(super) fn misses(&self, c: &Candidate, xr: f64, yr: f64, acc: &Acc) -> bool {
        // beyond the hit by more than the z-fighting test's relative distance
        let zmax = acc
            .best
            .map_or(f64::INFINITY, |(_, z, _)| z + 1e-5 * z.abs());
        let persp = self.camera.is_perspective();
        match &self.nets[c.surface as usize] {
            Net::Poly(_, Some(k)) => k.misses(persp, xr, yr, zmax),
            Net::Rat(_, Some(k)) => k.misses(persp, xr, yr, zmax),
            _ => false,
        }
    }

    /// True if a rejected root of candidate `c` on the ray through
    /// `(xr, yr)` leaves no kept root of its surface elsewhere on the ray:
    /// the ray meets the surface at most once (a planar surface, the ray
    /// not in its plane), or every Bézier patch of it is excluded by its
    /// convex hull or wholly trimmed away.
    #[inline]
    fn no_other_root(&self, c: &Candidate, xr: f64, yr: f64) -> bool {
        let sid = c.surface as usize;
        let persp = self.camera.is_perspective();
        let gone = |u, v| self.accept.excludes(sid, u, v);
        self.single_root(sid, xr, yr)
            || match &self.nets[sid] {
                Net::Poly(_, Some(k)) => k.misses_but(persp, xr, yr, f64::INFINITY, gone),
                Net::Rat(_, Some(k)) => k.misses_but(persp, xr, yr, f64::INFINITY, gone),
                _ => false,
            }
    }

    /// True if the ray through `(xr, yr)` meets camera-space surface `sid`
    /// at most once: the surface is planar and the ray not in its plane
    /// ([`Patches::single_root`]).
    #[inline]
    pub(super) fn single_root(&self, sid: usize, xr: f64, yr: f64) -> bool {
        let dir = || {
            if self.camera.is_perspective() {
                DVec3::new(xr, yr, 1.0).normalize()
            } else {
                DVec3::Z
            }
        };
        match &self.nets[sid] {
            Net::Poly(_, Some(k)) => k.single_root(dir),
            Net::Rat(_, Some(k)) => k.single_root(dir),
            _ => false,
        }
    }

    /// The distance along the ray of the root of surface `sid` polished
    /// from the converged `(u, v)` to 1e-4 of the tolerance (`None` if it
    /// does not converge).
    fn polish(&self, sid: i32, u: f64, v: f64, xr: f64, yr: f64) -> Option<f64> {
        let prm = Params {
            tol_px: self.prm.tol_px * 1e-4,
            ..self.prm
        };
        let c = Candidate {
            surface: sid,
            u,
            v,
            depth: 0.0,
            orient: 0,
        };
        let o = self.newton_with(&c, xr, yr, &prm);
        (o.status == Status::Converged).then_some(o.t)
    }

    /// Solve candidate `c` from the coherent start of `trail` if it has
    /// one and its root is taken ([`Ctx::try_coherent`]), else from the
    /// map's start ([`Ctx::try_candidate`]).
    #[inline]
    fn try_along(&self, c: &Candidate, trail: &Trail, xr: f64, yr: f64, acc: &mut Acc, tag: u8) {
        let ((ua, ub), (va, vb)) = self.cam[c.surface as usize].domain();
        if let Some(start) = trail.predict(c, ub - ua, vb - va) {
            if self.try_coherent(c, start, xr, yr, acc, tag) {
                return;
            }
        }
        self.try_candidate(c, xr, yr, acc, tag);
    }

    /// Solver one candidate; keep it in `best` if it is the nearest hit.
    #[inline]
    pub(super) fn try_candidate(&self, c: &Candidate, xr: f64, yr: f64, acc: &mut Acc, tag: u8) {
        let o = self.newton(c, xr, yr);
        self.take(c, o, xr, yr, acc, tag);
    }

    /// Account the solve `o` of candidate `c` (tagged `tag`) in `acc`.
    #[inline]
    pub(super) fn take(
        &self,
        c: &Candidate,
        mut o: Solve,
        xr: f64,
        yr: f64,
        acc: &mut Acc,
        tag: u8,
    ) {
        acc.iters = acc.iters.saturating_add(o.iterations);
        let converged = o.status == Status::Converged;
        // the accept step: a rejected root (outside a trimmed surface's
        // kept region) is no hit; the pixel goes on to its next candidate.
        // The same surface may still hold a kept root behind it (the
        // inside of its back, seen through the trimmed-away front), which
        // no layer of the map may carry: the candidate counts as lost, and
        // the certified search, which honours the trims, decides (`rescue`).
        let hit = if converged {
            let h = self
                .accept
                .root(c.surface as usize, o.u, o.v, o.t, o.residual);
            if h.is_none() {
                o.status = Status::LeftDomain;
            }
            h
        } else {
            None
        };
        if hit.is_some() && tag != TAG_BORROWED && (o.depth - c.depth).abs() <= self.jump(c.depth) {
            // an own layer's root on its own layer: a coherent start for
            // the next pixel's same layer
            acc.own_roots.add(Root {
                surface: c.surface,
                orient: c.orient,
                u: o.u,
                v: o.v,
                depth: o.depth,
            });
        }
        if converged && self.single_root(c.surface as usize, xr, yr) {
            // the only root of its surface on this ray: that surface is
            // settled, no other solve of it can lose a root
            acc.settle(c.surface);
        }
        let settled = acc.is_settled(c.surface);
        if converged
            && !settled
            && o.depth > c.depth + self.jump(c.depth)
            && replaces_lost(acc.lost, c, tag)
        {
            // Converged well behind the candidate's own depth: Newton
            // jumped to another layer, the candidate's sheet is unsolved
            // (see `rescue`). The hit is still a hit.
            acc.lost = Some((*c, Status::Diverged, tag));
            acc.lost_rejected = None;
        }
        if let Some(h) = hit {
            let mut nearer = acc.best.is_none_or(|(b, _, _)| o.t < b.t);
            if let Some((b, _, _)) = acc.best {
                if z_fights(&b, c.surface, o.t) {
                    acc.z_fight = true;
                    // Two surfaces within Z_FIGHT_REL along the ray: their
                    // order is decided by roots polished far below the
                    // tolerance, not by where each solve happened to stop
                    // (at `tol_px`, depth errors of a grazing ray can exceed
                    // the surfaces' distance).
                    if let (Some(p), Some(q)) = (
                        self.polish(c.surface, h.u, h.v, xr, yr),
                        self.polish(b.surface, b.u, b.v, xr, yr),
                    ) {
                        nearer = p < q;
                    }
                }
            }
            if nearer {
                acc.best = Some((h, o.depth, tag));
                acc.root = Some(Root {
                    surface: c.surface,
                    orient: c.orient,
                    u: h.u,
                    v: h.v,
                    depth: o.depth,
                });
            }
        } else {
            // A rejected root that leaves no kept root of its surface on
            // the ray (a plane; patches hull-excluded or trimmed away) is
            // not lost: nothing to search for.
            let out_of_range = matches!(o.status, Status::BehindEye | Status::BeyondFar);
            let alone = converged && self.no_other_root(c, xr, yr);
            if !out_of_range && !alone && !settled && replaces_lost(acc.lost, c, tag) {
                acc.lost = Some((*c, o.status, tag));
                acc.lost_rejected = converged.then_some((o.u, o.v));
            }
            if !out_of_range && !converged && !settled {
                acc.note_fail(c);
            }
            if acc.first_fail.is_none() {
                // A miss reports a finite residual or NaN, never inf.
                let r = if o.residual.is_finite() {
                    o.residual
                } else {
                    f64::NAN
                };
                acc.first_fail = Some((o.status, r));
            }
        }
    }

    /// A start for a nearer part of root `r`'s sheet (depth `z`) at map
    /// pixel `(i, j)`: the nearest layer of its 8 neighbours on that
    /// surface and sheet that lies in front of `z` by more than
    /// [`Ctx::jump`] plus [`STEP_RATIO`] times the step from it to the
    /// next pixel beyond it in the same direction (its layer of the sheet
    /// nearest in depth; none there sets no bound).
    #[inline]
    fn step_start(&self, i: usize, j: usize, r: &Root, z: f64) -> Option<Candidate> {
        let (h, w) = (self.map.height as isize, self.map.width as isize);
        let lim = z - self.jump(z);
        if !(self.front[i * self.map.width + j] < lim) {
            // no layer of the 3x3 block lies in front of `lim` (the usual case)
            return None;
        }
        let on_sheet = |c: &&Candidate| c.surface == r.surface && c.orient == r.orient;
        let mut out: Option<Candidate> = None;
        for (di, dj) in NEIGHBOURS {
            let (ii, jj) = (i as isize + di, j as isize + dj);
            if ii < 0 || ii >= h || jj < 0 || jj >= w {
                continue;
            }
            let k = ii as usize * self.map.width + jj as usize;
            let Some(c) = self.map.layers[k]
                .iter()
                .filter(on_sheet)
                .filter(|c| c.depth < lim)
                .min_by(|a, b| a.depth.total_cmp(&b.depth))
            else {
                continue;
            };
            if out.is_some_and(|o| o.depth <= c.depth) {
                continue;
            }
            let (ii, jj) = (ii + di, jj + dj);
            if ii >= 0 && ii < h && jj >= 0 && jj < w {
                let k = ii as usize * self.map.width + jj as usize;
                let next = self.map.layers[k]
                    .iter()
                    .filter(on_sheet)
                    .map(|o| (o.depth - c.depth).abs())
                    .min_by(f64::total_cmp);
                if next.is_some_and(|d| z - c.depth <= self.jump(z) + STEP_RATIO * d) {
                    continue;
                }
            }
            out = Some(*c);
        }
        out
    }

    /// Pixel `(gi, gj)` of the image; `trail` holds the roots of the
    /// pixels before it in its run of coherent starts and gets its own.
    pub(super) fn pixel(
        &self,
        gi: usize,
        gj: usize,
        count: &mut TileCount,
        trail: &mut Trail,
    ) -> Hit {
        if !self.near[(gi - self.oi) * self.map.width + (gj - self.oj)] {
            trail.push(&Roots::default());
            return Hit::miss(Status::NoSeed, 0);
        }
        let mut acc = Acc::default();
        let hit = self.pixel_acc(gi, gj, count, trail, &mut acc);
        let mut roots = Roots::default();
        if let Some(r) = acc.root.filter(|r| {
            hit.surface == r.surface
                && hit.u.to_bits() == r.u.to_bits()
                && hit.v.to_bits() == r.v.to_bits()
        }) {
            roots.add(r);
        }
        for &r in acc.own_roots.all() {
            roots.add(r);
        }
        trail.push(&roots);
        hit
    }

    fn pixel_acc(
        &self,
        gi: usize,
        gj: usize,
        count: &mut TileCount,
        trail: &Trail,
        acc: &mut Acc,
    ) -> Hit {
        // `(gi, gj)` is the image pixel, `(i, j)` the pixel in this band's map.
        let (i, j) = (gi - self.oi, gj - self.oj);
        if !self.near[i * self.map.width + j] {
            return Hit::miss(Status::NoSeed, 0);
        }
        let layers = self.map.at(i, j);
        let n_own = layers.iter().take_while(|c| c.surface >= 0).count();
        let own = &layers[..n_own];
        let (xr, yr) = self.camera.plane_point(gi, gj);
        // 1. Own layers, nearest first; one well behind an accepted hit is
        //    a farther layer (e.g. the back of a closed surface).
        for (k, c) in own.iter().enumerate() {
            if let Some((_, z, _)) = acc.best {
                if c.depth > z + self.slack(z) {
                    continue;
                }
            }
            let tag = if k == 0 { TAG_FIRST } else { TAG_OTHER };
            self.try_along(c, trail, xr, yr, acc, tag);
        }
        // 1b. A step in depth: a neighbouring pixel shows the hit's surface
        //    and sheet well in front of the hit. Where a surface's nearer
        //    part ends in a silhouette beside a farther part of the same
        //    sheet (a grazing double sheet), the nearer part's coverage can
        //    stop short of this pixel while the signatures stay equal, so
        //    nothing below would look for it: the neighbour's layer is a
        //    start for it, and if that fails in front of the hit the pixel
        //    is certified (`rescue`).
        if let (Some((_, z, _)), Some(r)) = (acc.best, acc.root) {
            if let Some(c) = self.step_start(i, j, &r, z) {
                let o = self.newton(&c, xr, yr);
                if o.status == Status::Converged && (o.depth - z).abs() <= self.jump(z) {
                    // the hit's own root again: the sheet is steep here,
                    // there is no step
                    acc.iters = acc.iters.saturating_add(o.iterations);
                } else {
                    self.take(&c, o, xr, yr, acc, TAG_BORROWED);
                }
            }
        }
        // 2. Near silhouettes, candidates borrowed from neighbours: always
        //    when the own layers found nothing, and after an own hit only
        //    near a fold or for borrowed layers that may be nearer. Near a
        //    fold a sliver of the other sheet may hold the nearest root
        //    without reaching the map: there every candidate is also tried
        //    on the other sheet.
        if acc.best.is_some() && !differs(self.map, self.sig, self.uniform, i, j) {
            self.rescue(i, j, xr, yr, acc, count, false);
            return (*acc).finish(count);
        }
        // Dedupe tightly (a false match could hide a nearer layer; a false
        // mismatch only costs a Newton solve).
        let persp = self.camera.is_perspective();
        let (foot, flat) = if persp {
            (self.prm.pixel, 0.0)
        } else {
            (0.0, self.prm.pixel)
        };
        // the cap's left-outs matter only in front of a hit (below)
        let left_below = acc.best.map_or(f64::NEG_INFINITY, |(_, z, _)| z);
        let b = borrowed(
            self.map,
            self.sig,
            i,
            j,
            own,
            |z| 1e-3 * z.abs() + foot * z.abs() + flat,
            left_below,
        );
        let (extra, n, fold) = (b.cands, b.n, b.fold);
        if n > 0 {
            count.tried += 1;
        }
        // No own layer: most such pixels lie just outside a silhouette,
        // where the borrowed candidates' Newton solves can only fail; or
        // (no candidate at all) about the image of a span too small for
        // any pixel centre (a sphere of 0.3 px), whose surface the
        // certified search takes from the surface grid. Shown empty by
        // convex hulls alone, the pixel is a miss with no solve (its
        // certified search would have found nothing: it examines the same
        // surfaces' patches).
        let orphan = || self.orphan.is_some_and(|o| o[i * self.map.width + j]);
        if n_own == 0 && (n > 0 || orphan()) {
            if self.hull_miss(i, j, xr, yr, &extra[..n], acc) {
                return Hit::miss(Status::NoSeed, 0);
            }
            // Not shown empty: some surface of the 3x3 block or the grid
            // may meet the ray, and the capped candidates need not be of
            // it. Unless a candidate hits or fails, the miss is not
            // proven, and the pixel is certified (`rescue`).
            acc.unproven_miss = true;
        }
        for c in &extra[..n] {
            if let Some((h, z, _)) = acc.best {
                // Without a fold only a nearer layer can change the result:
                // of the hit's own surface, nearer by 0.1 % (else it is
                // the hit's sheet seen from a neighbour); of another
                // surface, nearer or behind by at most
                // BORROWED_BEHIND_FOOT footprints (a neighbouring
                // surface's edge may stand in front of the hit by a hair,
                // and its layer is a neighbour's). The depth is a
                // neighbour's, hence twice the slack.
                let ahead = if h.surface == c.surface {
                    z * (1.0 - 1e-3)
                } else {
                    z + BORROWED_BEHIND_FOOT * self.foot(z)
                };
                if (!fold && c.depth > ahead) || c.depth > z + 2.0 * self.slack(z) {
                    continue;
                }
            }
            if self.misses(c, xr, yr, acc) {
                continue;
            }
            // A coherent start, as for the own layers: where the pixels
            // before it converged on the candidate's surface and sheet
            // (a borrowed hit beside a silhouette, or the neighbouring
            // patch of a seam), their extrapolated root is a far better
            // start than the neighbour's layer, from which Newton often
            // fails and sends the pixel to the certified search.
            self.try_along(c, trail, xr, yr, acc, TAG_BORROWED);
        }
        // A surface the cap left out whose layer lies in front of the hit
        // and whose hulls do not exclude the ray there is solved from that
        // layer: a nearer root it finds is taken. Its failure alone is not
        // lost (a sliver of a neighbour's edge or a seam's other face);
        // only well in front of the hit, as follows.
        if let Some((h, _, _)) = acc.best {
            for c in &b.left[..b.nl] {
                let z = acc.best.map_or(f64::INFINITY, |b| b.1);
                if c.surface == h.surface || c.depth >= z || self.misses(c, xr, yr, acc) {
                    continue;
                }
                let o = self.newton(c, xr, yr);
                // distinctly nearer: a root within `same_root` of the hit
                // is the hit's point (a seam, where two faces meet)
                let nearer = z - same_root(z, self.prm.tol_px, self.foot(z));
                if o.status == Status::Converged && o.depth < nearer {
                    self.take(c, o, xr, yr, acc, TAG_BORROWED);
                } else {
                    acc.iters = acc.iters.saturating_add(o.iterations);
                    if o.status != Status::Converged {
                        acc.note_fail(c);
                    }
                }
            }
        }
        // A surface the cap left out whose layer lies in front of the hit
        // by the jump and by DEPTH_SLACK (an occluding part of the model,
        // not one of several faces that meet within a hair of the hit),
        // and whose pieces' hulls do not exclude the ray there: it counts
        // as lost (unless a candidate lost in front of the hit already
        // does), so the pixel is certified with it.
        if let Some((_, z, _)) = acc.best {
            for c in &b.left[..b.nl] {
                let in_front = |l: &Candidate, t: u8| l.depth + self.lost_margin(z, t, acc) < z;
                let free = acc.lost.is_none_or(|(l, _, t)| !in_front(&l, t));
                if in_front(c, TAG_BORROWED)
                    && c.depth + DEPTH_SLACK * z.abs() < z
                    && (free || replaces_lost(acc.lost, c, TAG_BORROWED))
                    && !self.misses(c, xr, yr, acc)
                    && !self.tree_misses(c.surface as usize, xr, yr, z)
                {
                    acc.lost = Some((*c, Status::NoSeed, TAG_BORROWED));
                    acc.lost_rejected = None;
                }
            }
        }
        if fold {
            for c in own.iter().chain(&extra[..n]) {
                let mut f = *c;
                f.orient = -f.orient;
                if let Some((_, z, _)) = acc.best {
                    if f.depth > z + 2.0 * self.slack(z) {
                        continue;
                    }
                }
                if self.misses(&f, xr, yr, acc) {
                    continue;
                }
                self.try_candidate(&f, xr, yr, acc, TAG_BORROWED);
            }
        }
        self.rescue(i, j, xr, yr, acc, count, fold);
        (*acc).finish(count)
    }
}

/// True if failed candidate `c` (tagged `tag`) should be the pixel's
/// `lost` one instead of `lost`: an own layer (the map covers the pixel
/// with it) before a borrowed one, then the nearer.
pub(super) fn replaces_lost(lost: Option<(Candidate, Status, u8)>, c: &Candidate, tag: u8) -> bool {
    lost.is_none_or(|(l, _, lt)| {
        let (own, lown) = (tag != TAG_BORROWED, lt != TAG_BORROWED);
        (own && !lown) || (own == lown && c.depth < l.depth)
    })
}

/// How much larger than the step beyond it a neighbour's step in depth
/// may be on one smooth sheet ([`Ctx::step_start`]). Successive steps of
/// a smooth sheet differ little, except towards a silhouette, where the
/// depth grows like the square root of the distance to it; the ratio of
/// two successive steps of a square root is at most 1 / (sqrt 2 - 1) =
/// 2.41 (at the silhouette itself).
const STEP_RATIO: f64 = 3.0;

/// Offsets of the 8 neighbouring pixels.
const NEIGHBOURS: [(isize, isize); 8] = [
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, -1),
    (0, 1),
    (1, -1),
    (1, 0),
    (1, 1),
];

pub(super) const TAG_FIRST: u8 = 0;
pub(super) const TAG_OTHER: u8 = 1;
pub(super) const TAG_BORROWED: u8 = 2;

/// Per-pixel accumulator over candidates.
#[derive(Default, Clone, Copy)]
pub(super) struct Acc {
    pub(super) best: Option<(Hit, f64, u8)>,
    pub(super) first_fail: Option<(Status, f64)>,
    pub(super) iters: u32,
    /// Two surfaces converged at about the same distance.
    pub(super) z_fight: bool,
    /// Nearest (by map depth) candidate whose solve failed.
    pub(super) lost: Option<(Candidate, Status, u8)>,
    /// The lost candidate's root was found but rejected by the accept step
    /// (outside a trimmed region): the ray meets that surface, so the
    /// silhouette excuses of `rescue` do not apply. Holds the rejected
    /// root's `(u, v)` (a known root for the certified search).
    pub(super) lost_rejected: Option<(f64, f64)>,
    /// The pixel has no own layer and convex hulls did not show its ray
    /// empty ([`Ctx::hull_miss`]): a miss needs the certified search even
    /// if no candidate failed (all of them excluded by their hulls, the
    /// surface that meets the ray left out by the cap).
    pub(super) unproven_miss: bool,
    /// The root and candidate of `best` when a candidate set it (for the
    /// next pixel's coherent start; stale if a rescue replaced `best`).
    pub(super) root: Option<Root>,
    /// Roots of the own layers that converged on their own layer (for the
    /// next pixel's coherent starts of those layers).
    pub(super) own_roots: Roots,
    /// Surfaces the ray meets at most once ([`Ctx::single_root`]) on which
    /// a solve converged: their only root on the ray is known (kept or
    /// rejected), so another solve of them that fails (e.g. a start
    /// flipped to the other sheet near a fold) loses nothing.
    settled: [i32; MAX_SETTLED],
    n_settled: u8,
    /// Per surface, the nearest (by map depth) candidate whose solve did
    /// not converge (an unsettled surface, in the near-far range), for
    /// the [`MAX_BESIDE`] nearest such surfaces: where one of them lies
    /// about the hit's depth, by less than the margin that makes a failed
    /// candidate `lost`, a sliver of it may still stand in front of the
    /// hit (`rescue`).
    pub(super) beside: [Option<Candidate>; MAX_BESIDE],
}

/// Failed surfaces remembered per pixel ([`Acc::beside`]). Three: at the
/// corner of a patch grid, three neighbouring patches meet the pixel's.
pub(super) const MAX_BESIDE: usize = 3;

/// Settled surfaces remembered per pixel ([`Acc::settle`]); more are
/// forgotten (their failures then count as lost, as without the record).
const MAX_SETTLED: usize = 4;

impl Acc {
    #[inline]
    fn settle(&mut self, surface: i32) {
        let n = self.n_settled as usize;
        if n < MAX_SETTLED && !self.settled[..n].contains(&surface) {
            self.settled[n] = surface;
            self.n_settled += 1;
        }
    }

    /// Record failed candidate `c` in [`Acc::beside`]: it replaces its
    /// surface's entry if nearer, takes a free slot, or else replaces the
    /// farthest entry if nearer than it.
    #[inline]
    pub(super) fn note_fail(&mut self, c: &Candidate) {
        // (slot, depth) of the farthest entry
        let mut far = (0, f64::NEG_INFINITY);
        for (k, slot) in self.beside.iter_mut().enumerate() {
            match slot {
                None => {
                    *slot = Some(*c);
                    return;
                }
                Some(b) if b.surface == c.surface => {
                    if c.depth < b.depth {
                        *b = *c;
                    }
                    return;
                }
                Some(b) if b.depth > far.1 => far = (k, b.depth),
                Some(_) => {}
            }
        }
        if c.depth < far.1 {
            self.beside[far.0] = Some(*c);
        }
    }

    #[inline]
    fn is_settled(&self, surface: i32) -> bool {
        self.settled[..self.n_settled as usize].contains(&surface)
    }

    pub(super) fn finish(self, count: &mut TileCount) -> Hit {
        match self.best {
            Some((mut h, _, tag)) => {
                h.iterations = self.iters;
                count.z_fight += self.z_fight as usize;
                match tag {
                    TAG_BORROWED => count.recovered += 1,
                    TAG_OTHER => count.second += 1,
                    _ => {}
                }
                h
            }
            None => {
                let (st, res) = self.first_fail.unwrap_or((Status::NoSeed, f64::NAN));
                let mut h = Hit::miss(st, self.iters);
                h.residual = res;
                h
            }
        }
    }
}
