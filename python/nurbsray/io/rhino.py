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
* Trims are not kept; a Brep face counts as trimmed unless openNURBS says
  that the face alone is a plain surface (``BrepFace.DuplicateFace(False)
  .IsSurface``: one face bounded by the surface's natural boundary).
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


def _is_trimmed(face: Any) -> bool:
    """openNURBS' own test: a copy of the face alone is not ``IsSurface``
    (a single face whose boundary is the surface's natural boundary)."""
    dup = face.DuplicateFace(False)
    return dup is None or not dup.IsSurface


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
                    trimmed += _is_trimmed(face)
            elif isinstance(g, rh.Surface):
                ns = g if isinstance(g, rh.NurbsSurface) else g.ToNurbsSurface()
                if ns is None:
                    raise ValueError("surface has no NURBS form")
                out.append(surface_from_rhino(ns))
        except ValueError as e:
            raise ValueError(f"{name}: {where}: {e}") from None
    return Scene(out), trimmed
