"""Rhino ``.3dm`` files through ``rhino3dm`` (the ``io`` extra).

Converted objects: every face of every Brep (its underlying surface's NURBS
form), free NURBS surfaces and other surfaces with a NURBS form
(``Surface`` subclasses via ``ToNurbsSurface``, ``Extrusion`` via
``ToBrep``). Curves, meshes, SubD, points, annotations, block instances and
everything else are ignored.

Conventions handled here:

* Rhino stores ``n + p - 1`` knots per direction: the two end
  ("superfluous") knots are omitted. They do not influence the surface on
  its domain; the reader adds them back as ``KnotList.SuperfluousKnot``
  (a copy of the end knot for clamped vectors).
* ``NurbsSurfacePointList.GetControlPoint`` returns a ``Point4d`` in
  **homogeneous** form (``w x, w y, w z, w``); the reader divides by w.
* ``BrepFace.OrientationIsReversed``: u is reversed (``u -> u0 + u1 - u``)
  so that ``Su x Sv`` is the face's outward normal, and its loops with it.

Trims
-----
rhino3dm exposes no 2D trim curves (``BrepTrim`` has only ``EdgeIndex``,
``IsReversed`` and its vertex indices), so the loops are derived
(:func:`face_trims`): every trim's 3D edge (``BrepEdge.ToNurbsCurve``,
traversed backwards when ``IsReversed``) is pulled back into the parameter
space of the face's ``ToNurbsSurface()`` by closest-point Newton
(Gauss-Newton on ``|S(u, v) - C(t)|``, started from a grid search), sampled
adaptively until the polyline through the pulled-back points deviates from
the pulled-back curve by at most ``EPS_UV`` times the (u, v) diagonal at
every chord midpoint; each trim becomes a degree-1 curve through its
samples. Working in the NURBS form's parameter directly sidesteps the
difference between ``face.PointAt(u, v)`` (the underlying surface's own
parameter) and ``ToNurbsSurface()`` (``GetNurbsFormParameterFromSurface
Parameter``): the trims are never read in the former.

On closed surfaces a seam edge is used twice; its side (u0 or u1) is chosen
with the other ambiguous trims of the loop so that the loop closes and has
the orientation its ``LoopType`` asks for (outer counter-clockwise, inner
clockwise). Samples at a singular side (a pole) take the free parameter of
their neighbour along the trim; singular trims (``EdgeIndex == -1``) are iso
segments between their neighbours' ends.

The loops' tolerance (``TrimmedSurface.tol``) is the largest distance from an
edge to the surface (the pull-back residual, bounded by the file's edge
tolerance) over the smallest singular value of the surface's Jacobian at the
samples, and at least 1e-9 of the (u, v) diagonal. A face whose trims cannot
be derived is drawn untrimmed, and :func:`read` counts it.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np

from ..scene import Scene
from ..surface import Surface
from ._trims import CurveTuple, FaceTrims, _basis_eval, mirror_u, reverse_curve, reverse_u_surface, signed_area, faces_to_scene

__all__ = ["read", "read_faces", "face_trims", "surface_from_rhino", "EPS_UV"]

#: Sampling tolerance of the derived trims, relative to the (u, v) diagonal:
#: every chord of a trim's polyline is within this of the pulled-back edge
#: at its midpoint.
EPS_UV = 1e-6


def _knots(kl: Any) -> np.ndarray:
    k = [float(x) for x in kl]
    return np.array([float(kl.SuperfluousKnot(True))] + k + [float(kl.SuperfluousKnot(False))])


def surface_from_rhino(ns: Any) -> Surface:
    """Convert a ``rhino3dm.NurbsSurface`` to a :class:`~nurbsray.Surface`.

    Parameters
    ----------
    ns : rhino3dm.NurbsSurface

    Returns
    -------
    Surface
    """
    pl = ns.Points
    nu, nv = pl.CountU, pl.CountV
    h = np.empty((nu, nv, 4))
    for i in range(nu):
        for j in range(nv):
            c = pl.GetControlPoint(i, j)
            h[i, j] = (c.X, c.Y, c.Z, c.W)
    p, q = ns.Degree(0), ns.Degree(1)
    ku, kv = _knots(ns.KnotsU), _knots(ns.KnotsV)
    if ns.IsRational:
        w = h[..., 3]
        if not (w > 0).all():
            raise ValueError("non-positive weight")
        return Surface(h[..., :3] / w[..., None], ku, kv, p, q, w)
    return Surface(h[..., :3], ku, kv, p, q)


def _curve3d(nc: Any) -> Tuple[np.ndarray, np.ndarray, int, Optional[np.ndarray]]:
    """A ``rhino3dm.NurbsCurve`` as (points (n, 3), knots, degree, weights or None)."""
    pl = nc.Points
    h = np.array([(pl[i].X, pl[i].Y, pl[i].Z, pl[i].W) for i in range(len(pl))], dtype=float)
    kn = _knots(nc.Knots)
    if nc.IsRational:
        return h[:, :3] / h[:, 3:4], kn, int(nc.Degree), h[:, 3].copy()
    return h[:, :3], kn, int(nc.Degree), None


# --------------------------------------------------------------------------- closest points
class _Pullback:
    """Closest points on one surface, vectorised (grid start, then Gauss-Newton)."""

    def __init__(self, s: Surface, periods: Tuple[float, float] = (0.0, 0.0), grid: int = 48) -> None:
        self.s = s
        self.periods = periods
        (self.u0, self.u1), (self.v0, self.v1) = s.domain
        ku, kv = s.knots
        nu = max(grid, 4 * len(np.unique(ku)))
        nv = max(grid, 4 * len(np.unique(kv)))
        uu, vv = np.meshgrid(np.linspace(self.u0, self.u1, min(nu, 160)), np.linspace(self.v0, self.v1, min(nv, 160)), indexing="ij")
        self.guv = np.column_stack([uu.ravel(), vv.ravel()])
        self.gp = s.evaluate(self.guv[:, 0], self.guv[:, 1])

    def start(self, P: np.ndarray) -> np.ndarray:
        out = np.empty((len(P), 2))
        step = max(1, 4_000_000 // len(self.gp))
        for a in range(0, len(P), step):
            d = ((P[a:a + step, None, :] - self.gp[None]) ** 2).sum(-1)
            out[a:a + step] = self.guv[d.argmin(axis=1)]
        return out

    def clamp(self, uv: np.ndarray) -> np.ndarray:
        """Into the domain: wrapped in a closed direction (so Newton crosses the seam), clamped otherwise."""
        out = np.empty_like(uv)
        for c, (a, b) in enumerate(((self.u0, self.u1), (self.v0, self.v1))):
            x = uv[:, c]
            if self.periods[c]:
                x = np.where((x < a) | (x > b), a + np.mod(x - a, self.periods[c]), x)
            out[:, c] = np.clip(x, a, b)
        return out

    def solve(self, P: np.ndarray, uv: np.ndarray, iters: int = 40) -> Tuple[np.ndarray, np.ndarray]:
        """Closest points to ``P`` from starts ``uv``; returns (uv, 3D residual)."""
        uv = self.clamp(uv)
        diag = np.hypot(self.u1 - self.u0, self.v1 - self.v0)
        active = np.ones(len(P), dtype=bool)
        for _ in range(iters):
            if not active.any():
                break
            idx = np.flatnonzero(active)
            d = self.s.derivatives(uv[idx, 0], uv[idx, 1], order=2)
            r = d[:, 0, 0] - P[idx]
            Su, Sv = d[:, 1, 0], d[:, 0, 1]
            a = (Su * Su).sum(-1) + (d[:, 2, 0] * r).sum(-1)
            b = (Su * Sv).sum(-1) + (d[:, 1, 1] * r).sum(-1)
            c = (Sv * Sv).sum(-1) + (d[:, 0, 2] * r).sum(-1)
            gu, gv = (Su * r).sum(-1), (Sv * r).sum(-1)
            det = a * c - b * b
            ok = (det > 1e-300) & (a > 0) & (c > 0)
            # Newton on the gradient of |S - P|^2 / 2 where its Hessian is positive
            # definite; a scaled gradient step elsewhere (at poles, saddles)
            du = np.where(ok, -(c * gu - b * gv) / np.where(ok, det, 1.0), -gu / np.maximum(a, 1e-300))
            dv = np.where(ok, -(a * gv - b * gu) / np.where(ok, det, 1.0), -gv / np.maximum(c, 1e-300))
            du = np.clip(np.nan_to_num(du), -0.25 * (self.u1 - self.u0), 0.25 * (self.u1 - self.u0))
            dv = np.clip(np.nan_to_num(dv), -0.25 * (self.v1 - self.v0), 0.25 * (self.v1 - self.v0))
            new = self.clamp(uv[idx] + np.column_stack([du, dv]))
            moved = np.hypot(du, dv) * (np.hypot(*(new - uv[idx]).T) > 0)
            uv[idx] = new
            active[idx[moved <= 1e-15 * diag]] = False
        res = np.linalg.norm(self.s.evaluate(uv[:, 0], uv[:, 1]) - P, axis=-1)
        return uv, res


# --------------------------------------------------------------------------- one face
class _Trim:
    def __init__(self, curve: Optional[Tuple[np.ndarray, np.ndarray, int, Optional[np.ndarray]]], reverse: bool) -> None:
        self.curve = curve
        self.reverse = reverse
        self.t = np.zeros(0)
        self.uv = np.zeros((0, 2))
        self.res = np.zeros(0)

    def points(self, t: np.ndarray) -> np.ndarray:
        assert self.curve is not None
        pts, kn, deg, w = self.curve
        return _basis_eval(pts, kn, deg, w, t)


def _unwrap(x: np.ndarray, period: float) -> np.ndarray:
    """Make a sequence continuous modulo ``period`` (no step above period / 2)."""
    if period <= 0 or len(x) < 2:
        return x
    d = np.diff(x)
    return x - np.concatenate([[0.0], np.cumsum(np.round(d / period) * period)])


def face_trims(brep: Any, fi: int, ns: Optional[Any] = None) -> FaceTrims:
    """The NURBS surface and derived trim loops of face ``fi`` of a ``rhino3dm.Brep``.

    Parameters
    ----------
    brep : rhino3dm.Brep
    fi : int
        The face index.
    ns : rhino3dm.NurbsSurface, optional
        The face's ``UnderlyingSurface().ToNurbsSurface()`` if already made.

    Returns
    -------
    FaceTrims
        ``error`` is set (loops empty) when the trims cannot be derived.
    """
    face = brep.Faces[fi]
    if ns is None:
        ns = face.UnderlyingSurface().ToNurbsSurface()
    surface = surface_from_rhino(ns)
    rev = bool(face.OrientationIsReversed)
    (u0, u1), (v0, v1) = surface.domain
    try:
        loops, outer, tol = _derive_loops(brep, face, ns, surface)
    except (ValueError, FloatingPointError) as e:
        return FaceTrims(reverse_u_surface(surface) if rev else surface, [], 0.0, rev, str(e), [])
    if rev:
        surface = reverse_u_surface(surface)
        loops = mirror_u(loops, u0, u1)
    return FaceTrims(surface, loops, tol, rev, None, outer)


def _derive_loops(brep: Any, face: Any, ns: Any, surface: Surface) -> Tuple[List[List[CurveTuple]], List[bool], float]:
    (u0, u1), (v0, v1) = surface.domain
    diag = float(np.hypot(u1 - u0, v1 - v0))
    eps = EPS_UV * diag
    periods = (u1 - u0 if ns.IsClosed(0) else 0.0, v1 - v0 if ns.IsClosed(1) else 0.0)
    # singular sides (openNURBS: 0 south v0, 1 east u1, 2 north v1, 3 west u0) and their points
    poles = []
    for side in range(4):
        if ns.IsSingular(side):
            coord, val = ((1, v0), (0, u1), (1, v1), (0, u0))[side]
            mid = 0.5 * (u0 + u1) if coord == 1 else 0.5 * (v0 + v1)
            uv = (mid, val) if coord == 1 else (val, mid)
            poles.append((coord, val, surface.evaluate(*uv)))
    pb = _Pullback(surface, periods)
    lo, hi = surface.bounds
    size3 = float(np.linalg.norm(hi - lo))

    trims_by_loop: List[List[_Trim]] = []
    outer: List[bool] = []
    for li in range(len(face.Loops)):
        loop = face.Loops[li]
        ts: List[_Trim] = []
        for tr in loop.Trims:
            if tr.EdgeIndex < 0:
                ts.append(_Trim(None, False))
                continue
            nc = brep.Edges[tr.EdgeIndex].ToNurbsCurve()
            if nc is None:
                raise ValueError(f"loop {li}: edge {tr.EdgeIndex} has no NURBS form")
            ts.append(_Trim(_curve3d(nc), bool(tr.IsReversed)))
        trims_by_loop.append(ts)
        outer.append(int(loop.LoopType) == 1 or str(loop.LoopType).endswith("Outer"))

    # 1. initial samples: 8 per knot span of every edge, pulled back from a grid start
    every = [t for ts in trims_by_loop for t in ts if t.curve is not None]
    for tr in every:
        pts, kn, deg, _ = tr.curve  # type: ignore[misc]
        ks = np.unique(kn[deg:len(pts) + 1])
        t = np.concatenate([np.linspace(a, b, 8, endpoint=False) for a, b in zip(ks[:-1], ks[1:])] + [ks[-1:]])
        tr.t = t[::-1].copy() if tr.reverse else t
    if every:
        P = np.vstack([tr.points(tr.t) for tr in every])
        uv, res = pb.solve(P, pb.start(P))
        k = 0
        for tr in every:
            n = len(tr.t)
            tr.uv, tr.res = uv[k:k + n], res[k:k + n]
            k += n

    def fix(tr: _Trim) -> None:
        """Unwrap along the trim and give pole samples their neighbour's free parameter."""
        P = tr.points(tr.t)
        for c in (0, 1):
            tr.uv[:, c] = _unwrap(tr.uv[:, c], periods[c])
        at_pole = np.zeros(len(tr.t), dtype=bool)
        for coord, val, q in poles:
            hit = np.linalg.norm(P - q, axis=-1) <= 1e-9 * size3 + 1e-300
            tr.uv[hit, coord] = val
            at_pole |= hit
            free = 1 - coord
            if hit.any() and (~hit).any():
                ok = np.flatnonzero(~at_pole)
                for i in np.flatnonzero(hit):
                    j = ok[np.argmin(np.abs(ok - i))]
                    tr.uv[i, free] = tr.uv[j, free]
        tr.pole = at_pole  # type: ignore[attr-defined]

    for tr in every:
        fix(tr)

    # 2. refine: insert chord midpoints until every chord is within eps of the pull-back
    for _ in range(30):
        mids_t, mids_uv, owners = [], [], []
        for tr in every:
            tm = 0.5 * (tr.t[:-1] + tr.t[1:])
            guess = 0.5 * (tr.uv[:-1] + tr.uv[1:])
            mids_t.append(tm)
            mids_uv.append(guess)
            owners.append(tr)
        if not owners:
            break
        P = np.vstack([tr.points(t) for tr, t in zip(owners, mids_t)])
        start = np.vstack(mids_uv)
        wrapped = start.copy()
        for c, lo_c in ((0, u0), (1, v0)):
            if periods[c]:
                wrapped[:, c] = lo_c + np.mod(wrapped[:, c] - lo_c, periods[c])
        uv, res = pb.solve(P, wrapped, iters=20)
        # back to the unwrapped branch of each chord
        for c in (0, 1):
            if periods[c]:
                uv[:, c] += np.round((start[:, c] - uv[:, c]) / periods[c]) * periods[c]
        k = 0
        changed = False
        for tr, tm, guess in zip(owners, mids_t, mids_uv):
            n = len(tm)
            muv, mres = uv[k:k + n], res[k:k + n]
            k += n
            pole_chord = tr.pole[:-1] | tr.pole[1:]  # type: ignore[attr-defined]
            err = np.hypot(*(muv - guess).T)
            # a chord ending at a pole: its pole end took its neighbour's free parameter,
            # so measure along the fixed one only
            err = np.where(pole_chord, np.abs(muv - guess).min(axis=1), err)
            bad = (err > eps) & (np.abs(np.diff(tr.t)) > 1e-12 * (abs(tr.t[0]) + abs(tr.t[-1]) + 1))
            if not bad.any():
                continue
            changed = True
            ins = np.flatnonzero(bad) + 1
            tr.t = np.insert(tr.t, ins, tm[bad])
            tr.uv = np.insert(tr.uv, ins, muv[bad], axis=0)
            tr.res = np.insert(tr.res, ins, mres[bad])
            fix(tr)
        if not changed:
            break

    # 3. seams: choose the period shift of every trim so that loops close
    loops: List[List[CurveTuple]] = []
    for li, ts in enumerate(trims_by_loop):
        loops.append(_assemble(li, ts, periods, (u0, u1, v0, v1), outer[li], eps))

    # 4. tolerance: pull-back residual over the smallest Jacobian singular value
    tol = 1e-9 * diag
    if every:
        uv = pb.clamp(np.vstack([tr.uv for tr in every]))
        res = np.concatenate([tr.res for tr in every])
        d = surface.derivatives(uv[:, 0], uv[:, 1], order=1)
        J = np.stack([d[:, 1, 0], d[:, 0, 1]], axis=-1)
        sig = np.linalg.svd(J, compute_uv=False)[:, -1]
        # per sample: a 3D distance res off the surface is at most res / sigma_min in (u, v);
        # at a pole (sigma -> 0) the sample's free parameter was set from its neighbour
        ok = sig > 1e-6 * max(float(sig.max()), 1e-300)
        if ok.any():
            tol = max(tol, float((res[ok] / sig[ok]).max()))
    gaps = [_gap(a, b) for loop in loops for a, b in zip(loop, loop[1:] + loop[:1])]
    if gaps and max(gaps) > tol:
        raise ValueError(f"derived loops do not close: gap {max(gaps):.3g} in (u, v) above tolerance {tol:.3g}")
    return loops, outer, tol


def _gap(a: CurveTuple, b: CurveTuple) -> float:
    return float(np.hypot(*(a[0][-1] - b[0][0])))


def _polyline(uv: np.ndarray) -> CurveTuple:
    n = len(uv)
    kn = np.concatenate([[0.0], np.arange(n, dtype=float), [n - 1.0]]) / (n - 1)
    return uv.copy(), kn, 1, None


def _assemble(li: int, ts: Sequence[_Trim], periods: Tuple[float, float], box: Tuple[float, float, float, float],
              outer: bool, eps: float) -> List[CurveTuple]:
    """Shift every trim by whole periods so that it lies in the domain, chain the
    seam trims (on u0 or on u1) so the loop closes with the orientation its
    type asks for, and fill singular trims with iso segments."""
    u0, u1, v0, v1 = box
    lo, hi = np.array([u0, v0]), np.array([u1, v1])
    choices: List[List[np.ndarray]] = []  # per trim: candidate (n, 2) polylines
    for tr in ts:
        if tr.curve is None:
            choices.append([])
            continue
        cands = []
        shifts = [[0.0]] * 2
        shifts = [[k * periods[c] for k in (-2, -1, 0, 1, 2)] if periods[c] else [0.0] for c in (0, 1)]
        best = None
        for su in shifts[0]:
            for sv in shifts[1]:
                q = tr.uv + [su, sv]
                slack = 1e-7 * (hi - lo)
                inside = ((q >= lo - slack) & (q <= hi + slack)).all(axis=1)
                score = int(inside.sum())
                if best is None or score > best:
                    best, cands = score, [q]
                elif score == best:
                    cands.append(q)
        choices.append(cands)
    n_amb = sum(len(c) > 1 for c in choices)
    if n_amb > 10:
        raise ValueError(f"loop {li}: {n_amb} seam trims, too many sides to choose from")
    best_key, best_loop = None, None
    for pick in itertools.product(*[range(max(len(c), 1)) for c in choices]):
        polys: List[Optional[np.ndarray]] = [c[k] if c else None for c, k in zip(choices, pick)]
        curves = _fill_singular(polys)
        if curves is None:
            continue
        gap = sum(_gap(a, b) for a, b in zip(curves, curves[1:] + curves[:1]))
        area = signed_area(np.vstack([c[0] for c in curves] + [curves[0][0][:1]]))
        key = (round(gap / max(eps, 1e-300)) if gap > eps else 0, -(area if outer else -area))
        if best_key is None or key < best_key:
            best_key, best_loop = key, curves
    if best_loop is None:
        raise ValueError(f"loop {li}: no trims")
    area = signed_area(np.vstack([c[0] for c in best_loop] + [best_loop[0][0][:1]]))
    if (area < 0) == outer:  # the loop runs the wrong way for its type: reverse it
        best_loop = [reverse_curve(c) for c in reversed(best_loop)]
    return best_loop


def _fill_singular(polys: Sequence[Optional[np.ndarray]]) -> Optional[List[CurveTuple]]:
    """Curves of a loop: polylines as they are, singular trims as segments from
    the previous trim's end to the next trim's start."""
    n = len(polys)
    if all(p is None for p in polys):
        return None
    out: List[CurveTuple] = []
    for i, p in enumerate(polys):
        if p is not None:
            out.append(_polyline(p))
            continue
        j = (i - 1) % n
        while polys[j] is None:
            j = (j - 1) % n
        k = (i + 1) % n
        while polys[k] is None:
            k = (k + 1) % n
        a, b = polys[j][-1], polys[k][0]  # type: ignore[index]
        out.append(_polyline(np.vstack([a, b])))
    return out


def read_faces(path: Path) -> List[FaceTrims]:
    """Every Brep face and free surface of a .3dm file as surface + trim loops.

    Parameters
    ----------
    path : pathlib.Path

    Returns
    -------
    list of FaceTrims
        Free surfaces have no loops (they are drawn whole).

    Raises
    ------
    ValueError
        If the file cannot be read or a face has no NURBS form (the message
        names the object).
    """
    from . import require

    rh = require("rhino3dm", "reading .3dm files")
    name = Path(path).name
    f = rh.File3dm.Read(str(path))
    if f is None:
        raise ValueError(f"{name}: not a readable 3dm file (rhino3dm could not open it)")
    out: List[FaceTrims] = []
    for k, obj in enumerate(f.Objects):
        g = obj.Geometry
        where = f"object {k} ({type(g).__name__})"
        try:
            if isinstance(g, rh.Extrusion):
                g = g.ToBrep(False)
            if isinstance(g, rh.Brep):
                faces = g.Faces
                for fi in range(len(faces)):
                    ns = faces[fi].UnderlyingSurface().ToNurbsSurface()
                    if ns is None:
                        raise ValueError(f"face {fi} has no NURBS form")
                    ft = face_trims(g, fi, ns)
                    if ft.error is not None:
                        ft.error = f"{where}: face {fi}: {ft.error}"
                    out.append(ft)
            elif isinstance(g, rh.Surface):
                ns = g if isinstance(g, rh.NurbsSurface) else g.ToNurbsSurface()
                if ns is None:
                    raise ValueError("surface has no NURBS form")
                out.append(FaceTrims(surface_from_rhino(ns)))
        except ValueError as e:
            raise ValueError(f"{name}: {where}: {e}") from None
    return out


def read(path: Path) -> Tuple[Scene, int]:
    """Read a .3dm file.

    Parameters
    ----------
    path : pathlib.Path

    Returns
    -------
    (Scene, int)
        The scene (a :class:`~nurbsray.TrimmedSurface` per Brep face, a
        :class:`~nurbsray.Surface` per free surface) and the number of faces
        drawn untrimmed because their trims could not be derived.
    """
    return faces_to_scene(read_faces(path))
