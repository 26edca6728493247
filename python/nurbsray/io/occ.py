"""STEP and IGES files through ``cadquery-ocp`` (the ``io`` extra).

Every face of the file becomes one B-spline surface:

1. the face's geometric surface (location applied) is restricted to the
   face's parameter bounds (``BRepTools.UVBounds``) with a
   ``Geom_RectangularTrimmedSurface`` (this makes infinite planes, cylinders
   and cones finite);
2. ``GeomConvert.SurfaceToBSplineSurface`` converts it: analytic planes,
   cylinders, cones, spheres, tori and surfaces of revolution become their
   exact rational B-spline forms (with weights); B-splines are copied;
3. if the face is ``TopAbs_REVERSED``, u is reversed (``UReverse``) so that
   ``Su x Sv`` is the face's outward normal.

Trims are not kept. A face counts as trimmed when its area differs from the
area of its UV-bounds rectangle on the surface by more than 1e-6 relative
(e.g. a disk-shaped cap on a square plane patch).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, List, Tuple

import numpy as np

from ..scene import Scene
from ..surface import Surface

__all__ = ["read", "face_to_bspline", "surface_from_bspline", "bspline_from_surface"]


def surface_from_bspline(bs: Any) -> Surface:
    """Convert an OCP ``Geom_BSplineSurface`` to a :class:`~nurbsray.Surface`."""
    nu, nv = bs.NbUPoles(), bs.NbVPoles()
    pts = np.empty((nu, nv, 3))
    w = np.empty((nu, nv))
    for i in range(nu):
        for j in range(nv):
            p = bs.Pole(i + 1, j + 1)
            pts[i, j] = (p.X(), p.Y(), p.Z())
            w[i, j] = bs.Weight(i + 1, j + 1)

    p, q = bs.UDegree(), bs.VDegree()
    ku, kv = np.array(_seq(bs, True)), np.array(_seq(bs, False))
    rational = bs.IsURational() or bs.IsVRational()
    return Surface(pts, ku, kv, p, q, w if rational else None)


def bspline_from_surface(surface: Surface) -> Any:
    """Convert a :class:`~nurbsray.Surface` to an OCP ``Geom_BSplineSurface``
    (the inverse of :func:`surface_from_bspline`), e.g. to intersect it
    exactly with OpenCascade (``GeomAPI_IntCS``).

    Raises
    ------
    ImportError
        If cadquery-ocp is not installed (the ``io`` extra).
    """
    try:
        from OCP.Geom import Geom_BSplineSurface
        from OCP.gp import gp_Pnt
    except ImportError as e:  # pragma: no cover - exercised without the extra
        raise ImportError("converting to OpenCascade requires the 'io' extra: pip install nurbsray[io]") from e
    try:  # OCP >= 8: NCollection arrays live in OCP.collections
        from OCP.collections import Array1_double as A1R, Array1_int as A1I, Array2_double as A2R, Array2_gp_Pnt as A2P
    except ImportError:  # OCP 7.x
        from OCP.TColgp import TColgp_Array2OfPnt as A2P
        from OCP.TColStd import TColStd_Array1OfInteger as A1I, TColStd_Array1OfReal as A1R, TColStd_Array2OfReal as A2R

    P, W = surface.points, surface.weights
    nu, nv = P.shape[:2]
    poles, weights = A2P(1, nu, 1, nv), A2R(1, nu, 1, nv)
    for i in range(nu):
        for j in range(nv):
            poles.SetValue(i + 1, j + 1, gp_Pnt(float(P[i, j, 0]), float(P[i, j, 1]), float(P[i, j, 2])))
            weights.SetValue(i + 1, j + 1, 1.0 if W is None else float(W[i, j]))

    def knots(kv: np.ndarray) -> Tuple[Any, Any]:
        vals, mults = np.unique(kv, return_counts=True)
        a, m = A1R(1, len(vals)), A1I(1, len(vals))
        for i, (x, c) in enumerate(zip(vals, mults)):
            a.SetValue(i + 1, float(x))
            m.SetValue(i + 1, int(c))
        return a, m

    (ku, kv), (p, q) = surface.knots, surface.degree
    uk, um = knots(ku)
    vk, vm = knots(kv)
    if W is None:
        return Geom_BSplineSurface(poles, uk, vk, um, vm, p, q, False, False)
    return Geom_BSplineSurface(poles, weights, uk, vk, um, vm, p, q, False, False)


def _seq(bs: Any, u: bool) -> List[float]:
    """Flat knot sequence from distinct knots and multiplicities."""
    if u:
        n, knot, mult = bs.NbUKnots(), bs.UKnot, bs.UMultiplicity
    else:
        n, knot, mult = bs.NbVKnots(), bs.VKnot, bs.VMultiplicity
    out: List[float] = []
    for i in range(1, n + 1):
        out.extend([knot(i)] * mult(i))
    return out


def face_to_bspline(face: Any) -> Tuple[Any, Tuple[float, float, float, float]]:
    """The face's surface as a ``Geom_BSplineSurface`` over its UV bounds."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepTools import BRepTools
    from OCP.Geom import Geom_BSplineSurface, Geom_RectangularTrimmedSurface
    from OCP.GeomConvert import GeomConvert
    from OCP.TopAbs import TopAbs_REVERSED

    surf = BRep_Tool.Surface_s(face)
    u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
    trimmed = Geom_RectangularTrimmedSurface(surf, u0, u1, v0, v1)
    bs = GeomConvert.SurfaceToBSplineSurface_s(trimmed)
    if not isinstance(bs, Geom_BSplineSurface):
        raise ValueError("conversion to B-spline failed")
    if bs.IsUPeriodic():
        bs.SetUNotPeriodic()
    if bs.IsVPeriodic():
        bs.SetVNotPeriodic()
    if face.Orientation() == TopAbs_REVERSED:
        bs.UReverse()
    return bs, (u0, u1, v0, v1)


def _face_is_trimmed(face: Any, surf_area_ref: float) -> bool:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    g = GProp_GProps()
    BRepGProp.SurfaceProperties_s(face, g)
    a = g.Mass()
    return abs(a - surf_area_ref) > 1e-6 * max(abs(surf_area_ref), 1e-300)


def _rect_area(face: Any, uv: Tuple[float, float, float, float]) -> float:
    from OCP.BRep import BRep_Tool
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    mk = BRepBuilderAPI_MakeFace(BRep_Tool.Surface_s(face), *uv, 1e-9)
    g = GProp_GProps()
    BRepGProp.SurfaceProperties_s(mk.Face(), g)
    return g.Mass()


def read(path: Path) -> Tuple[Scene, int]:
    """Read a STEP or IGES file; returns ``(scene, trimmed_face_count)``."""
    from . import require

    require("OCP", "reading STEP/IGES files")
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    name = Path(path).name
    ext = Path(path).suffix.lower()
    if ext in (".step", ".stp"):
        from OCP.STEPControl import STEPControl_Reader as R
    else:
        from OCP.IGESControl import IGESControl_Reader as R
    reader = R()
    if reader.ReadFile(str(path)) != IFSelect_RetDone:
        raise ValueError(f"{name}: the {ext[1:].upper()} reader could not parse the file")
    if reader.TransferRoots() == 0:
        raise ValueError(f"{name}: no transferable entities")
    shape = reader.OneShape()
    out: List[Surface] = []
    trimmed = 0
    exp = TopExp_Explorer(shape, TopAbs_FACE)
    k = 0
    while exp.More():
        face = TopoDS.Face(exp.Current())
        try:
            bs, uv = face_to_bspline(face)
            out.append(surface_from_bspline(bs))
            trimmed += _face_is_trimmed(face, _rect_area(face, uv))
        except Exception as e:  # OCP raises its own Standard_Failure types
            raise ValueError(f"{name}: face {k}: {e}") from None
        k += 1
        exp.Next()
    return Scene(out), trimmed
