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
scale: offset 1e6, scaled 1e-6 and 1e6                 S          S
camera: inside a sphere, plane crossing the eye        S          S
plane, surface behind, fov 1e-3 (far and close), 179
tiny: spheres of radius 0.3 px (point sampling)        S          S
=====================================================  =========  ==========

S = supported (no wrong pixel beyond a rate of 1e-4 outside a 2-pixel
silhouette margin, t within 1e-6 of the feature size), E = explicit
failure (every wrong pixel carries a failure status; no case needs it now).
(1) Rays lying in the plane may hit or miss. (2) The nearest surface wins
on every pixel; ``stats["z_fighting"]`` counts the pixels where two
surfaces converged within 1e-6 relative distance.

The stiff weight cases and the C0 crease were silently wrong at a few
pixels (a farther root reported as converged: up to 137 of 65536 pixels
for Martin on the torus at 256^2) until both intersectors got the
certified subdivision search of :mod:`nurbsray` (``src/subdivision.rs``)
as their second chance: wherever a start fails in front of the accepted
hit, convex-hull tests on the surface's Bezier pieces either find the
nearer root or prove there is none; what they cannot decide within their
limits is reported as ``UNRESOLVED``, never as a farther hit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import analytic, shapes
from .camera import Camera
from .result import Status
from .scene import Scene
from .shapes import AnalyticSurface
from .surface import Surface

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
    "silhouette_margin",
    "basis_matrix",
]

#: The two intersectors every case is run with.
METHODS: Tuple[str, ...] = ("prior-map", "martin")

Reference = Callable[[np.ndarray, np.ndarray], Dict[str, np.ndarray]]


# --------------------------------------------------------------------------- the case record
@dataclass
class Case:
    """One stress case.

    Attributes
    ----------
    name : str
        Unique name, ``"<group>/<variant>"``.
    group : str
        One of the issue's case groups (``weights``, ``degree``, ``knots``,
        ``degenerate``, ``coincident``, ``scale``, ``camera``, ``tiny``).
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
    margin_px : int
        Pixels within this Chebyshev distance of a reference silhouette
        (a change of hit/miss or surface id between neighbours) are left
        out of the wrong-pixel rate and counted separately.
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
    margin_px: int = 2
    rel_tol: float = 1e-6
    ambiguous: Optional[Callable[[np.ndarray, np.ndarray], np.ndarray]] = None
    martin_tol: Optional[float] = None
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


# --------------------------------------------------------------------------- references
def _scene_closed_form(surfaces: Sequence[Any]) -> Reference:
    """Nearest hit over surfaces that each have a closed form (``.analytic`` or a cone)."""

    def ref(o: np.ndarray, d: np.ndarray) -> Dict[str, np.ndarray]:
        n = len(o)
        best = np.full(n, np.inf)
        sid = np.full(n, -1, dtype=np.int32)
        for k, s in enumerate(surfaces):
            if isinstance(s, _Cone):
                t = s.intersect(o, d)
            elif isinstance(getattr(s, "analytic", None), analytic.Sphere):
                t = _sphere_t(s.analytic, o, d)
            elif getattr(s, "analytic", None) is not None:
                t = analytic.intersect(s, o, d)["t"]
            elif isinstance(s, _Never):
                continue
            else:
                t = s.reference(o, d)
            nearer = t < best
            best = np.where(nearer, t, best)
            sid = np.where(nearer, k, sid)
        return {"t": best, "surface": sid}

    return ref


def _sphere_t(g: analytic.Sphere, o: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Nearest t > 0 on a sphere, well conditioned for far origins: the
    quadratic is solved from the point of the ray nearest the centre
    (``t = s0 +- sqrt(r^2 - |m|^2)``), so no ``|o - c|^2 - r^2``
    cancellation occurs (``analytic.intersect`` loses ~|o - c|^2 eps / r
    in t there: 1e-6 at 1.2e5 radii)."""
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    q = o - np.asarray(g.center)
    s0 = -np.einsum("ij,ij->i", q, d)
    m = q + s0[:, None] * d
    h2 = (g.radius - np.linalg.norm(m, axis=1)) * (g.radius + np.linalg.norm(m, axis=1))
    ok = h2 >= 0
    h = np.sqrt(np.where(ok, h2, 0.0))
    t1, t2 = s0 - h, s0 + h
    t = np.where(t1 > 0, t1, np.where(t2 > 0, t2, np.inf))
    return np.where(ok, t, np.inf)


class _Never:
    """Marker for a surface no ray can hit (zero area)."""


@dataclass
class _Cone:
    """Cone with apex ``apex``, axis unit ``a`` (apex -> base), half-angle tan ``k``, height ``hgt``."""

    apex: np.ndarray
    a: np.ndarray
    k: float
    hgt: float

    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        q = o - self.apex
        qa, da = q @ self.a, d @ self.a
        k2 = 1.0 + self.k * self.k
        # |q + t d|^2 - k2 ((q + t d).a)^2 = 0
        A = 1.0 - k2 * da * da
        B = np.einsum("ij,ij->i", q, d) - k2 * qa * da
        C = np.einsum("ij,ij->i", q, q) - k2 * qa * qa
        disc = B * B - A * C
        ok = disc >= 0
        s = np.sqrt(np.where(ok, disc, 0.0))
        qq = -(B + np.copysign(s, B))
        with np.errstate(divide="ignore", invalid="ignore"):
            r1 = np.where(qq != 0, C / qq, np.nan)
            r2 = np.where(A != 0, qq / A, np.nan)
        best = np.full(len(o), np.inf)
        for r in (r1, r2):
            h = qa + r * da
            good = ok & np.isfinite(r) & (r > 0) & (h >= 0) & (h <= self.hgt)
            best = np.where(good & (r < best), r, best)
        return best


def basis_matrix(knots: np.ndarray, p: int, n: int, x: np.ndarray) -> np.ndarray:
    """All B-spline basis functions ``N_{i,p}(x)``, shape (len(x), n), by Cox-de Boor.

    Independent of the Rust core (used for references). ``x`` must lie in
    the domain ``[knots[p], knots[n]]``; the right end belongs to the last
    non-empty span.
    """
    k = np.asarray(knots, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    m = len(k)
    s = np.searchsorted(k, x, side="right") - 1
    s = np.clip(s, p, n - 1)
    N = np.zeros((len(x), m - 1))
    N[np.arange(len(x)), s] = 1.0
    for deg in range(1, p + 1):
        Nn = np.zeros((len(x), m - 1 - deg))
        for i in range(m - 1 - deg):
            ld = k[i + deg] - k[i]
            rd = k[i + deg + 1] - k[i + 1]
            acc = np.zeros(len(x))
            if ld > 0:
                acc += (x - k[i]) / ld * N[:, i]
            if rd > 0:
                acc += (k[i + deg + 1] - x) / rd * N[:, i + 1]
            Nn[:, i] = acc
        N = Nn
    return N[:, :n]


def _greville(knots: np.ndarray, p: int, n: int) -> np.ndarray:
    return np.array([knots[i + 1 : i + p + 1].mean() for i in range(n)])


class _Graph:
    """A polynomial graph surface ``(x(u), y(v), h(u, v))`` and its sampled reference.

    ``frame`` = (origin, scale): world point = origin + scale * (x, y, h).
    """

    def __init__(
        self,
        ku: np.ndarray,
        kv: np.ndarray,
        p: int,
        q: int,
        Z: np.ndarray,
        origin: Sequence[float] = (0.0, 0.0, 0.0),
        scale: float = 1.0,
    ) -> None:
        self.ku, self.kv = np.asarray(ku, float), np.asarray(kv, float)
        self.p, self.q = p, q
        self.Z = np.asarray(Z, float)
        self.nu, self.nv = self.Z.shape
        self.origin = np.asarray(origin, float)
        self.scale = float(scale)
        a0, a1 = self.ku[p], self.ku[self.nu]
        b0, b1 = self.kv[q], self.kv[self.nv]
        self.dom = (a0, a1, b0, b1)
        gx = (_greville(self.ku, p, self.nu) - a0) / (a1 - a0)
        gy = (_greville(self.kv, q, self.nv) - b0) / (b1 - b0)
        pts = np.empty((self.nu, self.nv, 3))
        pts[..., 0] = gx[:, None]
        pts[..., 1] = gy[None, :]
        pts[..., 2] = self.Z
        self.points = self.origin + self.scale * pts
        self.zlo, self.zhi = float(self.Z.min()), float(self.Z.max())

    def surface(self) -> Surface:
        return Surface(self.points, self.ku, self.kv, self.p, self.q)

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        a0, a1, b0, b1 = self.dom
        u = a0 + np.clip(x, 0.0, 1.0) * (a1 - a0)
        v = b0 + np.clip(y, 0.0, 1.0) * (b1 - b0)
        Bu = basis_matrix(self.ku, self.p, self.nu, u)
        Bv = basis_matrix(self.kv, self.q, self.nv, v)
        return np.einsum("ki,ij,kj->k", Bu, self.Z, Bv)

    def reference(self, o: np.ndarray, d: np.ndarray, samples: int = 256) -> np.ndarray:
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        pad = 1e-9 * (1.0 + self.zhi - self.zlo)  # a flat graph has a zero-height box
        lo = np.array([0.0, 0.0, self.zlo - pad])
        hi = np.array([1.0, 1.0, self.zhi + pad])
        ol = (o - self.origin) / self.scale  # local frame; t scales by `scale`
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            t0 = (lo - ol) * inv
            t1 = (hi - ol) * inv
        tmin = np.nanmax(np.where(np.isnan(t0), -np.inf, np.minimum(t0, t1)), axis=1)
        tmax = np.nanmin(np.where(np.isnan(t1), np.inf, np.maximum(t0, t1)), axis=1)
        tmin = np.maximum(tmin, 0.0)
        out = np.full(len(o), np.inf)
        live = np.flatnonzero(tmax > tmin)
        if len(live) == 0:
            return out
        a, b = tmin[live], tmax[live]
        ol, dl = ol[live], d[live]
        ts = a[:, None] + (b - a)[:, None] * np.linspace(0.0, 1.0, samples)[None, :]

        def f(t: np.ndarray, rows: np.ndarray) -> np.ndarray:
            # t lies in the slab interval, so p is inside the box up to
            # rounding; height() clips x, y to [0, 1]
            p = ol[rows] + t[:, None] * dl[rows]
            return p[:, 2] - self.height(p[:, 0], p[:, 1])

        rows = np.repeat(np.arange(len(live)), samples)
        F = f(ts.ravel(), rows).reshape(len(live), samples)
        s0 = np.sign(F[:, :-1])
        s1 = np.sign(F[:, 1:])
        change = (s0 * s1 <= 0) & np.isfinite(F[:, :-1]) & np.isfinite(F[:, 1:]) & ((s0 != 0) | (s1 != 0))
        has = change.any(axis=1)
        idx = np.argmax(change, axis=1)
        r = np.flatnonzero(has)
        lo_t = ts[r, idx[r]]
        hi_t = ts[r, idx[r] + 1]
        flo = F[r, idx[r]]
        for _ in range(64):
            mid = 0.5 * (lo_t + hi_t)
            fm = f(mid, r)
            same = np.sign(fm) == np.sign(flo)
            lo_t = np.where(same, mid, lo_t)
            flo = np.where(same, fm, flo)
            hi_t = np.where(same, hi_t, mid)
        res = np.full(len(live), np.inf)
        res[r] = 0.5 * (lo_t + hi_t)
        out[live] = res * self.scale
        return out


class _GraphSurface:
    """Pairs a core Surface with its graph reference (for _scene_closed_form)."""

    def __init__(self, g: _Graph) -> None:
        self.g = g
        self.surface = g.surface()

    def reference(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        return self.g.reference(o, d)


def reference_for(items: Sequence[Any]) -> Reference:
    """The scene reference for a list of reference items (public for tests)."""
    return _scene_closed_form(items)


# --------------------------------------------------------------------------- builders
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


def _look(eye: Sequence[float], target: Sequence[float], size: int, fov: float = 40.0, up=(0.0, 0.0, 1.0)) -> Camera:
    return Camera.look_at(eye, target, up, fov, size, size)


def _smooth_heights(nu: int, nv: int, seed: int, amp: float = 0.25) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.linspace(0, 1, nu)[:, None]
    y = np.linspace(0, 1, nv)[None, :]
    base = amp * np.sin(2.1 * x + 0.7) * np.cos(1.7 * y - 0.3)
    return base + 0.1 * amp * rng.standard_normal((nu, nv))


def _clamped(n: int, p: int, a: float = 0.0, b: float = 1.0, interior: Optional[Sequence[float]] = None) -> np.ndarray:
    if interior is None:
        interior = np.linspace(0, 1, n - p + 1)[1:-1]
    inner = a + (b - a) * np.asarray(interior, float)
    return np.concatenate([np.full(p + 1, a), inner, np.full(p + 1, b)])


def _graph_case_parts(g: _Graph) -> Tuple[Scene, Reference]:
    gs = _GraphSurface(g)
    return Scene([gs.surface]), _scene_closed_form([gs])


_GRAPH_EYE = (0.5 + 1.3, 0.5 - 1.7, 1.9)
_GRAPH_TARGET = (0.5, 0.5, 0.0)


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
    S = {"prior-map": "supported", "martin": "supported"}

    def add(name: str, scene: Scene, cam: Camera, ref: Reference, feat: float, claim: str, **kw: Any) -> None:
        if only is not None and not any(name == o or name.startswith(o.rstrip("/") + "/") or name.startswith(o) for o in only):
            return
        claims = dict(S)
        claims.update(kw.pop("claims", {}))
        out.append(Case(name, name.split("/")[0], scene, cam, ref, feat, claims, claim, **kw))

    # 1. weights -----------------------------------------------------------------
    eye = (2.2, -2.9, 1.7)
    sph = shapes.sphere((0, 0, 0), 1.0)
    for tag, cu, cv, sc in (
        ("mobius_v_1e3", 1.0, 1e3, 1.0),
        ("mobius_v_1e6", 1.0, 1e6, 1.0),
        ("mobius_u_1e3", 1e3, 1.0, 1.0),
        ("small_1e-8", 1.0, 1.0, 1e-8),
        ("mobius_small", 1.0, 1e3, 1e-8),
    ):
        s = _mobius(sph, cu, cv, sc)
        add(f"weights/{tag}", Scene([s]), _look(eye, (0, 0, 0), size), _scene_closed_form([s]), 1.0,
            f"sphere with weights x {sc:g} * {cu:g}^i * {cv:g}^j (same shape): closed form")
    tor = _mobius(shapes.torus((0, 0, 0), (0, 0, 1), 1.0, 0.35), 1e2, 1e3)
    add("weights/torus_mobius", Scene([tor]), _look((2.0, -2.6, 1.8), (0, 0, 0), size), _scene_closed_form([tor]), 0.35,
        "torus, Moebius weights (ratios 1e2, 1e3): closed form")

    # 2. degree ------------------------------------------------------------------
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

    # 3. knots -------------------------------------------------------------------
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

    # 4. degenerate geometry -----------------------------------------------------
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

    # 5. near-coincident surfaces -------------------------------------------------
    for tag, order in (("planes_near_first", (0, 1)), ("planes_far_first", (1, 0))):
        a = shapes.plane((-1, -1, 0.0), (2, 0, 0), (0, 2, 0))
        b = shapes.plane((-1, -1, -2e-9 * math.sqrt(2) * 1.0), (2, 0, 0), (0, 2, 0))  # 1e-9 of the diameter (2 sqrt 2) below
        items = [a, b] if order == (0, 1) else [b, a]
        add(f"coincident/{tag}", Scene(items), _look((1.2, -2.0, 2.5), (0, 0, 0), size), _scene_closed_form(items), 1.0,
            "two planes 1e-9 of the diameter apart: the upper (nearer) one must win on every pixel",
            martin_tol=1e-13 * Scene(items).diameter)
    a = shapes.sphere((0, 0, 0), 1.0)
    b = shapes.sphere((0, 0, 0), 1.0 - 2e-9)
    add("coincident/spheres", Scene([b, a]), _look(eye, (0, 0, 0), size), _scene_closed_form([b, a]), 1.0,
        "concentric spheres 1e-9 of the diameter apart: the outer one must win",
        martin_tol=1e-13 * Scene([b, a]).diameter)

    # 6. scale and position ------------------------------------------------------
    base = [shapes.sphere((0, 0, 0), 1.0), shapes.torus((0, 0, 0), (0, 0, 1), 2.0, 0.4)]
    for tag, scale, off in (("offset_1e6", 1.0, (1e6, -1e6, 1e6)), ("scaled_1e-6", 1e-6, (0, 0, 0)), ("scaled_1e6", 1e6, (0, 0, 0)),
                            ("scaled_1e-6_offset", 1e-6, (1.0, 2.0, 3.0))):
        items = [_affine(s, scale, off) for s in base]
        e = np.array((3.5, -4.5, 3.0)) * scale + np.asarray(off)
        add(f"scale/{tag}", Scene(items), _look(e, np.asarray(off, float), size), _scene_closed_form(items), 0.4 * scale,
            f"sphere + torus scaled by {scale:g}, offset {off}: closed form, error relative to the tube radius")

    # 7. camera -------------------------------------------------------------------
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

    # 8. tiny surfaces -----------------------------------------------------------
    rng = np.random.default_rng(8)
    cam = _look((0, -10, 0), (0, 0, 0), size, fov=30.0)
    px = 10 * math.tan(math.radians(15)) * 2 / size  # pixel footprint at the spheres
    items = [shapes.sphere((x, 0, z), 0.3 * px) for x, z in rng.uniform(-4, 4, (24, 2))]
    add("tiny/subpixel_spheres", Scene(items), cam, _scene_closed_form(items), 0.3 * px,
        "24 spheres of radius 0.3 pixel: point sampling (a pixel is hit iff its centre ray hits)", margin_px=0)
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


# --------------------------------------------------------------------------- evaluation
@dataclass
class Evaluation:
    """The outcome of one method on one case.

    Attributes
    ----------
    case, method : str
    pixels : int
        Number of rays.
    margin : int
        Pixels within the silhouette margin (not counted as wrong).
    wrong : int
        Pixels outside the margin where hit/miss or the surface differ
        from the reference, or the hit is on the right surface but farther
        than ``rel_tol`` (relative to the feature size) from the reference
        (another root).
    wrong_margin : int
        The same inside the margin.
    wrong_unflagged : int
        Wrong pixels outside the margin that report ``CONVERGED``: a hit
        where the reference has none, another surface, or another root (a
        silent wrong answer; a wrong miss carries its non-converged status).
    max_rel_err : float
        Largest ``|t - t_ref| / feature_size`` over pixels where both hit
        the same surface, outside the margin (0 if none).
    iterations : numpy.ndarray
        Histogram of the per-ray iteration counts (index = count).
    status_counts : dict
    seconds : float
    bad_values : list of str
        Violations of the miss-value contract (NaN/inf where not allowed).
    max_iterations : int
    iteration_bound : int
        The documented bound that ``max_iterations`` must respect.
    stats : dict
        The result's own ``stats``.
    wrong_status_counts : dict
        Statuses of the wrong pixels outside the margin (``no_seed`` there
        is a miss the map gave no candidate for: the least explicit failure).
    """

    case: str
    method: str
    pixels: int
    margin: int
    wrong: int
    wrong_margin: int
    wrong_unflagged: int
    max_rel_err: float
    iterations: np.ndarray
    status_counts: Dict[str, int]
    seconds: float
    bad_values: List[str]
    max_iterations: int
    iteration_bound: int
    stats: Dict[str, Any]
    wrong_status_counts: Dict[str, int] = field(default_factory=dict)

    @property
    def wrong_rate(self) -> float:
        """``wrong / (pixels - margin)``."""
        n = self.pixels - self.margin
        return self.wrong / n if n > 0 else 0.0


def silhouette_margin(ref_surface: np.ndarray, margin: int) -> np.ndarray:
    """Pixels within Chebyshev distance ``margin`` of a change of the reference id."""
    s = ref_surface
    edge = np.zeros(s.shape, dtype=bool)
    edge[:, 1:] |= s[:, 1:] != s[:, :-1]
    edge[:, :-1] |= s[:, 1:] != s[:, :-1]
    edge[1:, :] |= s[1:, :] != s[:-1, :]
    edge[:-1, :] |= s[1:, :] != s[:-1, :]
    out = edge.copy()
    for _ in range(max(0, margin - 1)):
        g = out.copy()
        g[1:, :] |= out[:-1, :]
        g[:-1, :] |= out[1:, :]
        g[:, 1:] |= out[:, :-1]
        g[:, :-1] |= out[:, 1:]
        g[1:, 1:] |= out[:-1, :-1]
        g[:-1, :-1] |= out[1:, 1:]
        g[1:, :-1] |= out[:-1, 1:]
        g[:-1, 1:] |= out[1:, :-1]
        out = g
    return out if margin > 0 else np.zeros(s.shape, dtype=bool)


ALL_OUTPUTS = ("t", "surface", "uv", "position", "normal", "iterations", "status", "residual")


def check_values(r: Any) -> List[str]:
    """Violations of the miss-value contract in a RenderResult (empty = fine)."""
    bad: List[str] = []
    hit = r.status == Status.CONVERGED
    for name in ("t",):
        if name in r:
            t = r.t
            if np.isnan(t).any():
                bad.append("t has NaN")
            if not np.isfinite(t[hit]).all():
                bad.append("t not finite on a hit")
            if not np.all(np.isposinf(t[~hit])):
                bad.append("t of a miss is not +inf")
            if (t[hit] <= 0).any():
                bad.append("t <= 0 on a hit")
    if "surface" in r:
        if (r.surface[hit] < 0).any() or (r.surface[~hit] != -1).any():
            bad.append("surface id inconsistent with status")
    for name in ("uv", "position", "normal", "residual"):
        if name in r:
            a = getattr(r, name)
            if not np.isfinite(a[hit]).all():
                bad.append(f"{name} not finite on a hit")
            if name != "residual" and not np.isnan(a[~hit]).all():
                bad.append(f"{name} of a miss is not NaN")
            if name == "residual" and np.isinf(a[~hit]).any():
                bad.append("residual of a miss is inf")
    if "normal" in r and hit.any():
        nl = np.linalg.norm(r.normal[hit], axis=-1)
        if not np.allclose(nl, 1.0, atol=1e-9):
            bad.append("normal not unit on a hit")
    return bad


def _run(case: Case, method: str, max_iter: int, outputs: Sequence[str], threads: Optional[int] = None) -> Any:
    import nurbsray

    if method == "prior-map" or method == "prior-map-rgb8":
        from .render import render

        kw: Dict[str, Any] = {}
        if threads is not None:
            kw["threads"] = threads
        return render(case.scene, case.camera, method=method, max_iter=max_iter, outputs=tuple(outputs), **kw)
    if method == "martin":
        o, d = case.rays()
        h, w = o.shape[:2]
        r = nurbsray.intersect(case.scene, o.reshape(-1, 3), d.reshape(-1, 3), method="martin", max_iter=max_iter,
                               outputs=tuple(outputs), tol=case.martin_tol)
        arrays = {k: getattr(r, k).reshape((h, w) + getattr(r, k).shape[1:]) for k in r.outputs}
        from .result import RenderResult

        return RenderResult(arrays, r.timings, r.stats, method="martin", shape=(h, w), camera=case.camera)
    raise ValueError(f"method: unknown method {method!r}")


def iteration_bound(method: str, max_iter: int) -> int:
    """The documented per-ray bound on ``iterations`` (uint8 output saturates at 255).

    prior-map: at most ``2 * LAYERS = 6`` candidates per pixel (its own map
    layers and borrowed ones near silhouettes), each tried on at most two
    sheets near folds (12 solves), plus, when the nearest sheet was lost, up
    to ``8 * LAYERS = 24`` second starts from the neighbouring pixels (36
    solves), then one certified search of at most ``MAX_NODES = 4096``
    pieces with one solve each; every solve is capped at ``max_iter``.
    Martin: ``max_iter`` per seed, up to five seeds per box hit, and one
    certified search per failed sub-patch in front of the hit. Both totals
    are finite but far above 255, so the bound that applies to the output
    is its saturation at 255; the work itself is bounded by these caps
    (no ray can loop).
    """
    if method not in ("prior-map", "prior-map-rgb8", "martin"):
        raise ValueError(f"method: unknown method {method!r}")
    return 255


def run_case(case: Case, method: str, max_iter: int = 16, threads: Optional[int] = None) -> Evaluation:
    """Run ``method`` on ``case`` and compare it with the reference.

    Parameters
    ----------
    case : Case
    method : {"prior-map", "prior-map-rgb8", "martin"}
    max_iter : int
        Newton iteration cap per candidate / seed.
    threads : int, optional
        Thread pool size for ``render``.

    Returns
    -------
    Evaluation
    """
    ref = case.reference_image()
    t0 = time.perf_counter()
    r = _run(case, method, max_iter, ALL_OUTPUTS, threads)
    secs = time.perf_counter() - t0
    hit = r.status == Status.CONVERGED
    rs, rt = ref["surface"], ref["t"]
    m = silhouette_margin(rs, case.margin_px)
    if case.ambiguous is not None:
        o, d = case.rays()
        m = m | case.ambiguous(o.reshape(-1, 3), d.reshape(-1, 3)).reshape(m.shape)
    same = (r.surface == rs) & hit & (rs >= 0) & np.isfinite(rt)
    err_all = np.where(same, np.abs(np.where(same, r.t, 0) - np.where(same, rt, 0)) / case.feature_size, 0.0)
    # wrong: hit/miss or surface id differ, or a hit on the right surface
    # at the wrong place (another root: error above the case tolerance)
    wrong = (r.surface != rs) | (err_all > case.rel_tol)
    err = err_all[same & ~m]
    it = r.iterations.astype(np.int64).ravel()
    counts = {Status(k).name.lower(): int(v) for k, v in zip(*np.unique(r.status, return_counts=True))}
    wsel = r.status[wrong & ~m]
    wcounts = {Status(k).name.lower(): int(v) for k, v in zip(*np.unique(wsel, return_counts=True))}
    return Evaluation(
        case=case.name,
        method=method,
        pixels=int(rs.size),
        margin=int(m.sum()),
        wrong=int((wrong & ~m).sum()),
        wrong_margin=int((wrong & m).sum()),
        wrong_unflagged=int((wrong & hit & ~m).sum()),
        max_rel_err=float(err.max()) if err.size else 0.0,
        iterations=np.bincount(it, minlength=1),
        status_counts=counts,
        seconds=secs,
        bad_values=check_values(r),
        max_iterations=int(it.max()) if it.size else 0,
        iteration_bound=iteration_bound(method, max_iter),
        stats=dict(r.stats),
        wrong_status_counts=wcounts,
    )


def support_matrix() -> Dict[str, Dict[str, str]]:
    """Claims per case: ``case name -> method -> "supported" | "explicit"``."""
    return {c.name: dict(c.claims) for c in cases(16)}


def support_matrix_markdown() -> str:
    """The support matrix (case x method) as a Markdown table."""
    lines = ["| case | prior-map | martin | claim |", "|---|---|---|---|"]
    for c in cases(16):
        lines.append(f"| {c.name} | {c.claims['prior-map']} | {c.claims['martin']} | {c.claim} |")
    return "\n".join(lines)
