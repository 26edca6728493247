//! Ray traversal: BVH near to far, Newton from each hit sub-patch's seeds,
//! nearest accepted hit kept (it prunes the rest of the traversal).

use super::bvh::{slab, MAX_DEPTH};
use super::flatten::{SubPatch, KEPT};
use super::Accel;
use crate::camera::{Camera, Window};
use crate::error::{Error, Result};
use crate::geometry::bezier::{locate, BezierNet};
use crate::geometry::surface::Surface;
use crate::intersect::accept::{same_root, z_fights, Accept};
use crate::intersect::batch::{par_rays, pixel_ray};
use crate::intersect::certified::{in_piece, leaf_root, nearest_root, Leaf, RayForms, RaySearch};
use crate::intersect::hit::{Hit, Status};
use crate::intersect::newton::planes::{solve, solve_from, Criteria, Planes};
use crate::intersect::newton::Solve;
use crate::intersect::newton::OVERLAP;
use crate::scene::Scene;
use glam::{DVec3, DVec4};
use std::sync::atomic::AtomicBool;

/// Rays per parallel work item.
const CHUNK: usize = 256;
/// Failed sub-patches remembered per ray for the second chance.
const MAX_FAILED: usize = 8;

/// One certified search of a sub-patch (see [`crate::intersect::certified`]).
struct Certify<'a> {
    /// The accept step roots pass.
    accept: Accept<'a>,
    s: &'a Surface,
    patch: SubPatch,
    pl: &'a Planes,
    o: DVec3,
    d: DVec3,
    c: &'a Criteria,
    /// Leaves: pieces 1/100 of the sub-patch's box across the ray.
    leaf: f64,
    iters: u32,
    /// The search's frame: the sub-patch's box centre `c`, to which the
    /// piece's net is translated ([`relative`]), the ray's origin `o - c`
    /// and its planes' offsets in that frame. A sub-patch far from the
    /// world origin (1e6 away) then keeps the precision of its own size in
    /// every hull test: the forms of its control points are not the small
    /// differences of two numbers of the offset's magnitude.
    o_rel: DVec3,
    d1: f64,
    d2: f64,
}

/// The net `h` translated by `-c` (homogeneous: `x - c w`), exactly up to
/// the rounding of coordinates of the net's own size.
fn relative(mut n: BezierNet, c: DVec3) -> BezierNet {
    for h in n.net.iter_mut() {
        *h = (h.truncate() - c * h.w).extend(h.w);
    }
    n
}

impl RayForms for Certify<'_> {
    #[inline]
    fn forms(&self, h: DVec4) -> (f64, f64, f64) {
        // `h` is a control point of the translated net (see `relative`)
        let x = h.truncate();
        (
            self.pl.n1.dot(x) + self.d1 * h.w,
            self.pl.n2.dot(x) + self.d2 * h.w,
            self.d.dot(x / h.w - self.o_rel),
        )
    }
}

impl Certify<'_> {
    /// Newton's acceptance tolerance at distance `t` along the ray.
    fn tol(&self, t: f64) -> f64 {
        self.c.tol_abs + self.c.tol_depth * (t.max(0.0) * self.c.forward.dot(self.d)).max(0.0)
    }
}

impl RaySearch for Certify<'_> {
    type Root = Solve;
    fn leaf_size(&self, _: f64) -> f64 {
        self.leaf
    }
    fn hit_size(&self, t: f64) -> f64 {
        // every point of a piece this narrow across the ray (both forms
        // within it: distance <= sqrt 2 times it < 0.71 tol) meets
        // Newton's tolerance at depth >= t
        0.5 * self.tol(t)
    }
    fn same_root(&self, t: f64) -> f64 {
        // roots of one surface closer than this along the ray are one root
        same_root(t, self.tol(t), 1.0)
    }
    fn solve(&mut self, u: f64, v: f64, pc: &BezierNet, tiny: bool) -> Leaf<Solve> {
        let r = self.newton(u, v, pc);
        let found = leaf_root(r, tiny, || self.point(u, v));
        let (accept, sid) = (self.accept, self.patch.surface as usize);
        Leaf::accepted(found, |o| {
            accept.root(sid, o.u, o.v, o.t, o.residual).is_some()
        })
    }
    fn excluded(&self, piece: &BezierNet) -> bool {
        self.accept
            .excludes(self.patch.surface as usize, piece.u, piece.v)
    }
    fn root_uv(&self, r: &Solve) -> Option<(f64, f64)> {
        Some((r.u, r.v))
    }
}

impl Certify<'_> {
    /// The point at `(u, v)` as a root (a tiny piece's centre), if in range.
    fn point(&self, u: f64, v: f64) -> Option<(Solve, f64)> {
        let p = self.s.point(u, v);
        let t = self.d.dot(p - self.o);
        let res = (self.pl.n1.dot(p) + self.pl.d1).hypot(self.pl.n2.dot(p) + self.pl.d2);
        if !(t > self.c.t_min && t <= self.c.t_max) {
            return None;
        }
        let r = Solve {
            status: Status::Converged,
            u,
            v,
            t,
            depth: t,
            iterations: 0,
            residual: res,
        };
        Some((r, t))
    }

    /// Newton from `(u, v)`: the root, its t, and whether it lies in `pc`.
    fn newton(&mut self, u: f64, v: f64, pc: &BezierNet) -> Option<(Solve, f64, bool)> {
        // Newton may roam (any root is an intersection); the piece is
        // resolved if the root lies in it (with the usual overlap)
        let r = solve_from(
            self.s,
            &self.patch.region(),
            self.o,
            self.d,
            self.pl,
            u,
            v,
            self.c,
            true,
        );
        self.iters = self.iters.saturating_add(r.iterations);
        (r.status == Status::Converged).then_some((r, r.t, in_piece(pc, r.u, r.v)))
    }
}

/// The nearest accepted hit of one ray so far, and what its second
/// chances left undecided.
struct Nearest<'a> {
    /// The accept step every root passes.
    accept: Accept<'a>,
    hit: Hit,
    t: f64,
    /// Smallest t of a part the certified search left unresolved.
    unresolved: f64,
    /// The first converged roots of the ray, nearest or not: (surface, u,
    /// v), for [`explained`].
    roots: [(u32, f64, f64); MAX_ROOTS],
    n_roots: usize,
}

impl Nearest<'_> {
    /// Pass converged root `r` on `surface` through the accept step and
    /// keep it if it is nearer. False if the root was rejected (the caller
    /// goes on as after a failed start).
    fn offer(&mut self, r: &Solve, surface: u32, kept: bool) -> bool {
        // a root known to lie in the kept region needs no trim test
        let accept = if kept { Accept::ALL } else { self.accept };
        // every converged root, kept or rejected, is a crossing of the
        // ray with its surface: it explains its neighbours' failures
        // ([`explained`] is about the geometry, not the trims)
        if self.n_roots < MAX_ROOTS {
            self.roots[self.n_roots] = (surface, r.u, r.v);
            self.n_roots += 1;
        }
        let Some(h) = accept.root(surface as usize, r.u, r.v, r.t, r.residual) else {
            return false;
        };
        if h.t < self.t {
            self.t = h.t;
            self.hit = h;
        }
        true
    }

    /// The second chance of failed sub-patch `pi` (entered at `entry`):
    /// the certified search, unless the patch lies behind the hit or its
    /// failure is [`explained`] by it. Returns the Newton iterations spent
    /// and whether the search ran.
    #[allow(clippy::too_many_arguments)]
    fn second_chance(
        &mut self,
        acc: &Accel,
        scene: &Scene,
        pi: usize,
        entry: f64,
        o: DVec3,
        d: DVec3,
        pl: &Planes,
        c: &Criteria,
    ) -> (u32, bool) {
        let sp = &acc.patches[pi];
        let surf = &scene.surfaces()[sp.surface as usize];
        if entry >= self.t || explained(sp, surf, &self.roots[..self.n_roots], d) {
            return (0, false);
        }
        let same = self.hit.is_hit() && self.hit.surface == sp.surface as i32;
        let (root, unresolved, it) =
            certify(self.accept, acc, scene, pi, o, d, pl, c, self.t, same);
        self.unresolved = self.unresolved.min(unresolved);
        if let Some((r, _)) = root {
            self.offer(&r, acc.patches[pi].surface, false);
        }
        (it, true)
    }
}

/// Converged roots remembered per ray for [`explained`].
const MAX_ROOTS: usize = 4;

/// True if the failure of sub-patch `sp` is explained by a converged root
/// of the ray (the accepted hit, a farther one, e.g. on a coincident
/// face, or one the trims rejected: each is a crossing of the ray with its
/// surface): the root lies on the same surface within the sub-patch's
/// interval widened by Newton's overlap but within its knot span (it sits
/// at the sub-patch's edge, and Newton from the centre was carried out of
/// it), and the ray is not
/// steep enough to cross the sub-patch more than once
/// ([`SubPatch::single_crossing`]); that root is not
/// nearer than the hit, so nothing nearer hides there. The most common
/// failures (neighbours of a converged sub-patch whose boxes the ray also
/// crosses) then cost no certified search.
fn explained(sp: &SubPatch, s: &Surface, roots: &[(u32, f64, f64)], d: DVec3) -> bool {
    // the widened interval, clipped to the sub-patch's own knot span: a
    // Bézier span is smooth, while beyond a knot the surface may crease
    // (a C0 knot), and a root across it explains nothing here
    let (ku, kv) = (s.knots_u().knots(), s.knots_v().knots());
    let (su, sv) = (sp.span_u as usize, sp.span_v as usize);
    let (mu, mv) = (OVERLAP * (sp.u1 - sp.u0), OVERLAP * (sp.v1 - sp.v0));
    let (a0, a1) = ((sp.u0 - mu).max(ku[su]), (sp.u1 + mu).min(ku[su + 1]));
    let (b0, b1) = ((sp.v0 - mv).max(kv[sv]), (sp.v1 + mv).min(kv[sv + 1]));
    sp.single_crossing(d)
        && roots
            .iter()
            .any(|&(sid, u, v)| sid == sp.surface && u >= a0 && u <= a1 && v >= b0 && v <= b1)
}

/// Certified search of sub-patch `pi` for a root with `t_min < t < t_max`
/// (`hit_same_surface`: the hit at `t_max` lies on this sub-patch's surface):
/// (nearest root found, smallest t of a part left unresolved (inf if
/// none), Newton iterations spent).
#[allow(clippy::too_many_arguments)]
fn certify(
    accept: Accept,
    acc: &Accel,
    scene: &Scene,
    pi: usize,
    o: DVec3,
    d: DVec3,
    pl: &Planes,
    c: &Criteria,
    t_max: f64,
    hit_same_surface: bool,
) -> (Option<(Solve, f64)>, f64, u32) {
    let patch = acc.patches[pi];
    let si = patch.surface as usize;
    let s = &scene.surfaces()[si];
    let (uc, vc) = (0.5 * (patch.u0 + patch.u1), 0.5 * (patch.v0 + patch.v1));
    let Some(span) = locate(acc.nets_of(scene, si), uc, vc) else {
        return (None, f64::INFINITY, 0);
    };
    let centre = 0.5 * (patch.lo + patch.hi);
    let piece = relative(span.sub(patch.u0, patch.u1, patch.v0, patch.v1), centre);
    let o_rel = o - centre;
    let mut search = Certify {
        accept,
        s,
        patch,
        pl,
        o,
        d,
        c,
        leaf: 1e-2 * (patch.hi - patch.lo).length(),
        iters: 0,
        o_rel,
        d1: -pl.n1.dot(o_rel),
        d2: -pl.n2.dot(o_rel),
    };
    // Only a root distinctly nearer than the accepted hit replaces it:
    // nearer by more than `same_root`, and, when the hit lies on this
    // sub-patch's own surface, by more than 1e-2 of the sub-patch box's
    // smallest extent (a second root of one surface closer than that to
    // the hit is a grazing double root at the same visible point;
    // excluding it would cost subdivision down to `same_root`, ~30
    // levels). The smallest extent, not the diagonal: a long thin
    // sub-patch (a fillet's quarter cylinder, 3.4 long and 0.3 across)
    // has two distinct roots 0.028 apart along a ray, below 1e-2 of its
    // diagonal. Another surface's root is searched down to `same_root`.
    let gap = if hit_same_surface {
        search
            .same_root(t_max)
            .max(1e-2 * (patch.hi - patch.lo).min_element())
    } else {
        search.same_root(t_max)
    };
    let hi = if t_max.is_finite() {
        t_max - gap
    } else {
        t_max
    };
    let out = nearest_root(std::slice::from_ref(&piece), &mut search, c.t_min, hi);
    let unresolved = if out.is_unresolved() {
        out.unresolved
    } else {
        f64::INFINITY
    };
    (out.best, unresolved, search.iters)
}

/// Intersect one ray `o + t d` (`d` unit) with the scene.
pub fn trace_ray(acc: &Accel, scene: &Scene, o: DVec3, d: DVec3, c: &Criteria) -> Hit {
    trace_ray_info(acc, scene, &Accept::ALL, o, d, c).0
}

/// What one ray did beyond its [`Hit`] (summed into [`TraceStats`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RayInfo {
    /// The certified subdivision search ran.
    pub certified: bool,
    /// Two surfaces converged within [`crate::intersect::accept::Z_FIGHT_REL`] of the
    /// nearest hit's distance (which one wins is decided by rounding).
    pub z_fight: bool,
}

/// Per-batch counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TraceStats {
    /// Rays that ran the certified search.
    pub certified: usize,
    /// Rays with z-fighting (see [`RayInfo::z_fight`]).
    pub z_fighting: usize,
}

impl TraceStats {
    fn add(&mut self, r: RayInfo) {
        self.certified += r.certified as usize;
        self.z_fighting += r.z_fight as usize;
    }
}

/// [`trace_ray`] with its [`RayInfo`].
pub fn trace_ray_info(
    acc: &Accel,
    scene: &Scene,
    accept: &Accept,
    o: DVec3,
    d: DVec3,
    c: &Criteria,
) -> (Hit, RayInfo) {
    let nodes = &acc.nodes;
    if nodes.is_empty() {
        return (Hit::miss(Status::NoSeed, 0), RayInfo::default());
    }
    let mut ray = RayTrace {
        acc,
        scene,
        o,
        d,
        inv: d.recip(),
        pl: Planes::new(o, d),
        c,
        nb: Nearest {
            accept: *accept,
            hit: Hit::miss(Status::NoSeed, 0),
            t: c.t_max,
            unresolved: f64::INFINITY,
            roots: [(0, 0.0, 0.0); MAX_ROOTS],
            n_roots: 0,
        },
        first_fail: None,
        iters: 0,
        info: RayInfo::default(),
        failed: [(0usize, f64::INFINITY); MAX_FAILED],
        n_failed: 0,
    };
    // near-to-far traversal; a node entered beyond the nearest hit is skipped
    let mut stack = [(0u32, 0.0f64); MAX_DEPTH + 8];
    let mut sp = 0usize;
    if let Some(t0) = ray.slab(nodes[0].lo, nodes[0].hi) {
        stack[0] = (0, t0);
        sp = 1;
    }
    while sp > 0 {
        sp -= 1;
        let (ni, tn) = stack[sp];
        if tn > ray.nb.t {
            continue;
        }
        let node = &nodes[ni as usize];
        if node.count > 0 {
            let (a, b) = (node.start as usize, (node.start + node.count) as usize);
            for pi in a..b {
                ray.visit(pi);
            }
        } else {
            sp = ray.push_children(&mut stack, sp, ni + 1, node.start);
        }
    }
    ray.finish()
}

/// The state of one ray's traversal.
struct RayTrace<'a> {
    acc: &'a Accel,
    scene: &'a Scene,
    o: DVec3,
    d: DVec3,
    inv: DVec3,
    pl: Planes,
    c: &'a Criteria,
    nb: Nearest<'a>,
    /// Status and residual of the first failed start (a miss reports it).
    first_fail: Option<(Status, f64)>,
    iters: u32,
    info: RayInfo,
    /// Sub-patches whose seeds all failed, nearest box entries kept.
    failed: [(usize, f64); MAX_FAILED],
    n_failed: usize,
}

impl RayTrace<'_> {
    /// Entry distance of the box `[lo, hi]`, if the ray enters it before
    /// the nearest hit so far.
    #[inline]
    fn slab(&self, lo: DVec3, hi: DVec3) -> Option<f64> {
        slab(lo, hi, self.o, self.inv, self.nb.t)
    }

    /// Push the children `l`, `r` of an inner node that the ray enters
    /// onto `stack` (above `sp`), the far one first so that the near one
    /// is popped first; the new stack size.
    #[inline]
    fn push_children(&self, stack: &mut [(u32, f64)], mut sp: usize, l: u32, r: u32) -> usize {
        let nodes = &self.acc.nodes;
        let tl = self.slab(nodes[l as usize].lo, nodes[l as usize].hi);
        let tr = self.slab(nodes[r as usize].lo, nodes[r as usize].hi);
        match (tl, tr) {
            (Some(a), Some(b)) => {
                let (near, far) = if a <= b {
                    ((l, a), (r, b))
                } else {
                    ((r, b), (l, a))
                };
                stack[sp] = far;
                stack[sp + 1] = near;
                sp += 2;
            }
            (Some(a), None) => {
                stack[sp] = (l, a);
                sp += 1;
            }
            (None, Some(b)) => {
                stack[sp] = (r, b);
                sp += 1;
            }
            (None, None) => {}
        }
        sp
    }

    /// Sub-patch `pi` of a leaf: its seeds if the ray enters its box; a
    /// sub-patch whose seeds leave it unsearched is kept for a second chance.
    fn visit(&mut self, pi: usize) {
        let patch = &self.acc.patches[pi];
        let Some(entry) = self.slab(patch.lo, patch.hi) else {
            return;
        };
        if !self.seeds(pi) {
            self.remember_failed(pi, entry);
        }
    }

    /// Newton from the seeds of sub-patch `pi`: the interval's centre; for
    /// leaves on the domain border, then the midpoint of each border edge
    /// (tried only if the previous seed failed). True if a root was
    /// accepted inside the sub-patch's own interval and the ray crosses it
    /// at most once (then nothing else can hide in it).
    fn seeds(&mut self, pi: usize) -> bool {
        let patch = &self.acc.patches[pi];
        let s = &self.scene.surfaces()[patch.surface as usize];
        let uc = 0.5 * (patch.u0 + patch.u1);
        let vc = 0.5 * (patch.v0 + patch.v1);
        let seeds = [
            (true, uc, vc),
            (patch.border & 1 != 0, patch.u0, vc),
            (patch.border & 2 != 0, patch.u1, vc),
            (patch.border & 4 != 0, uc, patch.v0),
            (patch.border & 8 != 0, uc, patch.v1),
        ];
        let region = patch.region();
        for &(on, u, v) in &seeds {
            if !on {
                continue;
            }
            let r = solve(s, &region, self.o, self.d, &self.pl, u, v, self.c);
            self.iters += r.iterations;
            if r.status == Status::Converged {
                // A root in the overlap (outside the sub-patch's own
                // interval) leaves the interval itself unsearched: it may
                // hold a nearer root (e.g. across a C0 crease), so it gets
                // the second chance too. A grazing ray can also cross one
                // sub-patch twice (near a silhouette): only if it is not
                // steeper than the sub-patch's slope bound; such hits get
                // the second chance too (a ring at silhouettes).
                let inside =
                    r.u >= patch.u0 && r.u <= patch.u1 && r.v >= patch.v0 && r.v <= patch.v1;
                let searched = inside && patch.single_crossing(self.d);
                let z_fight = z_fights(&self.nb.hit, patch.surface as i32, r.t);
                // a root in a sub-patch wholly inside the kept region needs
                // no trim test; one Newton carried beyond the sub-patch's
                // interval (into the overlap) does
                let kept = inside && patch.border & KEPT != 0;
                if self.nb.offer(&r, patch.surface, kept) {
                    self.info.z_fight |= z_fight;
                } else if self.first_fail.is_none() {
                    // rejected by the accept step (outside the kept
                    // region): a root found, not a hit; the other seeds
                    // would find it again
                    self.first_fail = Some((Status::LeftDomain, r.residual));
                }
                return searched;
            }
            if self.first_fail.is_none() {
                self.first_fail = Some((r.status, r.residual));
            }
        }
        false
    }

    /// Keep failed sub-patch `pi` (box entered at `entry`) for its second
    /// chance; with no room left, the nearest-entry one kept so far gets
    /// its second chance now (with the current, larger bound: still
    /// certified) and `pi` takes its place.
    fn remember_failed(&mut self, pi: usize, entry: f64) {
        if self.n_failed < MAX_FAILED {
            self.failed[self.n_failed] = (pi, entry);
            self.n_failed += 1;
            return;
        }
        let (k, _) = self
            .failed
            .iter()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |acc, (k, f)| {
                    if f.1 < acc.1 {
                        (k, f.1)
                    } else {
                        acc
                    }
                },
            );
        let (fpi, fentry) = self.failed[k];
        self.failed[k] = (pi, entry);
        self.second_chance(fpi, fentry);
    }

    /// The second chance of failed sub-patch `pi` ([`Nearest::second_chance`]).
    fn second_chance(&mut self, pi: usize, entry: f64) {
        let (it, ran) = self.nb.second_chance(
            self.acc, self.scene, pi, entry, self.o, self.d, &self.pl, self.c,
        );
        self.iters = self.iters.saturating_add(it);
        self.info.certified |= ran;
    }

    /// Second chances of the failed sub-patches, then the ray's outcome.
    ///
    /// A sub-patch in front of the accepted hit whose seeds all failed may
    /// hold the nearest root (a start outside Newton's basin, e.g. with a
    /// crowded rational parametrisation, or at a C0 crease); reporting the
    /// farther hit would then be a silent wrong answer. Each such
    /// sub-patch is searched by certified subdivision (convex-hull
    /// exclusion, Newton on small pieces); if a part of it in front of the
    /// hit can be neither excluded nor solved, the ray reports UNRESOLVED.
    fn finish(mut self) -> (Hit, RayInfo) {
        for k in 0..self.n_failed {
            let (pi, entry) = self.failed[k];
            self.second_chance(pi, entry);
        }
        let nb = &self.nb;
        let mut best = nb.hit;
        if nb.unresolved < nb.t {
            best = Hit::miss(Status::Unresolved, 0);
        } else if !best.is_hit() {
            if let Some((st, res)) = self.first_fail {
                best = Hit::miss(st, 0);
                best.residual = res;
            }
        }
        best.iterations = self.iters;
        (best, self.info)
    }
}

/// Intersect a batch of rays (`dirs` unit), in parallel over chunks; the
/// result does not depend on the thread count (every ray is independent).
/// `cancel` is checked between chunks; when set, the batch stops with
/// [`Error::Interrupted`].
pub fn trace(
    acc: &Accel,
    scene: &Scene,
    accept: &Accept,
    origins: &[DVec3],
    dirs: &[DVec3],
    c: &Criteria,
    cancel: &AtomicBool,
) -> Result<(Vec<Hit>, TraceStats)> {
    let n = origins.len().min(dirs.len());
    let (out, st) = par_rays(n, CHUNK, cancel, |i, st: &mut TraceStats| {
        let (hit, info) = trace_ray_info(acc, scene, accept, origins[i], dirs[i], c);
        st.add(info);
        hit
    });
    Ok((out, sum(&st)?))
}

/// Counters of all chunks, in chunk order (integer sums: order-free
/// anyway); `Interrupted` if a chunk was cancelled.
fn sum(parts: &[Option<TraceStats>]) -> Result<TraceStats> {
    let mut all = TraceStats::default();
    for p in parts {
        all = add(all, &p.ok_or(Error::Interrupted)?);
    }
    Ok(all)
}

fn add(a: TraceStats, b: &TraceStats) -> TraceStats {
    TraceStats {
        certified: a.certified + b.certified,
        z_fighting: a.z_fighting + b.z_fighting,
    }
}

/// Intersect every pixel ray of `cam` (row-major, the rays of
/// `Camera::ray`, i.e. exactly those of `Camera.rays()`). Hits closer than
/// the camera's near plane (depth along `forward` below `near`) are
/// rejected like hits at `t <= t_min`.
pub fn trace_camera(
    acc: &Accel,
    scene: &Scene,
    accept: &Accept,
    cam: &Camera,
    c: &Criteria,
    cancel: &AtomicBool,
) -> Result<(Vec<Hit>, TraceStats)> {
    trace_window(acc, scene, accept, cam, &Window::full(cam), c, cancel)
}

/// [`trace_camera`] for the pixels of `win` only (row-major over the
/// window): each ray depends only on its pixel, so the hits are bitwise
/// those of the same pixels of [`trace_camera`].
pub fn trace_window(
    acc: &Accel,
    scene: &Scene,
    accept: &Accept,
    cam: &Camera,
    win: &Window,
    c: &Criteria,
    cancel: &AtomicBool,
) -> Result<(Vec<Hit>, TraceStats)> {
    let (out, st) = par_rays(win.len(), CHUNK, cancel, |k, st: &mut TraceStats| {
        let (o, d, cr) = pixel_ray(cam, win, k, c);
        let (hit, info) = trace_ray_info(acc, scene, accept, o, d, &cr);
        st.add(info);
        hit
    });
    Ok((out, sum(&st)?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::surface::Surface;
    use std::sync::Arc;

    /// Bilinear square [-1, 1]^2 at z = 0 and a bicubic bump above it.
    fn scene() -> Scene {
        let sq = Surface::try_new(
            vec![
                DVec3::new(-1., -1., 0.),
                DVec3::new(-1., 1., 0.),
                DVec3::new(1., -1., 0.),
                DVec3::new(1., 1., 0.),
            ],
            2,
            2,
            vec![0., 0., 1., 1.],
            vec![0., 0., 1., 1.],
            1,
            1,
            None,
        )
        .unwrap();
        Scene::new(vec![Arc::new(sq)])
    }

    #[test]
    fn plane_hits_at_exact_depth_and_misses_outside() {
        let sc = scene();
        let acc = Accel::build(&sc, 1e-3).unwrap();
        let c = Criteria {
            tol_abs: 1e-12,
            tol_depth: 0.0,
            forward: DVec3::ZERO,
            max_iter: 16,
            t_min: 1e-9,
            t_max: f64::INFINITY,
        };
        let d = DVec3::new(0.1, -0.2, -1.0).normalize();
        let o = DVec3::new(0.3, 0.4, 2.0);
        let h = trace_ray(&acc, &sc, o, d, &c);
        assert!(h.is_hit());
        // exact: t = 2 / |d.z|; tol 1e-12 off the ray, ~1e-12 along it
        assert!((h.t - 2.0 / d.z.abs()).abs() < 1e-11);
        let p = o + d * h.t;
        assert!((h.u - (p.x + 1.0) / 2.0).abs() < 1e-11 && (h.v - (p.y + 1.0) / 2.0).abs() < 1e-11);
        // outside the square, or pointing away, or beyond t_max: no hit
        assert!(!trace_ray(&acc, &sc, DVec3::new(3.0, 0.0, 2.0), d, &c).is_hit());
        assert!(!trace_ray(&acc, &sc, o, -d, &c).is_hit());
        let c2 = Criteria { t_max: 1.0, ..c };
        assert!(!trace_ray(&acc, &sc, o, d, &c2).is_hit());
    }
}
