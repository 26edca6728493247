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
struct Nearest {
    best: Option<Root>,
    t_max: f64,
    z_fight: bool,
}

impl Sink for Nearest {
    /// A second root of the best root's surface within the best root's
    /// error bound is that root (a tangency, an edge); another surface may
    /// lie nearer by less (coincident surfaces), up to the best root itself.
    fn bound(&self, surface: u32) -> f64 {
        match self.best {
            Some(b) if b.surface == surface => b.t - b.bound,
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
        near_misses: 0,
    };
    let mut sink = Nearest {
        best: None,
        t_max: c.t_max,
        z_fight: false,
    };
    traverse(acc, scene, &mut cl, &mut sink);
    let info = RayInfo {
        pieces: cl.pieces,
        z_fight: sink.z_fight,
    };
    let hit = match sink.best {
        Some(b) if cl.unresolved >= b.t - b.bound => hit_of(&b, cl.iterations),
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
        near_misses: 0,
    };
    let mut sink = All {
        roots: Vec::new(),
        t_max: c.t_max,
    };
    traverse(acc, scene, &mut cl, &mut sink);
    let surf = scene.surfaces();
    let connected = |a: &Root, b: &Root| {
        // the surface at 1/4, 1/2, 3/4 of the way from a to b in (u, v)
        // within twice the tolerance of the ray
        let s = &surf[a.surface as usize];
        [0.25, 0.5, 0.75].iter().all(|&f| {
            let p = s.point(a.u + f * (b.u - a.u), a.v + f * (b.v - a.v));
            let off = (frame.pl.n1.dot(p) + frame.pl.d1).hypot(frame.pl.n2.dot(p) + frame.pl.d2);
            off <= 2.0 * frame.tol(frame.d.dot(p - frame.o))
        })
    };
    let roots = merge(sink.roots, |t| cl.same_point(t), connected);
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

/// True if the pieces of two roots of one surface touch (their closed
/// rectangles meet, up to a rounding slack).
fn touching(a: &Root, b: &Root) -> bool {
    let meet = |a0: f64, a1: f64, b0: f64, b1: f64| {
        let slack = 1e-9 * (a1 - a0).max(b1 - b0) + 4.0 * f64::EPSILON * a1.abs().max(b1.abs());
        a0 <= b1 + slack && b0 <= a1 + slack
    };
    a.surface == b.surface
        && meet(a.piece[0], a.piece[1], b.piece[0], b.piece[1])
        && meet(a.piece[2], a.piece[3], b.piece[2], b.piece[3])
}

/// Merge the roots of one ray that are one root, sorted by t:
///
/// * roots of one surface whose pieces touch, or which follow each other
///   along the ray, and which `connected` joins (the surface between them
///   stays within the tolerance of the ray):
///   the pieces that end in the band of points within the tolerance of a
///   tangent ray tile that band, so its roots form one connected cluster
///   (one double root), while the two simple roots of a ray through a
///   tube, in touching pieces too, stay apart;
/// * roots whose intervals `t +- bound` overlap, widened by `same(t)`: a
///   root on a patch edge found from both sides, a seam, coincident
///   surfaces.
///
/// A merged root is its member nearest to the ray (smallest residual),
/// with a bound that covers every member's interval.
pub fn merge(
    mut roots: Vec<Root>,
    same: impl Fn(f64) -> f64,
    connected: impl Fn(&Root, &Root) -> bool,
) -> Vec<Root> {
    roots.sort_by(order);
    let n = roots.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let join = |p: &mut Vec<usize>, i: usize, j: usize| {
        let (ri, rj) = (find(p, i), find(p, j));
        if ri != rj {
            p[ri.max(rj)] = ri.min(rj);
        }
    };
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (&roots[i], &roots[j]);
            if b.t - b.bound <= a.t + a.bound + same(b.t) || touching(a, b) && connected(a, b) {
                join(&mut parent, i, j);
            }
        }
        // the next root of the same surface along the ray, if the surface
        // between them stays on the ray (a band of a tangency)
        if let Some(j) = (i + 1..n).find(|&j| roots[j].surface == roots[i].surface) {
            if connected(&roots[i], &roots[j]) {
                join(&mut parent, i, j);
            }
        }
    }
    // per cluster (keyed by its first member in t order): representative,
    // lowest and highest member interval ends
    let mut clusters: Vec<(usize, Root, f64, f64)> = Vec::new();
    for i in 0..n {
        let r = roots[i];
        let k = find(&mut parent, i);
        match clusters.iter_mut().find(|c| c.0 == k) {
            Some(c) => {
                if r.residual < c.1.residual {
                    c.1 = r;
                }
                c.2 = c.2.min(r.t - r.bound);
                c.3 = c.3.max(r.t + r.bound);
            }
            None => clusters.push((k, r, r.t - r.bound, r.t + r.bound)),
        }
    }
    let mut out: Vec<Root> = clusters
        .into_iter()
        .map(|(_, r, lo, hi)| Root {
            bound: r.bound.max(r.t - lo).max(hi - r.t),
            ..r
        })
        .collect();
    out.sort_by(order);
    out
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
            piece: [t, t, 0.0, 0.0],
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
            |_, _| false,
        );
        assert_eq!(m.len(), 2);
        assert_eq!(m[0].t, 1.15);
        // the bound covers every member's interval: [0.9, 1.4]
        assert!(m[0].t - m[0].bound <= 0.9 + 1e-15 && m[0].t + m[0].bound >= 1.4 - 1e-15);
        assert_eq!(m[1].t, 2.0);
        // far apart along the ray but from touching pieces of one surface:
        // one root (a tangent band); on another surface: two
        let mut a = root(1.0, 1e-9, 0.0);
        let mut b = root(1.5, 1e-9, 1e-12);
        a.piece = [0.0, 0.5, 0.0, 1.0];
        b.piece = [0.5, 0.7, 0.2, 0.3];
        assert_eq!(merge(vec![a, b], same, |_, _| true).len(), 1);
        // ... unless the surface between them leaves the ray
        assert_eq!(merge(vec![a, b], same, |_, _| false).len(), 2);
        b.surface = 1;
        assert_eq!(merge(vec![a, b], same, |_, _| true).len(), 2);
    }
}
