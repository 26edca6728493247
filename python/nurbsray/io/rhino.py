"""Rhino ``.3dm`` files through ``rhino3dm`` (the ``io`` extra).

Converted objects: every face of every Brep (its underlying surface's NURBS
form), free NURBS surfaces and other surfaces with a NURBS form
(``Surface``, ``Extrusion`` via ``ToNurbsSurface``/``ToBrep``). Curves,
meshes, points, annotations and everything else are ignored.

Conventions handled here:

* Rhino stores ``n + p - 1`` knots per direction: the two end
  ("superfluous") knots are omitted. They do not influence the surface on
  its domain; the reader adds them back as ``KnotList.SuperfluousKnot``
  (a copy of the end knot for clamped vectors).
* ``NurbsSurfacePointList.GetControlPoint`` returns a ``Point4d`` in
  **homogeneous** form (``w x, w y, w z, w``); the reader divides by w.
* Trims are not kept; a Brep face counts as trimmed unless it has one loop
  whose trim end points are all corners of the surface (a heuristic that
  recognises untrimmed four-sided faces, including ones with collapsed
  edges).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, List, Tuple

import numpy as np

from ..scene import Scene
from ..surface import Surface

__all__ = ["read", "surface_from_rhino"]


def _knots(kl: Any) -> np.ndarray:
    k = [float(x) for x in kl]
    return np.array([float(kl.SuperfluousKnot(True))] + k + [float(kl.SuperfluousKnot(False))])


def surface_from_rhino(ns: Any) -> Surface:
    """Convert a ``rhino3dm.NurbsSurface`` to a :class:`~nurbsray.Surface`."""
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


def _is_trimmed(rh: Any, brep: Any, face: Any, ns: Any) -> bool:
    loops = face.Loops
    if len(loops) != 1:
        return True
    (u0, u1), (v0, v1) = ((ns.Domain(d).T0, ns.Domain(d).T1) for d in (0, 1))
    corners = np.array([[c.X, c.Y, c.Z] for c in (ns.PointAt(u, v) for u in (u0, u1) for v in (v0, v1))])
    bb = ns.GetBoundingBox()
    tol = 1e-6 * max(1.0, float(np.linalg.norm([bb.Max.X - bb.Min.X, bb.Max.Y - bb.Min.Y, bb.Max.Z - bb.Min.Z])))
    loop = face.OuterLoop
    trims = loop.Trims
    n = loop.TrimCount
    if n > 4:
        return True
    for t in range(n):
        e = trims[t].EdgeIndex
        if e < 0:
            continue  # singular trim (collapsed edge)
        edge = brep.Edges[e]
        for pt in (edge.PointAtStart, edge.PointAtEnd):
            d = np.linalg.norm(corners - [pt.X, pt.Y, pt.Z], axis=1).min()
            if d > tol:
                return True
    return False


def read(path: Path) -> Tuple[Scene, int]:
    """Read a .3dm file; returns ``(scene, trimmed_face_count)``."""
    from . import require

    rh = require("rhino3dm", "reading .3dm files")
    name = Path(path).name
    f = rh.File3dm.Read(str(path))
    if f is None:
        raise ValueError(f"{name}: not a readable 3dm file (rhino3dm could not open it)")
    out: List[Surface] = []
    trimmed = 0
    for k, obj in enumerate(f.Objects):
        g = obj.Geometry
        where = f"object {k} ({type(g).__name__})"
        try:
            if isinstance(g, rh.Extrusion):
                g = g.ToBrep(False)
            if isinstance(g, rh.Brep):
                faces = g.Faces
                for fi in range(len(faces)):
                    face = faces[fi]
                    ns = face.UnderlyingSurface().ToNurbsSurface()
                    if ns is None:
                        raise ValueError(f"face {fi} has no NURBS form")
                    out.append(surface_from_rhino(ns))
                    trimmed += _is_trimmed(rh, g, face, ns)
            elif isinstance(g, rh.Surface):
                ns = g if isinstance(g, rh.NurbsSurface) else g.ToNurbsSurface()
                if ns is None:
                    raise ValueError("surface has no NURBS form")
                out.append(surface_from_rhino(ns))
        except ValueError as e:
            raise ValueError(f"{name}: {where}: {e}") from None
    return Scene(out), trimmed
