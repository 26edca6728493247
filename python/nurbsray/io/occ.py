"""STEP and IGES files through ``cadquery-ocp`` (the ``io`` extra).

Every face of the file becomes one trimmed B-spline surface
(:class:`~nurbsray.TrimmedSurface`):

1. the whole shape is converted with ``BRepBuilderAPI_NurbsConvert(shape,
   True)``: every surface becomes a B-spline and every pcurve is rebuilt in
   that B-spline's parameter (converting each face's surface alone with
   ``GeomConvert`` and keeping the file's pcurves is wrong: the B-spline's
   parameter is not the original one);
2. each face is taken FORWARD; its wires are walked with
   ``BRepTools_WireExplorer``; every edge gives its pcurve
   (``BRep_Tool.CurveOnSurface``) over its range (``BRep_Tool.Range``),
   converted to a 2D B-spline (``Geom2dConvert``) and reversed when the
   edge is REVERSED. A seam edge appears twice in its loop (once per
   side); a degenerate edge at a pole has a pcurve, which closes the loop.
   On a FORWARD face the material lies on the left of every loop (outer
   wires counter-clockwise, holes clockwise);
3. the surface is restricted (``Segment``, exact knot insertion) to the
   (u, v) box of its loops, which makes a periodic surface non-periodic
   over the one period window that the face uses (faces whose bounds run
   past the period or across the seam), and clamped to the natural range
   of a non-periodic one (loops that run past it by a tolerance stay as
   they are: outside the domain nothing is drawn anyway);
4. if the face is ``TopAbs_REVERSED``, u is reversed (``u -> u0 + u1 -
   u``) so that ``Su x Sv`` is the face's outward normal, and the loops are
   mirrored and reversed with it, so the material stays on their left.

The closure and ON tolerance of a face's loops (``TrimmedSurface.tol``) is
its largest edge tolerance (``BRep_Tool.Tolerance``, the file's bound on the
distance between an edge and its pcurve on the surface) mapped to (u, v) by
the smallest singular value of the surface's Jacobian along the edge, and at
least every (u, v) gap between consecutive pcurves whose 3D gap is within the
vertex tolerance.

A face whose trims cannot be read (no pcurve, a conversion failure, a loop
that does not close within its tolerance) is drawn untrimmed; :func:`read`
counts those faces (``load`` warns once per file). OpenCascade's messages
("Total number of loaded entities", "**** ERR StepFile ...") are silenced
during reads; the reader's own output is kept and quoted when a file
cannot be read.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Iterator, List, Optional, Tuple

import numpy as np

from ..scene import Scene
from ..surface import Surface
from ._trims import CurveTuple, FaceTrims, curve_points, mirror_u, reverse_u_surface, faces_to_scene

__all__ = ["read", "read_faces", "read_shape", "shape_faces", "face_trims", "face_to_bspline",
           "surface_from_bspline", "bspline_from_surface", "quiet"]


# --------------------------------------------------------------------------- conversions
def surface_from_bspline(bs: Any) -> Surface:
    """Convert an OCP ``Geom_BSplineSurface`` to a :class:`~nurbsray.Surface`.

    Parameters
    ----------
    bs : OCP.Geom.Geom_BSplineSurface
        A non-periodic B-spline surface.

    Returns
    -------
    Surface
    """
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


def curve_from_bspline2d(bs: Any) -> CurveTuple:
    """Convert an OCP ``Geom2d_BSplineCurve`` to ``(points (n, 2), knots, degree, weights or None)``."""
    if bs.IsPeriodic():
        bs.SetNotPeriodic()
    n = bs.NbPoles()
    pts = np.array([(bs.Pole(i).X(), bs.Pole(i).Y()) for i in range(1, n + 1)], dtype=float)
    knots: List[float] = []
    for i in range(1, bs.NbKnots() + 1):
        knots.extend([bs.Knot(i)] * bs.Multiplicity(i))
    w = np.array([bs.Weight(i) for i in range(1, n + 1)], dtype=float) if bs.IsRational() else None
    return pts, np.array(knots), int(bs.Degree()), w


def bspline_from_surface(surface: Surface) -> Any:
    """Convert a :class:`~nurbsray.Surface` to an OCP ``Geom_BSplineSurface``
    (the inverse of :func:`surface_from_bspline`), e.g. to intersect it
    exactly with OpenCascade (``GeomAPI_IntCS``).

    Parameters
    ----------
    surface : Surface
        The surface (of a :class:`~nurbsray.TrimmedSurface`: its ``.surface``).

    Returns
    -------
    OCP.Geom.Geom_BSplineSurface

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
    A1R, A1I, A2R, A2P = _arrays()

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


def _arrays() -> Tuple[Any, Any, Any, Any]:
    try:  # OCP >= 8: NCollection arrays live in OCP.collections
        from OCP.collections import Array1_double as A1R, Array1_int as A1I, Array2_double as A2R, Array2_gp_Pnt as A2P
    except ImportError:  # OCP 7.x
        from OCP.TColgp import TColgp_Array2OfPnt as A2P
        from OCP.TColStd import TColStd_Array1OfInteger as A1I, TColStd_Array1OfReal as A1R, TColStd_Array2OfReal as A2R
    return A1R, A1I, A2R, A2P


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
    """The surface of a face of a ``BRepBuilderAPI_NurbsConvert``-ed shape as a
    non-periodic ``Geom_BSplineSurface`` restricted to the face's (u, v) box
    (before any orientation flip), and that box.

    Parameters
    ----------
    face : OCP.TopoDS.TopoDS_Face
        A face whose surface is a B-spline (after ``BRepBuilderAPI_NurbsConvert``).

    Returns
    -------
    (Geom_BSplineSurface, (u0, u1, v0, v1))
    """
    from OCP.BRepTools import BRepTools

    return _restricted_bspline(face, BRepTools.UVBounds_s(face))


def _restricted_bspline(face: Any, box: Tuple[float, float, float, float]) -> Tuple[Any, Tuple[float, float, float, float]]:
    from OCP.BRep import BRep_Tool
    from OCP.Geom import Geom_BSplineSurface

    surf = BRep_Tool.Surface_s(face)
    if not isinstance(surf, Geom_BSplineSurface):
        raise ValueError(f"the face's surface is a {surf.DynamicType().Name()}, not a B-spline after NurbsConvert")
    bs = surf.Copy()
    u0, u1, v0, v1 = box
    win = []
    for periodic, (a, b), (k0, k1), period in (
        (bs.IsUPeriodic(), (u0, u1), bs.Bounds()[:2], bs.UPeriod() if bs.IsUPeriodic() else 0.0),
        (bs.IsVPeriodic(), (v0, v1), bs.Bounds()[2:], bs.VPeriod() if bs.IsVPeriodic() else 0.0),
    ):
        if periodic:
            b = min(b, a + period)  # one period at most: the rest is the same surface again
        else:
            a, b = max(a, k0), min(b, k1)
            if not b > a:  # the box lies outside the natural range: keep the whole surface
                a, b = k0, k1
        win.append((a, b))
    (a, b), (c, d) = win
    k = bs.Bounds()
    periods = (bs.UPeriod() if bs.IsUPeriodic() else 0.0, bs.VPeriod() if bs.IsVPeriodic() else 0.0)
    if periods[0] or periods[1] or (a, b, c, d) != tuple(k):
        bs.Segment(a, b, c, d)
    shift = [0.0, 0.0]
    for i, (want, got) in enumerate(((a, bs.Bounds()[0]), (c, bs.Bounds()[2]))):
        if periods[i]:
            # Segment moves a window that starts outside the stored period by whole
            # periods (e.g. u0 = -4e-11 becomes 2 pi - 4e-11); undo that shift
            shift[i] = round((got - want) / periods[i]) * periods[i]
    if bs.IsUPeriodic():
        bs.SetUNotPeriodic()
    if bs.IsVPeriodic():
        bs.SetVNotPeriodic()
    if shift[0] or shift[1]:
        ku, kv = _arrays()[0], None
        _ = kv
        uk = ku(1, bs.NbUKnots())
        for i in range(1, bs.NbUKnots() + 1):
            uk.SetValue(i, bs.UKnot(i) - shift[0])
        vk = ku(1, bs.NbVKnots())
        for i in range(1, bs.NbVKnots() + 1):
            vk.SetValue(i, bs.VKnot(i) - shift[1])
        bs.SetUKnots(uk)
        bs.SetVKnots(vk)
    return bs, (a, b, c, d)


# --------------------------------------------------------------------------- trims of one face
def _jacobian_sigma_min(bs: Any, uv: np.ndarray) -> np.ndarray:
    from OCP.gp import gp_Pnt, gp_Vec

    out = np.empty(len(uv))
    p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
    for i, (u, v) in enumerate(uv):
        bs.D1(float(u), float(v), p, du, dv)
        J = np.array([[du.X(), dv.X()], [du.Y(), dv.Y()], [du.Z(), dv.Z()]])
        out[i] = np.linalg.svd(J, compute_uv=False)[-1]
    return out


def face_trims(face: Any) -> FaceTrims:
    """The surface and trim loops of one face of a ``BRepBuilderAPI_NurbsConvert``-ed shape.

    Parameters
    ----------
    face : OCP.TopoDS.TopoDS_Face
        Any orientation; it is read FORWARD and the orientation is applied last.

    Returns
    -------
    FaceTrims
        ``error`` is set (and ``loops`` empty) when the trims cannot be read;
        the surface is then the face's whole B-spline surface.
    """
    from OCP.BRep import BRep_Tool
    from OCP.BRepTools import BRepTools, BRepTools_WireExplorer
    from OCP.Geom2d import Geom2d_TrimmedCurve
    from OCP.Geom2dConvert import Geom2dConvert
    from OCP.TopAbs import TopAbs_FORWARD, TopAbs_REVERSED, TopAbs_WIRE
    from OCP.TopExp import TopExp, TopExp_Explorer
    from OCP.TopoDS import TopoDS

    rev = face.Orientation() == TopAbs_REVERSED
    fwd = TopoDS.Face(face.Oriented(TopAbs_FORWARD))
    loops: List[List[CurveTuple]] = []
    outer: List[bool] = []
    edge_tol: List[Tuple[float, np.ndarray, bool]] = []  # (3D tolerance, samples in uv, degenerate)
    gaps: List[Tuple[float, float, float]] = []  # (uv gap, 3D gap, vertex tolerance)
    error: Optional[str] = None
    try:
        outer_wire = BRepTools.OuterWire_s(fwd)
        wexp = TopExp_Explorer(fwd, TopAbs_WIRE)
        while wexp.More():
            wire = TopoDS.Wire(wexp.Current())
            loop: List[CurveTuple] = []
            ends: List[Tuple[Any, Any]] = []
            we = BRepTools_WireExplorer(wire, fwd)
            k = 0
            while we.More():
                e = we.Current()
                c2 = BRep_Tool.CurveOnSurface_s(e, fwd, 0.0, 0.0)
                if c2 is None:
                    raise ValueError(f"edge {k} of a wire has no pcurve")
                t0, t1 = BRep_Tool.Range_s(e, fwd)
                bs2 = Geom2dConvert.CurveToBSplineCurve_s(Geom2d_TrimmedCurve(c2, t0, t1))
                if e.Orientation() == TopAbs_REVERSED:
                    bs2.Reverse()
                c = curve_from_bspline2d(bs2)
                loop.append(c)
                edge_tol.append((BRep_Tool.Tolerance_s(e), curve_points(c, 4), BRep_Tool.Degenerated_s(e)))
                ends.append((TopExp.FirstVertex_s(e, True), TopExp.LastVertex_s(e, True)))
                k += 1
                we.Next()
            if loop:
                loops.append(loop)
                outer.append(wire.IsSame(outer_wire))
                for i in range(len(loop)):  # gap from the end of curve i to the start of curve i+1
                    a, b = loop[i][0][-1], loop[(i + 1) % len(loop)][0][0]
                    vtx = ends[i][1]
                    gaps.append((float(np.hypot(*(a - b))), 0.0, BRep_Tool.Tolerance_s(vtx)))
            wexp.Next()
        if not loops:
            raise ValueError("the face has no wires")
        all_pts = np.vstack([curve_points(c, 16) for loop in loops for c in loop])
        lo, hi = all_pts.min(axis=0), all_pts.max(axis=0)
        bs, (u0, u1, v0, v1) = _restricted_bspline(fwd, (lo[0], hi[0], lo[1], hi[1]))
    except Exception as e:  # OCP raises its own Standard_Failure types
        error = str(e) or type(e).__name__
        bs, (u0, u1, v0, v1) = _restricted_bspline(fwd, BRepTools.UVBounds_s(fwd))
        loops, outer = [], []

    surface = surface_from_bspline(bs)
    tol = 1e-9 * float(np.hypot(u1 - u0, v1 - v0))
    if error is None:
        from OCP.gp import gp_Pnt

        for t3, uv, degenerate in edge_tol:
            if degenerate:
                continue
            s = _jacobian_sigma_min(bs, np.clip(uv, [u0, v0], [u1, v1]))
            big = s.max()
            s = s[s > 1e-6 * big] if big > 0 else s
            if len(s) and s.min() > 0:
                tol = max(tol, t3 / s.min())
        for g, _, vtol in gaps:
            if g > tol:
                tol = max(tol, g * (1 + 1e-9)) if g <= _uv_of_3d(bs, vtol, u0, u1, v0, v1) else tol
        if rev:
            surface = reverse_u_surface(surface)
            loops = mirror_u(loops, u0, u1)
    elif rev:
        surface = reverse_u_surface(surface)
    _ = gp_Pnt if error is None else None
    return FaceTrims(surface, loops, tol=tol, reversed=rev, error=error, outer=outer)


def _uv_of_3d(bs: Any, tol3d: float, u0: float, u1: float, v0: float, v1: float) -> float:
    """A (u, v) distance that ``tol3d`` (scene units) allows: ``tol3d`` over the
    smallest non-degenerate Jacobian singular value on a 5x5 grid."""
    uu, vv = np.meshgrid(np.linspace(u0, u1, 5), np.linspace(v0, v1, 5))
    s = _jacobian_sigma_min(bs, np.column_stack([uu.ravel(), vv.ravel()]))
    big = s.max()
    s = s[s > 1e-6 * big] if big > 0 else s
    return float(tol3d / s.min()) if len(s) and s.min() > 0 else 0.0


# --------------------------------------------------------------------------- messenger
@contextlib.contextmanager
def quiet() -> Iterator[List[str]]:
    """Silence OpenCascade while reading: its messenger's printers are detached
    and the process's stdout (file descriptor 1, where OCCT's C++ code
    prints) goes to a temporary file. Yields a list that receives what was
    printed, for error messages.
    """
    from OCP.Message import Message

    messenger = Message.DefaultMessenger_s()
    printers = messenger.Printers()
    saved = [printers.Value(i) for i in range(1, printers.Length() + 1)]
    for p in saved:
        messenger.RemovePrinter(p)
    captured: List[str] = []
    sys.stdout.flush()
    fd = sys.stdout.fileno() if hasattr(sys.stdout, "fileno") and _has_fileno(sys.stdout) else 1
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        dup = os.dup(1)
        try:
            os.dup2(tmp.fileno(), 1)
            yield captured
        finally:
            try:
                sys.stdout.flush()
            except Exception:  # a closed or detached stdout
                pass
            os.dup2(dup, 1)
            os.close(dup)
            tmp.seek(0)
            captured.extend(tmp.read().decode("utf-8", "replace").splitlines())
            for p in saved:
                messenger.AddPrinter(p)
    _ = fd


def _has_fileno(stream: Any) -> bool:
    try:
        stream.fileno()
        return True
    except Exception:  # pytest's capture, io.StringIO
        return False


# --------------------------------------------------------------------------- files
def read_shape(path: Path) -> Any:
    """Read a STEP or IGES file into one OCP shape, quietly.

    Parameters
    ----------
    path : pathlib.Path
        ``.step``/``.stp`` or ``.iges``/``.igs``.

    Returns
    -------
    OCP.TopoDS.TopoDS_Shape

    Raises
    ------
    ValueError
        If the file cannot be parsed or holds nothing transferable (the
        message quotes OpenCascade's first report lines).
    """
    from . import require

    require("OCP", "reading STEP/IGES files")
    from OCP.IFSelect import IFSelect_RetDone

    name = Path(path).name
    ext = Path(path).suffix.lower()
    if ext in (".step", ".stp"):
        from OCP.STEPControl import STEPControl_Reader as R
    else:
        from OCP.IGESControl import IGESControl_Reader as R
    with quiet() as out:
        reader = R()
        ok = reader.ReadFile(str(path)) == IFSelect_RetDone
        n = reader.TransferRoots() if ok else 0
        shape = reader.OneShape() if n else None
    said = "; ".join(line.strip() for line in out if "ERR" in line or "rror" in line)[:300]
    if not ok:
        raise ValueError(f"{name}: the {ext[1:].upper()} reader could not parse the file" + (f" ({said})" if said else ""))
    if shape is None:
        raise ValueError(f"{name}: no transferable entities")
    return shape


def shape_faces(shape: Any) -> List[FaceTrims]:
    """Convert a shape (``BRepBuilderAPI_NurbsConvert(shape, True)`` first) to one
    :class:`~nurbsray.io._trims.FaceTrims` per face, in ``TopExp_Explorer`` order.

    Parameters
    ----------
    shape : OCP.TopoDS.TopoDS_Shape

    Returns
    -------
    list of FaceTrims
    """
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    with quiet():
        conv = BRepBuilderAPI_NurbsConvert(shape, True).Shape()
        out: List[FaceTrims] = []
        exp = TopExp_Explorer(conv, TopAbs_FACE)
        while exp.More():
            out.append(face_trims(TopoDS.Face(exp.Current())))
            exp.Next()
    return out


def read_faces(path: Path) -> List[FaceTrims]:
    """Every face of a STEP or IGES file as surface + trim loops (see the module docstring).

    Parameters
    ----------
    path : pathlib.Path

    Returns
    -------
    list of FaceTrims

    Raises
    ------
    ValueError
        If the file cannot be read, or a face cannot be converted at all
        (the message names the face).
    """
    shape = read_shape(path)
    try:
        return shape_faces(shape)
    except Exception as e:  # OCP raises its own Standard_Failure types
        raise ValueError(f"{Path(path).name}: {e}") from None


def read(path: Path) -> Tuple[Scene, int]:
    """Read a STEP or IGES file.

    Parameters
    ----------
    path : pathlib.Path

    Returns
    -------
    (Scene, int)
        The scene (one :class:`~nurbsray.TrimmedSurface` per face) and the
        number of faces drawn untrimmed because their trims could not be read.
    """
    return faces_to_scene(read_faces(path))
