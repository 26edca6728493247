"""Intersection of arbitrary rays with a scene (Martin et al. 2000 baseline,
or Bézier clipping).

The prior-values map of Sisojevs & Glazs only serves camera rays; this
module intersects any rays (shadow rays, reflections, rays from user code)
with one of two methods:

* ``"martin"``: Martin, Cohen, Fish and Shirley, *Practical ray tracing of
  trimmed NURBS surfaces* (JGT 2000): flatness-driven knot refinement into
  sub-patches, a binned-SAH BVH over their control-point boxes, and
  Newton's method with the ray written as two planes, seeded at each hit
  box's parameter centre. The BVH is built once per scene (and
  ``flatness``) and cached.
* ``"bezier-clip"``: Bézier clipping (Nishita, Sederberg and Kakimoto
  1990, in the robust form of Efremov, Havran and Seidel 2005): the
  rational Bézier patches of the knot decomposition, a BVH over their
  boxes, and per ray the patches' homogeneous nets in the ray's distance
  space, clipped against the convex hull of the distance control polygon
  alternately in u and v, split where a clip removes less than 20 %, with
  Newton's method only on pieces proven to hold one root. It needs no
  start and finds every intersection along a ray (``all_hits=True``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

from . import _core, _core_results
from ._args import as_float, as_float_array, as_int
from ._handles import camera_data as _camera_data
from ._handles import output_names as _outputs
from ._handles import scene_data as _scene_data
from .result import DEFAULT_OUTPUTS, AllHits, RenderResult

if TYPE_CHECKING:
    from .camera import Camera
    from .scene import SceneLike

__all__ = ["intersect", "DEFAULT_FLATNESS", "METHODS", "ALL_HITS_METHODS"]

#: Default flatness of the sub-patches: largest chord deviation, relative to
#: the diameter of the surface's control net.
DEFAULT_FLATNESS: float = 1e-3

#: Methods of :func:`intersect`.
METHODS: Tuple[str, ...] = ("martin", "bezier-clip")
#: Methods of :func:`intersect` that find every hit along a ray (``all_hits=True``).
ALL_HITS_METHODS: Tuple[str, ...] = ("bezier-clip",)
_METHODS = METHODS


def _flatness(flatness: object) -> float:
    f = as_float(flatness, "flatness")
    if not f > 0:
        raise ValueError(f"flatness: must be > 0, got {f}")
    return f


def _max_iter(max_iter: object) -> int:
    return as_int(max_iter, "max_iter", minimum=1, maximum=1000)


def _t_max(t_max: object) -> float:
    t = as_float(t_max, "t_max", finite=False)
    if math.isnan(t) or t <= 0:
        raise ValueError(f"t_max: must be > 0 (inf allowed), got {t}")
    return t


def _threads(threads: object) -> Optional[int]:
    """``threads``: None (all cores) or a pool size in [1, 1024]."""
    if threads is None:
        return None
    return as_int(threads, "threads", minimum=1, maximum=1024)


@overload
def intersect(
    scene: SceneLike,
    origins: npt.ArrayLike,
    directions: npt.ArrayLike,
    method: str = ...,
    tol: Optional[float] = ...,
    max_iter: int = ...,
    t_max: float = ...,
    outputs: Sequence[str] = ...,
    t_min: Optional[float] = ...,
    flatness: float = ...,
    *,
    all_hits: Literal[False] = ...,
    threads: Optional[int] = ...,
) -> RenderResult: ...


@overload
def intersect(
    scene: SceneLike,
    origins: npt.ArrayLike,
    directions: npt.ArrayLike,
    method: str = ...,
    tol: Optional[float] = ...,
    max_iter: int = ...,
    t_max: float = ...,
    outputs: Sequence[str] = ...,
    t_min: Optional[float] = ...,
    flatness: float = ...,
    *,
    all_hits: Literal[True],
    threads: Optional[int] = ...,
) -> AllHits: ...


@overload
def intersect(
    scene: SceneLike,
    origins: npt.ArrayLike,
    directions: npt.ArrayLike,
    method: str = ...,
    tol: Optional[float] = ...,
    max_iter: int = ...,
    t_max: float = ...,
    outputs: Sequence[str] = ...,
    t_min: Optional[float] = ...,
    flatness: float = ...,
    *,
    all_hits: bool = ...,
    threads: Optional[int] = ...,
) -> Union[RenderResult, AllHits]: ...


def intersect(
    scene: SceneLike,
    origins: npt.ArrayLike,
    directions: npt.ArrayLike,
    method: str = "martin",
    tol: Optional[float] = None,
    max_iter: int = 16,
    t_max: float = math.inf,
    outputs: Sequence[str] = DEFAULT_OUTPUTS,
    t_min: Optional[float] = None,
    flatness: float = DEFAULT_FLATNESS,
    *,
    all_hits: bool = False,
    threads: Optional[int] = None,
) -> Union[RenderResult, AllHits]:
    """Intersect arbitrary rays with a scene: the nearest hit per ray, or every hit.

    Parameters
    ----------
    scene : Scene, Surface or sequence of Surface
        The surfaces (surface ids are their indices). The BVH is cached per
        Scene (and per Surface); a list is a new scene at every call.
    origins : array_like, shape (N, 3)
        Ray origins.
    directions : array_like, shape (N, 3)
        Ray directions, finite and non-zero; they need not be unit: they are
        normalised, and ``t`` is the distance along the *normalised*
        direction (i.e. in scene units from the origin).
    method : {"martin", "bezier-clip"}
        Intersection method: ``"martin"``, Martin et al. 2000, or
        ``"bezier-clip"``, Bézier clipping (Nishita et al. 1990, Efremov et
        al. 2005). The prior-values map only serves camera rays (see
        ``render``).
    tol : float, optional
        Tolerance in scene units: a surface point whose distance from the
        ray (the two plane residuals) is below ``tol`` is on it. Newton
        stops there, and Bézier clipping stops splitting a piece once all
        of its control points lie within ``tol`` of the ray. Along a ray
        at incidence ``cos`` (the cosine between ray and normal) such a
        point may lie up to ``tol / cos`` from the true root in ``t``;
        ``"bezier-clip"`` polishes each root to a residual of
        ``tol * cos`` (a few more Newton steps at grazing rays), so its
        ``t`` is within about ``tol`` too, while ``"martin"`` (the paper's
        baseline, as published) stops at ``tol``. Default: ``1e-9`` times
        the diameter of the scene's control nets (i.e. a fraction 1e-9 of
        the scene's size).
    max_iter : int
        Newton iteration cap per seed (1..1000); for ``"bezier-clip"``,
        per Newton finish of a clipped piece.
    t_max : float
        Hits farther than this are rejected (``BEYOND_FAR``).
    outputs : sequence of str
        Outputs to compute (see ``nurbsray.result.OUTPUTS``).
    t_min : float, optional
        Self-intersection epsilon: hits with ``t <= t_min`` are rejected,
        so that a ray leaving a surface does not report the point it starts
        from. Default ``1e-6`` times the scene diameter (safe for rays
        leaving the surface at angles above ~1e-3 rad with the default
        ``tol``).
    flatness : float
        Martin: sub-patch flatness of the refinement, relative to each
        surface's control-net diameter (smaller: more, flatter
        sub-patches). Validated but not used by ``"bezier-clip"``, which
        clips the Bézier patches of the knot decomposition as they are.
    all_hits : bool
        Return every intersection along each ray (an :class:`AllHits`)
        instead of the nearest. Only ``"bezier-clip"`` enumerates roots;
        Martin's Newton seeds and its certified search look for the
        nearest root only, so other methods raise ``ValueError``.
    threads : int, optional
        Run on a private pool of this many threads (default: all cores).
        The output does not depend on it.

    Returns
    -------
    RenderResult or AllHits
        With ``all_hits=True``, an :class:`~nurbsray.result.AllHits`: flat
        ``t``, ``surface``, ``uv``, ``error_bound`` (and ``residual``) of
        every hit, sorted by ``t`` per ray, with CSR ``offsets`` (ray ``i``
        owns ``offsets[i]:offsets[i + 1]``) and a per-ray ``status``; a
        tangent double root is reported once (``outputs`` is ignored).
        Otherwise a :class:`RenderResult` with arrays of shape (N,) (``uv`` (N, 2), ``position``/``normal`` (N, 3));
        ``timings`` (:class:`~nurbsray.result.Timings`) has ``build`` (0
        when the BVH was cached), ``trace`` and ``total`` (the prior map's
        stages are ``None``); ``stats``
        (:class:`~nurbsray.result.RenderStats`) has ``bvh_cached``,
        ``patches``, ``bvh_nodes``, ``flatness``, ``certified`` (rays that
        ran the certified subdivision search on a sub-patch whose Newton
        starts failed in front of the hit) and ``z_fighting`` (rays on which
        two surfaces converged within 1e-6 relative distance) besides the
        usual counts, and ``max_iter``; ``tol_px``, ``solver`` and the prior
        map's figures are ``None``. For ``"bezier-clip"``, ``patches``,
        ``bvh_nodes`` and ``bvh_cached`` describe its BVH of Bézier
        patches, ``clip_pieces`` counts the pieces clipped, ``certified``
        is 0 (every hit is found by clipping) and ``flatness`` is ``None``;
        a ray with no hit has status ``NO_SEED`` (every part of the scene
        was excluded), or ``UNRESOLVED`` if a part in front of any hit
        could not be decided within the clipping's limits (65,536 pieces
        per ray).

    Raises
    ------
    TypeError, ValueError
        On a bad argument; the message names it.
    """
    if not isinstance(method, str):
        raise TypeError(f"method: expected a string, got {method!r}")
    if not isinstance(all_hits, (bool, np.bool_)):
        raise TypeError(f"all_hits: expected a bool, got {all_hits!r}")
    if all_hits and method not in ALL_HITS_METHODS:
        raise ValueError(
            f"all_hits: every hit along a ray is found by method={ALL_HITS_METHODS[0]!r} only, "
            f"not {method!r} (Martin's Newton seeds and certified search, and the prior-values map, "
            "look for the nearest hit)"
        )
    if method not in _METHODS:
        raise ValueError(
            f"method: unknown method {method!r}; arbitrary rays support {_METHODS} "
            "(the prior-values map only serves camera rays: use render)"
        )
    raw = _scene_data(scene)
    o = as_float_array(origins, "origins", ndim=2, shape=(None, 3))
    d = as_float_array(directions, "directions", ndim=2, shape=(None, 3))
    if o.shape[0] != d.shape[0]:
        raise ValueError(f"directions: has {d.shape[0]} rows but origins has {o.shape[0]}")
    if d.size:
        with np.errstate(over="ignore"):
            norms = np.linalg.norm(d, axis=1)
        bad = np.flatnonzero(~(norms > 0) | ~np.isfinite(norms))
        if bad.size:
            raise ValueError(f"directions: row {int(bad[0])} is zero (or its length overflows)")
    tol_v = None
    if tol is not None:
        tol_v = as_float(tol, "tol")
        if not tol_v > 0:
            raise ValueError(f"tol: must be > 0, got {tol_v}")
    t_min_v = None
    if t_min is not None:
        t_min_v = as_float(t_min, "t_min")
        if t_min_v < 0:
            raise ValueError(f"t_min: must be >= 0, got {t_min_v}")
    tm = _t_max(t_max)
    if t_min_v is not None and tm <= t_min_v:
        raise ValueError(f"t_max: must be > t_min ({t_min_v}), got {tm}")
    mi = _max_iter(max_iter)
    th = _threads(threads)
    fl = _flatness(flatness)
    if method == "bezier-clip":
        names = _outputs(outputs)
        ret = _core_results.clip_intersect(
            _core.clip_intersect(raw, o, d, tol_v, mi, tm, t_min_v, names, bool(all_hits), th), o.shape[0]
        )
        stats = dict(ret.stats, max_iter=mi)
        if all_hits:
            return AllHits(ret.arrays, timings=ret.timings, stats=stats, method=method)
        return RenderResult(ret.arrays, timings=ret.timings, stats=stats, method=method, shape=ret.shape)
    out = _core_results.martin_intersect(
        _core.martin_intersect(raw, o, d, tol_v, mi, tm, t_min_v, _outputs(outputs), fl, th),
        o.shape[0],
    )
    stats = dict(out.stats, max_iter=mi)
    return RenderResult(out.arrays, timings=out.timings, stats=stats, method="martin", shape=out.shape)


def _render_martin(
    scene: SceneLike,
    camera: Camera,
    tol_px: float = 1e-3,
    max_iter: int = 16,
    outputs: Sequence[str] = DEFAULT_OUTPUTS,
    t_max: Optional[float] = math.inf,
    flatness: float = DEFAULT_FLATNESS,
    threads: Optional[int] = None,
    window: Optional[Tuple[int, int, int, int]] = None,
) -> RenderResult:
    """Render ``camera``'s pixel rays with the Martin et al. baseline.

    The rays are exactly those of ``camera.rays()`` (one per pixel centre),
    so that both methods of ``render`` are measured on identical rays. The
    tolerance is in pixels, like the prior map's: Newton stops when the
    distance of the surface point from the ray is below
    ``tol_px * pixel_size * depth`` (perspective; ``pixel_size`` on the
    projection plane at unit distance) or ``tol_px * pixel_size``
    (orthographic).

    Parameters
    ----------
    scene : Scene, Surface or sequence of Surface
    camera : Camera
    tol_px : float
        Tolerance in pixels (> 0).
    max_iter : int
        Newton iteration cap per seed.
    outputs : sequence of str
        Outputs to compute.
    t_max : float or None
        Far limit along the ray (``None``: none; the camera's ``far`` also
        applies, and so does its near plane).
    flatness : float
        Sub-patch flatness of the refinement.
    threads : int, optional
        Private pool size (the output does not depend on it).
    window : (x0, y0, x1, y1), optional
        Only the pixels ``[x0, x1) x [y0, y1)`` (validated by the caller,
        :func:`nurbsray.render`), bitwise those of the whole render.

    Returns
    -------
    RenderResult
        Arrays of shape (H, W, ...) (or the window's); ``timings``
        ``build``/``trace``/``total``; ``stats`` as for :func:`intersect`,
        with ``tol_px``.
    """
    raw = _scene_data(scene)
    cam = _camera_data(camera)
    tp = as_float(tol_px, "tol_px")
    if not tp > 0:
        raise ValueError(f"tol_px: must be > 0, got {tp}")
    mi = _max_iter(max_iter)
    out = _core_results.martin_render(
        _core.martin_render(
            raw,
            cam,
            tp,
            mi,
            _t_max(math.inf if t_max is None else t_max),
            _outputs(outputs),
            _flatness(flatness),
            _threads(threads),
            window,
        )
    )
    stats = dict(out.stats, tol_px=tp, max_iter=mi)
    return RenderResult(
        out.arrays, timings=out.timings, stats=stats, method="martin", shape=out.shape, camera=camera, window=window
    )


def _render_clip(
    scene: SceneLike,
    camera: Camera,
    tol_px: float = 1e-3,
    max_iter: int = 16,
    outputs: Sequence[str] = DEFAULT_OUTPUTS,
    t_max: Optional[float] = math.inf,
    threads: Optional[int] = None,
    window: Optional[Tuple[int, int, int, int]] = None,
) -> RenderResult:
    """Render ``camera``'s pixel rays by Bézier clipping.

    The rays are exactly those of ``camera.rays()``, and the tolerance is in
    pixels as for Martin (:func:`_render_martin`): a piece is a hit once all
    of its control points lie within ``tol_px * pixel_size * depth``
    (perspective) or ``tol_px * pixel_size`` (orthographic) of the ray, and
    a Newton finish stops at that residual.

    Parameters
    ----------
    scene : Scene, Surface or sequence of Surface
    camera : Camera
    tol_px : float
        Tolerance in pixels (> 0).
    max_iter : int
        Newton iteration cap per Newton finish.
    outputs : sequence of str
        Outputs to compute.
    t_max : float or None
        Far limit along the ray (``None``: none; the camera's ``far`` and
        near planes also apply).
    threads : int, optional
        Private pool size (the output does not depend on it).
    window : (x0, y0, x1, y1), optional
        Only the pixels ``[x0, x1) x [y0, y1)``, bitwise those of the whole
        render.

    Returns
    -------
    RenderResult
        Arrays of shape (H, W, ...) (or the window's); ``timings``
        ``build``/``trace``/``total``; ``stats`` as for :func:`intersect`
        with ``method="bezier-clip"``, with ``tol_px``.
    """
    raw = _scene_data(scene)
    cam = _camera_data(camera)
    tp = as_float(tol_px, "tol_px")
    if not tp > 0:
        raise ValueError(f"tol_px: must be > 0, got {tp}")
    mi = _max_iter(max_iter)
    out = _core_results.clip_render(
        _core.clip_render(
            raw,
            cam,
            tp,
            mi,
            _t_max(math.inf if t_max is None else t_max),
            _outputs(outputs),
            _threads(threads),
            window,
        )
    )
    stats = dict(out.stats, tol_px=tp, max_iter=mi)
    return RenderResult(
        out.arrays,
        timings=out.timings,
        stats=stats,
        method="bezier-clip",
        shape=out.shape,
        camera=camera,
        window=window,
    )
