"""Trimmed faces as plain data, shared by the STEP/IGES and 3dm readers.

A reader turns every face into a :class:`FaceTrims`: the face's B-spline
surface (a :class:`~nurbsray.Surface`, oriented so that ``Su x Sv`` is the
face's outward normal) and its trim loops in that surface's (u, v) domain,
each a list of 2D NURBS curves ``(points (n, 2), knots, degree, weights or
None)`` chained end to start, with the material on the **left** (outer
loops counter-clockwise, holes clockwise), and the closure / ON tolerance
``tol`` in (u, v). :func:`to_scene_item` makes the
:class:`~nurbsray.TrimmedSurface` of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..scene import Scene
from ..surface import Surface

if TYPE_CHECKING:
    from ..trim import TrimmedSurface

__all__ = ["CurveTuple", "FaceTrims", "faces_to_scene", "mirror_u", "reverse_curve", "sample_loop", "signed_area", "to_scene_item"]

#: ``(points (n, 2), knots (n + degree + 1,), degree, weights (n,) or None)``
CurveTuple = Tuple[np.ndarray, np.ndarray, int, Optional[np.ndarray]]


@dataclass
class FaceTrims:
    """One face: its surface, its loops (material on the left) and their tolerance."""

    surface: Surface
    loops: List[List[CurveTuple]] = field(default_factory=list)
    #: closure and ON tolerance in (u, v), derived from the file's edge tolerances
    tol: float = 0.0
    #: the face was REVERSED (OCC) / ``OrientationIsReversed`` (Rhino): u was flipped
    reversed: bool = False
    #: why the trims could not be read (the face then renders untrimmed), else None
    error: Optional[str] = None
    #: which loops are outer loops (Rhino's loop type; OCC: the outer wire)
    outer: List[bool] = field(default_factory=list)


# --------------------------------------------------------------------------- curves
def _basis_eval(points: np.ndarray, knots: np.ndarray, degree: int, weights: Optional[np.ndarray], t: np.ndarray) -> np.ndarray:
    """Evaluate a NURBS curve (any dimension) at ``t`` (de Boor on homogeneous
    points, vectorised; for sampling loops and edges). ``t`` is clamped to the domain."""
    t = np.asarray(t, dtype=float)
    p = degree
    n = len(points)
    dim = points.shape[1]
    hom = np.concatenate([points * (1.0 if weights is None else weights[:, None]),
                          (np.ones(n) if weights is None else weights)[:, None]], axis=1)
    lo, hi = knots[p], knots[n]
    tc = np.clip(t, lo, hi)
    span = np.searchsorted(knots, tc, side="right") - 1
    span = np.clip(span, p, n - 1)
    d = np.stack([hom[span - p + j] for j in range(p + 1)], axis=1)  # (k, p+1, dim+1)
    for r in range(1, p + 1):
        for j in range(p, r - 1, -1):
            i = span - p + j
            den = knots[i + p - r + 1] - knots[i]
            a = np.where(den > 0, (tc - knots[i]) / np.where(den > 0, den, 1.0), 0.0)
            d[:, j] = (1 - a)[:, None] * d[:, j - 1] + a[:, None] * d[:, j]
    h = d[:, p]
    return h[:, :dim] / h[:, dim:dim + 1]


def curve_points(c: CurveTuple, n_per_span: int = 16) -> np.ndarray:
    """Dense samples of a curve (both ends included), ``n_per_span`` per knot span."""
    pts, kn, deg, w = c
    nb = len(pts)
    ks = np.unique(kn[deg:nb + 1])
    if len(ks) < 2:
        return np.vstack([pts[0], pts[-1]])
    t = np.concatenate([np.linspace(a, b, n_per_span, endpoint=False) for a, b in zip(ks[:-1], ks[1:])] + [ks[-1:]])
    return _basis_eval(pts, kn, deg, w, t)


def sample_loop(loop: Sequence[CurveTuple], n_per_span: int = 16) -> np.ndarray:
    """A closed polyline through dense samples of a loop (the last point repeats the first)."""
    parts = [curve_points(c, n_per_span) for c in loop]
    poly = np.vstack([p[:-1] for p in parts] + [parts[0][:1]])
    return poly


def signed_area(poly: np.ndarray) -> float:
    """Shoelace area of a closed polyline (positive counter-clockwise)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def reverse_curve(c: CurveTuple) -> CurveTuple:
    """The same curve traversed backwards (knots ``a + b - k``, reversed)."""
    pts, kn, deg, w = c
    return pts[::-1].copy(), _reversed_knots(kn), deg, None if w is None else w[::-1].copy()


def mirror_u(loops: List[List[CurveTuple]], u0: float, u1: float) -> List[List[CurveTuple]]:
    """Map u -> u0 + u1 - u and reverse every loop, so the material stays on the left."""
    out = []
    for loop in loops:
        new = []
        for c in reversed(loop):
            pts, kn, deg, w = reverse_curve(c)
            pts = pts.copy()
            pts[:, 0] = (u0 + u1) - pts[:, 0]
            new.append((pts, kn, deg, w))
        out.append(new)
    return out


def reverse_u_surface(s: Surface) -> Surface:
    """``s`` with u reversed (``u -> u0 + u1 - u``): the normal flips."""
    (ku, kv), (p, q) = s.knots, s.degree
    w = s.weights
    (u0, u1), _ = s.domain
    return Surface(s.points[::-1].copy(), _reversed_knots(ku, u0, u1), kv, p, q, None if w is None else w[::-1].copy())


def _reversed_knots(k: np.ndarray, a: Optional[float] = None, b: Optional[float] = None) -> np.ndarray:
    """``a + b - k`` reversed (``a, b``: the domain, default the end knots), with the
    knots equal to ``a`` or ``b`` mapped exactly (the domain is unchanged)."""
    a = k[0] if a is None else a
    b = k[-1] if b is None else b
    r = k[::-1]
    out = (a + b) - r
    out[r == b] = a
    out[r == a] = b
    return out


# --------------------------------------------------------------------------- point in loops (tests, checks)
def winding(polys: Sequence[np.ndarray], u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Winding number of the closed polylines ``polys`` around the points (u, v)."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    w = np.zeros(u.shape, dtype=np.int64)
    for poly in polys:
        a, b = poly[:-1], poly[1:]
        for (x0, y0), (x1, y1) in zip(a, b):
            up = (y0 <= v) & (y1 > v)
            dn = (y1 <= v) & (y0 > v)
            if not (up.any() or dn.any()):
                continue
            cross = (x1 - x0) * (v - y0) - (u - x0) * (y1 - y0)
            w += (up & (cross > 0)).astype(np.int64) - (dn & (cross < 0)).astype(np.int64)
    return w


def winding_fast(polys: Sequence[np.ndarray], u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """:func:`winding`, vectorised over segments (memory: points x segments)."""
    u = np.asarray(u, dtype=float).ravel()
    v = np.asarray(v, dtype=float).ravel()
    seg = np.vstack([np.hstack([p[:-1], p[1:]]) for p in polys])  # (m, 4)
    out = np.zeros(u.shape, dtype=np.int64)
    step = max(1, 2_000_000 // max(len(seg), 1))
    for s in range(0, len(u), step):
        uu, vv = u[s:s + step, None], v[s:s + step, None]
        x0, y0, x1, y1 = seg[:, 0], seg[:, 1], seg[:, 2], seg[:, 3]
        up = (y0 <= vv) & (y1 > vv)
        dn = (y1 <= vv) & (y0 > vv)
        cross = (x1 - x0) * (vv - y0) - (uu - x0) * (y1 - y0)
        out[s:s + step] = (up & (cross > 0)).sum(axis=1) - (dn & (cross < 0)).sum(axis=1)
    return out


# --------------------------------------------------------------------------- to the public types
def to_scene_item(face: FaceTrims) -> Union[Surface, "TrimmedSurface"]:
    """The :class:`~nurbsray.TrimmedSurface` of a face (its surface alone when its
    trims could not be read)."""
    if face.error is not None or not face.loops:
        return face.surface
    from .. import Curve, TrimmedSurface  # type: ignore[attr-defined]

    loops = [[Curve(p, k, d, w) for (p, k, d, w) in loop] for loop in face.loops]
    return TrimmedSurface(face.surface, loops, tol=face.tol)


def faces_to_scene(faces: Sequence[FaceTrims]) -> Tuple[Scene, int]:
    """The scene of a reader's faces, one item per face.

    Parameters
    ----------
    faces : sequence of FaceTrims

    Returns
    -------
    (Scene, int)
        The scene and the number of faces drawn untrimmed: those whose trims
        could not be read, and those whose loops do not close within their
        tolerance (``face.error`` is set to say why, naming the face).
    """
    items: List[Union[Surface, "TrimmedSurface"]] = []
    untrimmed = 0
    for k, f in enumerate(faces):
        try:
            items.append(to_scene_item(f))
        except ValueError as e:  # loops that do not close within their tolerance
            f.error = f"face {k}: {e}"
            items.append(f.surface)
        untrimmed += f.error is not None
    return Scene(items), untrimmed


def point_distance_to_polys(polys: Sequence[np.ndarray], u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Distance in (u, v) from each point to the nearest polyline segment."""
    q = np.column_stack([np.ravel(u), np.ravel(v)])
    seg = np.vstack([np.hstack([p[:-1], p[1:]]) for p in polys])
    out = np.full(len(q), np.inf)
    step = max(1, 2_000_000 // max(len(seg), 1))
    for s in range(0, len(q), step):
        pq = q[s:s + step, None, :]
        a, b = seg[None, :, :2], seg[None, :, 2:]
        ab = b - a
        L = np.einsum("...i,...i->...", ab, ab)
        t = np.clip(np.einsum("...i,...i->...", pq - a, ab) / np.where(L > 0, L, 1.0), 0, 1)
        d = np.linalg.norm(pq - (a + t[..., None] * ab), axis=-1)
        out[s:s + step] = d.min(axis=1)
    return out
