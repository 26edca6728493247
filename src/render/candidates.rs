//! The candidates of a pixel from the prior-values map: its own layers,
//! and near silhouettes those borrowed from neighbouring pixels, with the
//! neighbourhood tests the second chances use.

use crate::prior_map::{Candidate, Layers, PriorMap, LAYERS};
use rayon::prelude::*;

/// Order-independent signature of a pixel's candidate set (surface, sheet).
pub(super) fn signature(l: &Layers) -> u64 {
    let mut h = 0u64;
    for c in l.iter().filter(|c| c.surface >= 0) {
        // splitmix64 of (surface, orientation)
        let mut x =
            ((c.surface as u64) << 2 | (c.orient + 1) as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
        x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        h = h.wrapping_add(x ^ (x >> 31));
    }
    h
}

/// Pixels within the margin (Chebyshev distance) of a covered pixel: a
/// separable dilation of the coverage (rows, then columns).
pub(super) fn near_coverage(map: &PriorMap) -> Vec<bool> {
    let (w, h, m) = (map.width, map.height, map.margin);
    let mut rows = vec![false; w * h];
    rows.par_chunks_mut(w).enumerate().for_each(|(i, row)| {
        let src = &map.layers[i * w..(i + 1) * w];
        let mut last: Option<usize> = None; // last covered column seen
        for j in 0..w {
            if src[j][0].surface >= 0 {
                last = Some(j);
            }
            row[j] = last.is_some_and(|l| j - l <= m);
        }
        let mut next: Option<usize> = None;
        for j in (0..w).rev() {
            if src[j][0].surface >= 0 {
                next = Some(j);
            }
            row[j] |= next.is_some_and(|n| n - j <= m);
        }
    });
    let mut out = vec![false; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(i, row)| {
        let (i0, i1) = (i.saturating_sub(m), (i + m).min(h - 1));
        for ii in i0..=i1 {
            for (o, &r) in row.iter_mut().zip(&rows[ii * w..(ii + 1) * w]) {
                *o |= r;
            }
        }
    });
    out
}

/// True if (all but two of) the pixels at Chebyshev distance 1..=r of
/// (i, j) inside the map carry a layer of `c`'s surface and sheet within `slack` of its
/// depth (a torus has two layers of one orientation). Pixels beyond the
/// image border are not known and not required: at worst a sheet whose
/// silhouette runs within the margin outside the image makes a correct
/// farther hit an explicit failure, never a silent wrong answer.
pub(super) fn surrounded(
    map: &PriorMap,
    i: usize,
    j: usize,
    c: &Candidate,
    r: usize,
    slack: f64,
) -> bool {
    let (w, h) = (map.width, map.height);
    // Up to two single-pixel cracks of the map (T-junctions of the adaptive
    // tessellation) are tolerated; a silhouette within the margin leaves a
    // whole side of the ring uncovered (at least 2r + 1 >= 3 pixels).
    let mut missing = 0;
    for ii in i.saturating_sub(r)..=(i + r).min(h - 1) {
        for jj in j.saturating_sub(r)..=(j + r).min(w - 1) {
            if (ii, jj) != (i, j)
                && !map.layers[ii * w + jj].iter().any(|o| {
                    o.surface == c.surface
                        && o.orient == c.orient
                        && (o.depth - c.depth).abs() <= slack
                })
            {
                missing += 1;
                if missing > 2 {
                    return false;
                }
            }
        }
    }
    true
}

/// Row-major indices of the pixels of the 3x3 block around (i, j) (clipped
/// at the image border), in row then column order, (i, j) included.
pub(super) fn block3(map: &PriorMap, i: usize, j: usize) -> impl Iterator<Item = usize> {
    let (w, h) = (map.width, map.height);
    (i.saturating_sub(1)..=(i + 1).min(h - 1))
        .flat_map(move |ii| (j.saturating_sub(1)..=(j + 1).min(w - 1)).map(move |jj| ii * w + jj))
}

/// [`block3`] without (i, j): its (up to 8) neighbours.
pub(super) fn neighbours8(map: &PriorMap, i: usize, j: usize) -> impl Iterator<Item = usize> {
    let me = i * map.width + j;
    block3(map, i, j).filter(move |&k| k != me)
}

/// Per pixel, true if every pixel of its row within `margin` columns of
/// it (inside the map) has its signature: the row part of [`differs`],
/// from the runs of equal signatures of each row.
pub(super) fn row_uniform(map: &PriorMap, sig: &[u64]) -> Vec<bool> {
    let (w, m) = (map.width, map.margin);
    let mut out = vec![false; sig.len()];
    for (row, o) in sig.chunks(w).zip(out.chunks_mut(w)) {
        let mut a = 0;
        while a < w {
            // the run [a, b] of equal signatures
            let mut b = a;
            while b + 1 < w && row[b + 1] == row[a] {
                b += 1;
            }
            for (j, x) in o.iter_mut().enumerate().take(b + 1).skip(a) {
                *x = a <= j.saturating_sub(m) && (j + m).min(w - 1) <= b;
            }
            a = b + 1;
        }
    }
    out
}

/// True if a pixel within `margin` of (i, j) has another candidate
/// signature (`uniform` from [`row_uniform`]: a row of the window differs
/// unless it is uniform and has (i, j)'s signature).
pub(super) fn differs(map: &PriorMap, sig: &[u64], uniform: &[bool], i: usize, j: usize) -> bool {
    let me = sig[i * map.width + j];
    let m = map.margin;
    let (i0, i1) = (i.saturating_sub(m), (i + m).min(map.height - 1));
    (i0..=i1).any(|ii| {
        let k = ii * map.width + j;
        !uniform[k] || sig[k] != me
    })
}

/// Candidates pixel (i, j) borrows near silhouettes: those of neighbours
/// within the margin (other signature) that its own layers `own` lack
/// (same surface and sheet at about the same depth, `slack`), nearest
/// Chebyshev ring first, at most [`LAYERS`] of them. Also tells whether a
/// fold is near: background in the neighbourhood (or here), or one
/// surface with both orientations (both among the pixels scanned before
/// the cap). And of the surfaces of the candidates the cap leaves out
/// that no kept candidate has, the nearest layer of each (at most
/// [`LEFT`], in scan order), of those with a depth below `left_below`
/// (none if it is not finite: the scan stops at the cap): a nearer
/// surface farther out in the window must not be crowded out by farther
/// ones close by.
pub(super) fn borrowed(
    map: &PriorMap,
    sig: &[u64],
    i: usize,
    j: usize,
    own: &[Candidate],
    slack: impl Fn(f64) -> f64,
    left_below: f64,
) -> Borrowed {
    let mut out = [Candidate::NONE; LAYERS];
    let mut n = 0;
    let mut left = [Candidate::NONE; LEFT];
    let mut nl = 0;
    let mut fold = own.is_empty();
    let (h, w) = (map.height as isize, map.width as isize);
    let me = sig[i * map.width + j];
    let (i, j) = (i as isize, j as isize);
    'rings: for r in 1..=map.margin as isize {
        for di in -r..=r {
            let ii = i + di;
            if ii < 0 || ii >= h {
                continue;
            }
            let step = if di == -r || di == r { 1 } else { 2 * r };
            let mut dj = -r;
            while dj <= r {
                let jj = j + dj;
                dj += step;
                if jj < 0 || jj >= w {
                    continue;
                }
                let k = ii as usize * map.width + jj as usize;
                if sig[k] == me {
                    continue;
                }
                if n == LAYERS && !left_below.is_finite() {
                    break 'rings;
                }
                if n < LAYERS {
                    fold |= map.layers[k][0].surface < 0;
                }
                for c in map.layers[k].iter().filter(|c| c.surface >= 0) {
                    if n == LAYERS && !(c.depth < left_below) {
                        continue;
                    }
                    // Known: a candidate of the same surface and sheet at
                    // about the same depth (a torus has several layers of
                    // one orientation, told apart by depth).
                    let same = |o: &Candidate| {
                        o.surface == c.surface
                            && o.orient == c.orient
                            && (o.depth - c.depth).abs() <= slack(o.depth)
                    };
                    if own.iter().any(same) || out[..n].iter().any(same) {
                        continue;
                    }
                    if n < LAYERS {
                        out[n] = *c;
                        n += 1;
                    } else if !own.iter().chain(&out[..n]).any(|o| o.surface == c.surface) {
                        match left[..nl].iter_mut().find(|l| l.surface == c.surface) {
                            Some(l) if c.depth < l.depth => *l = *c,
                            Some(_) => {}
                            None if nl < LEFT => {
                                left[nl] = *c;
                                nl += 1;
                            }
                            None => {}
                        }
                    }
                }
            }
        }
    }
    let all = own.iter().chain(&out[..n]);
    fold |= all.clone().enumerate().any(|(a, x)| {
        all.clone()
            .take(a)
            .any(|y| x.surface == y.surface && x.orient != y.orient)
    });
    Borrowed {
        cands: out,
        n,
        fold,
        left,
        nl,
    }
}

/// What [`borrowed`] found.
pub(super) struct Borrowed {
    /// The candidates to try, `cands[..n]`.
    pub(super) cands: [Candidate; LAYERS],
    pub(super) n: usize,
    /// A fold is near.
    pub(super) fold: bool,
    /// Left out by the cap, of surfaces not among the candidates:
    /// `left[..nl]`.
    pub(super) left: [Candidate; LEFT],
    pub(super) nl: usize,
}

/// Most surfaces [`borrowed`] reports as left out by the cap (a 5x5
/// window of 3 layers holds up to 72 fragments, but rarely more than a
/// few surfaces).
pub(super) const LEFT: usize = 8;

#[cfg(test)]
mod tests {
    use super::*;

    /// `differs` through `row_uniform` equals the direct test over the
    /// whole window, for every pixel of maps with runs of signatures of
    /// all lengths, at margins 0 to 3 (the map's border clips the window).
    #[test]
    fn differs_matches_the_window_test() {
        let (w, h) = (23, 9);
        for m in 0..=3 {
            let map = PriorMap {
                width: w,
                height: h,
                layers: vec![[Candidate::NONE; LAYERS]; w * h],
                err_px: 0.0,
                margin: m,
                triangles: 0,
                culled_spans: 0,
                spans: 0,
            };
            // runs of 1..=7 equal values per row, shifted from row to row
            let sig: Vec<u64> = (0..w * h)
                .map(|k| {
                    let (i, j) = (k / w, k % w);
                    let x = (j + 3 * i) as u64;
                    (x / (1 + (x % 7))) % 3
                })
                .collect();
            let uniform = row_uniform(&map, &sig);
            for i in 0..h {
                for j in 0..w {
                    let me = sig[i * w + j];
                    let (i0, i1) = (i.saturating_sub(m), (i + m).min(h - 1));
                    let (j0, j1) = (j.saturating_sub(m), (j + m).min(w - 1));
                    let direct = (i0..=i1).any(|ii| (j0..=j1).any(|jj| sig[ii * w + jj] != me));
                    assert_eq!(differs(&map, &sig, &uniform, i, j), direct, "{m} {i} {j}");
                }
            }
        }
    }
}
