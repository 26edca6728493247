//! A scene: an ordered list of surfaces (index = surface id), each with
//! an optional trimmed region of its parameter domain.

use crate::error::{Error, Result};
use crate::geometry::surface::Surface;
use crate::geometry::trim::Trim;
use glam::DVec3;
use std::sync::Arc;

/// An immutable list of surfaces. Surface ids are indices into it.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    surfaces: Vec<Arc<Surface>>,
    /// Per surface, its kept region (`None`: untrimmed).
    trims: Vec<Option<Arc<Trim>>>,
    trimmed: bool,
}

impl Scene {
    /// A scene of the given untrimmed surfaces.
    pub fn new(surfaces: Vec<Arc<Surface>>) -> Self {
        let trims = vec![None; surfaces.len()];
        Self {
            surfaces,
            trims,
            trimmed: false,
        }
    }
    /// A scene of surfaces with their trims (`trims[i]` belongs to surface `i`).
    pub fn with_trims(surfaces: Vec<Arc<Surface>>, trims: Vec<Option<Arc<Trim>>>) -> Result<Self> {
        if trims.len() != surfaces.len() {
            return Err(Error::invalid(
                "trims",
                format!(
                    "expected one entry per surface ({}), got {}",
                    surfaces.len(),
                    trims.len()
                ),
            ));
        }
        // a trim that keeps the whole domain (a face's natural boundary)
        // rejects nothing: its surface is tested as an untrimmed one
        let trims: Vec<_> = trims
            .into_iter()
            .map(|t| t.filter(|t| !t.keeps_domain()))
            .collect();
        let trimmed = trims.iter().any(Option::is_some);
        Ok(Self {
            surfaces,
            trims,
            trimmed,
        })
    }
    /// The surfaces.
    pub fn surfaces(&self) -> &[Arc<Surface>] {
        &self.surfaces
    }
    /// The trims, one entry per surface.
    pub fn trims(&self) -> &[Option<Arc<Trim>>] {
        &self.trims
    }
    /// The kept region of surface `i`, if it is trimmed.
    #[inline]
    pub fn trim(&self, i: usize) -> Option<&Trim> {
        self.trims.get(i).and_then(|t| t.as_deref())
    }
    /// True if any surface is trimmed.
    pub fn is_trimmed(&self) -> bool {
        self.trimmed
    }
    /// Number of surfaces.
    pub fn len(&self) -> usize {
        self.surfaces.len()
    }
    /// True if there are no surfaces.
    pub fn is_empty(&self) -> bool {
        self.surfaces.is_empty()
    }
    /// Bounds of all control nets (contain the surfaces).
    pub fn control_bounds(&self) -> (DVec3, DVec3) {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for s in &self.surfaces {
            let (a, b) = s.control_bounds();
            lo = lo.min(a);
            hi = hi.max(b);
        }
        (lo, hi)
    }
}
