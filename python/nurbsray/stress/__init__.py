"""Stiff and extreme cases for the intersectors, generated in code (issue 8).

:func:`cases` returns named :class:`Case` objects: a scene, a camera whose
pixel rays are cast (by ``render`` for the prior-map method and by
``intersect`` for the Martin baseline), an independent reference for those
rays, the feature size that errors are measured against, and what each
method claims on the case. :func:`run_case` runs one method on one case
and measures it against the reference (:class:`Evaluation`).

References never come from the code under test:

* closed forms (:func:`nurbsray.analytic.intersect`) for the exact shapes of
  :mod:`nurbsray.shapes`, also after weight changes that keep the shape
  (a Moebius reparametrisation ``w_j <- w_j c^j`` of each rational Bezier
  segment) and after affine maps (offsets, scalings);
* a closed-form cone (quadratic) for the collapsed-edge cone;
* for polynomial *graph* surfaces ``S(u, v) = (x(u), y(v), h(u, v))`` (the
  control points sit at the normalised Greville abscissae, so that x and y
  are affine in u and v by linear precision, for any knot vector, clamped
  or not): the height ``h`` is evaluated by an independent Cox-de Boor
  recursion in NumPy, and each ray is intersected by dense sampling of
  ``z_ray(t) - h(x(t), y(t))`` along its segment inside the control box,
  then bisection of the first sign change to full precision. Tangential
  touches can be missed by sampling; they lie within the silhouette margin.

Support matrix
--------------
``S`` = supported: no wrong pixel outside the silhouette margin (wrong
pixel = hit/miss or surface id differs from the reference), error relative
to the feature size below ``Case.rel_tol``; ``E(status)`` = not supported,
the listed explicit statuses are reported instead (never NaN, a panic or a
hang). :func:`support_matrix` gives the per-case claims (``case -> method
-> claim``); :func:`support_matrix_markdown` prints them for the README.
Misses always carry t = inf, surface = -1 and NaN uv/position/normal/
residual; no other NaN or inf occurs, and every ray returns within its
iteration bound (:func:`iteration_bound`).

=====================================================  =========  ==========
case (group/variants)                                  prior-map  martin
=====================================================  =========  ==========
weights: x 1e-8; Moebius ratios 1e3 and 1e6 in v,      S          S
1e3 in u; torus with Moebius ratios 1e2 (u), 1e3 (v)
degree: 1..10 Bezier graphs; degree 10, 40x40 net      S          S
knots: unclamped, span 1e-9 of the domain, domains     S          S
[0,1e-6], [0,1e6], [1e6,1e6+1]; C0 crease
degenerate: sphere pole, cone apex, zero-area patch,   S          S
plane edge-on (1), fold hit 3 times, grazing 0.5 deg
coincident: planes / spheres 1e-9 of the diameter      S (2)      S (2)
apart, both scene orders
scale: offset 1e6, scaled 1e-6 and 1e6, unit sphere    S          S
at 1e6 seen from 5 away
camera: inside a sphere, plane crossing the eye        S          S
plane, surface behind, fov 1e-3 (far and close), 179
tiny: spheres of radius 0.3 px (point sampling)        S          S
silhouette: 300 spheres of 3 px, 40 tori of 2 px,      S          S
spheres/tori with weights x 28^i 28^j, sphere + torus
from 6 random views, thin torus 1 and 0.1 deg edge-on
=====================================================  =========  ==========

S = supported (no wrong pixel beyond a rate of 1e-4 off the ±1e-3 px band
around the true silhouettes and trim edges, :func:`silhouette_band`; t
within 1e-6 of the feature size), E = explicit
failure (every wrong pixel carries a failure status; no case needs it now).
(1) Rays lying in the plane may hit or miss. (2) The nearest surface wins
on every pixel; ``stats["z_fighting"]`` counts the pixels where two
surfaces converged within 1e-6 relative distance.

The stiff weight cases and the C0 crease were silently wrong at a few
pixels (a farther root reported as converged: up to 137 of 65536 pixels
for Martin on the torus at 256^2) until both intersectors got the
certified subdivision search of :mod:`nurbsray` (``src/intersect/certified.rs``)
as their second chance: wherever a start fails in front of the accepted
hit, convex-hull tests on the surface's Bezier pieces either find the
nearer root or prove there is none; what they cannot decide within their
limits is reported as ``UNRESOLVED``, never as a farther hit.

Modules: :mod:`~nurbsray.stress.references` (the independent references),
:mod:`~nurbsray.stress.catalog` (:class:`Case` and the case groups),
:mod:`~nurbsray.stress.evaluation` (:func:`run_case`, :class:`Evaluation`).
``import nurbsray`` does not load this package; ``nurbsray.stress`` does,
on first access.
"""

from __future__ import annotations

from .catalog import Case, _clamped, case_names, cases, get_case, support_matrix, support_matrix_markdown
from .evaluation import (
    ALL_OUTPUTS,
    METHODS,
    Evaluation,
    check_values,
    iteration_bound,
    run_case,
    silhouette_band,
)
from .references import Reference, _Cone, _Graph, _GraphSurface, _Never, basis_matrix, reference_for

__all__ = [
    "Case",
    "Evaluation",
    "cases",
    "case_names",
    "get_case",
    "run_case",
    "reference_for",
    "METHODS",
    "support_matrix",
    "support_matrix_markdown",
    "iteration_bound",
    "check_values",
    "silhouette_band",
    "basis_matrix",
]

