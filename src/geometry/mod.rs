//! Layer 1, geometry: NURBS surfaces and what is computed from them alone,
//! without a ray or a camera.
//!
//! * [`knots`]: knot vectors and B-spline basis functions;
//! * [`surface`]: the validated NURBS surface and its evaluation;
//! * [`insert`]: knot insertion, knot refinement and Bézier decomposition;
//! * [`bezier`]: the one rational Bézier-net type and its de Casteljau
//!   operations (used by the certified search and Martin's flattening);
//! * [`tessellate`]: triangle meshes with a chordal error bound;
//! * [`unrolled`]: `Surface::point` unrolled for degrees 1 to 3 (many points).

pub mod bezier;
pub mod curve;
pub mod insert;
pub mod knots;
pub mod surface;
pub mod tessellate;
pub mod trim;
pub mod unrolled;
