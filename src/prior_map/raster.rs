//! Rasterization of the projected triangles into candidate layers, and the
//! map's geometry ([`Geometry`]: what is prepared once per render).

use super::encoding::quantize;
use super::tessellation::*;
use super::{margin_for, Candidate, Encoding, Layers, PriorMap, BAND, LAYERS, RGB8_MAX_SURFACES};
use crate::camera::{Camera, Projection};
use crate::error::{Error, Result};
use crate::geometry::surface::Surface;
use crate::geometry::trim::{RectClass, Trim};
use rayon::prelude::*;
use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Insert `c` into the depth-sorted layers (ties keep the earlier fragment first).
#[inline]
pub fn insert(layers: &mut Layers, c: Candidate) {
    if !(c.depth < layers[LAYERS - 1].depth) {
        return;
    }
    let mut k = LAYERS - 1;
    while k > 0 && c.depth < layers[k - 1].depth {
        layers[k] = layers[k - 1];
        k -= 1;
    }
    layers[k] = c;
}

/// Rasterize the triangles `idx` (in order) into the rows `[y0, y1)` and
/// columns `[x0, x1)` held by `buf` (row-major, `x1 - x0` per row). On a
/// trimmed surface (`trims`), a fragment is kept only near the kept region
/// (see `uv_margin`), so that the map's candidates are the kept region's
/// and Newton with the accept step decides at the trim edge.
pub(super) fn raster_tile(
    tris: &[ScreenTri],
    idx: &[u32],
    buf: &mut [Layers],
    (x0, x1): (usize, usize),
    y0: usize,
    y1: usize,
    trims: &[Option<Arc<Trim>>],
) {
    let tw = x1 - x0;
    for &ti in idx {
        let t = &tris[ti as usize];
        // the pixels of the tile whose centres the bounding box holds
        let j0 = (t.bb[0] as i64).max(x0 as i64);
        let j1 = (t.bb[1] as i64).min(x1 as i64 - 1);
        let i0 = (t.bb[2] as i64).max(y0 as i64);
        let i1 = (t.bb[3] as i64).min(y1 as i64 - 1);
        if j1 < j0 || i1 < i0 {
            continue;
        }
        let (j0, j1, i0, i1) = (j0 as usize, j1 as usize, i0 as usize, i1 as usize);
        // a triangle whose (u, v) box meets no cell wholly outside the
        // kept region needs no test per fragment (its fragments' (u, v)
        // are convex combinations of its vertices')
        let trim = trims.get(t.surf as usize).and_then(|x| x.as_deref());
        let (trim, margin) = match trim {
            Some(tr) => {
                let uv = uv_box(t);
                let ((u0, u1), (v0, v1)) = uv;
                if tr.near_all(u0, u1, v0, v1) {
                    (None, 0.0)
                } else {
                    (Some(tr), uv_margin(t, uv))
                }
            }
            None => (None, 0.0),
        };
        let area = (t.x[1] - t.x[0]) * (t.y[2] - t.y[0]) - (t.y[1] - t.y[0]) * (t.x[2] - t.x[0]);
        let inv = 1.0 / area;
        // Edge k runs from vertex k+1 to k+2 (opposite vertex k).
        let mut owns_ties = [false; 3];
        for (k, o) in owns_ties.iter_mut().enumerate() {
            let (a, b) = ((k + 1) % 3, (k + 2) % 3);
            let (dx, dy) = (t.x[b] - t.x[a], t.y[b] - t.y[a]);
            // Antisymmetric: of two triangles sharing an edge, exactly one owns it.
            *o = dy > 0.0 || (dy == 0.0 && dx < 0.0);
        }
        for i in i0..=i1 {
            let py = i as f64 + 0.5;
            for j in j0..=j1 {
                let px = j as f64 + 0.5;
                let mut e = [0.0; 3];
                let mut ok = true;
                for k in 0..3 {
                    let (a, b) = ((k + 1) % 3, (k + 2) % 3);
                    let ek = (t.x[b] - t.x[a]) * (py - t.y[a]) - (t.y[b] - t.y[a]) * (px - t.x[a]);
                    if ek < 0.0 || (ek == 0.0 && !owns_ties[k]) {
                        ok = false;
                        break;
                    }
                    e[k] = ek;
                }
                if !ok {
                    continue;
                }
                let b = [e[0] * inv, e[1] * inv, e[2] * inv];
                let a = b[0] * t.a[0] + b[1] * t.a[1] + b[2] * t.a[2];
                let u = t.rp[0].dec((b[0] * t.au[0] + b[1] * t.au[1] + b[2] * t.au[2]) / a);
                let v = t.rp[1].dec((b[0] * t.av[0] + b[1] * t.av[1] + b[2] * t.av[2]) / a);
                let z = (b[0] * t.az[0] + b[1] * t.az[1] + b[2] * t.az[2]) / a;
                if trim.is_some_and(|tr| !tr.near(u, v, margin)) {
                    continue;
                }
                insert(
                    &mut buf[(i - y0) * tw + (j - x0)],
                    Candidate {
                        surface: t.surf,
                        u,
                        v,
                        depth: z,
                        orient: t.orient,
                    },
                );
            }
        }
    }
}

/// The box `((u0, u1), (v0, v1))` of a triangle's vertices' (u, v).
fn uv_box(t: &ScreenTri) -> ((f64, f64), (f64, f64)) {
    let at = |k: usize| (t.rp[0].dec(t.au[k] / t.a[k]), t.rp[1].dec(t.av[k] / t.a[k]));
    let (p0, p1, p2) = (at(0), at(1), at(2));
    (
        (p0.0.min(p1.0).min(p2.0), p0.0.max(p1.0).max(p2.0)),
        (p0.1.min(p1.1).min(p2.1), p0.1.max(p1.1).max(p2.1)),
    )
}

/// How far (in u or v) a fragment's interpolated (u, v) may lie from the
/// true (u, v) of its pixel's ray: the triangle's (u, v) extent (from its
/// box [`uv_box`]) scaled to two pixels of its image (the tessellation
/// error is below a quarter of a pixel, so two pixels is eight times
/// that), and never more than the whole extent.
fn uv_margin(t: &ScreenTri, ((u0, u1), (v0, v1)): ((f64, f64), (f64, f64))) -> f64 {
    let (du, dv) = (u1 - u0, v1 - v0);
    let px = (0..3)
        .map(|k| (t.x[(k + 1) % 3] - t.x[k]).hypot(t.y[(k + 1) % 3] - t.y[k]))
        .fold(0.0f64, f64::max);
    let scale = if px > 2.0 { 2.0 / px } else { 1.0 };
    du.max(dv) * scale
}

/// Clip-plane depth: the camera's near distance, or (perspective with
/// `near = 0`) a tiny fraction of the scene's extent, so that projected
/// coordinates stay finite.
pub fn clip_depth(camera: &Camera, surfaces: &[Surface]) -> f64 {
    if camera.is_perspective() {
        let mut ext = 0.0f64;
        for s in surfaces {
            let (lo, hi) = s.control_bounds();
            ext = ext.max(lo.abs().max_element()).max(hi.abs().max_element());
        }
        camera.near.max(1e-9 * ext).max(f64::MIN_POSITIVE)
    } else {
        camera.near
    }
}

/// Build the prior-values map of camera-space surfaces `cam` (control points
/// already mapped by `Camera::to_camera`). `cancel` is checked between tiles.
pub fn build(
    cam: &[Surface],
    camera: &Camera,
    encoding: Encoding,
    trims: &[Option<Arc<Trim>>],
    cancel: &AtomicBool,
) -> Result<PriorMap> {
    let g = prepare(cam, camera, encoding, trims, cancel)?;
    let (w, h) = (g.width, g.height);
    let mut layers = vec![[Candidate::NONE; LAYERS]; w * h];
    layers
        .par_chunks_mut(BAND * w)
        .enumerate()
        .for_each(|(b, rows)| {
            if !cancel.load(Ordering::Relaxed) {
                let y0 = b * BAND;
                raster_tile(
                    &g.tris,
                    &g.bins[b],
                    rows,
                    (0, w),
                    y0,
                    (y0 + BAND).min(h),
                    &g.trims,
                );
            }
        });
    if cancel.load(Ordering::Relaxed) {
        return Err(Error::Interrupted);
    }
    if encoding == Encoding::Rgb8 {
        quantize(&mut layers, cam);
    }
    Ok(g.map(layers, h))
}

/// Stage 1 up to rasterization: the projected triangles, binned into
/// bands of `BAND` rows. Any run of rows of the map can then be
/// rasterized on its own ([`Geometry::rows`]), identically to the same
/// rows of [`build`]'s map, so that a renderer can hold the map a band
/// (plus halo) at a time.
pub struct Geometry {
    tris: Vec<ScreenTri>,
    /// Per surface, its kept region (fragments outside it are dropped).
    trims: Vec<Option<Arc<Trim>>>,
    bins: Vec<Vec<u32>>,
    encoding: Encoding,
    pub width: usize,
    pub height: usize,
    pub err_px: f64,
    pub margin: usize,
    pub triangles: usize,
    pub culled_spans: usize,
    pub spans: usize,
    /// The images of the spans in view that kept no triangle
    /// ([`SpanTris::orphan`]), in span order.
    orphans: Vec<[f64; 4]>,
}

impl Geometry {
    /// Per pixel of rows `y0..y1` and columns `x0..x1` (row-major), true
    /// if its centre lies within `margin + 1` pixels of the image of a span
    /// that no pixel centre shows (a surface smaller than the pixel
    /// spacing): no layer of the map can start a solve there, so the
    /// renderer certifies such a pixel's miss. `None` if the scene has no
    /// such span (the usual case, which pays nothing).
    pub fn orphan_mask(&self, y0: usize, y1: usize, x0: usize, x1: usize) -> Option<Vec<bool>> {
        if self.orphans.is_empty() {
            return None;
        }
        let w = x1 - x0;
        let mut out = vec![false; w * (y1 - y0)];
        let pad = self.margin as f64 + 1.0;
        // pixel (i, j) has its centre at (j + 0.5, i + 0.5): the first
        // index at or after `a - pad`, and one past the last at or before
        // `b + pad`, clipped to [o, e]
        let lo = |a: f64, o: usize| ((a - pad - 0.5).ceil().max(o as f64)) as usize;
        let hi = |b: f64, e: usize| ((b + pad - 0.5).floor() + 1.0).clamp(0.0, e as f64) as usize;
        for r in &self.orphans {
            let (j0, j1) = (lo(r[0], x0), hi(r[1], x1));
            let (i0, i1) = (lo(r[2], y0), hi(r[3], y1));
            for i in i0..i1.max(i0) {
                for j in j0..j1.max(j0) {
                    out[(i - y0) * w + (j - x0)] = true;
                }
            }
        }
        Some(out)
    }

    /// The encoding the map is made for.
    pub fn encoding(&self) -> Encoding {
        self.encoding
    }

    /// The map's layers of rows `y0..y1` (full width, row-major).
    ///
    /// Pixel for pixel the same as [`build`]: a pixel's layers depend only
    /// on the triangles covering its centre, taken in triangle order; all
    /// of them are in the bin of the pixel's band, and the union of the
    /// bins of the bands overlapping `y0..y1` is visited in ascending order.
    pub fn rows(&self, cam: &[Surface], y0: usize, y1: usize) -> Vec<Layers> {
        self.region(cam, y0, y1, 0, self.width)
    }

    /// The map's layers of rows `y0..y1` and columns `x0..x1` (row-major,
    /// `x1 - x0` per row): pixel for pixel the same as [`build`] too, as
    /// a pixel's layers depend only on the triangles covering its centre.
    pub fn region(
        &self,
        cam: &[Surface],
        y0: usize,
        y1: usize,
        x0: usize,
        x1: usize,
    ) -> Vec<Layers> {
        // the bins are ascending: merge them, each triangle once
        let mut idx: Cow<[u32]> = Cow::Borrowed(&self.bins[y0 / BAND]);
        for b in y0 / BAND + 1..=(y1 - 1) / BAND {
            idx = Cow::Owned(merge_dedup(&idx, &self.bins[b]));
        }
        let mut layers = vec![[Candidate::NONE; LAYERS]; (x1 - x0) * (y1 - y0)];
        raster_tile(&self.tris, &idx, &mut layers, (x0, x1), y0, y1, &self.trims);
        if self.encoding == Encoding::Rgb8 {
            quantize(&mut layers, cam);
        }
        layers
    }

    /// A [`PriorMap`] of `h` full-width rows holding `layers`.
    pub fn map(&self, layers: Vec<Layers>, h: usize) -> PriorMap {
        self.map_region(layers, self.width, h)
    }

    /// A [`PriorMap`] of `h` rows of `w` columns holding `layers`.
    pub fn map_region(&self, layers: Vec<Layers>, w: usize, h: usize) -> PriorMap {
        PriorMap {
            width: w,
            height: h,
            layers,
            err_px: self.err_px,
            margin: self.margin,
            triangles: self.triangles,
            culled_spans: self.culled_spans,
            spans: self.spans,
        }
    }
}

/// Tessellate, clip, project and bin (stage 1 without the per-pixel map).
pub fn prepare(
    cam: &[Surface],
    camera: &Camera,
    encoding: Encoding,
    trims: &[Option<Arc<Trim>>],
    cancel: &AtomicBool,
) -> Result<Geometry> {
    if encoding == Encoding::Rgb8 && cam.len() > RGB8_MAX_SURFACES {
        return Err(Error::invalid(
            "encoding",
            format!(
                "'rgb8' numbers surfaces in 8 bits (red = surface + 1): at most {RGB8_MAX_SURFACES} surfaces, the scene has {}",
                cam.len()
            ),
        ));
    }
    let (w, h) = (camera.width, camera.height);
    let (ex, ey) = match camera.projection {
        Projection::Perspective { tan_x, tan_y } => (tan_x, tan_y),
        Projection::Orthographic { half_w, half_h } => (half_w, half_h),
    };
    // Cull with a frustum widened by a few pixels, so that the silhouette
    // margin still finds the triangles just outside the image.
    let pad = 8.0 * camera.pixel_size();
    let view = View {
        persp: camera.is_perspective(),
        ex,
        ey,
        w: w as f64,
        h: h as f64,
        zn: clip_depth(camera, cam),
        far: camera.far,
        pad,
    };
    let mut jobs = Vec::new();
    let mut trimmed_away = 0;
    for (k, s) in cam.iter().enumerate() {
        let (p, q) = s.degree();
        let (nu, nv) = s.size();
        let su = spans(s.knots_u().knots(), p, nu);
        let sv = spans(s.knots_v().knots(), q, nv);
        let trim = trims.get(k).and_then(|t| t.as_deref());
        for a in &su {
            for b in &sv {
                // a span wholly outside the kept region is not tessellated
                if trim.is_some_and(|t| t.classify_rect(a.1, a.2, b.1, b.2) == RectClass::Out) {
                    trimmed_away += 1;
                    continue;
                }
                jobs.push(SpanJob {
                    surf: k,
                    su: *a,
                    sv: *b,
                });
            }
        }
    }
    let parts: Vec<SpanTris> = jobs
        .par_iter()
        .map(|j| {
            if cancel.load(Ordering::Relaxed) {
                return SpanTris {
                    tris: Vec::new(),
                    err: 0.0,
                    culled: false,
                    orphan: None,
                };
            }
            tessellate_span(&cam[j.surf], j.surf as i32, j, &view)
        })
        .collect();
    if cancel.load(Ordering::Relaxed) {
        return Err(Error::Interrupted);
    }
    let err_px = parts.iter().map(|p| p.err).fold(0.0, f64::max);
    let culled_spans = parts.iter().filter(|p| p.culled).count() + trimmed_away;
    let tris = concat(&parts);
    let bins = bin_bands(&tris, w, h);
    let orphans = parts.iter().filter_map(|p| p.orphan).collect();
    Ok(Geometry {
        triangles: tris.len(),
        tris,
        trims: trims.to_vec(),
        bins,
        encoding,
        width: w,
        height: h,
        err_px,
        margin: margin_for(err_px),
        culled_spans,
        spans: jobs.len() + trimmed_away,
        orphans,
    })
}

/// The triangles of `parts`, in order, in one vector (copied in parallel).
fn concat(parts: &[SpanTris]) -> Vec<ScreenTri> {
    let n = parts.iter().map(|p| p.tris.len()).sum();
    let mut out: Vec<ScreenTri> = Vec::with_capacity(n);
    let mut rest = &mut out.spare_capacity_mut()[..n];
    let mut dst = Vec::with_capacity(parts.len());
    for p in parts {
        let (a, b) = rest.split_at_mut(p.tris.len());
        dst.push(a);
        rest = b;
    }
    dst.into_par_iter().zip(parts).for_each(|(d, p)| {
        for (d, t) in d.iter_mut().zip(&p.tris) {
            d.write(*t);
        }
    });
    // SAFETY: the slices of `dst` tile the first `n` slots of the spare
    // capacity, and each was written in full (one slot per triangle).
    unsafe { out.set_len(n) };
    out
}

/// Triangles per chunk of the parallel binning (fixed, so that the bins
/// do not depend on the thread count).
const BIN_CHUNK: usize = 1 << 13;

/// Bin the triangles into bands of [`BAND`] rows, each band's in ascending
/// order (determinism: each band rasterizes straight into its rows of the
/// map in triangle order). A triangle is in every band holding a row of
/// pixel centres inside its bounding box and the image, and in no band
/// if no pixel centre of the image is inside its bounding box (it covers
/// none). Chunks of [`BIN_CHUNK`] triangles are binned in parallel, and
/// each band concatenates its chunks' lists in chunk order.
fn bin_bands(tris: &[ScreenTri], w: usize, h: usize) -> Vec<Vec<u32>> {
    let nb = h.div_ceil(BAND);
    let local: Vec<Vec<Vec<u32>>> = tris
        .par_chunks(BIN_CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let mut bins: Vec<Vec<u32>> = vec![Vec::new(); nb];
            for (k, t) in chunk.iter().enumerate() {
                let Some([_, _, i0, i1]) = ScreenTri::in_image(t.bb, w, h) else {
                    continue;
                };
                let id = (c * BIN_CHUNK + k) as u32;
                for bin in &mut bins[i0 / BAND..=i1 / BAND] {
                    bin.push(id);
                }
            }
            bins
        })
        .collect();
    (0..nb)
        .into_par_iter()
        .map(|b| {
            let mut v = Vec::with_capacity(local.iter().map(|l| l[b].len()).sum());
            for l in &local {
                v.extend_from_slice(&l[b]);
            }
            v
        })
        .collect()
}

/// The union of two ascending lists, ascending, each value once.
fn merge_dedup(a: &[u32], b: &[u32]) -> Vec<u32> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        let (x, y) = (a[i], b[j]);
        if x <= y {
            out.push(x);
            i += 1;
            j += usize::from(x == y);
        } else {
            out.push(y);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_dedup_is_the_sorted_union() {
        let a = [1, 3, 4, 9, 12];
        let b = [0, 3, 5, 9, 13, 20];
        let mut want: Vec<u32> = a.iter().chain(&b).copied().collect();
        want.sort_unstable();
        want.dedup();
        assert_eq!(merge_dedup(&a, &b), want);
        assert_eq!(merge_dedup(&[], &b), b.to_vec());
        assert_eq!(merge_dedup(&a, &[]), a.to_vec());
    }

    fn tri(y0: f64, y1: f64, x: f64) -> ScreenTri {
        let (xs, ys) = ([x, x + 3.0, x], [y0, y0, y1]);
        ScreenTri {
            x: xs,
            y: ys,
            a: [1.0; 3],
            au: [0.0; 3],
            av: [0.0; 3],
            az: [1.0; 3],
            surf: 0,
            orient: 1,
            rp: [Reparam::identity(0.0, 1.0); 2],
            bb: ScreenTri::pixel_bounds(&xs, &ys),
        }
    }

    #[test]
    fn bins_hold_each_band_of_rows_a_triangle_can_cover() {
        // More triangles than one chunk, so that the chunks' lists are joined.
        let (w, h) = (40, 70);
        let tris: Vec<ScreenTri> = (0..BIN_CHUNK + 500)
            .map(|k| {
                let y0 = (k % 97) as f64 - 10.0;
                tri(y0, y0 + (k % 23) as f64 * 0.7, (k % 50) as f64 - 5.0)
            })
            .collect();
        let bins = bin_bands(&tris, w, h);
        assert_eq!(bins.len(), h.div_ceil(BAND));
        for (b, bin) in bins.iter().enumerate() {
            assert!(
                bin.windows(2).all(|p| p[0] < p[1]),
                "band {b} not ascending"
            );
            for (k, t) in tris.iter().enumerate() {
                // a pixel centre (j + 0.5, i + 0.5) of the band inside the box
                let rows = (b * BAND..((b + 1) * BAND).min(h)).filter(|&i| {
                    let y = i as f64 + 0.5;
                    y >= t.y.iter().fold(f64::MAX, |m, &v| m.min(v))
                        && y <= t.y.iter().fold(f64::MIN, |m, &v| m.max(v))
                });
                let cols = (0..w).filter(|&j| {
                    let x = j as f64 + 0.5;
                    x >= t.x.iter().fold(f64::MAX, |m, &v| m.min(v))
                        && x <= t.x.iter().fold(f64::MIN, |m, &v| m.max(v))
                });
                let covers = rows.count() > 0 && cols.count() > 0;
                assert_eq!(
                    bin.binary_search(&(k as u32)).is_ok(),
                    covers,
                    "band {b} triangle {k}"
                );
            }
        }
    }
}
