//! A binned-SAH bounding volume hierarchy over sub-patch boxes, stored as
//! flat depth-first nodes (left child = next node).

use glam::DVec3;

/// Bins per axis of the SAH sweep.
const BINS: usize = 16;
/// Largest leaf.
const MAX_LEAF: usize = 4;
/// Depth limit of the build; traversal stacks are sized from it.
pub const MAX_DEPTH: usize = 56;
/// Cost of one box test relative to one Newton solve (SAH constants).
const C_TRAV: f64 = 0.3;
const C_ISECT: f64 = 1.0;

/// A flat BVH node. `count == 0`: inner node with children `self + 1` and
/// `start`; otherwise a leaf over items `start .. start + count`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Node {
    pub lo: DVec3,
    pub hi: DVec3,
    pub start: u32,
    pub count: u32,
}

#[derive(Clone, Copy)]
struct Aabb {
    lo: DVec3,
    hi: DVec3,
}

impl Aabb {
    const EMPTY: Aabb = Aabb {
        lo: DVec3::splat(f64::INFINITY),
        hi: DVec3::splat(f64::NEG_INFINITY),
    };
    #[inline]
    fn grow(&mut self, lo: DVec3, hi: DVec3) {
        self.lo = self.lo.min(lo);
        self.hi = self.hi.max(hi);
    }
    #[inline]
    fn area(&self) -> f64 {
        let e = self.hi - self.lo;
        if e.x < 0.0 {
            0.0
        } else {
            e.x * e.y + e.y * e.z + e.z * e.x
        }
    }
}

/// Build over boxes `(lo, hi)`. Returns the nodes and the item order
/// (`order[k]` is the original index of the k-th item in leaf order).
pub fn build(boxes: &[(DVec3, DVec3)]) -> (Vec<Node>, Vec<u32>) {
    let mut order: Vec<u32> = (0..boxes.len() as u32).collect();
    let centres: Vec<DVec3> = boxes.iter().map(|(l, h)| 0.5 * (*l + *h)).collect();
    let mut nodes = Vec::with_capacity(2 * boxes.len().max(1));
    if boxes.is_empty() {
        return (nodes, order);
    }
    build_rec(boxes, &centres, &mut order, 0, boxes.len(), 0, &mut nodes);
    (nodes, order)
}

fn build_rec(
    boxes: &[(DVec3, DVec3)],
    centres: &[DVec3],
    order: &mut [u32],
    start: usize,
    end: usize,
    depth: usize,
    nodes: &mut Vec<Node>,
) {
    let mut bb = Aabb::EMPTY;
    let mut cb = Aabb::EMPTY;
    for &i in &order[start..end] {
        let (l, h) = boxes[i as usize];
        bb.grow(l, h);
        cb.grow(centres[i as usize], centres[i as usize]);
    }
    let me = nodes.len();
    nodes.push(Node {
        lo: bb.lo,
        hi: bb.hi,
        start: start as u32,
        count: (end - start) as u32,
    });
    let n = end - start;
    if n <= 1 || depth >= MAX_DEPTH {
        return;
    }
    // Binned SAH over the centroid bounds, all three axes.
    let ext = cb.hi - cb.lo;
    let mut best = (f64::INFINITY, 0usize, 0usize); // cost, axis, split bin
    for axis in 0..3 {
        if !(ext[axis] > 0.0) {
            continue;
        }
        let scale = BINS as f64 / ext[axis];
        let mut bins = [Aabb::EMPTY; BINS];
        let mut cnt = [0usize; BINS];
        for &i in &order[start..end] {
            let b = (((centres[i as usize][axis] - cb.lo[axis]) * scale) as usize).min(BINS - 1);
            let (l, h) = boxes[i as usize];
            bins[b].grow(l, h);
            cnt[b] += 1;
        }
        let mut right_area = [0.0; BINS];
        let mut right_cnt = [0usize; BINS];
        let mut acc = Aabb::EMPTY;
        let mut c = 0;
        for b in (1..BINS).rev() {
            acc.grow(bins[b].lo, bins[b].hi);
            c += cnt[b];
            right_area[b] = acc.area();
            right_cnt[b] = c;
        }
        let mut acc = Aabb::EMPTY;
        let mut c = 0;
        for b in 0..BINS - 1 {
            acc.grow(bins[b].lo, bins[b].hi);
            c += cnt[b];
            if c == 0 || right_cnt[b + 1] == 0 {
                continue;
            }
            let cost = acc.area() * c as f64 + right_area[b + 1] * right_cnt[b + 1] as f64;
            if cost < best.0 {
                best = (cost, axis, b + 1);
            }
        }
    }
    let parent_area = bb.area().max(f64::MIN_POSITIVE);
    let leaf_cost = C_ISECT * n as f64;
    let split_cost = C_TRAV + C_ISECT * best.0 / parent_area;
    let mid = if best.0.is_finite() && (split_cost < leaf_cost || n > MAX_LEAF) {
        let (axis, bin) = (best.1, best.2);
        let scale = BINS as f64 / ext[axis];
        let slice = &mut order[start..end];
        let mut k = 0;
        for idx in 0..slice.len() {
            let i = slice[idx] as usize;
            let b = (((centres[i][axis] - cb.lo[axis]) * scale) as usize).min(BINS - 1);
            if b < bin {
                slice.swap(idx, k);
                k += 1;
            }
        }
        start + k
    } else if n > MAX_LEAF {
        // all centroids coincide: split in the middle of the list
        start + n / 2
    } else {
        return;
    };
    if mid == start || mid == end {
        return;
    }
    build_rec(boxes, centres, order, start, mid, depth + 1, nodes);
    let right = nodes.len() as u32;
    build_rec(boxes, centres, order, mid, end, depth + 1, nodes);
    nodes[me].start = right;
    nodes[me].count = 0;
}

/// Slab test: `(t_near, t_far)` of the ray against a box, clipped to
/// `[0, t_max]`; `None` if it misses. `inv` = 1 / direction (inf for 0).
#[inline]
pub fn slab(lo: DVec3, hi: DVec3, o: DVec3, inv: DVec3, t_max: f64) -> Option<f64> {
    let t1 = (lo - o) * inv;
    let t2 = (hi - o) * inv;
    // f64::min/max ignore a NaN operand (0 * inf when the origin lies on
    // a slab plane of a direction component that is zero).
    let tn =
        t1.x.min(t2.x)
            .max(t1.y.min(t2.y))
            .max(t1.z.min(t2.z))
            .max(0.0);
    let tf =
        t1.x.max(t2.x)
            .min(t1.y.max(t2.y))
            .min(t1.z.max(t2.z))
            .min(t_max);
    if tn <= tf {
        Some(tn)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_in_exactly_one_leaf_and_nodes_bound_children() {
        let mut boxes = Vec::new();
        for i in 0..200 {
            let x = (i as f64 * 0.618).fract() * 10.0;
            let y = (i as f64 * 0.414).fract() * 10.0;
            let l = DVec3::new(x, y, (i % 7) as f64);
            boxes.push((l, l + DVec3::splat(0.3)));
        }
        let (nodes, order) = build(&boxes);
        let mut seen = vec![0; boxes.len()];
        for (k, nd) in nodes.iter().enumerate() {
            if nd.count > 0 {
                for &i in &order[nd.start as usize..(nd.start + nd.count) as usize] {
                    seen[i as usize] += 1;
                    let (l, h) = boxes[i as usize];
                    assert!(l.cmpge(nd.lo).all() && h.cmple(nd.hi).all());
                }
            } else {
                for c in [k + 1, nd.start as usize] {
                    assert!(nodes[c].lo.cmpge(nd.lo).all() && nodes[c].hi.cmple(nd.hi).all());
                }
            }
        }
        assert!(seen.iter().all(|&c| c == 1));
    }
}
