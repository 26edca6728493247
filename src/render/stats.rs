//! Counters of a prior-map render.

use crate::intersect::hit::Hit;

/// Counters of a render beyond the per-status counts.
#[derive(Debug, Clone, Copy, Default)]
pub struct Stats {
    /// Hits at pixels the map left empty (found through the silhouette margin).
    pub silhouette_recovered: usize,
    /// Pixels the margin search gave candidates to.
    pub silhouette_tried: usize,
    /// Hits won by a candidate other than the map's nearest.
    pub second_candidate_hits: usize,
    /// Pixels where two different surfaces converged within [`crate::intersect::accept::Z_FIGHT_REL`]
    /// relative distance of each other (coincident surfaces; also pixels
    /// on an edge shared by two patches).
    pub z_fighting: usize,
    /// Pixels whose nearest sheet was lost from its own start and found
    /// again, from a neighbouring pixel's start or by the certified search
    /// (see `Ctx::rescue`).
    pub rescued: usize,
    /// Pixels reported as `Unresolved` because their nearest sheet was lost
    /// and the certified search could not decide (instead of a farther
    /// hit: see `Ctx::rescue`).
    pub lost: usize,
    /// Pixels that ran the certified subdivision search (a failed
    /// candidate in front of the accepted hit, or a failed own layer).
    pub certified: usize,
    pub margin_px: usize,
    pub err_px: f64,
    pub triangles: usize,
    pub spans: usize,
    pub culled_spans: usize,
    pub map_s: f64,
    pub newton_s: f64,
}

/// Hits (row-major) and statistics.
#[derive(Debug, Clone)]
pub struct Output {
    pub hits: Vec<Hit>,
    pub stats: Stats,
}

/// Counters of one row of pixels, added into [`Stats`].
#[derive(Default, Clone, Copy)]
pub(super) struct TileCount {
    pub(super) certified: usize,
    pub(super) recovered: usize,
    pub(super) tried: usize,
    pub(super) second: usize,
    pub(super) z_fight: usize,
    pub(super) rescued: usize,
    pub(super) lost: usize,
}

impl Stats {
    /// Add the counters of one row.
    pub(super) fn add(&mut self, c: &TileCount) {
        self.silhouette_recovered += c.recovered;
        self.silhouette_tried += c.tried;
        self.second_candidate_hits += c.second;
        self.z_fighting += c.z_fight;
        self.rescued += c.rescued;
        self.lost += c.lost;
        self.certified += c.certified;
    }
}
