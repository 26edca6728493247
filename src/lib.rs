//! nurbsray: exact ray casting of NURBS surfaces.
//!
//! Method: A. Sisojevs, A. Glazs, prior-values map + Newton-Cramer
//! refinement in the projection plane; baseline: Martin et al. 2000. The
//! method, its robustness policy and the measurements behind its
//! constants: [`method`].
//!
//! The pure-Rust core (everything but the private `bindings` module) knows
//! nothing of Python. Its layers, each importing only those before it:
//!
//! 1. [`geometry`]: knot vectors, surfaces, knot insertion, Bézier nets,
//!    tessellation (with [`camera`], [`scene`], [`error`] as base modules);
//! 2. [`intersect`]: hits, the one accept step, one Newton core, the
//!    certified search, the [`intersect::Intersector`] contract;
//! 3. [`prior_map`] (stage 1 of the paper) and [`martin`] (the baseline,
//!    an [`intersect::Intersector`]);
//! 4. [`render`]: the paper's renderer (map, then Newton per pixel);
//! 5. `bindings`: the one pyo3 module.

// Numerical kernels transcribe The NURBS Book's indexed algorithms; index
// loops read closer to the source than iterator chains.
#![allow(clippy::needless_range_loop)]
// `!(x > 0.0)` is used on purpose: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bezier_clip;
pub mod camera;
pub mod error;
pub mod geometry;
pub mod image;
pub mod intersect;
pub mod martin;
pub mod prior_map;
pub mod render;
pub mod scene;

#[doc = include_str!("method.md")]
pub mod method {}

mod bindings;

pub use camera::Camera;
pub use error::{Error, Result};
pub use geometry::surface::Surface;
pub use scene::Scene;
