//! One ray through the scene: the BVH of Bézier patches near to far, each
//! patch the ray's box test lets through clipped ([`super::driver`]); the
//! nearest root, or all of them, merged where they are one.

use super::driver::{Clipper, Root, Sink};
use super::frame::Frame;
use super::ClipAccel;
use crate::intersect::accept::{z_fights, Accept};
use crate::intersect::hit::{Hit, Status};
use crate::intersect::newton::planes::Criteria;
use crate::martin::bvh::{slab, MAX_DEPTH};
use crate::scene::Scene;
use glam::DVec3;

/// What one ray did beyond its roots.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RayInfo {
    /// Pieces the clipping examined.
    pub pieces: u32,
    /// Two surfaces met the ray within [`crate::intersect::accept::Z_FIGHT_REL`]
    /// of the nearest hit.
    pub z_fight: bool,
}

/// The nearest root so far.
struct Nearest<'a> {
    best: Option<Root>,
    t_max: f64,
    same: &'a dyn Fn(f64) -> f64,
    z_fight: bool,
}

impl Sink for Nearest<'_> {
    /// A second root of the best root's surface within the same-root
    /// distance is that root (a tangent or edge); another surface may lie
    /// nearer by less (coincident surfaces), up to the best root itself.
    fn bound(&self, surface: u32) -> f64 {
        match self.best {
            Some(b) if b.surface == surface => b.t - (self.same)(b.t),
            Some(b) => b.t,
            None => self.t_max,
        }
    }
    fn reach(&self) -> f64 {
        self.best.map_or(self.t_max, |b| b.t)
    }
    fn push(&mut self, r: Root) {
        if let Some(b) = self.best {
            let h = hit_of(&b, 0);
            if z_fights(&h, r.surface as i32, r.t) {
                self.z_fight = true;
            }
        }
        if self.best.is_none_or(|b| order(&r, &b).is_lt()) {
            self.best = Some(r);
        }
    }
}

/// Every root.
struct All {
    roots: Vec<Root>,
    t_max: f64,
}

impl Sink for All {
    fn bound(&self, _: u32) -> f64 {
        self.t_max
    }
    fn reach(&self) -> f64 {
        self.t_max
    }
    fn push(&mut self, r: Root) {
        self.roots.push(r);
    }
}

/// A total order of roots: by t, then surface, u, v (deterministic).
fn order(a: &Root, b: &Root) -> std::cmp::Ordering {
    a.t.total_cmp(&b.t)
        .then(a.surface.cmp(&b.surface))
        .then(a.u.total_cmp(&b.u))
        .then(a.v.total_cmp(&b.v))
}

/// The [`Hit`] of a root.
fn hit_of(r: &Root, iterations: u32) -> Hit {
    Hit {
        t: r.t,
        surface: r.surface as i32,
        u: r.u,
        v: r.v,
        iterations,
        status: Status::Converged,
        residual: r.residual,
    }
}

/// Visit the patches whose boxes the ray enters before `sink`'s bound,
/// near to far, and clip them.
fn traverse(acc: &ClipAccel, scene: &Scene, cl: &mut Clipper, sink: &mut impl Sink) {
    let nodes = &acc.nodes;
    if nodes.is_empty() {
        return;
    }
    let (o, d) = (cl.frame.o, cl.frame.d);
    let inv = d.recip();
    let hit = |lo: DVec3, hi: DVec3, tb: f64| slab(lo, hi, o, inv, tb);
    let mut stack = [(0u32, 0.0f64); MAX_DEPTH + 8];
    let mut sp = 0usize;
    if let Some(t0) = hit(nodes[0].lo, nodes[0].hi, sink.reach()) {
        stack[0] = (0, t0);
        sp = 1;
    }
    while sp > 0 {
        sp -= 1;
        let (ni, tn) = stack[sp];
        if tn > sink.reach() {
            continue;
        }
        let node = &nodes[ni as usize];
        if node.count > 0 {
            for pi in node.start..node.start + node.count {
                let p = &acc.patches[pi as usize];
                if hit(p.lo, p.hi, sink.reach()).is_none() {
                    continue;
                }
                let sid = p.surface as usize;
                let net = cl.frame.net(&p.net);
                cl.patch(sid, &scene.surfaces()[sid], &net, sink);
            }
        } else {
            let (l, r) = (ni + 1, node.start);
            let tb = sink.reach();
            let tl = hit(nodes[l as usize].lo, nodes[l as usize].hi, tb);
            let tr = hit(nodes[r as usize].lo, nodes[r as usize].hi, tb);
            let mut push = |x: (u32, f64)| {
                stack[sp] = x;
                sp += 1;
            };
            match (tl, tr) {
                (Some(a), Some(b)) if a <= b => {
                    push((r, b));
                    push((l, a));
                }
                (Some(a), Some(b)) => {
                    push((l, a));
                    push((r, b));
                }
                (Some(a), None) => push((l, a)),
                (None, Some(b)) => push((r, b)),
                (None, None) => {}
            }
        }
    }
}

/// The nearest hit of the ray `o + t d` (`d` unit), `t_min < t <= t_max`.
/// A miss is `NoSeed` (every part excluded) or `Unresolved` (a part in
/// front of any hit could not be decided within [`super::driver::MAX_PIECES`]).
pub fn nearest(
    acc: &ClipAccel,
    scene: &Scene,
    accept: &Accept,
    o: DVec3,
    d: DVec3,
    c: &Criteria,
) -> (Hit, RayInfo) {
    let frame = Frame::new(o, d, c);
    let mut cl = Clipper {
        frame: &frame,
        c,
        accept: *accept,
        iterations: 0,
        pieces: 0,
        unresolved: f64::INFINITY,
    };
    let same = |t: f64| crate::intersect::accept::same_root(t, frame.tol(t), 1.0);
    let mut sink = Nearest {
        best: None,
        t_max: c.t_max,
        same: &same,
        z_fight: false,
    };
    traverse(acc, scene, &mut cl, &mut sink);
    let info = RayInfo {
        pieces: cl.pieces,
        z_fight: sink.z_fight,
    };
    let hit = match sink.best {
        Some(b) if cl.unresolved >= b.t - same(b.t) => hit_of(&b, cl.iterations),
        _ if cl.unresolved.is_finite() => Hit::miss(Status::Unresolved, cl.iterations),
        Some(b) => hit_of(&b, cl.iterations),
        None => Hit::miss(Status::NoSeed, cl.iterations),
    };
    (hit, info)
}

/// Every hit of the ray, sorted by t, roots that are one merged (see
/// [`merge`]), and the ray's status: `Converged` if it has hits,
/// `NoSeed` if it has none, `Unresolved` if a part could not be decided
/// (the hits found are still listed).
pub fn all(
    acc: &ClipAccel,
    scene: &Scene,
    accept: &Accept,
    o: DVec3,
    d: DVec3,
    c: &Criteria,
) -> (Vec<Root>, Status, RayInfo, u32) {
    let frame = Frame::new(o, d, c);
    let mut cl = Clipper {
        frame: &frame,
        c,
        accept: *accept,
        iterations: 0,
        pieces: 0,
        unresolved: f64::INFINITY,
    };
    let mut sink = All {
        roots: Vec::new(),
        t_max: c.t_max,
    };
    traverse(acc, scene, &mut cl, &mut sink);
    let roots = merge(sink.roots, |t| cl.same_root(t));
    let status = if cl.unresolved.is_finite() {
        Status::Unresolved
    } else if roots.is_empty() {
        Status::NoSeed
    } else {
        Status::Converged
    };
    let z = roots
        .windows(2)
        .any(|w| z_fights(&hit_of(&w[0], 0), w[1].surface as i32, w[1].t));
    let info = RayInfo {
        pieces: cl.pieces,
        z_fight: z,
    };
    (roots, status, info, cl.iterations)
}

/// Sort `roots` by t and merge those that are one: a root whose interval
/// `t +- bound` reaches the previous one's, widened by `same(t)`, belongs
/// to it (the pieces of a tangent double root, a root on a patch edge
/// found from both sides, a seam). A merged root is its member nearest to
/// the ray (smallest residual), with a bound that covers every member.
pub fn merge(mut roots: Vec<Root>, same: impl Fn(f64) -> f64) -> Vec<Root> {
    roots.sort_by(order);
    let mut out: Vec<(Root, f64)> = Vec::with_capacity(roots.len());
    for r in roots {
        if let Some((rep, hi)) = out.last_mut() {
            if r.t - r.bound <= *hi + same(r.t) {
                let keep_new = r.residual < rep.residual;
                let members_hi = hi.max(r.t + r.bound);
                let lo_new = r.t - r.bound;
                let (old_lo, old_t, old_b) = (rep.t - rep.bound, rep.t, rep.bound);
                if keep_new {
                    // the new representative must cover the old members
                    let b = (r.bound).max(r.t - old_lo).max(members_hi - r.t);
                    *rep = Root { bound: b, ..r };
                } else {
                    let b = old_b
                        .max(members_hi - old_t)
                        .max(old_t - lo_new.min(old_lo));
                    rep.bound = b;
                }
                *hi = members_hi;
                continue;
            }
        }
        let hi = r.t + r.bound;
        out.push((r, hi));
    }
    out.into_iter().map(|(r, _)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root(t: f64, bound: f64, residual: f64) -> Root {
        Root {
            t,
            surface: 0,
            u: t,
            v: 0.0,
            residual,
            bound,
        }
    }

    #[test]
    fn overlapping_roots_merge_and_separate_ones_stay() {
        let same = |_: f64| 1e-6;
        // three pieces of one tangent root, then a separate root
        let m = merge(
            vec![
                root(2.0, 0.5, 0.0),
                root(1.0, 0.1, 1e-9),
                root(1.15, 0.1, 1e-12),
                root(1.3, 0.1, 1e-10),
            ],
            same,
        );
        assert_eq!(m.len(), 2);
        assert_eq!(m[0].t, 1.15);
        // the bound covers every member's interval: [0.9, 1.4]
        assert!(m[0].t - m[0].bound <= 0.9 + 1e-15 && m[0].t + m[0].bound >= 1.4 - 1e-15);
        assert_eq!(m[1].t, 2.0);
    }
}
