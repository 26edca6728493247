//! Second chances and certification of the pixels that may hide the
//! nearest root: starts from neighbouring pixels, then the certified
//! subdivision search ([`crate::intersect::certified`]) on the
//! camera-space surfaces.

use super::candidates::{block3, neighbours8, surrounded};
use super::hull_tree::HullTree;
use super::options::{BORROWED_BEHIND_FOOT, JUMP_REL, MAX_NEIGHBOUR_SURFACES};
use super::pixel::{Acc, Ctx, SpanNets, MAX_BESIDE, TAG_FIRST, TAG_OTHER};
use super::stats::TileCount;
use super::surface_grid::SurfaceGrid;
use crate::geometry::bezier::BezierNet;
use crate::intersect::accept::same_root;
use crate::intersect::certified::{
    in_piece, leaf_root, nearest_root, nearest_root_around, nearest_root_beside, Leaf, RayForms,
    RaySearch,
};
use crate::intersect::hit::Status;
use crate::intersect::newton::Solve;
use crate::prior_map::Candidate;
use glam::DVec4;

impl Ctx<'_> {
    /// The certification of one pixel. Three kinds of pixel may hide the
    /// nearest root: a failed candidate in front of the accepted hit (a
    /// start outside Newton's basin, a jump of Newton to another layer, a
    /// crack of the map that left only a farther sheet); a pixel whose
    /// candidates all failed without a hit (at a silhouette the map's
    /// coverage stops short of the true one); and, near a fold (`fold`), a
    /// hit that came from a borrowed, flipped or farther candidate (which
    /// may be the far sheet's). A hit from the pixel's own nearest layer
    /// keeps to that layer's sheet (Newton rejects roots across a fold)
    /// and is not searched. First, if the map shows the lost sheet all
    /// around this pixel, it gets second starts from the 8 neighbouring
    /// pixels' layers of that sheet (cheap); then the certified
    /// subdivision search ([`crate::intersect::certified`]) decides, on the
    /// hit's surface (whose hit is a known root, certified by its corner
    /// pieces), the lost candidate's and the surfaces the neighbouring
    /// pixels show in front of the hit, between the near plane and the
    /// accepted hit: the nearest root it finds wins; if none exists the
    /// accepted hit (or the miss) stands; if a part could be neither
    /// excluded nor solved, the pixel reports `Unresolved`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn rescue(
        &self,
        i: usize,
        j: usize,
        xr: f64,
        yr: f64,
        acc: &mut Acc,
        count: &mut TileCount,
        fold: bool,
    ) {
        let z = acc.best.map_or(f64::INFINITY, |(_, z, _)| z);
        // the nearest failed candidate, if it lies in front of the hit (or
        // there is no hit)
        let lost = acc
            .lost
            .filter(|&(l, _, t)| acc.best.is_none() || l.depth + self.lost_margin(z, t, acc) < z)
            .map(|(l, _, _)| l)
            // A lost candidate whose root the trims rejected hides nothing
            // if the hull tree shows that its surface has no kept point
            // on the ray in front of the hit (the rejected root lies deep
            // in a trimmed-away part: the pieces about it are wholly
            // outside the kept region).
            .filter(|l| {
                acc.best.is_none()
                    || acc.lost_rejected.is_none()
                    || !self.tree_misses(l.surface as usize, xr, yr, z)
            });
        match (acc.best.is_some(), lost) {
            // nothing failed: no candidate at all (or only behind the eye
            // or beyond far) and nothing the hulls could not exclude, or
            // a hit away from any silhouette
            (false, None) if !acc.unproven_miss => return,
            // a hit near a fold from the pixel's own nearest layer: Newton
            // keeps to that layer's sheet (it rejects a root across the
            // fold), so it is that sheet's root
            // (but the failed surfaces beside it are searched)
            (true, None) if !fold || acc.best.is_some_and(|b| b.2 == TAG_FIRST) => {
                let beside = self.beside(acc, None, xr, yr, z);
                let own = self.other_sheet(acc, xr, yr, z);
                if beside[0].is_some() || own.is_some() {
                    count.certified += 1;
                    self.beside_search(xr, yr, &beside, own, z, acc, count);
                }
                return;
            }
            _ => {}
        }
        if let (None, Some(l)) = (acc.best, lost) {
            // No hit: the miss stands if the hull tree excludes every
            // surface the certified search would examine (the lost
            // candidate's, the 3x3 block's and the grid's).
            if self.hull_miss(i, j, xr, yr, std::slice::from_ref(&l), acc) {
                return;
            }
        }
        if let Some(l) = lost {
            let inside = acc.lost_rejected.is_none()
                && surrounded(
                    self.map,
                    i,
                    j,
                    &l,
                    self.map.margin.max(1),
                    self.slack(l.depth),
                );
            if inside && self.neighbour_starts(i, j, xr, yr, &l, z, acc) {
                count.rescued += 1;
                return;
            }
        }
        count.certified += 1;
        let beside = self.beside(acc, lost, xr, yr, z);
        let lost = lost.map(|l| (l.surface, acc.lost_rejected));
        self.certified_rescue(i, j, xr, yr, lost, &beside, z, acc, count);
    }

    /// The failed candidates of [`Acc::beside`] whose surfaces are
    /// searched in front of the hit at depth `z`, besides the hit's and
    /// the `lost` candidate's: of another surface, about the hit's depth
    /// (in front of it by less than the lost margin, or behind it by at
    /// most BORROWED_BEHIND_FOOT footprints: its depth is a neighbouring
    /// pixel's), and not excluded by its surface's hull tree in front of
    /// the hit. Where two patches of a grid overlap at their common edge
    /// by a hair, the nearer one's edge can stand in front of the hit over
    /// a sliver narrower than the tessellation's chord error: no layer
    /// shows it, and Newton from a neighbour's layer leaves the domain
    /// (10,000-patch grid, 512²: 37 of the 57 pixels with a farther root).
    /// None without a hit.
    fn beside(
        &self,
        acc: &Acc,
        lost: Option<Candidate>,
        xr: f64,
        yr: f64,
        z: f64,
    ) -> [Option<Candidate>; MAX_BESIDE] {
        let mut out = [None; MAX_BESIDE];
        let Some((h, _, _)) = acc.best else {
            return out;
        };
        let lim = z + BORROWED_BEHIND_FOOT * self.foot(z);
        let mut n = 0;
        for b in acc.beside.iter().flatten() {
            if b.surface != h.surface
                && lost.is_none_or(|l| l.surface != b.surface)
                && b.depth < lim
                && !self.tree_misses(b.surface as usize, xr, yr, z)
            {
                out[n] = Some(*b);
                n += 1;
            }
        }
        out
    }

    /// How far in front of the hit at depth `z` a failed candidate of tag
    /// `t` must lie for the pixel to be certified: [`Ctx::jump`], except
    /// when the pixel's nearest own layer failed and a farther one hit,
    /// where the relative part alone ([`JUMP_REL`]): the nearest fragment
    /// at the pixel centre failing beside a farther one's root is how a
    /// thin wall's near sheet shows when a pixel is as wide as the wall
    /// (teacup 64^2).
    #[inline]
    pub(super) fn lost_margin(&self, z: f64, t: u8, acc: &Acc) -> f64 {
        if t == TAG_FIRST && acc.best.is_some_and(|b| b.2 != TAG_FIRST) {
            JUMP_REL * z.abs()
        } else {
            self.jump(z)
        }
    }

    /// Second starts for lost candidate `l` from the 8 neighbouring
    /// pixels' layers of its sheet: true (and `acc` updated) if one
    /// converged distinctly in front of the hit at depth `z`.
    #[allow(clippy::too_many_arguments)]
    fn neighbour_starts(
        &self,
        i: usize,
        j: usize,
        xr: f64,
        yr: f64,
        l: &Candidate,
        z: f64,
        acc: &mut Acc,
    ) -> bool {
        let sl = self.slack(l.depth);
        for k in neighbours8(self.map, i, j) {
            for c in self.map.layers[k].iter() {
                if c.surface != l.surface || c.orient != l.orient || (c.depth - l.depth).abs() > sl
                {
                    continue;
                }
                let mut trial = Acc::default();
                self.try_candidate(c, xr, yr, &mut trial, TAG_OTHER);
                acc.iters = acc.iters.saturating_add(trial.iters);
                if let Some((h, d, _)) = trial.best {
                    if d + self.slack(z) < z {
                        acc.best = Some((h, d, TAG_OTHER));
                        return true;
                    }
                }
            }
        }
        false
    }

    /// True if the ray through pixel `(i, j)` of the map, through `(xr,
    /// yr)`, provably meets none of the surfaces of the candidates `cands`
    /// and of the layers of the pixel's 3x3 block (trims included),
    /// nor those the [`SurfaceGrid`] lists for it, between the near and
    /// the far limit, by the convex hulls of their Bézier pieces alone
    /// ([`Ctx::tree_misses`]): every candidate's solve would fail, and the
    /// certified search, which examines those surfaces
    /// ([`Ctx::search_surfaces`], then the grid's), would find nothing.
    pub(super) fn hull_miss(
        &self,
        i: usize,
        j: usize,
        xr: f64,
        yr: f64,
        cands: &[Candidate],
        acc: &Acc,
    ) -> bool {
        let block = block3(self.map, i, j).flat_map(|k| self.map.layers[k].iter());
        let mut seen = [-1i32; HULL_SURFACES];
        let mut n = 0;
        for c in cands.iter().chain(block) {
            if c.surface < 0 || seen[..n].contains(&c.surface) {
                continue;
            }
            if n == HULL_SURFACES {
                return false;
            }
            seen[n] = c.surface;
            n += 1;
            if self.misses(c, xr, yr, acc) {
                continue;
            }
            // (a trimmed surface too: the tree skips its pieces wholly
            // outside the kept region, so a ray through a hole wider than
            // the tree's stop size is excluded as well)
            let sid = c.surface as usize;
            if !self.tree_misses(sid, xr, yr, f64::INFINITY) {
                return false;
            }
        }
        // and the surfaces the certified search adds from the grid
        self.grid_misses(i, j, xr, yr, &seen[..n])
    }

    /// True if the ray through map pixel `(i, j)`, through `(xr, yr)`,
    /// provably meets none of the surfaces the [`SurfaceGrid`] lists for
    /// it that are not in `skip` ([`Ctx::tree_misses`], trims included),
    /// examining at most [`HULL_SURFACES`] of them.
    fn grid_misses(&self, i: usize, j: usize, xr: f64, yr: f64, skip: &[i32]) -> bool {
        let grid = self.grid();
        let mut n = 0;
        for e in grid.over(i + self.oi, j + self.oj, xr, yr) {
            let sid = e.surface as i32;
            if skip.contains(&sid) {
                continue;
            }
            n += 1;
            if n > HULL_SURFACES || !self.tree_misses(sid as usize, xr, yr, f64::INFINITY) {
                return false;
            }
        }
        true
    }

    /// The render's [`SurfaceGrid`], built on first use.
    fn grid(&self) -> &SurfaceGrid {
        self.grid
            .get_or_init(|| SurfaceGrid::build(self.camera, self.cam, self.prm.near))
    }

    /// The surfaces the certified search examines in front of depth `z`:
    /// `first` (the hit's surface and the lost candidate's, if any); then
    /// the other surfaces this pixel and its 8 neighbours show in front of
    /// `z` (where two patches meet, their separately tessellated edges
    /// leave sub-pixel cracks, and at a silhouette the map's coverage
    /// stops short of the true one, so the nearer root may have no
    /// fragment at this pixel).
    fn search_surfaces(
        &self,
        i: usize,
        j: usize,
        first: [Option<i32>; 2],
        beside: &[Option<Candidate>],
        z: f64,
    ) -> Surfaces {
        let mut out = Surfaces {
            sids: [-1; SEARCHED],
            starts: [None; SEARCHED],
            n: 0,
        };
        for s in first.into_iter().flatten() {
            if !out.sids[..out.n].contains(&s) {
                out.sids[out.n] = s;
                out.n += 1;
            }
        }
        // the failed candidates beside the hit, then at most
        // MAX_NEIGHBOUR_SURFACES more from the 3x3 block
        let mut cap = 2 + MAX_NEIGHBOUR_SURFACES;
        for c in beside.iter().flatten() {
            if !out.sids[..out.n].contains(&c.surface) {
                out.sids[out.n] = c.surface;
                out.starts[out.n] = Some(*c);
                out.n += 1;
                cap += 1;
            }
        }
        for k in block3(self.map, i, j) {
            for c in self.map.layers[k].iter() {
                if c.surface >= 0
                    && c.depth < z + self.jump(z)
                    && !out.sids[..out.n].contains(&c.surface)
                {
                    if out.n == cap {
                        return out;
                    }
                    out.sids[out.n] = c.surface;
                    out.starts[out.n] = Some(*c);
                    out.n += 1;
                }
            }
        }
        out
    }

    /// A root of the pixel ray through `(xr, yr)` on surface `sid`, found
    /// by Newton from a neighbouring pixel's layer `start` of it, and
    /// whether the accept step keeps it; tried only where it can spare the
    /// certified search: on a trimmed surface (a rejected root is a known
    /// root for [`nearest_root_around`], which then needs no subdivision
    /// about it) and on a surface the ray meets at most once
    /// ([`Ctx::single_root`]: the root found is its only one). Adds
    /// Newton's iterations to `iters`.
    fn start_root(
        &self,
        sid: i32,
        start: Option<Candidate>,
        single: bool,
        xr: f64,
        yr: f64,
        iters: &mut u32,
    ) -> Option<(Solve, bool)> {
        let c = start.filter(|_| single || self.accept.tests(sid as usize))?;
        let o = self.newton(&c, xr, yr);
        *iters = iters.saturating_add(o.iterations);
        let kept = self
            .accept
            .root(sid as usize, o.u, o.v, o.t, o.residual)
            .is_some();
        (o.status == Status::Converged).then_some((o, kept))
    }

    /// The certified search in front of the hit at depth `z` (or of the
    /// near-to-far range without one): the nearest root found replaces the
    /// hit; a part left undecided in front of it makes the pixel
    /// `Unresolved`.
    #[allow(clippy::too_many_arguments)]
    fn certified_rescue(
        &self,
        i: usize,
        j: usize,
        xr: f64,
        yr: f64,
        lost: Option<(i32, Option<(f64, f64)>)>,
        beside: &[Option<Candidate>],
        z: f64,
        acc: &mut Acc,
        count: &mut TileCount,
    ) {
        // only a root distinctly nearer than the accepted hit replaces it
        // (the accepted one is Newton-converged; a root within the search's
        // `same_root` of it is the same root)
        let hi = if z.is_finite() {
            // nearer by more than the search's `same_root` (a second root
            // of a grazing double root half a footprint nearer is still
            // the nearer root: the known root's corner pieces exclude the
            // rest cheaply, see `nearest_root_beside`)
            z - same_root(z, self.prm.tol_px, self.foot(z))
        } else {
            self.prm.far
        };
        // the accepted hit, a known root of its surface
        let known = acc.best.map(|(h, _, _)| (h.surface, (h.u, h.v)));
        // the lost candidate's rejected root, a known root of its surface
        let rejected = lost.and_then(|(s, r)| r.map(|r| (s, r)));
        let surfaces =
            self.search_surfaces(i, j, [known.map(|k| k.0), lost.map(|l| l.0)], beside, z);
        let mut sought = Sought::default();
        for k in 0..surfaces.n {
            let sid = surfaces.sids[k];
            let top = sought.top(hi);
            let root = known.filter(|k| k.0 == sid).map(|k| k.1);
            let mut rej = rejected.filter(|k| k.0 == sid).map(|k| k.1);
            // A surface the ray meets at most once holds nothing but a
            // root already known: the accepted hit (nothing nearer on its
            // surface) or a rejected root (no kept root on it).
            let single = self.single_root(sid as usize, xr, yr);
            if single && (root.is_some() || rej.is_some()) {
                continue;
            }
            if root.is_none() && rej.is_none() {
                let start = surfaces.starts[k];
                match self.start_root(sid, start, single, xr, yr, &mut acc.iters) {
                    // its only root: a candidate if nearer, no search
                    Some((o, true)) if single => {
                        if o.depth > self.prm.near && o.depth < top {
                            sought.found = Some((o, o.depth, sid));
                        }
                        continue;
                    }
                    Some((_, false)) if single => continue,
                    Some((o, false)) => rej = Some((o.u, o.v)),
                    _ => {}
                }
            }
            self.search_one(xr, yr, sid, top, root, rej, &mut sought, &mut acc.iters);
        }
        // Then the surfaces the map shows nowhere around the pixel but
        // whose control net's image holds it, nearest control depth first:
        // a sliver of a surface seen edge-on can hold the nearest root and
        // cover no pixel centre nearby ([`SurfaceGrid`]). Only a root
        // nearer by JUMP_REL is sought there: faces that meet within a hair
        // of the hit, which the map's layers may leave out, would each
        // cost a certified search down to the tolerance (the human head),
        // and a sliver in front of the model lies well in front.
        let grid = self.grid();
        for e in grid.over(i + self.oi, j + self.oj, xr, yr) {
            let top = sought.top(hi);
            let top = if top.is_finite() {
                top - JUMP_REL * top.abs()
            } else {
                top
            };
            if !(e.zmin < top) {
                // this and every later entry lie wholly behind `top`
                break;
            }
            let sid = e.surface as i32;
            if surfaces.sids[..surfaces.n].contains(&sid) {
                continue;
            }
            self.search_one(xr, yr, sid, top, None, None, &mut sought, &mut acc.iters);
        }
        self.conclude(sought, z, acc, count);
    }

    /// The certified search of surface `sid` for the nearest root of the
    /// pixel ray through `(xr, yr)` with depth in `(near, top)`, `root` a
    /// known root of it on this surface (see [`nearest_root_beside`]) and
    /// `rej` a root of it outside its kept region (see
    /// [`nearest_root_around`]); with neither, first the hull tree, which
    /// may show the whole surface beside the ray. A nearer root replaces
    /// the one `s` holds, and a part left undecided lowers its
    /// `unresolved`.
    #[allow(clippy::too_many_arguments)]
    fn search_one(
        &self,
        xr: f64,
        yr: f64,
        sid: i32,
        top: f64,
        root: Option<(f64, f64)>,
        rej: Option<(f64, f64)>,
        s: &mut Sought,
        iters: &mut u32,
    ) {
        if root.is_none() && rej.is_none() && self.tree_misses(sid as usize, xr, yr, top) {
            // the ray passes beside the whole surface in front of `top`
            return;
        }
        let SpanNets { rects, tree } = self.span_nets(sid as usize);
        // only the spans whose control net's image contains the pixel and
        // whose smallest control depth lies in front of `top`
        let nets = tree
            .nets()
            .zip(rects)
            .filter(|&((_, z), r)| in_rect(r, xr, yr) && !(z >= top))
            .map(|((n, _), _)| n);
        let mut search = Certify {
            ctx: self,
            sid: sid as usize,
            xr,
            yr,
            persp: self.camera.is_perspective(),
            iters: 0,
        };
        let near = self.prm.near;
        let out = match (root, rej) {
            (None, None) => nearest_root(nets, &mut search, near, top),
            (Some(r), None) => nearest_root_beside(nets, &mut search, near, top, r),
            _ => nearest_root_around(nets, &mut search, near, top, root, rej),
        };
        *iters = iters.saturating_add(search.iters);
        if out.is_unresolved() {
            s.unresolved = s.unresolved.min(out.unresolved);
        }
        if let Some((o, d)) = out.best {
            if d < top {
                s.found = Some((o, d, sid));
            }
        }
    }

    /// Take a certified search's outcome `s` in front of the hit at depth
    /// `z` (or of the near-to-far range without one): its nearest root
    /// replaces the hit if nearer, with no part left undecided in front of
    /// it, and kept by the accept step; else a part left undecided in
    /// front of the hit makes the pixel `Unresolved`.
    fn conclude(&self, s: Sought, z: f64, acc: &mut Acc, count: &mut TileCount) {
        let Sought { found, unresolved } = s;
        if let Some((o, d, sid)) = found {
            if d < z && !(unresolved < d) {
                if let Some(h) = self.accept.root(sid as usize, o.u, o.v, o.t, o.residual) {
                    acc.best = Some((h, d, TAG_OTHER));
                    count.rescued += 1;
                    return;
                }
            }
        }
        if unresolved < z {
            count.lost += 1;
            acc.best = None;
            acc.first_fail = Some((Status::Unresolved, f64::NAN));
        }
    }

    /// The hit's surface and root, if a root of its other sheet may lie
    /// in front of the hit at depth `z`. The hit's sheet is the sign of
    /// the projection's Jacobian at the hit (`-orient`, see `solve`).
    /// Unless the hull tree shows that the ray meets the surface in front
    /// of the hit on pieces of that sign alone ([`HullTree::one_sheet`]),
    /// another sheet may hold a nearer root: where an open surface turns
    /// away just before its edge, its back shows over a sliver that no
    /// pixel centre of the map reaches and no layer of the window holds
    /// (10,000-patch grid, 512²: 13 of the 20 pixels with a farther root
    /// before this test).
    fn other_sheet(&self, acc: &Acc, xr: f64, yr: f64, z: f64) -> Option<(i32, (f64, f64))> {
        let ((h, _, _), r) = acc.best.zip(acc.root)?;
        if r.surface != h.surface || r.orient == 0 || self.single_root(h.surface as usize, xr, yr) {
            return None;
        }
        let hi = z - same_root(z, self.prm.tol_px, self.foot(z));
        let stop = SHEET_STOP * self.prm.pixel;
        let gone = |u, v| self.accept.excludes(h.surface as usize, u, v);
        let tree = &self.span_nets(h.surface as usize).tree;
        // (a surface reaching behind the near plane is not tested: its
        // image says nothing of its sheets there)
        let one = tree.one_sheet(xr, yr, hi, -r.orient, stop, SHEET_BUDGET, gone);
        (one == Some(false)).then_some((h.surface, (h.u, h.v)))
    }

    /// The certified search in front of the hit at depth `z` of the hit's
    /// surface where its other sheet may lie in front (`own`: the surface
    /// and the hit, a known root of it; [`Ctx::other_sheet`]), and of the
    /// surfaces of the failed candidates `beside` (about the hit's depth,
    /// not excluded by their hulls): the nearest root found replaces the
    /// hit; a part left undecided in front of it makes the pixel
    /// `Unresolved`.
    #[allow(clippy::too_many_arguments)]
    fn beside_search(
        &self,
        xr: f64,
        yr: f64,
        beside: &[Option<Candidate>],
        own: Option<(i32, (f64, f64))>,
        z: f64,
        acc: &mut Acc,
        count: &mut TileCount,
    ) {
        let hi = z - same_root(z, self.prm.tol_px, self.foot(z));
        let mut sought = Sought::default();
        if let Some((sid, root)) = own {
            self.search_one(
                xr,
                yr,
                sid,
                hi,
                Some(root),
                None,
                &mut sought,
                &mut acc.iters,
            );
        }
        for b in beside.iter().flatten() {
            let top = sought.top(hi);
            self.search_one(
                xr,
                yr,
                b.surface,
                top,
                None,
                None,
                &mut sought,
                &mut acc.iters,
            );
        }
        self.conclude(sought, z, acc, count);
    }
}

impl Ctx<'_> {
    /// True if the ray through `(xr, yr)` provably meets no point of
    /// surface `sid` between the near plane and depth `hi`, by the hulls
    /// and smallest control depths of its pieces in the surface's
    /// [`HullTree`], or by the trims (a piece wholly outside a trimmed
    /// surface's kept region holds no hit).
    pub(super) fn tree_misses(&self, sid: usize, xr: f64, yr: f64, hi: f64) -> bool {
        let stop = HULL_STOP * self.prm.pixel;
        let gone = |u, v| self.accept.excludes(sid, u, v);
        self.span_nets(sid)
            .tree
            .misses(xr, yr, hi, stop, HULL_BUDGET, gone)
    }

    /// Surface `sid`'s camera-space Bézier nets, their image rectangles
    /// and hull tree, built on first use.
    fn span_nets(&self, sid: usize) -> &SpanNets {
        let persp = self.camera.is_perspective();
        self.bez[sid].get_or_init(|| {
            let nets = crate::geometry::bezier::nets(&self.cam[sid]);
            let rects = nets.iter().map(|n| image_rect(n, persp)).collect();
            let tree = HullTree::new(nets, persp, self.prm.near);
            SpanNets { rects, tree }
        })
    }
}

/// True if the projection-plane point `(x, y)` lies in rectangle `r =
/// [x0, x1, y0, y1]`.
#[inline]
pub(super) fn in_rect(r: &[f64; 4], x: f64, y: f64) -> bool {
    r[0] <= x && x <= r[1] && r[2] <= y && y <= r[3]
}

/// [`Ctx::tree_misses`] gives up on a piece whose image is at most this
/// many pixels wide and still not beside the ray (the ray passes within
/// about that of the surface, or meets it): Newton and the certified
/// search decide.
const HULL_STOP: f64 = 2.0;
/// Smallest piece (pixels) that [`Ctx::other_sheet`] splits: a piece in
/// front of the hit that straddles a fold of the hit's surface and is not
/// beside the ray at this size sends the pixel to the certified search.
const SHEET_STOP: f64 = 0.25;
/// Most pieces one [`Ctx::other_sheet`] query examines.
const SHEET_BUDGET: usize = 128;
/// Most surfaces [`Ctx::hull_miss`] examines (more: it gives up).
const HULL_SURFACES: usize = 8;
/// Most pieces [`Ctx::tree_misses`] examines per surface and query.
const HULL_BUDGET: usize = 32;

/// The surfaces a pixel's certified search examines
/// ([`Ctx::search_surfaces`]), and for those a neighbouring pixel
/// brought in, that pixel's layer of it (a Newton start).
struct Surfaces {
    sids: [i32; SEARCHED],
    starts: [Option<Candidate>; SEARCHED],
    n: usize,
}

/// What a certified search over several surfaces in front of a hit has
/// found so far: the nearest root (its solve, depth and surface) and the
/// smallest depth left undecided.
#[derive(Clone, Copy)]
struct Sought {
    found: Option<(Solve, f64, i32)>,
    unresolved: f64,
}

impl Default for Sought {
    fn default() -> Self {
        Sought {
            found: None,
            unresolved: f64::INFINITY,
        }
    }
}

impl Sought {
    /// The depth a further root must lie in front of: the nearest found,
    /// else `hi`.
    fn top(&self, hi: f64) -> f64 {
        self.found.map_or(hi, |f| f.1)
    }
}

/// Most surfaces [`Ctx::search_surfaces`] lists.
const SEARCHED: usize = 2 + MAX_BESIDE + MAX_NEIGHBOUR_SURFACES;

/// The projection-plane rectangle `[x0, x1, y0, y1]` of a camera-space
/// Bézier net's control points (which contains the patch's image when
/// every control point is in front of the eye: the image of the convex hull
/// is the hull of the images); the whole plane otherwise.
pub(super) fn image_rect(n: &BezierNet, persp: bool) -> [f64; 4] {
    let mut r = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for h in &n.net {
        let (x, y) = if persp {
            if !(h.z > 0.0) {
                return [
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                ];
            }
            (h.x / h.z, h.y / h.z)
        } else {
            (h.x / h.w, h.y / h.w)
        };
        r = [r[0].min(x), r[1].max(x), r[2].min(y), r[3].max(y)];
    }
    if r.iter().all(|v| !v.is_nan()) {
        r
    } else {
        [
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
        ]
    }
}

/// One certified search of a pixel ray on one camera-space surface.
struct Certify<'c, 'a> {
    ctx: &'c Ctx<'a>,
    sid: usize,
    xr: f64,
    yr: f64,
    persp: bool,
    iters: u32,
}

impl RayForms for Certify<'_, '_> {
    #[inline]
    fn forms(&self, h: DVec4) -> (f64, f64, f64) {
        // the pixel ray through the eye (perspective: x = xr z, y = yr z)
        // or along z (orthographic: x = xr, y = yr); depth = camera z
        if self.persp {
            (h.x - self.xr * h.z, h.y - self.yr * h.z, h.z / h.w)
        } else {
            (h.x - self.xr * h.w, h.y - self.yr * h.w, h.z / h.w)
        }
    }
}

impl Certify<'_, '_> {
    /// One pixel footprint (camera-space length) at depth `z`.
    #[inline]
    fn foot(&self, z: f64) -> f64 {
        self.ctx.foot(z.max(self.ctx.prm.near))
    }
}

impl RaySearch for Certify<'_, '_> {
    type Root = Solve;
    fn leaf_size(&self, z: f64) -> f64 {
        self.foot(z)
    }
    fn hit_size(&self, z: f64) -> f64 {
        // f1, f2 within this of 0 at depth >= z: residual below tol_px / 2
        0.5 * self.ctx.prm.tol_px * self.foot(z)
    }
    fn same_root(&self, z: f64) -> f64 {
        same_root(z, self.ctx.prm.tol_px, self.foot(z))
    }
    fn solve(&mut self, u: f64, v: f64, pc: &BezierNet, tiny: bool) -> Leaf<Solve> {
        let r = self.newton(u, v, pc);
        let found = leaf_root(r, tiny, || self.point(u, v));
        let (accept, sid) = (self.ctx.accept, self.sid);
        Leaf::accepted(found, |o| {
            accept.root(sid, o.u, o.v, o.t, o.residual).is_some()
        })
    }
    fn excluded(&self, piece: &BezierNet) -> bool {
        self.ctx.accept.excludes(self.sid, piece.u, piece.v)
    }
    fn excluded_uv(&self, u: (f64, f64), v: (f64, f64)) -> bool {
        self.ctx.accept.excludes(self.sid, u, v)
    }
    fn early(&self) -> bool {
        // on trimmed surfaces, where a crossing of the ray may be a
        // rejected root (an untrimmed surface's search is unchanged)
        self.ctx.accept.tests(self.sid)
    }
    fn root_uv(&self, r: &Solve) -> Option<(f64, f64)> {
        Some((r.u, r.v))
    }
}

impl Certify<'_, '_> {
    /// The point at `(u, v)` as a root (a tiny piece's centre), if in range.
    fn point(&self, u: f64, v: f64) -> Option<(Solve, f64)> {
        let cx = self.ctx;
        let p = cx.cam[self.sid].point(u, v);
        let (px, py) = if self.persp {
            (p.x / p.z, p.y / p.z)
        } else {
            (p.x, p.y)
        };
        let res = (px - self.xr).hypot(py - self.yr) / cx.prm.pixel;
        let t = if self.persp {
            p.z * (self.xr * self.xr + self.yr * self.yr + 1.0).sqrt()
        } else {
            p.z
        };
        if !(p.z >= cx.prm.near && t > 0.0 && t <= cx.prm.far && res.is_finite()) {
            return None;
        }
        let o = Solve {
            u,
            v,
            iterations: 0,
            status: Status::Converged,
            residual: res,
            depth: p.z,
            t,
        };
        Some((o, p.z))
    }

    /// Newton from `(u, v)`: the root, its depth, and whether it lies in `pc`.
    fn newton(&mut self, u: f64, v: f64, pc: &BezierNet) -> Option<(Solve, f64, bool)> {
        let cx = self.ctx;
        let c = Candidate {
            surface: self.sid as i32,
            u,
            v,
            depth: 0.0,
            orient: 0,
        };
        let o = cx.newton(&c, self.xr, self.yr);
        self.iters = self.iters.saturating_add(o.iterations);
        if o.status != Status::Converged {
            return None;
        }
        Some((o, o.depth, in_piece(pc, o.u, o.v)))
    }
}
