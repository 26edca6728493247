//! Which pixel rays provably miss a surface, from a tree of its Bézier
//! pieces in image space that all pixels of a render share.
//!
//! Just outside a silhouette a pixel's neighbours hand it candidates whose
//! solves can only fail; that the ray misses their surfaces is shown by
//! convex hulls, as in the certified search
//! ([`crate::intersect::certified`]), but a search per pixel splits the
//! same pieces again for every pixel of the silhouette's ring. Here the
//! pieces are split once, on first use, and kept: each node holds a piece,
//! the images of its control points and their bounding rectangle, and its
//! two halves are built when a query first needs them (a [`OnceLock`], so
//! the tree and every answer are the same whichever thread builds it).
//!
//! The test is exact for the hull: with positive weights a piece lies in
//! the convex hull of its Euclidean control points, and when all of them
//! lie in front of the eye the image of that hull is the convex hull of
//! their images (a perspective projection maps the half-space `z > 0`
//! projectively), so the ray through an image point outside the images'
//! hull cannot meet the piece. A piece with a control point at or behind
//! the near plane decides nothing.

use super::sheet::Jacobian;
use crate::geometry::bezier::BezierNet;
use std::sync::OnceLock;

/// Most halvings of a span in the tree (the queries' size limit ends
/// them far sooner on any surface that is not degenerate).
const MAX_LEVEL: u32 = 30;

/// One piece of a span and its image.
struct Node {
    net: BezierNet,
    /// Images of the control points (projection-plane coordinates).
    img: Vec<(f64, f64)>,
    /// Their bounding rectangle `[x0, x1, y0, y1]`.
    rect: [f64; 4],
    /// The vertices of their convex hull, counter-clockwise (built on the
    /// first query that needs it, then kept: many pixels ask the same
    /// node, most nodes only their rectangle).
    hull: OnceLock<Vec<(f64, f64)>>,
    /// The smallest depth of its control points (the piece lies at or
    /// behind it).
    zmin: f64,
    /// Every control point lies in front of the near plane and its image
    /// is finite: the node can decide.
    valid: bool,
    level: u32,
    halves: OnceLock<Box<Halves>>,
    /// The answer of the queries' `gone` for its parameter rectangle
    /// (kept: on a trimmed surface each answer classifies the rectangle
    /// against the trim loops, and many pixels ask the same node).
    gone: OnceLock<bool>,
    /// The Bernstein form of its projection's Jacobian (a root's from its
    /// net, a half's from its parent's by a split; set on the first
    /// [`HullTree::one_sheet`] query that needs it).
    jac: OnceLock<Option<Jacobian>>,
}

/// A node's two halves and the direction it was split in.
struct Halves {
    nodes: [Node; 2],
    along_u: bool,
}

/// A surface's spans as a lazily split tree of image-space hulls.
pub(super) struct HullTree {
    roots: Vec<Node>,
    persp: bool,
    near: f64,
    /// Per sign (`-1`, `+1`), the pieces [`HullTree::one_sheet`] starts
    /// from (built on its first query of that sign).
    sheets: [OnceLock<SheetBins>; 2],
}

/// A piece of the tree: its root's index, then the halves taken from it
/// (bit `l` of `path` at level `l`).
#[derive(Clone, Copy)]
struct Piece {
    root: u32,
    path: u32,
    level: u8,
}

/// The pieces of a surface not proven on one sheet, each at most
/// [`SHEET_LEAF`] times the query's stop wide in the image (or proven on
/// the other sheet at any size), binned by their image
/// rectangles: a query looks only at those whose rectangle may hold its
/// pixel and that lie in front of its depth, and continues the walk from
/// them. A surface may have hundreds of spans, and a span that folds
/// (its silhouette) holds its fold in a thin band of pieces: most pixels
/// find no piece at all.
struct SheetBins {
    /// `[x0, y0]` and the cells' size.
    origin: (f64, f64),
    cell: (f64, f64),
    nx: usize,
    ny: usize,
    /// Cell `k`'s pieces are `pieces[start[k]..start[k + 1]]`, row-major,
    /// each cell's nearest first (by smallest control depth).
    start: Vec<u32>,
    pieces: Vec<u32>,
    /// The pieces, and their smallest control depths.
    all: Vec<Piece>,
    zmin: Vec<f64>,
    /// A piece not wholly behind the near plane has a control point at or
    /// behind it: its image says nothing, and no query is decided.
    reaches_behind: bool,
}

/// The pieces that [`SheetBins`] keeps are split down to this many times
/// the query's stop.
const SHEET_LEAF: f64 = 64.0;

/// Most cells of [`SheetBins`] in each direction.
const SHEET_CELLS: usize = 64;

impl SheetBins {
    /// The pieces of `tree` not proven on sheet `sign` (nor wholly
    /// `gone`), split down to `leaf` wide, binned.
    fn new(
        tree: &HullTree,
        sign: i8,
        leaf: f64,
        gone: &impl Fn((f64, f64), (f64, f64)) -> bool,
    ) -> SheetBins {
        let (mut all, mut zmin, mut reaches_behind) = (Vec::new(), Vec::new(), false);
        let mut bb = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let mut stack: Vec<(&Node, Piece)> = Vec::new();
        for (k, root) in tree.roots.iter().enumerate().rev() {
            root.jac
                .get_or_init(|| Jacobian::of_net(&root.net, tree.persp));
            stack.push((
                root,
                Piece {
                    root: k as u32,
                    path: 0,
                    level: 0,
                },
            ));
            while let Some((n, p)) = stack.pop() {
                if *n.gone.get_or_init(|| gone(n.net.u, n.net.v)) {
                    continue;
                }
                if !n.valid {
                    // wholly behind the near plane, it meets no ray in
                    // front of it (the convex hull)
                    if !n.net.net.iter().all(|h| h.z < tree.near * h.w) {
                        reaches_behind = true;
                    }
                    continue;
                }
                let s = n.sheet();
                if s == sign {
                    continue;
                }
                let r = &n.rect;
                if s != 0 || (r[1] - r[0]).max(r[3] - r[2]) <= leaf || n.level >= MAX_LEVEL - 1 {
                    bb = [
                        bb[0].min(r[0]),
                        bb[1].max(r[1]),
                        bb[2].min(r[2]),
                        bb[3].max(r[3]),
                    ];
                    all.push(p);
                    zmin.push(n.zmin);
                    continue;
                }
                let h = n.halves(tree.persp, tree.near);
                let parent = n.jac.get().and_then(|j| j.as_ref());
                for (b, c) in h.nodes.iter().enumerate().rev() {
                    c.jac
                        .get_or_init(|| parent.map(|j| j.half(h.along_u, b == 1)));
                    let q = Piece {
                        root: p.root,
                        path: p.path | (b as u32) << p.level,
                        level: p.level + 1,
                    };
                    stack.push((c, q));
                }
            }
        }
        let listed: Vec<usize> = (0..all.len()).collect();

        let count_of = |w: f64| ((w / leaf).ceil() as usize).clamp(1, SHEET_CELLS);
        let (nx, ny) = if listed.is_empty() {
            (0, 0)
        } else {
            (count_of(bb[1] - bb[0]), count_of(bb[3] - bb[2]))
        };
        let cell = (
            ((bb[1] - bb[0]) / nx.max(1) as f64).max(f64::MIN_POSITIVE),
            ((bb[3] - bb[2]) / ny.max(1) as f64).max(f64::MIN_POSITIVE),
        );
        let origin = (bb[0], bb[2]);
        let span = |lo: f64, hi: f64, o: f64, c: f64, n: usize| {
            let a = (((lo - o) / c).floor().max(0.0) as usize).min(n - 1);
            let b = (((hi - o) / c).floor().max(0.0) as usize).min(n - 1);
            a..=b
        };
        let rects: Vec<[f64; 4]> = all.iter().map(|&p| tree.node(p).rect).collect();
        let cells = |k: usize| {
            let r = &rects[k];
            let (xs, ys) = (
                span(r[0], r[1], origin.0, cell.0, nx),
                span(r[2], r[3], origin.1, cell.1, ny),
            );
            ys.flat_map(move |cy| xs.clone().map(move |cx| cy * nx + cx))
        };
        let mut count = vec![0u32; nx * ny + 1];
        for &k in &listed {
            for c in cells(k) {
                count[c + 1] += 1;
            }
        }
        for c in 0..nx * ny {
            count[c + 1] += count[c];
        }
        let start = count.clone();
        let mut fill = count;
        let mut pieces = vec![0u32; start.last().map_or(0, |&n| n as usize)];
        for &k in &listed {
            for c in cells(k) {
                pieces[fill[c] as usize] = k as u32;
                fill[c] += 1;
            }
        }
        for c in 0..nx * ny {
            pieces[start[c] as usize..start[c + 1] as usize].sort_by(|&a, &b| {
                zmin[a as usize]
                    .total_cmp(&zmin[b as usize])
                    .then(a.cmp(&b))
            });
        }
        SheetBins {
            origin,
            cell,
            nx,
            ny,
            start,
            pieces,
            all,
            zmin,
            reaches_behind,
        }
    }

    /// The pieces whose rectangle may hold `(x, y)` and that lie in front
    /// of depth `hi`, nearest first.
    fn at(&self, x: f64, y: f64, hi: f64) -> impl Iterator<Item = Piece> + '_ {
        let fx = (x - self.origin.0) / self.cell.0;
        let fy = (y - self.origin.1) / self.cell.1;
        let inside = self.nx > 0
            && fx >= 0.0
            && fy >= 0.0
            && fx < self.nx as f64 + 1.0
            && fy < self.ny as f64 + 1.0;
        let cell = inside.then(|| {
            let (cx, cy) = (
                (fx as usize).min(self.nx - 1),
                (fy as usize).min(self.ny - 1),
            );
            cy * self.nx + cx
        });
        let listed = cell.map_or(&[][..], |c| {
            &self.pieces[self.start[c] as usize..self.start[c + 1] as usize]
        });
        let ahead = listed.partition_point(|&k| self.zmin[k as usize] < hi);
        listed[..ahead].iter().map(|&k| self.all[k as usize])
    }
}

impl Node {
    fn new(net: BezierNet, persp: bool, near: f64, level: u32) -> Node {
        let mut valid = true;
        let zmin = net
            .net
            .iter()
            .map(|h| h.z / h.w)
            .fold(f64::INFINITY, f64::min);
        let img: Vec<(f64, f64)> = net
            .net
            .iter()
            .map(|h| {
                if persp {
                    // in front of the near plane: z / w >= near with w > 0
                    valid &= h.z >= near * h.w;
                    (h.x / h.z, h.y / h.z)
                } else {
                    (h.x / h.w, h.y / h.w)
                }
            })
            .collect();
        let mut rect = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for &(x, y) in &img {
            valid &= x.is_finite() && y.is_finite();
            rect = [
                rect[0].min(x),
                rect[1].max(x),
                rect[2].min(y),
                rect[3].max(y),
            ];
        }
        Node {
            net,
            img,
            rect,
            hull: OnceLock::new(),
            zmin,
            valid,
            level,
            halves: OnceLock::new(),
            gone: OnceLock::new(),
            jac: OnceLock::new(),
        }
    }

    /// Its two halves across the direction in which its control polygon
    /// is longer in the image (built on first use).
    fn halves(&self, persp: bool, near: f64) -> &Halves {
        self.halves.get_or_init(|| {
            let n = &self.net;
            let at = |i: usize, j: usize| self.img[i * (n.q + 1) + j];
            let l1 = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() + (a.1 - b.1).abs();
            let (mut lu, mut lv) = (0.0f64, 0.0f64);
            for j in [0, n.q / 2, n.q] {
                lu = lu.max((0..n.p).map(|i| l1(at(i + 1, j), at(i, j))).sum());
            }
            for i in [0, n.p / 2, n.p] {
                lv = lv.max((0..n.q).map(|j| l1(at(i, j + 1), at(i, j))).sum());
            }
            let along_u = n.q == 0 || (n.p > 0 && lu >= lv);
            let (a, b) = n.split(along_u);
            let l = self.level + 1;
            Box::new(Halves {
                nodes: [Node::new(a, persp, near, l), Node::new(b, persp, near, l)],
                along_u,
            })
        })
    }

    /// The sign of its Jacobian ([`Jacobian::sign`]), 0 if unknown.
    fn sheet(&self) -> i8 {
        self.jac
            .get()
            .and_then(|j| j.as_ref())
            .map_or(0, Jacobian::sign)
    }
}

impl HullTree {
    /// The tree of the camera-space Bézier nets `nets` (positive weights)
    /// for a perspective (`persp`) or orthographic camera whose near
    /// plane is at depth `near`.
    pub(super) fn new(nets: Vec<BezierNet>, persp: bool, near: f64) -> HullTree {
        let roots = nets
            .into_iter()
            .map(|n| Node::new(n, persp, near, 0))
            .collect();
        HullTree {
            roots,
            persp,
            near,
            sheets: [OnceLock::new(), OnceLock::new()],
        }
    }

    /// The node of piece `p` (its halves built on the way, if not yet).
    fn node(&self, p: Piece) -> &Node {
        let mut n = &self.roots[p.root as usize];
        for l in 0..p.level {
            n = &n.halves(self.persp, self.near).nodes[(p.path >> l) as usize & 1];
        }
        n
    }

    /// The nets it was built from, in their order, each with its
    /// smallest control depth.
    pub(super) fn nets(&self) -> impl Iterator<Item = (&BezierNet, f64)> + Clone {
        self.roots.iter().map(|n| (&n.net, n.zmin))
    }

    /// True if the ray through the projection-plane point `(x, y)` meets
    /// no piece of the surface between the near plane and depth `hi`
    /// outside the parameter rectangles that `gone` rules out (a trimmed
    /// surface's pieces wholly outside its kept region), shown by the
    /// hulls and smallest control depths of pieces whose image is wider
    /// than `stop` (projection-plane units) in at most `budget` pieces;
    /// false if not shown (the ray passes within about `stop` of the
    /// surface's image in front of `hi`, or meets it). Each node keeps
    /// `gone`'s answer for its rectangle: every query of one tree must
    /// pass the same `gone` (the render's accept step).
    pub(super) fn misses(
        &self,
        x: f64,
        y: f64,
        hi: f64,
        stop: f64,
        budget: usize,
        gone: impl Fn((f64, f64), (f64, f64)) -> bool,
    ) -> bool {
        // depth first from each root, the last root first
        self.walk(
            x,
            y,
            hi,
            stop,
            budget,
            &gone,
            self.roots.iter().rev(),
            |_, _| false,
        )
    }

    /// True if every piece of the surface that the ray through `(x, y)`
    /// may meet between the near plane and depth `hi` (outside what `gone`
    /// rules out) lies on a sheet of Jacobian sign `sign`
    /// ([`Jacobian::sign`]), shown as in [`HullTree::misses`] with pieces
    /// proven on that sheet needing no further look: the ray meets the
    /// surface in front of `hi` only on sheets of that sign. False if not
    /// shown; `None` if the surface has a piece that is neither wholly in
    /// front of the near plane nor wholly behind it (its image says
    /// nothing of its sheets: the question is not decided). Every query of
    /// one tree must pass the same `stop` and `gone` (the pieces it starts
    /// from are built by the first).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn one_sheet(
        &self,
        x: f64,
        y: f64,
        hi: f64,
        sign: i8,
        stop: f64,
        budget: usize,
        gone: impl Fn((f64, f64), (f64, f64)) -> bool,
    ) -> Option<bool> {
        let bins = self.sheets[(sign > 0) as usize]
            .get_or_init(|| SheetBins::new(self, sign, SHEET_LEAF * stop, &gone));
        if bins.reaches_behind {
            return None;
        }
        // A start's Jacobian is set; a half's is split from its parent's
        // only if the half needs a look.
        let starts = bins.at(x, y, hi).map(|p| self.node(p));
        let on_sheet = |n: &Node, from: Option<(&Node, bool, usize)>| {
            let jac = n.jac.get_or_init(|| {
                let (parent, along_u, k) = from?;
                parent.jac.get()?.as_ref().map(|j| j.half(along_u, k == 1))
            });
            jac.as_ref().map_or(0, Jacobian::sign) == sign
        };
        Some(self.walk(x, y, hi, stop, budget, &gone, starts, on_sheet))
    }

    /// The query of [`HullTree::misses`] from the nodes `starts`, in their
    /// order, where a valid node for which `skip` (given the node and, for
    /// a half, its parent, the parent's split direction and which half it
    /// is) is true needs no further look. A split takes one node off and
    /// puts two on, and at most `budget` nodes are split, so the stack
    /// never holds more than `budget + 1` of them (the starts are not
    /// pushed: a surface may have hundreds of spans).
    #[allow(clippy::too_many_arguments)]
    fn walk<'a>(
        &'a self,
        x: f64,
        y: f64,
        hi: f64,
        stop: f64,
        budget: usize,
        gone: &impl Fn((f64, f64), (f64, f64)) -> bool,
        mut starts: impl Iterator<Item = &'a Node>,
        skip: impl Fn(&Node, Option<(&Node, bool, usize)>) -> bool,
    ) -> bool {
        let mut stack: Vec<(&Node, &Halves, usize)> = Vec::new();
        let mut nodes = 0usize;
        loop {
            let (n, from) = match stack.pop() {
                Some((parent, h, k)) => (&h.nodes[k], Some((parent, h.along_u, k))),
                None => match starts.next() {
                    Some(n) => (n, None),
                    None => return true,
                },
            };
            let r = &n.rect;
            if n.valid && (!(r[0] <= x && x <= r[1] && r[2] <= y && y <= r[3]) || n.zmin >= hi) {
                continue;
            }
            if *n.gone.get_or_init(|| gone(n.net.u, n.net.v)) {
                continue;
            }
            if !n.valid {
                return false;
            }
            if skip(n, from) {
                continue;
            }
            nodes += 1;
            if nodes > budget || n.level >= MAX_LEVEL {
                return false;
            }
            // (a valid node's image points are finite)
            if outside(n.hull.get_or_init(|| convex_hull(&n.img)), x, y) {
                continue;
            }
            if (r[1] - r[0]).max(r[3] - r[2]) <= stop {
                return false;
            }
            // the second half is looked at first
            let h = n.halves(self.persp, self.near);
            stack.push((n, h, 0));
            stack.push((n, h, 1));
        }
    }
}

/// The convex hull of `pts` (finite), counter-clockwise, without
/// collinear vertices (Andrew's monotone chain): one vertex if all
/// coincide, two if all are collinear.
fn convex_hull(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut p = pts.to_vec();
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    p.dedup();
    if p.len() <= 2 {
        return p;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut h: Vec<(f64, f64)> = Vec::with_capacity(2 * p.len());
    // the lower chain left to right, then the upper one right to left
    let n = p.len();
    for pass in 0..2 {
        let start = h.len();
        for k in 0..n {
            let q = if pass == 0 { p[k] } else { p[n - 1 - k] };
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        // the last point of each chain starts the other
        h.pop();
    }
    h
}

/// True if `(x, y)` lies outside the convex polygon `hull`
/// (counter-clockwise; a point or a segment for degenerate hulls): on the
/// outer side of one of its edges by more than rounding can explain
/// (1e-12 of the product of the edge's and the offset's L1 lengths; the
/// cross product's rounding error is below 1e-15 of it). A point on the
/// boundary, or within that of it, is not outside, nor is a point in line
/// with a degenerate hull: like the hull test of
/// [`crate::intersect::certified`], it answers `false` when unsure.
fn outside(hull: &[(f64, f64)], x: f64, y: f64) -> bool {
    match hull.len() {
        0 => false,
        1 => hull[0] != (x, y),
        h => (0..h).any(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % h]);
            let (ex, ey, px, py) = (b.0 - a.0, b.1 - a.1, x - a.0, y - a.1);
            let cross = ex * py - ey * px;
            cross < -1e-12 * (ex.abs() + ey.abs()) * (px.abs() + py.abs())
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::bezier::nets;
    use crate::geometry::surface::fixtures::quarter_cylinder;
    use glam::DVec3;

    /// The quarter cylinder in camera space (axis along y at x = -0.5,
    /// z = 3; eye at the origin looking along z), and the exact nearest
    /// hit of the pixel ray through `(a, b)`, in the fixture's coordinates.
    fn hits(a: f64, b: f64) -> bool {
        // camera (X, Y, Z) = (x - 0.5, z - 0.5, y + 3): the ray t (a, b, 1)
        let o = DVec3::new(0.5, -3.0, 0.5);
        let d = DVec3::new(a, 1.0, b);
        super::super::tests::exact(o, d).is_some()
    }

    #[test]
    fn the_hull_polygon_decides_as_the_offsets_test() {
        // random nets of 1 to 16 points (some collinear, some repeated)
        // and query points: `outside` must answer as the half-plane test
        // of the certified search does on the offsets (random data puts
        // no query within rounding of an edge)
        use crate::intersect::certified::beside_offsets;
        let mut uniform = crate::geometry::surface::fixtures::uniform();
        let mut rnd = || uniform() * 2.0 - 1.0;
        let mut outs = 0;
        for case in 0..3000 {
            let n = 1 + case % 16;
            let mut pts: Vec<(f64, f64)> = (0..n).map(|_| (rnd(), rnd())).collect();
            if case % 7 == 0 {
                // collinear: on the line y = 0.3 x + 0.1
                for p in &mut pts {
                    p.1 = 0.3 * p.0 + 0.1;
                }
            }
            if case % 11 == 0 && n > 1 {
                pts[1] = pts[0];
            }
            let hull = convex_hull(&pts);
            for _ in 0..20 {
                let (x, y) = (1.5 * rnd(), 1.5 * rnd());
                let want = beside_offsets(pts.iter().map(|&(a, b)| (a - x, b - y)));
                assert_eq!(outside(&hull, x, y), want, "{pts:?} at ({x}, {y})");
                outs += want as usize;
            }
            // no vertex is outside, whatever the rounding (a corner
            // control point is a point of the surface)
            for v in &hull {
                assert!(!outside(&hull, v.0, v.1), "{hull:?}");
            }
        }
        // both answers occur
        assert!(outs > 10_000 && outs < 58_000, "{outs}");
    }

    #[test]
    fn a_proven_miss_never_hits_and_most_misses_are_proven() {
        let s = quarter_cylinder().map_points(|p| DVec3::new(p.x - 0.5, p.z - 0.5, p.y + 3.0));
        let tree = HullTree::new(nets(&s), true, 0.01);
        let pixel = 1.0 / 200.0;
        let (mut proven, mut misses, mut answers) = (0, 0, Vec::new());
        for i in 0..120 {
            for j in 0..120 {
                let (a, b) = (-0.3 + 0.6 * i as f64 / 119.0, -0.3 + 0.6 * j as f64 / 119.0);
                let m = tree.misses(a, b, f64::INFINITY, 2.0 * pixel, 64, |_, _| false);
                answers.push(m);
                if m {
                    // the hull test is exact for the hull: a ray it excludes
                    // cannot meet the surface
                    assert!(!hits(a, b), "a ray through ({a}, {b}) hits the surface");
                    proven += 1;
                }
                misses += !hits(a, b) as usize;
            }
        }
        // Only rays within a few pixels of the silhouette or the edges
        // may stay unproven: on this 120 x 120 grid (1.0 px apart at 200
        // px per unit) the image's border is a few hundred grid points.
        assert!(misses > 2000, "the grid must see the surface's outside");
        assert!(
            proven * 10 >= misses * 8,
            "{proven} of {misses} misses proven"
        );
        // a second pass over the now refined tree gives the same answers
        let again: Vec<bool> = (0..120 * 120)
            .map(|k| {
                let (i, j) = (k / 120, k % 120);
                let (a, b) = (-0.3 + 0.6 * i as f64 / 119.0, -0.3 + 0.6 * j as f64 / 119.0);
                tree.misses(a, b, f64::INFINITY, 2.0 * pixel, 64, |_, _| false)
            })
            .collect();
        assert_eq!(answers, again);
    }

    #[test]
    fn one_sheet_never_claims_a_ray_that_meets_the_other_sheet_in_front() {
        // Random bicubic pieces curved enough that many fold in the image.
        // Sample each on a 25 x 25 grid of its parameters: a sample whose
        // Jacobian sign is not `s` lies on the ray through its own image
        // point, at its own depth, so `one_sheet` with a depth limit beyond
        // it must answer false for `s`. Rays through pieces wholly on sheet
        // `s` are mostly shown one-sheeted (the proof can succeed).
        use crate::render::sheet::tests::{h_and_partials, piece};
        let mut uniform = crate::geometry::surface::fixtures::uniform();
        let mut rnd = move || uniform() * 2.0 - 1.0;
        let stop = 0.25 / 200.0;
        let (mut claimed, mut asked, mut folded) = (0, 0, 0);
        for case in 0..60 {
            let net = piece(
                &mut rnd,
                (3, 3),
                0.5 + 2.0 * (case % 5) as f64 / 4.0,
                case % 3 == 0,
                case % 2 == 1,
            );
            let tree = HullTree::new(vec![net.clone()], true, 0.01);
            let mut signs = Vec::new();
            for a in 0..25 {
                for b in 0..25 {
                    // off the dyadic parameters where pieces split: a
                    // sample on a piece's edge lies on its hull's boundary,
                    // where the sample's and the split net's rounding
                    // (1e-17) decide the hull test either way
                    let (s, t) = ((a as f64 + 0.37) / 25.0, (b as f64 + 0.61) / 25.0);
                    let [h, hu, hv] = h_and_partials(&net, true, s, t);
                    let jac = h.dot(hu.cross(hv));
                    // the weight, for the Euclidean depth (`H_3` of the
                    // orthographic form)
                    let w = h_and_partials(&net, false, s, t)[0].z;
                    signs.push((h, w, jac));
                }
            }
            folded +=
                signs.iter().any(|x| x.2 > 0.0) as usize & signs.iter().any(|x| x.2 < 0.0) as usize;
            for &(h, w, jac) in &signs {
                let (x, y, z) = (h.x / h.z, h.y / h.z, h.z / w);
                for sign in [-1i8, 1] {
                    let one = tree.one_sheet(x, y, z * (1.0 + 1e-9), sign, stop, 128, |_, _| false);
                    // every piece lies in front of the near plane
                    let one = one.expect("decided");
                    if jac * sign as f64 <= 0.0 {
                        assert!(
                            !one,
                            "case {case}: a point of the other sheet at ({x}, {y}) depth {z}"
                        );
                    } else if signs.iter().all(|o| o.2 * sign as f64 > 0.0) {
                        // the whole piece on sheet `sign`
                        asked += 1;
                        claimed += one as usize;
                    }
                }
            }
        }
        assert!(folded > 10, "{folded} folding pieces");
        assert!(
            asked > 1000 && claimed * 10 >= asked * 9,
            "{claimed} of {asked}"
        );
    }
}
