"""The paper's renderer: prior-values map + Newton-Cramer refinement.

Stage 1 rasterizes every surface's tessellation with a z-buffer that keeps
a few candidate layers per pixel (surface, start (u, v), depth). Stage 2
refines each candidate by Newton's method in the projection plane (the 3x3
homogeneous system of Sisojevs & Glazs, solved by Cramer's rule, or the
2x2 non-homogeneous variant: ``solver=``) until the residual is below
``tol_px`` pixels.
"""

from __future__ import annotations

import enum
import warnings
from typing import TYPE_CHECKING, Optional, Sequence, Tuple, Union

from . import _core, _core_results
from ._args import as_float, as_int, as_window
from ._handles import camera_data as _camera_data
from ._handles import output_names as _outputs
from ._handles import scene_data as _scene_data
from .result import DEFAULT_OUTPUTS, SOLVERS, PriorMap, RenderResult

if TYPE_CHECKING:
    from .camera import Camera
    from .scene import SceneLike

__all__ = ["render", "prior_map", "METHODS", "SOLVERS", "REFINES", "MAX_ITER"]

#: Methods accepted by :func:`render`.
METHODS = ("prior-map", "prior-map-rgb8", "martin", "bezier-clip")
#: Deprecated name of :data:`SOLVERS` (the values of the old ``refine=``).
REFINES = SOLVERS
#: Largest ``max_iter`` (iterations are reported as uint8).
MAX_ITER = 255


def _threads(threads: object) -> Optional[int]:
    if threads is None:
        return None
    return as_int(threads, "threads", minimum=1, maximum=1024)


class _Unset(enum.Enum):
    """Default of a deprecated keyword, so that passing it (even ``None``) is seen."""

    UNSET = "unset"


def _solver(solver: Optional[str], refine: Union[str, _Unset]) -> str:
    """The Newton solver from ``solver=`` or the deprecated ``refine=``."""
    if refine is not _Unset.UNSET:
        if solver is not None:
            raise TypeError("refine: deprecated alias of solver; pass solver= only")
        warnings.warn("render(refine=...) is deprecated; use solver=...", DeprecationWarning, stacklevel=3)
        name, value = "refine", refine
    else:
        name, value = "solver", "cramer" if solver is None else solver
    if not isinstance(value, str):
        raise TypeError(f"{name}: expected a string, got {value!r}")
    if value not in SOLVERS:
        raise ValueError(f"{name}: must be one of {SOLVERS}, got {value!r}")
    return value


def render(
    scene: SceneLike,
    camera: Camera,
    method: str = "prior-map",
    tol_px: float = 1e-7,
    max_iter: int = 16,
    refine: Union[str, _Unset] = _Unset.UNSET,
    outputs: Sequence[str] = DEFAULT_OUTPUTS,
    *,
    solver: Optional[str] = None,
    threads: Optional[int] = None,
    window: Optional[Tuple[int, int, int, int]] = None,
    _force_rational: bool = False,
) -> RenderResult:
    """Ray cast a scene, one primary ray per pixel.

    Parameters
    ----------
    scene : nurbsray.Scene
        The surfaces (a Surface or a sequence of Surfaces is also accepted).
    camera : nurbsray.Camera
        The view; its pixel grid is the image.
    method : {"prior-map", "prior-map-rgb8", "martin", "bezier-clip"}
        ``"prior-map"``: the paper's method with a full-precision map;
        ``"prior-map-rgb8"``: the same with the paper's 8-bit RGB map;
        ``"martin"``: the Martin et al. (2000) baseline;
        ``"bezier-clip"``: Bézier clipping (Nishita et al. 1990, Efremov et
        al. 2005) on the same rays as Martin, with the same outputs and
        stats keys.
    tol_px : float
        Convergence tolerance: residual in the projection plane, in pixels (> 0).
    max_iter : int
        Newton iterations per candidate, in [1, 255].
    refine : {"cramer", "newton2x2"}, optional
        Deprecated name of ``solver`` (``DeprecationWarning``; passing both
        raises ``TypeError``).
    outputs : sequence of str
        Which arrays to compute (see :data:`nurbsray.result.OUTPUTS`).
    solver : {"cramer", "newton2x2"}, optional
        Newton solver of the prior-map methods: ``"cramer"`` (default), the
        paper's 3x3 homogeneous system solved by Cramer's rule, or
        ``"newton2x2"``, the 2x2 non-homogeneous Newton step. Ignored by
        ``"martin"`` and ``"bezier-clip"`` (their ``stats["solver"]`` is
        ``None``).
    threads : int, optional
        Run on a private pool of this many threads (default: all cores).
        The output does not depend on it.
    window : (x0, y0, x1, y1), optional
        Render only the pixel window ``[x0, x1) x [y0, y1)`` of the camera
        (columns ``x0..x1``, rows ``y0..y1``, half-open, image pixel
        indices with row 0 at the top; ``0 <= x0 < x1 <= width``,
        ``0 <= y0 < y1 <= height``). Its arrays, of shape
        ``(y1 - y0, x1 - x0[, k])``, are bitwise identical to
        ``full[y0:y1, x0:x1]`` of the whole render, for every method and
        output: the prior map is the whole camera's (same tessellation,
        margin and culling), rasterized only over the window plus its
        silhouette margin. The map's geometry (the whole camera's
        tessellation, which every window needs) is kept for the next
        windows of the same scene and camera in this process
        (``stats["map_cached"]``; the last two cameras are kept). ``stats``
        counts the window's pixels (the map figures ``triangles``,
        ``spans``, ... are the whole camera's) and ``timings`` are the
        window's (``map`` is 0 when the geometry was reused). This is what
        :func:`nurbsray.distributed.render` splits an image into.

    Returns
    -------
    RenderResult
        Arrays of shape (H, W[, k]) (or the window's), with ``timings``
        (:class:`~nurbsray.result.Timings`: ``map``, ``newton`` and
        ``geometry`` seconds for the prior map, ``build`` and ``trace`` for
        Martin and Bézier clipping, ``total`` for all) and ``stats``
        (:class:`~nurbsray.result.RenderStats`: ``rays``, ``hits``,
        ``mean_iterations``, ``status_counts``, ``z_fighting`` (pixels where
        two surfaces converged within 1e-6 relative distance),
        ``certified`` (pixels that ran the certified subdivision search),
        ``solver``, ... and, for the prior map, ``rescued`` (pixels whose
        nearest sheet was found again that way or from a neighbour's
        start), ``lost`` (pixels reported ``UNRESOLVED``), ...). Both have
        the same keys for every method; a figure a method lacks is ``None``.

    Raises
    ------
    TypeError, ValueError
        For a bad argument (the message names it).
    KeyboardInterrupt
        On Ctrl-C during the render (checked between tiles).
    """
    if not isinstance(method, str):
        raise TypeError(f"method: expected a string, got {method!r}")
    if method not in METHODS:
        raise ValueError(f"method: must be one of {METHODS}, got {method!r}")
    sv = _solver(solver, refine)
    tol = as_float(tol_px, "tol_px")
    if not tol > 0.0:
        raise ValueError(f"tol_px: must be > 0, got {tol}")
    mi = as_int(max_iter, "max_iter", minimum=1, maximum=MAX_ITER)
    outs = _outputs(outputs)
    th = _threads(threads)
    sd = _scene_data(scene)
    cd = _camera_data(camera)
    win = as_window(window)
    if method == "martin":
        from .intersect import _render_martin  # lazy: the baseline is optional at import time

        return _render_martin(scene, camera, tol, mi, outs, threads=th, window=win)
    if method == "bezier-clip":
        from .intersect import _render_clip

        return _render_clip(scene, camera, tol, mi, outs, threads=th, window=win)
    enc = "rgb8" if method == "prior-map-rgb8" else "float"
    out = _core_results.render_prior_map(
        _core.render_prior_map(sd, cd, enc, tol, mi, sv, list(outs), th, bool(_force_rational), win)
    )
    stats = dict(out.stats, solver=sv, tol_px=tol, max_iter=mi)
    return RenderResult(out.arrays, out.timings, stats, method=method, shape=out.shape, camera=camera, window=win)


def prior_map(
    scene: SceneLike, camera: Camera, encoding: str = "float", *, threads: Optional[int] = None
) -> PriorMap:
    """Stage 1 alone: the rasterized prior-values map.

    Parameters
    ----------
    scene : Scene, Surface or sequence of Surface
        The surfaces.
    camera : Camera
        The view.
    encoding : {"float", "rgb8"}
        ``"float"``: the full-precision map; ``"rgb8"``: the paper's 8-bit
        map, whose (H, W, 3) uint8 image (red = surface + 1, green/blue =
        the 8-bit (u, v) gradient, decoded as ``u0 = umin + (umax - umin)
        g / 255``) is ``PriorMap.rgb8``.
    threads : int, optional
        Private pool size (the output does not depend on it).

    Returns
    -------
    PriorMap
        For both encodings: ``surface`` (H, W) int32 (-1 = none), ``uv0``
        (H, W, 2) float64 (NaN = none), ``depth`` (H, W) float64 (camera
        depth, inf = none); all candidate layers as ``surface_layers``
        (H, W, K), ``uv0_layers`` (H, W, K, 2), ``depth_layers`` (H, W, K);
        ``margin_px``, ``tessellation_error_px``, ``triangles``, ``spans``,
        ``culled_spans``, ``encoding``; and ``rgb8``, the uint8 image
        (``None`` for ``"float"``). ``pm["surface"]`` works too.

    Raises
    ------
    ValueError
        For an unknown encoding, or ``"rgb8"`` with more than 254 surfaces.
    """
    if not isinstance(encoding, str):
        raise TypeError(f"encoding: expected a string, got {encoding!r}")
    if encoding not in ("float", "rgb8"):
        raise ValueError(f"encoding: must be 'float' or 'rgb8', got {encoding!r}")
    d = _core.prior_map(_scene_data(scene), _camera_data(camera), encoding, _threads(threads))
    return _core_results.prior_map(d, encoding)
