"""The stress cases: the :class:`Case` record and the catalogue :func:`cases`
(weights, degree, knots, degenerate geometry, coincident surfaces, scale,
camera, tiny surfaces), with the claims of the support matrix."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from .. import analytic, shapes
from ..camera import Camera
from ..scene import Scene
from ..shapes import AnalyticSurface
from ..surface import Surface
from .references import Reference, _Cone, _Graph, _GraphSurface, _Never, _scene_closed_form

__all__ = ["Case", "cases", "case_names", "get_case", "support_matrix", "support_matrix_markdown"]


@dataclass
class Case:
    """One stress case.

    Attributes
    ----------
    name : str
        Unique name, ``"<group>/<variant>"``.
    group : str
        One of the issue's case groups (``weights``, ``degree``, ``knots``,
        ``degenerate``, ``coincident``, ``scale``, ``camera``, ``tiny``,
        ``trim``, ``silhouette``).
    scene : Scene
        The surfaces.
    camera : Camera
        Its pixel rays are the rays of the case, for both methods.
    reference : callable
        ``reference(origins, directions) -> {"t", "surface"}`` for rays of
        shape (N, 3): nearest distance (inf = miss) and surface id (-1).
    feature_size : float
        Length that errors are divided by (e.g. the sphere radius).
    claims : dict
        ``method -> "supported"`` or ``"explicit"`` (every pixel whose
        result differs from the reference carries a non-converged status).
    band_px : float
        Half-width in pixels of the band around the true silhouettes and
        trim edges (the issue's ±1e-3 px): a pixel whose centre lies within
        it (some point of the image at this distance from the centre sees
        another surface, hit/miss, or a jump in depth) may be decided
        either way; it is left out of the wrong-pixel rate and counted
        separately (see :func:`nurbsray.stress.silhouette_band`).
    rel_tol : float
        Largest accepted ``|t - t_ref| / feature_size`` on correct pixels.
    ambiguous : callable, optional
        ``ambiguous(origins, directions) -> bool mask`` of rays for which
        both a hit and a miss are right (e.g. a ray lying in a plane); they
        are counted with the margin.
    martin_tol : float, optional
        ``tol`` handed to ``intersect`` (default: its own, 1e-9 of the
        scene diameter). Surfaces closer than the tolerance cannot be told
        apart: the coincident cases use 1e-13 of the diameter.
    tol_px : float, optional
        ``tol_px`` handed to ``render`` (default: its own, 1e-7). Along a
        grazing ray a root is only known within ``tol_px`` footprints over
        the sine of the incidence, which exceeds the 2e-9 gap of the
        concentric spheres near their silhouette: they use 1e-10.
    claim : str
        What is claimed, in words.
    """

    name: str
    group: str
    scene: Scene
    camera: Camera
    reference: Reference
    feature_size: float
    claims: Dict[str, str]
    claim: str
    band_px: float = 1e-3
    rel_tol: float = 1e-6
    ambiguous: Optional[Callable[[np.ndarray, np.ndarray], np.ndarray]] = None
    martin_tol: Optional[float] = None
    tol_px: Optional[float] = None
    _ref_cache: Optional[Dict[str, np.ndarray]] = field(default=None, repr=False)

    def rays(self) -> Tuple[np.ndarray, np.ndarray]:
        """The camera's pixel rays, shape (H, W, 3) each."""
        return self.camera.rays()

    def reference_image(self) -> Dict[str, np.ndarray]:
        """The reference on every pixel (cached): ``t`` (H, W), ``surface`` (H, W)."""
        if self._ref_cache is None:
            o, d = self.rays()
            h, w = o.shape[:2]
            r = self.reference(o.reshape(-1, 3), d.reshape(-1, 3))
            self._ref_cache = {"t": r["t"].reshape(h, w), "surface": r["surface"].reshape(h, w)}
        return self._ref_cache


def _mobius(s: AnalyticSurface, cu: float = 1.0, cv: float = 1.0, scale: float = 1.0) -> AnalyticSurface:
    """Same shape, new weights ``w_ij * scale * cu^(i - mid) * cv^(j - mid)``.

    Every rational Bezier segment of the shapes ends on a knot of full
    multiplicity, so ``w_i <- w_i c^i`` is a Moebius reparametrisation of
    each segment: the surface (and its closed form) is unchanged.
    """
    w = np.array(s.weights, dtype=np.float64)
    nu, nv = w.shape
    iu = np.arange(nu) - (nu - 1) / 2
    iv = np.arange(nv) - (nv - 1) / 2
    w = w * scale * (cu ** iu)[:, None] * (cv ** iv)[None, :]
    ku, kv = s.knots
    return AnalyticSurface(s.analytic, s.points, ku, kv, s.degree[0], s.degree[1], w)


def _affine(s: AnalyticSurface, scale: float, offset: Sequence[float]) -> AnalyticSurface:
    """``scale * x + offset`` applied to a shape (its closed form follows)."""
    off = np.asarray(offset, dtype=np.float64)
    g = s.analytic
    if isinstance(g, analytic.Sphere):
        return shapes.sphere(np.asarray(g.center) * scale + off, g.radius * scale)
    if isinstance(g, analytic.Torus):
        return shapes.torus(np.asarray(g.center) * scale + off, g.axis, g.R * scale, g.r * scale)
    if isinstance(g, analytic.Plane):
        return shapes.plane(np.asarray(g.origin) * scale + off, np.asarray(g.u_vec) * scale, np.asarray(g.v_vec) * scale)
    if isinstance(g, analytic.Cylinder):
        return shapes.cylinder(np.asarray(g.p0) * scale + off, np.asarray(g.p1) * scale + off, g.radius * scale)
    raise TypeError(type(g).__name__)


def _cone(apex: Sequence[float], base_center: Sequence[float], radius: float) -> Tuple[Surface, _Cone]:
    """A right circular cone (lateral surface) as a degree (2, 1) rational
    surface whose v = 1 edge is collapsed onto the apex."""
    c = shapes.cylinder(base_center, np.asarray(base_center) + (np.asarray(apex) - np.asarray(base_center)), radius)
    pts = np.array(c.points)
    pts[:, 1, :] = np.asarray(apex, float)
    ku, kv = c.knots
    s = Surface(pts, ku, kv, 2, 1, c.weights)
    ax = np.asarray(base_center, float) - np.asarray(apex, float)
    hgt = float(np.linalg.norm(ax))
    return s, _Cone(np.asarray(apex, float), ax / hgt, radius / hgt, hgt)


def _look(eye: npt.ArrayLike, target: npt.ArrayLike, size: int, fov: float = 40.0,
          up: npt.ArrayLike = (0.0, 0.0, 1.0)) -> Camera:
    return Camera.look_at(eye, target, up, fov, size, size)


def _smooth_heights(nu: int, nv: int, seed: int, amp: float = 0.25) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.linspace(0, 1, nu)[:, None]
    y = np.linspace(0, 1, nv)[None, :]
    base = amp * np.sin(2.1 * x + 0.7) * np.cos(1.7 * y - 0.3)
    return base + 0.1 * amp * rng.standard_normal((nu, nv))


def _clamped(n: int, p: int, a: float = 0.0, b: float = 1.0, interior: Optional[npt.ArrayLike] = None) -> np.ndarray:
    inside = np.linspace(0, 1, n - p + 1)[1:-1] if interior is None else interior
    inner = a + (b - a) * np.asarray(inside, float)
    return np.concatenate([np.full(p + 1, a), inner, np.full(p + 1, b)])


def _graph_case_parts(g: _Graph) -> Tuple[Scene, Reference]:
    gs = _GraphSurface(g)
    return Scene([gs.surface]), _scene_closed_form([gs])


_GRAPH_EYE = (0.5 + 1.3, 0.5 - 1.7, 1.9)
_GRAPH_TARGET = (0.5, 0.5, 0.0)


#: ``add(name, scene, camera, reference, feature_size, claim, **Case fields)``: the
#: callback through which a group builder hands its cases to :func:`cases`.
_Add = Callable[..., None]
#: Eye of the sphere cases (weights, coincident spheres).
_SPHERE_EYE = (2.2, -2.9, 1.7)


def _weights(add: _Add, size: int) -> None:
    """The weights cases."""
    sph = shapes.sphere((0, 0, 0), 1.0)
    for tag, cu, cv, sc in (
        ("mobius_v_1e3", 1.0, 1e3, 1.0),
        ("mobius_v_1e6", 1.0, 1e6, 1.0),
        ("mobius_u_1e3", 1e3, 1.0, 1.0),
        ("small_1e-8", 1.0, 1.0, 1e-8),
        ("mobius_small", 1.0, 1e3, 1e-8),
    ):
        s = _mobius(sph, cu, cv, sc)
        add(f"weights/{tag}", Scene([s]), _look(_SPHERE_EYE, (0, 0, 0), size), _scene_closed_form([s]), 1.0,
            f"sphere with weights x {sc:g} * {cu:g}^i * {cv:g}^j (same shape): closed form")
    tor = _mobius(shapes.torus((0, 0, 0), (0, 0, 1), 1.0, 0.35), 1e2, 1e3)
    add("weights/torus_mobius", Scene([tor]), _look((2.0, -2.6, 1.8), (0, 0, 0), size), _scene_closed_form([tor]), 0.35,
        "torus, Moebius weights (ratios 1e2, 1e3): closed form")


def _degree(add: _Add, size: int) -> None:
    """The degree cases."""
    for p in range(1, 11):
        n = p + 1 if p > 1 else 4
        ku = _clamped(n, p)
        g = _Graph(ku, ku, p, p, _smooth_heights(n, n, p))
        sc, ref = _graph_case_parts(g)
        add(f"degree/p{p}", sc, _look(_GRAPH_EYE, _GRAPH_TARGET, size), ref, 1.0,
            f"graph surface of degree ({p}, {p}), {n}x{n} control points: sampled reference")
    ku = _clamped(40, 10)
    g = _Graph(ku, ku, 10, 10, _smooth_heights(40, 40, 99))
    sc, ref = _graph_case_parts(g)
    add("degree/p10_40x40", sc, _look(_GRAPH_EYE, _GRAPH_TARGET, size), ref, 1.0,
        "degree (10, 10) with 40x40 control points (30 spans a side)")


def _knots(add: _Add, size: int) -> None:
    """The knots cases."""
    kc = np.array([0, 0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1, 1.0])
    Z = _smooth_heights(7, 7, 3)
    Z[3, :] += 0.15  # a ridge on the crease
    g = _Graph(kc, kc, 3, 3, Z)
    sc, ref = _graph_case_parts(g)
    add("knots/c0_crease", sc, _look(_GRAPH_EYE, _GRAPH_TARGET, size), ref, 1.0,
        "cubic, interior knot of multiplicity 3 (C0 crease) in u and v")
    ku = np.arange(-3.0, 8.0)  # unclamped uniform, n = 7, p = 3
    g = _Graph(ku, ku, 3, 3, _smooth_heights(7, 7, 4))
    sc, ref = _graph_case_parts(g)
    add("knots/unclamped", sc, _look(_GRAPH_EYE, _GRAPH_TARGET, size), ref, 1.0,
        "cubic, unclamped uniform knots")
    ks = _clamped(7, 3, interior=[0.3, 0.5, 0.5 + 1e-9])
    g = _Graph(ks, ks, 3, 3, _smooth_heights(7, 7, 5))
    sc, ref = _graph_case_parts(g)
    add("knots/short_span", sc, _look(_GRAPH_EYE, _GRAPH_TARGET, size), ref, 1.0,
        "cubic with a knot span 1e-9 of the domain")
    for tag, a, b in (("domain_1e-6", 0.0, 1e-6), ("domain_1e6", 0.0, 1e6), ("domain_offset", 1e6, 1e6 + 1.0)):
        kd = _clamped(6, 3, a, b)
        g = _Graph(kd, kd, 3, 3, _smooth_heights(6, 6, 6))
        sc, ref = _graph_case_parts(g)
        add(f"knots/{tag}", sc, _look(_GRAPH_EYE, _GRAPH_TARGET, size), ref, 1.0,
            f"cubic with parameter domain [{a:g}, {b:g}]^2")


def _degenerate(add: _Add, size: int) -> None:
    """The degenerate geometry cases."""
    s = shapes.sphere((0, 0, 0), 1.0)
    add("degenerate/sphere_pole", Scene([s]), Camera.look_at((0.0, 0.0, 3.0), (0, 0, 0), (0, 1, 0), 40.0, size, size),
        _scene_closed_form([s]), 1.0, "sphere seen along its axis: the pole (collapsed edge) at the image centre")
    cs, cref = _cone((0, 0, 1.0), (0, 0, -0.5), 0.8)
    add("degenerate/cone", Scene([cs]), _look((2.2, -2.6, 2.4), (0, 0, 0.2), size),
        _scene_closed_form([cref]), 0.8, "cone: rational surface with its v = 1 edge collapsed to the apex")
    zp = Surface(np.array([[[0, 0, 0], [1, 0, 0]], [[0.5, 0, 0], [1.5, 0, 0]]], float),
                 [0, 0, 1, 1], [0, 0, 1, 1], 1, 1)
    pl = shapes.plane((-1, -1, -0.5), (2, 0, 0), (0, 2, 0))
    add("degenerate/zero_area", Scene([zp, pl]), _look((1.5, -2.5, 2.0), (0.5, 0, 0), size),
        _scene_closed_form([_Never(), pl]), 1.0, "a zero-area patch (all points on a segment) above a plane: never hit")
    pe = shapes.plane((-1, -1, 0), (2, 0, 0), (0, 2, 0))
    add("degenerate/plane_edge_on", Scene([pe]), Camera.look_at((0, -3, 0), (0, 0, 0), (0, 0, 1), 40.0, size + 1, size + 1),
        _scene_closed_form([pe]), 1.0,
        "plane seen exactly edge-on: no hit, except on the middle pixel row whose rays lie in the plane (hit or miss both right)",
        ambiguous=lambda o, d: (np.abs(o[:, 2]) == 0) & (np.abs(d[:, 2]) < 1e-15))
    # S-fold: a graph in (x, z) rotated so that rays cross it several times
    Zf = np.array([[0.0] * 4, [0.6] * 4, [-0.6] * 4, [0.0] * 4]).reshape(4, 4)
    kf = _clamped(4, 3)
    g = _Graph(kf, kf, 3, 3, Zf, origin=(0, 0, 0))
    sc, ref = _graph_case_parts(g)
    add("degenerate/fold_multi_hit", sc, Camera.look_at((-1.2, 0.5, 0.08), (1.0, 0.5, 0.0), (0, 0, 1), 30.0, size, size),
        ref, 1.0, "wave seen at a grazing angle: rays cross it up to three times, the nearest must win")
    pg = shapes.plane((-1, -1, 0), (2, 0, 0), (0, 2, 0))
    add("degenerate/grazing_plane", Scene([pg]), Camera.look_at((0, -3, 0.03), (0, 0, 0), (0, 0, 1), 20.0, size, size),
        _scene_closed_form([pg]), 1.0, "plane seen at grazing angles (about 0.5 degree)")


def _coincident(add: _Add, size: int) -> None:
    """The near-coincident surfaces cases."""
    for tag, order in (("planes_near_first", (0, 1)), ("planes_far_first", (1, 0))):
        a = shapes.plane((-1, -1, 0.0), (2, 0, 0), (0, 2, 0))
        b = shapes.plane((-1, -1, -2e-9 * math.sqrt(2) * 1.0), (2, 0, 0), (0, 2, 0))  # 1e-9 of the diameter (2 sqrt 2) below
        items = [a, b] if order == (0, 1) else [b, a]
        add(f"coincident/{tag}", Scene(items), _look((1.2, -2.0, 2.5), (0, 0, 0), size), _scene_closed_form(items), 1.0,
            "two planes 1e-9 of the diameter apart: the upper (nearer) one must win on every pixel",
            martin_tol=1e-13 * Scene(items).diameter)
    a = shapes.sphere((0, 0, 0), 1.0)
    b = shapes.sphere((0, 0, 0), 1.0 - 2e-9)
    add("coincident/spheres", Scene([b, a]), _look(_SPHERE_EYE, (0, 0, 0), size), _scene_closed_form([b, a]), 1.0,
        "concentric spheres 1e-9 of the diameter apart: the outer one must win",
        martin_tol=1e-13 * Scene([b, a]).diameter, tol_px=1e-10)


def _scale(add: _Add, size: int) -> None:
    """The scale and position cases."""
    base = [shapes.sphere((0, 0, 0), 1.0), shapes.torus((0, 0, 0), (0, 0, 1), 2.0, 0.4)]
    for tag, scale, off in (("offset_1e6", 1.0, (1e6, -1e6, 1e6)), ("scaled_1e-6", 1e-6, (0, 0, 0)), ("scaled_1e6", 1e6, (0, 0, 0)),
                            ("scaled_1e-6_offset", 1e-6, (1.0, 2.0, 3.0))):
        items = [_affine(s, scale, off) for s in base]
        e = np.array((3.5, -4.5, 3.0)) * scale + np.asarray(off)
        add(f"scale/{tag}", Scene(items), _look(e, np.asarray(off, float), size), _scene_closed_form(items), 0.4 * scale,
            f"sphere + torus scaled by {scale:g}, offset {off}: closed form, error relative to the tube radius")


def _far(add: _Add, size: int) -> None:
    """A unit sphere 1e6 away from the origin, the eye 5 away from it."""
    c = np.array((1e6, -1e6, 1e6))
    s = shapes.sphere(c, 1.0)
    add("scale/far_sphere_eye_5", Scene([s]), _look(c + np.array((3.0, -4.0, 0.0)), c, size), _scene_closed_form([s]), 1.0,
        "sphere of radius 1 centred at (1e6, -1e6, 1e6), eye 5 away: closed form")


def _camera(add: _Add, size: int) -> None:
    """The camera cases."""
    s = shapes.sphere((0, 0, 0), 1.0)
    add("camera/inside_sphere", Scene([s]), _look((0.1, -0.2, 0.05), (1, 0.3, 0.2), size, fov=90.0), _scene_closed_form([s]), 1.0,
        "eye inside a closed sphere: every pixel hits its inside")
    big = shapes.plane((-20, -20, 0), (40, 0, 0), (0, 40, 0))
    add("camera/crossing_eye_plane", Scene([big]), _look((0, 0, 0.5), (0, 5, 0.0), size, fov=90.0), _scene_closed_form([big]), 1.0,
        "a ground plane extending behind the eye (projected weight changes sign): only the part in front is hit")
    s = shapes.sphere((0, -5, 0), 1.0)
    add("camera/behind", Scene([s]), _look((0, 0, 0), (0, 5, 0), size), _scene_closed_form([s]), 1.0,
        "a sphere entirely behind the camera: no hit")
    s = shapes.sphere((0, 0, 0), 1.0)
    add("camera/fov_1e-3", Scene([s]), _look((0, -1.2e5, 0), (0, 0, 0), size, fov=1e-3), _scene_closed_form([s]), 1.0,
        "fov 1e-3 degree from 1.2e5 away: the sphere fills the view")
    add("camera/fov_1e-3_close", Scene([s]), _look((0.3, -3, 0.2), (0, 0, 0), size, fov=1e-3), _scene_closed_form([s]), 1.0,
        "fov 1e-3 degree: a 5e-5 wide detail of the sphere")
    items = [shapes.sphere((0, 0.5, 0), 0.3), shapes.plane((-10, -10, -0.5), (20, 0, 0), (0, 20, 0))]
    add("camera/fov_179", Scene(items), _look((0, 0, 0), (0, 1, 0), size, fov=179.0), _scene_closed_form(items), 0.3,
        "fov 179 degrees: sphere near the eye and a ground plane to the horizon", rel_tol=1e-5)


def _tiny(add: _Add, size: int) -> None:
    """The tiny surfaces cases."""
    rng = np.random.default_rng(8)
    cam = _look((0, -10, 0), (0, 0, 0), size, fov=30.0)
    px = 10 * math.tan(math.radians(15)) * 2 / size  # pixel footprint at the spheres
    items = [shapes.sphere((x, 0, z), 0.3 * px) for x, z in rng.uniform(-4, 4, (24, 2))]
    add("tiny/subpixel_spheres", Scene(items), cam, _scene_closed_form(items), 0.3 * px,
        "24 spheres of radius 0.3 pixel: point sampling (a pixel is hit iff its centre ray hits)")


def _silhouette(add: _Add, size: int) -> None:
    """The silhouette cases of issue 14 (fixed sizes, as the issue states
    them) and families hunting the same weakness: many small objects,
    strongly Moebius-weighted patches, grazing double sheets."""
    # 300 spheres of radius ~3 px at 160^2
    n = 160
    cam = _look((0, -12, 0), (0, 0, 0), n, fov=40.0)
    px = 12 * math.tan(math.radians(20)) * 2 / n  # pixel footprint at y = 0
    rng = np.random.default_rng(14)
    items = [shapes.sphere((x, y, z), 3.0 * px * f)
             for (x, z), y, f in zip(rng.uniform(-4, 4, (300, 2)), rng.uniform(-1.0, 1.0, 300), rng.uniform(0.8, 1.2, 300))]
    add("silhouette/spheres_300", Scene(items), cam, _scene_closed_form(items), 3.0 * px,
        "300 spheres of radius ~3 px at 160^2 (overlapping in depth): closed form")
    # many small tori (~4 px across), tilted at random
    cam = _look((0, -12, 0), (0, 0, 0), 96, fov=40.0)
    px = 12 * math.tan(math.radians(20)) * 2 / 96
    rng = np.random.default_rng(15)
    tori = [shapes.torus((x, y, z), rng.normal(size=3), 1.6 * px, 0.6 * px)
            for (x, z), y in zip(rng.uniform(-4, 4, (40, 2)), rng.uniform(-1.0, 1.0, 40))]
    add("silhouette/tori_40", Scene(tori), cam, _scene_closed_form(tori), 0.6 * px,
        "40 tori of tube radius 0.6 px (outer radius 2.2 px) at 96^2, random axes: closed form")
    # a sphere as 8 rational Bezier patches with weights x 28^i 28^j
    sph = _mobius(shapes.sphere((0, 0, 0), 1.0), 28.0, 28.0)
    add("silhouette/sphere_mobius_28", Scene([sph]), _look(_SPHERE_EYE, (0, 0, 0), n), _scene_closed_form([sph]), 1.0,
        "sphere (8 rational Bezier patches), weights x 28^i 28^j (ratios to 6e5): closed form")
    tor = _mobius(shapes.torus((0, 0, 0), (0, 0, 1), 1.0, 0.35), 28.0, 28.0)
    add("silhouette/torus_mobius_28", Scene([tor]), _look((2.0, -2.6, 1.8), (0, 0, 0), n), _scene_closed_form([tor]), 0.35,
        "torus, weights x 28^i 28^j: closed form")
    # sphere + torus from 6 random views at 160x120
    pair = [shapes.sphere((0, 0, 0), 1.0), shapes.torus((0, 0, 0), (0.3, -0.2, 1.0), 1.7, 0.35)]
    rng = np.random.default_rng(16)
    for k in range(6):
        d = rng.normal(size=3)
        eye = 4.5 * d / np.linalg.norm(d)
        cam = Camera.look_at(eye, rng.uniform(-0.3, 0.3, 3), (0.0, 0.0, 1.0), 45.0, 160, 120)
        add(f"silhouette/sphere_torus_view{k}", Scene(pair), cam, _scene_closed_form(pair), 0.35,
            f"sphere + torus, random view {k} at 160x120: closed form")
    # grazing double sheets: a thin torus seen almost edge-on (its near and
    # far sheets a fraction of a pixel apart in the image over long arcs)
    thin = shapes.torus((0, 0, 0), (0, 0, 1), 1.0, 0.02)
    for tag, elev in (("edge_on_1deg", 1.0), ("edge_on_0.1deg", 0.1)):
        e = math.radians(elev)
        eye = (0.0, -3.0 * math.cos(e), 3.0 * math.sin(e))
        # rel_tol: along a grazing ray the tolerance across it (Martin: 1e-9
        # of the diameter, 1e-7 of the tube) becomes tol / sin(incidence),
        # incidences of a few degrees here: 1e-5 of the tube radius
        add(f"silhouette/thin_torus_{tag}", Scene([thin]), _look(eye, (0, 0, 0), n, fov=45.0), _scene_closed_form([thin]), 0.02,
            f"torus of tube radius 0.02 seen {elev:g} degree above its plane: near and far sheets graze", rel_tol=1e-5)


def _circle_loop(center: Tuple[float, float], r: float, ccw: bool) -> Any:
    """An exact rational circle in (u, v) (4 quarters, 9 points): a hole when clockwise."""
    from ..curve import Curve

    s = math.sqrt(0.5)
    unit = np.array([(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0)], float)
    if not ccw:
        unit[:, 1] *= -1.0
    w = np.array([1, s, 1, s, 1, s, 1, s, 1.0])
    k = np.array([0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1.0])
    return Curve(np.asarray(center) + r * unit, k, 2, w)


def _rect_loop(u0: float, u1: float, v0: float, v1: float) -> np.ndarray:
    """A counter-clockwise rectangle in (u, v) as a closed polyline."""
    return np.array([(u0, v0), (u1, v0), (u1, v1), (u0, v1), (u0, v0)], float)


def _band(cam: Camera, t: np.ndarray, cos_inc: np.ndarray) -> np.ndarray:
    """Distance on a surface that 1e-3 pixel of the view covers at distance
    ``t`` and incidence ``cos_inc`` (|n . d|): the ±1e-3 px band around
    a trim edge, in scene units along the surface."""
    return 1e-3 * cam.pixel_size * t / np.maximum(np.abs(cos_inc), 1e-12)


def _trim(add: _Add, size: int) -> None:
    """The trimmed cases: tiny holes, a trim along a seam, a trim through a pole."""
    from ..trim import TrimmedSurface

    # 1. a plane with 30 holes of radius 0.6 pixel, a plane behind it
    cam = _look((0.3, -1.6, 2.4), (0, 0, 0), size, fov=45.0)
    px = cam.pixel_size * float(np.linalg.norm([0.3, -1.6, 2.4]))  # pixel footprint at the plane's centre
    r_uv = 0.6 * px / 2.0  # (u, v) = ((x + 1) / 2, (y + 1) / 2)
    # holes 2.5 radii apart at least (overlapping holes would wind -1 where
    # they overlap: kept by the nonzero rule, not what a CAD file means)
    rng = np.random.default_rng(13)
    picked: List[np.ndarray] = []
    for _ in range(20000):
        p = rng.uniform(0.15, 0.85, 2)
        if all(np.linalg.norm(p - q) > 2.5 * r_uv for q in picked):
            picked.append(p)
            if len(picked) == 30:
                break
    centres = np.array(picked)
    top = shapes.plane((-1, -1, 0), (2, 0, 0), (0, 2, 0))
    holed = TrimmedSurface(top, [_rect_loop(0, 1, 0, 1)] + [[_circle_loop(tuple(c), r_uv, False)] for c in centres])
    low = shapes.plane((-3, -3, -0.5), (6, 0, 0), (0, 6, 0))

    def holes_ref(o: np.ndarray, d: np.ndarray) -> Dict[str, np.ndarray]:
        t1 = -o[:, 2] / d[:, 2]
        p = o + t1[:, None] * d
        uv = (p[:, :2] + 1.0) / 2.0
        in_sq = (t1 > 0) & np.all((uv >= 0) & (uv <= 1), axis=1)
        dist = np.min(np.linalg.norm(uv[:, None, :] - centres[None], axis=2), axis=1)
        kept = in_sq & (dist > r_uv)
        t2 = analytic.intersect(low.analytic, o, d)["t"]
        t = np.where(kept, t1, t2)
        sid = np.where(kept, 0, np.where(np.isfinite(t2), 1, -1)).astype(np.int32)
        return {"t": t, "surface": sid}

    def holes_amb(o: np.ndarray, d: np.ndarray) -> np.ndarray:
        dn = d / np.linalg.norm(d, axis=1, keepdims=True)
        t1 = -o[:, 2] / dn[:, 2]
        p = o + t1[:, None] * dn
        uv = (p[:, :2] + 1.0) / 2.0
        band = _band(cam, t1, dn[:, 2]) / 2.0
        dist = np.min(np.linalg.norm(uv[:, None, :] - centres[None], axis=2), axis=1)
        edge = np.min(np.abs(np.concatenate([uv, 1.0 - uv], axis=1)), axis=1)
        return (np.abs(dist - r_uv) <= band) | (edge <= band)

    add("trim/tiny_holes", Scene([holed, low]), cam, holes_ref, 0.5,
        "plane with 30 exact circular holes of radius 0.6 pixel (apart) above a plane: every pixel off the ±1e-3 px band of the hole edges",
        ambiguous=holes_amb)

    # 2. a cylinder band whose loop runs along the seam (u = 0 and u = 1)
    cyl = shapes.cylinder((0, 0, -0.5), (0, 0, 0.5), 0.6)
    band_s = TrimmedSurface(cyl, [_rect_loop(0, 1, 0.25, 0.75)])
    cam2 = _look((1.9, -1.1, 1.2), (0, 0, 0), size)

    def cyl_roots(o: np.ndarray, d: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1]
        c = o[:, 0] ** 2 + o[:, 1] ** 2 - 0.36
        disc = b * b - a * c
        ok = (disc >= 0) & (a > 0)
        h = np.sqrt(np.where(ok, disc, 0.0))
        ta = np.where(ok, (-b - h) / np.where(a > 0, a, 1.0), np.inf)
        tb = np.where(ok, (-b + h) / np.where(a > 0, a, 1.0), np.inf)
        return ta, tb

    def seam_ref(o: np.ndarray, d: np.ndarray) -> Dict[str, np.ndarray]:
        dn = d / np.linalg.norm(d, axis=1, keepdims=True)
        best = np.full(len(o), np.inf)
        for t in cyl_roots(o, d):
            z = o[:, 2] + t * dn[:, 2]
            ok = np.isfinite(t) & (t > 0) & (np.abs(z) <= 0.25)
            best = np.where(ok & (t < best), t, best)
        return {"t": best, "surface": np.where(np.isfinite(best), 0, -1).astype(np.int32)}

    def seam_amb(o: np.ndarray, d: np.ndarray) -> np.ndarray:
        dn = d / np.linalg.norm(d, axis=1, keepdims=True)
        amb = np.zeros(len(o), bool)
        for t in cyl_roots(o, d):
            p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * dn
            n = np.stack([p[:, 0], p[:, 1], np.zeros(len(o))], axis=1) / 0.6
            band = _band(cam2, t, np.einsum("ij,ij->i", n, dn))
            amb |= np.isfinite(t) & (np.abs(np.abs(p[:, 2]) - 0.25) <= band)
        return amb

    add("trim/seam", Scene([band_s]), cam2, seam_ref, 0.6,
        "cylinder band (z in [-0.25, 0.25]) whose trim loop runs along the seam: the inside of the far wall shows",
        ambiguous=seam_amb)

    # 3. half a sphere, its trim loop through both poles
    sph = shapes.sphere((0, 0, 0), 1.0)
    half = TrimmedSurface(sph, [_rect_loop(0, 0.5, 0, 1)])
    cam3 = _look((0.6, -2.6, 1.3), (0, 0, 0), size)

    def pole_ref(o: np.ndarray, d: np.ndarray) -> Dict[str, np.ndarray]:
        dn = d / np.linalg.norm(d, axis=1, keepdims=True)
        s0 = -np.einsum("ij,ij->i", o, dn)
        m = o + s0[:, None] * dn
        h2 = 1.0 - np.einsum("ij,ij->i", m, m)
        h = np.sqrt(np.where(h2 >= 0, h2, 0.0))
        best = np.full(len(o), np.inf)
        for t in (s0 - h, s0 + h):
            y = o[:, 1] + t * dn[:, 1]
            ok = (h2 >= 0) & (t > 0) & (y >= 0)
            best = np.where(ok & (t < best), t, best)
        return {"t": best, "surface": np.where(np.isfinite(best), 0, -1).astype(np.int32)}

    def pole_amb(o: np.ndarray, d: np.ndarray) -> np.ndarray:
        dn = d / np.linalg.norm(d, axis=1, keepdims=True)
        s0 = -np.einsum("ij,ij->i", o, dn)
        m = o + s0[:, None] * dn
        h2 = 1.0 - np.einsum("ij,ij->i", m, m)
        h = np.sqrt(np.where(h2 >= 0, h2, 0.0))
        amb = np.zeros(len(o), bool)
        for t in (s0 - h, s0 + h):
            p = o + t[:, None] * dn
            band = _band(cam3, t, np.einsum("ij,ij->i", p, dn))
            amb |= (h2 >= 0) & (np.abs(p[:, 1]) <= band)
        return amb

    add("trim/pole", Scene([half]), cam3, pole_ref, 1.0,
        "half a sphere (y >= 0) whose trim loop runs through both poles and along the seam: the inside of the far sheet shows",
        ambiguous=pole_amb)


#: The case groups, in the order of the support matrix.
_GROUPS: Tuple[Callable[[_Add, int], None], ...] = (
    _weights, _degree, _knots, _degenerate, _coincident, _scale, _far, _camera, _tiny, _trim, _silhouette,
)


def cases(size: int = 64, only: Optional[Sequence[str]] = None) -> List[Case]:
    """Every stress case, with ``size`` x ``size`` cameras.

    Parameters
    ----------
    size : int
        Image width and height in pixels of every case's camera (the tests
        use 64, the report 256).
    only : sequence of str, optional
        Names or group prefixes to keep (``"weights"``, ``"camera/fov"``).

    Returns
    -------
    list of Case
    """
    out: List[Case] = []
    S = {"prior-map": "supported", "martin": "supported", "bezier-clip": "supported"}

    def add(name: str, scene: Scene, cam: Camera, ref: Reference, feat: float, claim: str, **kw: Any) -> None:
        if only is not None and not any(name == o or name.startswith(o.rstrip("/") + "/") or name.startswith(o) for o in only):
            return
        claims = dict(S)
        claims.update(kw.pop("claims", {}))
        out.append(Case(name, name.split("/")[0], scene, cam, ref, feat, claims, claim, **kw))

    for group in _GROUPS:
        group(add, size)
    return out


def case_names(size: int = 64) -> List[str]:
    """Names of all cases."""
    return [c.name for c in cases(size)]


def get_case(name: str, size: int = 64) -> Case:
    """One case by name."""
    for c in cases(size, only=[name]):
        if c.name == name:
            return c
    raise ValueError(f"name: no stress case {name!r}")


def support_matrix() -> Dict[str, Dict[str, str]]:
    """Claims per case: ``case name -> method -> "supported" | "explicit"``."""
    return {c.name: dict(c.claims) for c in cases(16)}


def support_matrix_markdown() -> str:
    """The support matrix (case x method) as a Markdown table."""
    lines = ["| case | prior-map | martin | bezier-clip | claim |", "|---|---|---|---|---|"]
    for c in cases(16):
        lines.append(
            f"| {c.name} | {c.claims['prior-map']} | {c.claims['martin']} | {c.claims['bezier-clip']} | {c.claim} |"
        )
    return "\n".join(lines)
