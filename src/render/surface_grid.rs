//! Which surfaces may lie on a pixel's ray, without the map: every
//! camera-space surface binned by the image rectangle of its control net
//! on a grid of [`CELL`] x [`CELL`] pixels.
//!
//! The certified search of a pixel ([`super::Ctx::rescue`]) examines the
//! surfaces the map shows at and around the pixel. A surface whose image
//! there is a sliver thinner than a pixel (a patch seen edge-on next to a
//! silhouette) can hold the nearest root while no pixel centre nearby is
//! covered by its triangles, so the map never names it. The grid names it:
//! with positive weights a surface lies in the convex hull of its control
//! points, and when all of them lie in front of the near plane its image
//! lies in the rectangle of their images. A surface with a control point
//! at or behind the near plane is listed in every cell.
//!
//! The grid is built on the first certified pixel of a render (a render
//! with none builds nothing) over the whole camera image, so a window's
//! render gets the same answers.

use super::rescue::in_rect;
use crate::camera::Camera;
use crate::geometry::surface::Surface;

/// Side of a grid cell, in pixels.
const CELL: usize = 16;

/// One surface in a cell: its index and its smallest control depth.
#[derive(Debug, Clone, Copy)]
pub(super) struct Entry {
    pub(super) surface: u32,
    pub(super) zmin: f64,
}

/// The grid of a camera image over a scene's camera-space surfaces.
pub(super) struct SurfaceGrid {
    cols: usize,
    /// Per surface, the projection-plane rectangle `[x0, x1, y0, y1]` of
    /// its control points' images (infinite if one is not in front of
    /// the near plane).
    rects: Vec<[f64; 4]>,
    /// Per cell (row-major), its surfaces in increasing `zmin`, ties by
    /// index (a deterministic order).
    cells: Vec<Vec<Entry>>,
}

impl SurfaceGrid {
    /// The grid of `camera`'s image over the camera-space surfaces `cam`
    /// (near plane at depth `near`).
    pub(super) fn build(camera: &Camera, cam: &[Surface], near: f64) -> SurfaceGrid {
        let (w, h) = (camera.width, camera.height);
        let (cols, rows) = (w.div_ceil(CELL), h.div_ceil(CELL));
        let persp = camera.is_perspective();
        // pixel centres' projection-plane coordinates: x grows with the
        // column, y falls with the row
        let xs: Vec<f64> = (0..w).map(|j| camera.plane_point(0, j).0).collect();
        let ys: Vec<f64> = (0..h).map(|i| camera.plane_point(i, 0).1).collect();
        let monotone = xs.windows(2).all(|p| p[0] <= p[1]) && ys.windows(2).all(|p| p[0] >= p[1]);
        let mut cells: Vec<Vec<Entry>> = vec![Vec::new(); cols * rows];
        let mut rects = Vec::with_capacity(cam.len());
        for (sid, s) in cam.iter().enumerate() {
            let mut r = [
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ];
            let mut zmin = f64::INFINITY;
            let mut bounded = true;
            for p in s.points() {
                zmin = zmin.min(p.z);
                let (x, y) = if persp {
                    bounded &= p.z >= near;
                    (p.x / p.z, p.y / p.z)
                } else {
                    (p.x, p.y)
                };
                bounded &= x.is_finite() && y.is_finite();
                r = [r[0].min(x), r[1].max(x), r[2].min(y), r[3].max(y)];
            }
            if !bounded {
                r = [
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                ];
            }
            rects.push(r);
            // the pixels whose centre lies in the rectangle (all of them
            // if the centres are not in the expected order)
            let (j0, j1, i0, i1) = if monotone && bounded {
                (
                    xs.partition_point(|&x| x < r[0]),
                    xs.partition_point(|&x| x <= r[1]),
                    ys.partition_point(|&y| y > r[3]),
                    ys.partition_point(|&y| y >= r[2]),
                )
            } else {
                (0, w, 0, h)
            };
            if j0 >= j1 || i0 >= i1 {
                continue;
            }
            let e = Entry {
                surface: sid as u32,
                zmin: if zmin.is_nan() {
                    f64::NEG_INFINITY
                } else {
                    zmin
                },
            };
            for ci in i0 / CELL..=(i1 - 1) / CELL {
                for cj in j0 / CELL..=(j1 - 1) / CELL {
                    cells[ci * cols + cj].push(e);
                }
            }
        }
        for c in &mut cells {
            c.sort_by(|a, b| a.zmin.total_cmp(&b.zmin).then(a.surface.cmp(&b.surface)));
        }
        SurfaceGrid { cols, rects, cells }
    }

    /// The surfaces of the cell of image pixel `(gi, gj)`, smallest
    /// control depth first.
    #[inline]
    fn at(&self, gi: usize, gj: usize) -> &[Entry] {
        self.cells
            .get((gi / CELL) * self.cols + gj / CELL)
            .map_or(&[], |c| c.as_slice())
    }

    /// The surfaces of the cell of image pixel `(gi, gj)` whose control
    /// points' image rectangle holds the pixel's projection-plane point
    /// `(x, y)`, smallest control depth first.
    #[inline]
    pub(super) fn over(
        &self,
        gi: usize,
        gj: usize,
        x: f64,
        y: f64,
    ) -> impl Iterator<Item = &Entry> {
        self.at(gi, gj)
            .iter()
            .filter(move |e| in_rect(&self.rects[e.surface as usize], x, y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::tests::plane;
    use glam::DVec3;

    #[test]
    fn every_pixel_whose_ray_meets_a_surface_lists_it() {
        // The square |x|, |y| <= 1 of the plane z = 0, seen obliquely in
        // perspective: every pixel whose ray meets it (closed form) must
        // find it in its cell, with a rectangle that holds the ray's
        // projection-plane point.
        let camera = Camera::try_look_at(
            DVec3::new(1.5, -2.0, 3.0),
            DVec3::ZERO,
            DVec3::Z,
            false,
            50.0,
            64,
            48,
            0.01,
            f64::INFINITY,
        )
        .expect("valid camera");
        let s = plane(0.0, 1.0).map_points(|p| camera.to_camera(p));
        let grid = SurfaceGrid::build(&camera, std::slice::from_ref(&s), 0.01);
        let (mut meeting, mut listed) = (0, 0);
        for i in 0..48 {
            for j in 0..64 {
                let (o, d) = camera.ray(i, j);
                let p = o - d * (o.z / d.z);
                let meets = d.z < 0.0 && p.x.abs() <= 1.0 && p.y.abs() <= 1.0;
                let (x, y) = camera.plane_point(i, j);
                let found = grid.over(i, j, x, y).any(|e| e.surface == 0);
                assert!(
                    !meets || found,
                    "pixel ({i}, {j}) meets the square but is not listed"
                );
                meeting += meets as usize;
                listed += found as usize;
            }
        }
        // the view holds the square and more: the listing is not everything
        assert!(meeting > 0 && listed < 64 * 48, "{meeting} {listed}");
    }
}
