//! Options of a prior-map render and the constants of its per-pixel rules.

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::intersect::newton::projection::Params;
use crate::intersect::newton::Solver;
use crate::prior_map::Encoding;

/// Relative depth slack when deciding whether a later candidate could
/// still be nearer than an accepted hit.
pub const DEPTH_SLACK: f64 = 0.02;
/// Largest `max_iter` accepted (iterations are reported as uint8).
pub const MAX_ITER_LIMIT: i64 = 255;
/// Widest silhouette margin (rows) for which the map is held one band at a
/// time (see [`crate::render::render`]).
pub const MAX_HALO: usize = 64;
/// Relative depth difference of the jump test of a converged candidate (`Ctx::jump`).
pub const JUMP_REL: f64 = 2e-3;
/// Most surfaces of neighbouring pixels searched besides the lost one when
/// a candidate failed in front of the accepted hit (see `Ctx::rescue`).
pub const MAX_NEIGHBOUR_SURFACES: usize = 4;
/// How far behind an accepted hit (in pixel footprints at the hit's depth)
/// a borrowed layer of another surface may lie and still be solved at a
/// pixel away from any fold. The layer's depth is a neighbouring pixel's,
/// up to the margin away, so where a patch's edge stands in front of its
/// neighbour by a hair, the edge's layer beside the pixel can lie behind
/// the hit although its root at the pixel lies in front (1,000-patch grid:
/// 0.42 footprints behind, 2.6e-4 of the depth in front). One footprint,
/// the depth resolution of the pixel grid: the 1,000-patch grid agrees
/// with Martin at every pixel at 256² to 768² (1 pixel off at four of the
/// five sizes without it), for 0.5-1.7 % more Newton iterations on the
/// bundled models and the mechanical part and 8 % on the Rhino head.
pub const BORROWED_BEHIND_FOOT: f64 = 1.0;
/// Rows per stage-2 tile (tiles span the full width).
pub const TILE: usize = 32;

/// Options of a render.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    pub encoding: Encoding,
    pub tol_px: f64,
    pub max_iter: u32,
    pub solver: Solver,
    /// Private benchmark switch: push polynomial surfaces through the
    /// rational (homogeneous, weights = 1) path.
    pub force_rational: bool,
}

impl Options {
    /// Newton parameters for `camera`: tolerances from these options, pixel
    /// size and near/far from the camera, and the fold distance `fold_px`.
    pub(super) fn params(&self, camera: &Camera, fold_px: f64) -> Params {
        Params {
            tol_px: self.tol_px,
            max_iter: self.max_iter,
            pixel: camera.pixel_size(),
            solver: self.solver,
            near: camera.near,
            far: camera.far,
            fold_px,
        }
    }
}

impl Options {
    /// Validated options.
    pub fn try_new(
        encoding: Encoding,
        tol_px: f64,
        max_iter: i64,
        solver: Solver,
        force_rational: bool,
    ) -> Result<Self> {
        if !(tol_px.is_finite() && tol_px > 0.0) {
            return Err(Error::invalid(
                "tol_px",
                format!("must be finite and > 0, got {tol_px}"),
            ));
        }
        if !(1..=MAX_ITER_LIMIT).contains(&max_iter) {
            return Err(Error::invalid(
                "max_iter",
                format!("must be in [1, {MAX_ITER_LIMIT}], got {max_iter}"),
            ));
        }
        Ok(Self {
            encoding,
            tol_px,
            max_iter: max_iter as u32,
            solver,
            force_rational,
        })
    }
}
