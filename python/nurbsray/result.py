"""Result types shared by every intersector (prior map, Martin, ...).

* :class:`RenderResult`: what ``render`` (every method) and ``intersect``
  return: per-pixel / per-ray arrays plus typed ``stats`` and ``timings``;
* :class:`RenderStats` and :class:`Timings`: the ``stats`` and ``timings``
  dictionaries, with the same keys for every method (``None`` where a
  method has no such figure);
* :class:`PriorMap`: what ``prior_map`` returns (stage 1 alone);
* :class:`AllHits`: what ``intersect(..., all_hits=True)`` returns: every
  hit of every ray, in flat arrays with CSR offsets;
* :class:`Status`: the per-ray outcome codes.
"""

from __future__ import annotations

import dataclasses
import enum
import warnings
from typing import TYPE_CHECKING, Any, Dict, Iterator, List, Mapping, Optional, Tuple, Type, TypedDict, Union, cast

import numpy as np

if TYPE_CHECKING:
    from .camera import Camera

__all__ = [
    "Status",
    "RenderResult",
    "RenderStats",
    "Timings",
    "PriorMap",
    "AllHits",
    "make_stats",
    "make_timings",
    "OUTPUTS",
    "DEFAULT_OUTPUTS",
    "SOLVERS",
]

#: Every output an intersector can produce.
OUTPUTS: Tuple[str, ...] = ("t", "surface", "uv", "position", "normal", "iterations", "status", "residual")
#: What ``render``/``intersect`` produce when ``outputs`` is not given.
DEFAULT_OUTPUTS: Tuple[str, ...] = ("t", "surface", "uv", "normal", "iterations", "status")
#: Newton solvers of the prior-map method (``render(solver=...)``): the
#: paper's 3x3 homogeneous system solved by Cramer's rule, or the 2x2
#: non-homogeneous Newton step.
SOLVERS: Tuple[str, ...] = ("cramer", "newton2x2")


class Status(enum.IntEnum):
    """Outcome of one ray (the ``status`` output, uint8).

    Only ``CONVERGED`` is a hit; every other value is a miss with its reason.
    """

    #: Converged onto a surface inside its domain (a hit).
    CONVERGED = 0
    #: No candidate surface for the ray (no map entry, no box hit).
    NO_SEED = 1
    #: The iteration diverged (residual grew, singular system, NaN).
    DIVERGED = 2
    #: The iteration left the parameter domain (or the sub-patch interval).
    LEFT_DOMAIN = 3
    #: ``max_iter`` reached before the tolerance.
    MAX_ITER = 4
    #: Converged behind the eye (projected weight w <= 0, or t <= 0).
    BEHIND_EYE = 5
    #: Converged beyond the camera's far limit / ``t_max``.
    BEYOND_FAR = 6
    #: A nearer part of a surface could be neither excluded nor solved by
    #: the certified subdivision search (its limits were reached): the
    #: farther hit is withheld rather than reported as the nearest.
    UNRESOLVED = 7


class Timings(TypedDict):
    """``RenderResult.timings``: wall-clock seconds per stage.

    Every key is present for every method; a stage the method does not
    have is ``None``. Measured inside the core (``time.perf_counter``-like
    monotonic clock), so Python-side argument checks are not included.

    Attributes
    ----------
    map : float or None
        Prior map, stage 1: tessellation and rasterization of the
        prior-values map (s). ``None`` for Martin.
    newton : float or None
        Prior map, stage 2: Newton's method on the map's candidates, with
        the silhouette search, the rescue from neighbouring starts and the
        certified subdivision search (s). ``None`` for Martin. (Read as
        ``timings["refine"]`` before; that key still works, with a
        ``DeprecationWarning``.)
    build : float or None
        Martin: knot refinement into flat sub-patches and the BVH build
        (s); 0 when the BVH was cached. ``None`` for the prior map.
    trace : float or None
        Martin: BVH traversal, Newton from the box seeds and the certified
        search (s). ``None`` for the prior map.
    geometry : float or None
        Prior map: filling the output arrays (positions, normals, ...) from
        the hits (s). ``None`` for Martin (part of its ``total``).
    total : float or None
        The whole call inside the core (s); ``None`` only for a
        :class:`RenderResult` built by hand without timings.
    """

    map: Optional[float]
    newton: Optional[float]
    build: Optional[float]
    trace: Optional[float]
    geometry: Optional[float]
    total: Optional[float]


class RenderStats(TypedDict):
    """``RenderResult.stats``: counts and settings of one call.

    Every key is present for every method; a figure the method does not
    produce is ``None``. Counts are of rays (pixels for ``render``).

    Attributes
    ----------
    rays : int
        Rays cast (pixels for ``render``).
    hits : int
        Rays with status ``CONVERGED``.
    mean_iterations : float
        Newton iterations per ray, averaged over all rays (0 for no ray).
    total_iterations : int
        Newton iterations summed over all rays.
    status_counts : dict of str to int
        Rays per :class:`Status`, by lower-case name (``"converged"``, ...).
    iteration_histogram : list of int
        Rays per iteration count (index = iterations, saturating at 255;
        trailing zeros dropped).
    certified : int
        Rays that ran the certified subdivision search (a Newton start
        failed in front of the accepted hit).
    z_fighting : int
        Rays on which two different surfaces converged within 1e-6
        relative distance of each other.
    max_iter : int or None
        Newton iteration cap per candidate / seed that was used.
    tol_px : float or None
        Convergence tolerance in pixels (``render``); ``None`` for
        ``intersect`` (its tolerance is in scene units).
    solver : str or None
        Prior map: the Newton solver (one of :data:`SOLVERS`). ``None`` for
        Martin (two-plane Newton only). (Read as ``stats["refine"]``
        before; that key still works, with a ``DeprecationWarning``.)
    silhouette_recovered : int or None
        Prior map: hits at pixels the map left empty, found through the
        silhouette margin.
    silhouette_tried : int or None
        Prior map: pixels the margin search gave candidates to.
    second_candidate_hits : int or None
        Prior map: hits won by a candidate other than the map's nearest.
    rescued : int or None
        Prior map: pixels whose nearest sheet was lost from its own start
        and found again (from a neighbour's start or the certified search).
    lost : int or None
        Prior map: pixels reported ``UNRESOLVED`` because their nearest
        sheet was lost and the certified search could not decide.
    margin_px : int or None
        Prior map: silhouette margin of the map (pixels), from the
        tessellation error.
    tessellation_error_px : float or None
        Prior map: estimated tessellation error of the map (pixels).
    triangles : int or None
        Prior map: triangles rasterized.
    spans : int or None
        Prior map: knot-span rectangles of all surfaces.
    culled_spans : int or None
        Prior map: spans culled against the view frustum.
    layers : int or None
        Prior map: candidate layers kept per pixel.
    map_cached : bool or None
        Prior map: the map's geometry (the whole camera's tessellation)
        was reused from an earlier ``window=`` render of the same scene and
        camera (then ``timings["map"]`` is 0); always ``False`` for a whole
        image. ``None`` for Martin.
    bvh_cached : bool or None
        Martin: the BVH was reused from an earlier call.
    patches : int or None
        Martin: flat sub-patches of the refinement.
    bvh_nodes : int or None
        Martin: nodes of the BVH.
    flatness : float or None
        Martin: sub-patch flatness (chord deviation relative to each
        surface's control-net diameter).
    clip_pieces : int or None
        Bézier clipping: pieces of Bézier patches examined (clipping
        passes), all rays together. (``patches``, ``bvh_nodes`` and
        ``bvh_cached`` are then those of its BVH of Bézier patches.)

    Notes
    -----
    For a :class:`RenderResult` built by hand without stats, every value is
    ``None``.
    """

    rays: int
    hits: int
    mean_iterations: float
    total_iterations: int
    status_counts: Dict[str, int]
    iteration_histogram: List[int]
    certified: int
    z_fighting: int
    max_iter: Optional[int]
    tol_px: Optional[float]
    solver: Optional[str]
    silhouette_recovered: Optional[int]
    silhouette_tried: Optional[int]
    second_candidate_hits: Optional[int]
    rescued: Optional[int]
    lost: Optional[int]
    margin_px: Optional[int]
    tessellation_error_px: Optional[float]
    triangles: Optional[int]
    spans: Optional[int]
    culled_spans: Optional[int]
    layers: Optional[int]
    map_cached: Optional[bool]
    bvh_cached: Optional[bool]
    patches: Optional[int]
    bvh_nodes: Optional[int]
    flatness: Optional[float]
    clip_pieces: Optional[int]


class _Fields(dict):  # type: ignore[type-arg]
    """Runtime type of ``stats`` and ``timings``: a plain dict whose renamed
    keys stay readable (``d[old]`` and ``d.get(old)``, with a
    ``DeprecationWarning``); ``old in d`` is False."""

    _renamed: Dict[str, str] = {}
    _kind = ""

    def _alias(self, key: object, stacklevel: int) -> Any:
        new = self._renamed[key]  # type: ignore[index]
        warnings.warn(
            f"{self._kind}[{key!r}] is deprecated; use {self._kind}[{new!r}]", DeprecationWarning, stacklevel=stacklevel
        )
        return dict.get(self, new)

    def __missing__(self, key: object) -> Any:
        if key in self._renamed:
            return self._alias(key, 3)
        raise KeyError(key)

    def get(self, key: object, default: Any = None) -> Any:
        if key not in self and key in self._renamed:
            return self._alias(key, 3)
        return dict.get(self, key, default)


class _TimingsDict(_Fields):
    _renamed = {"refine": "newton"}
    _kind = "timings"


class _StatsDict(_Fields):
    _renamed = {"refine": "solver"}
    _kind = "stats"


def _with_all_fields(cls: Type[_Fields], fields: type, raw: Optional[Mapping[str, object]]) -> _Fields:
    """``raw`` as ``cls`` (a :class:`_Fields`), every field of the TypedDict
    ``fields`` present (``None`` where ``raw`` lacks it), extra keys kept."""
    d = cast(_Fields, cls.fromkeys(fields.__annotations__))
    if raw:
        d.update(raw)
    return d


def make_timings(raw: Optional[Mapping[str, object]] = None) -> Timings:
    """Timings with every stage of :class:`Timings`.

    Parameters
    ----------
    raw : mapping of str to float, optional
        Stage name -> seconds, as far as known.

    Returns
    -------
    Timings
        A new dict: every key of :class:`Timings` (``None`` where ``raw``
        has none), plus any other key of ``raw``; ``timings["refine"]``
        reads ``newton`` with a ``DeprecationWarning``.
    """
    return cast(Timings, _with_all_fields(_TimingsDict, Timings, raw))


def make_stats(raw: Optional[Mapping[str, object]] = None) -> RenderStats:
    """Stats with every field of :class:`RenderStats`.

    Parameters
    ----------
    raw : mapping of str to object, optional
        The figures known (e.g. what the core returned).

    Returns
    -------
    RenderStats
        A new dict: every key of :class:`RenderStats` (``None`` where
        ``raw`` has none), plus any other key of ``raw``;
        ``stats["refine"]`` reads ``solver`` with a ``DeprecationWarning``.
    """
    return cast(RenderStats, _with_all_fields(_StatsDict, RenderStats, raw))


class RenderResult:
    """Per-pixel (or per-ray) intersection results.

    Attributes are NumPy arrays, present only for the outputs that were
    requested (see :data:`OUTPUTS`); asking for another raises
    ``AttributeError`` naming the ``outputs`` argument.

    Miss values: ``t`` = inf, ``surface`` = -1, ``uv``/``position``/
    ``normal``/``residual`` = NaN. No other NaN or inf appears.

    Attributes
    ----------
    t : ndarray of float64
        Distance along the (unit) ray.
    surface : ndarray of int32
        Surface index in the scene.
    uv : ndarray of float64, shape (..., 2)
    position : ndarray of float64, shape (..., 3)
    normal : ndarray of float64, shape (..., 3)
        Unit normal, computed for final hits only.
    iterations : ndarray of uint8
        Newton iterations spent on the ray (saturates at 255).
    status : ndarray of uint8
        A :class:`Status` value.
    residual : ndarray of float64
        Final residual: pixels for the prior map (``residual_px``), scene
        units for Martin.
    timings : Timings
        Seconds per stage (``map``, ``newton``, ``build``, ``trace``,
        ``geometry``, ``total``; ``None`` for a stage the method lacks).
    stats : RenderStats
        ``rays``, ``hits``, ``mean_iterations``, ``status_counts``, ... (the
        same keys for every method; ``None`` for a figure the method lacks).
    method : str
        The method that produced it.
    shape : tuple of int
        Pixel grid (H, W) of a render, (N,) for ``intersect``.
    camera : Camera or None
        The camera of a render (``None`` for ``intersect``).
    window : (x0, y0, x1, y1) or None
        The pixel window of the camera these arrays cover
        (``render(..., window=...)``: columns ``x0..x1``, rows ``y0..y1``,
        half-open); ``None`` for the whole image (and for ``intersect``).

    Notes
    -----
    A result pickles (``pickle``, ``multiprocessing``, Dask) bit-exactly:
    its arrays as one compact binary payload, ``stats`` and ``timings`` as
    plain dicts.
    """

    def __init__(
        self,
        arrays: Mapping[str, np.ndarray],
        timings: Optional[Mapping[str, object]] = None,
        stats: Optional[Mapping[str, object]] = None,
        method: str = "",
        shape: Optional[Tuple[int, ...]] = None,
        camera: Optional[Camera] = None,
        window: Optional[Tuple[int, int, int, int]] = None,
    ) -> None:
        self._arrays: Dict[str, np.ndarray] = dict(arrays)
        self.timings: Timings = make_timings(timings)
        self.stats: RenderStats = make_stats(stats)
        self.method = method
        if shape is None:
            shape = next(iter(self._arrays.values())).shape[:1] if self._arrays else (0,)
        self.shape: Tuple[int, ...] = tuple(shape)
        self.camera = camera
        self.window: Optional[Tuple[int, int, int, int]] = None if window is None else tuple(window)  # type: ignore[assignment]

    def __reduce_ex__(self, protocol: Any) -> Tuple[Any, ...]:
        """Pickle the arrays as one compact binary payload (bit-exact, NaN payloads included).

        With protocol 5 each array is a ``PickleBuffer`` (out of band where
        the pickler allows it, as Dask's does: no copy), and the unpickled
        arrays are views of what arrived.
        """
        from . import _pickle

        header, arrays = _pickle.pack(_pickle.RESULT, [(k, self._arrays[k]) for k in self._arrays])
        meta = (dict(self.timings), dict(self.stats), self.method, self.shape, self.camera, self.window)
        return (_pickle.load_result, (header, _pickle.buffers(arrays, int(protocol))) + meta)

    @property
    def outputs(self) -> Tuple[str, ...]:
        """Names of the outputs present."""
        return tuple(k for k in OUTPUTS if k in self._arrays)

    @property
    def residual_px(self) -> np.ndarray:
        """Alias of ``residual`` for image renders (pixel units)."""
        return self.__getattr__("residual")

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith("_"):
            raise AttributeError(name)
        arrays = self.__dict__.get("_arrays", {})
        if name in arrays:
            return arrays[name]
        if name in OUTPUTS:
            raise AttributeError(
                f"output {name!r} was not computed; pass outputs=(..., {name!r}) to request it "
                f"(present: {tuple(arrays)})"
            )
        raise AttributeError(name)

    def __contains__(self, name: str) -> bool:
        return name in self._arrays

    @property
    def hit(self) -> np.ndarray:
        """Boolean mask of accepted hits."""
        if "status" in self._arrays:
            return self._arrays["status"] == Status.CONVERGED
        if "surface" in self._arrays:
            return self._arrays["surface"] >= 0
        if "t" in self._arrays:
            return np.isfinite(self._arrays["t"])
        raise AttributeError("hit mask needs one of the outputs 'status', 'surface' or 't'")

    def __repr__(self) -> str:
        s = self.stats
        return (
            f"RenderResult(method={self.method!r}, shape={self.shape}, outputs={self.outputs}, "
            f"hits={s.get('hits')}, rays={s.get('rays')}, mean_iterations={s.get('mean_iterations') or 0:.3g}, "
            f"timings={ {k: round(v, 4) for k, v in self.timings.items() if isinstance(v, float)} })"
        )

    def _repr_png_(self) -> Optional[bytes]:
        """PNG of the default shading, so that a result shows as a picture in Jupyter."""
        if len(self.shape) != 2:
            return None
        from .shade import png_bytes, shade

        return png_bytes(shade(self))


@dataclasses.dataclass(frozen=True, eq=False)
class PriorMap:
    """The prior-values map (stage 1 alone), as :func:`nurbsray.prior_map` returns it.

    Item access by field name works too (``pm["surface"]``, ``dict(pm)``),
    as for the dict returned before.

    Attributes
    ----------
    surface : ndarray, shape (H, W), int32
        Nearest candidate's surface per pixel (-1 = none).
    uv0 : ndarray, shape (H, W, 2), float64
        Its start (u, v) (NaN = none). With ``encoding="rgb8"``: the starts
        the 8-bit image decodes to (``umin + (umax - umin) g / 255``).
    depth : ndarray, shape (H, W), float64
        Its camera depth (scene units along the view axis; inf = none).
    surface_layers : ndarray, shape (H, W, K), int32
        Every candidate layer, nearest first (-1 = empty slot).
    uv0_layers : ndarray, shape (H, W, K, 2), float64
    depth_layers : ndarray, shape (H, W, K), float64
    margin_px : int
        Silhouette margin (pixels) derived from the tessellation error.
    tessellation_error_px : float
        Estimated tessellation error of the map (pixels).
    triangles : int
        Triangles rasterized.
    spans : int
        Knot-span rectangles of all surfaces.
    culled_spans : int
        Spans culled against the view frustum.
    encoding : str
        ``"float"`` or ``"rgb8"``.
    rgb8 : ndarray, shape (H, W, 3), uint8, or None
        For ``encoding="rgb8"``: the paper's image (red = surface + 1,
        green/blue = the 8-bit (u, v) gradient); ``None`` for ``"float"``.
    """

    surface: np.ndarray
    uv0: np.ndarray
    depth: np.ndarray
    surface_layers: np.ndarray
    uv0_layers: np.ndarray
    depth_layers: np.ndarray
    margin_px: int
    tessellation_error_px: float
    triangles: int
    spans: int
    culled_spans: int
    encoding: str = "float"
    rgb8: Optional[np.ndarray] = None

    def keys(self) -> Tuple[str, ...]:
        """Field names (so that ``dict(pm)`` works)."""
        return tuple(f.name for f in dataclasses.fields(self))

    def __getitem__(self, name: str) -> Union[np.ndarray, int, float, str, None]:
        if not isinstance(name, str) or name not in self.keys():
            raise KeyError(f"{name!r}: a PriorMap has {self.keys()}")
        return getattr(self, name)

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self.keys()

    def __iter__(self) -> Iterator[str]:
        return iter(self.keys())

    def __repr__(self) -> str:
        h, w = self.surface.shape
        return (
            f"PriorMap(encoding={self.encoding!r}, shape=({h}, {w}), layers={self.surface_layers.shape[-1]}, "
            f"covered={int((self.surface >= 0).sum())}, margin_px={self.margin_px}, triangles={self.triangles})"
        )


class AllHits:
    """Every intersection along each ray (``intersect(..., all_hits=True)``).

    Ray ``i`` owns the hits ``offsets[i]:offsets[i + 1]`` of the flat
    arrays, sorted by ``t``. Roots of one ray closer together than their
    error bounds (plus ``1e-9 t + 4 tol``) are one
    hit, and so are roots of one surface joined by a band of points within
    the tolerance of the ray: a tangent (double) root is reported once, and so is a hit on an
    edge shared by two patches or surfaces.

    Attributes
    ----------
    t : ndarray of float64, shape (K,)
        Distance along the (normalised) ray of each hit.
    surface : ndarray of int32, shape (K,)
        Surface index of each hit.
    uv : ndarray of float64, shape (K, 2)
        Parameters of each hit.
    error_bound : ndarray of float64, shape (K,)
        Bound on the distance (scene units) between the reported point and
        the intersection: the extent of the convex hull of the last clipped
        piece of the Bézier patch (guaranteed, up to rounding), or, after a
        Newton finish on a piece proven to hold one root, the residual over
        the cosine of the angle between ray and normal (first order),
        capped by that extent.
    residual : ndarray of float64, shape (K,)
        Distance of the surface point ``S(u, v)`` from the ray (scene units).
    offsets : ndarray of int64, shape (N + 1,)
        CSR offsets: ``offsets[0] == 0``, ``offsets[N] == K``.
    status : ndarray of uint8, shape (N,)
        Per ray: ``CONVERGED`` (at least one hit), ``NO_SEED`` (every part
        of the scene excluded: no hit), ``UNRESOLVED`` (a part could not be
        decided within the clipping's limits; the hits found are listed).
    stats : RenderStats
        As for the nearest hit; a ray counts as a hit if it has one.
    timings : Timings
        ``build``, ``trace``, ``total``.
    method : str
        The method that produced it.
    """

    def __init__(
        self,
        arrays: Mapping[str, np.ndarray],
        timings: Optional[Mapping[str, object]] = None,
        stats: Optional[Mapping[str, object]] = None,
        method: str = "",
    ) -> None:
        self.t: np.ndarray = arrays["t"]
        self.surface: np.ndarray = arrays["surface"]
        self.uv: np.ndarray = arrays["uv"]
        self.error_bound: np.ndarray = arrays["error_bound"]
        self.residual: np.ndarray = arrays["residual"]
        self.offsets: np.ndarray = arrays["offsets"]
        self.status: np.ndarray = arrays["status"]
        self.timings: Timings = make_timings(cast(Optional[Mapping[str, object]], timings))
        self.stats: RenderStats = make_stats(stats)
        self.method = method

    def __len__(self) -> int:
        """Number of rays."""
        return int(self.offsets.shape[0]) - 1

    @property
    def counts(self) -> np.ndarray:
        """Hits per ray, shape (N,)."""
        return np.diff(self.offsets)

    def ray(self, i: int) -> Dict[str, np.ndarray]:
        """The hits of ray ``i``: ``{"t", "surface", "uv", "error_bound", "residual"}``.

        Parameters
        ----------
        i : int
            Ray index, ``0 <= i < len(self)``.

        Returns
        -------
        dict of str to ndarray
            Views into the flat arrays, sorted by ``t``.

        Raises
        ------
        IndexError
            If ``i`` is out of range.
        """
        n = len(self)
        if not (-n <= i < n):
            raise IndexError(f"i: ray {i} out of range for {n} rays")
        i %= max(n, 1)
        a, b = int(self.offsets[i]), int(self.offsets[i + 1])
        return {
            "t": self.t[a:b],
            "surface": self.surface[a:b],
            "uv": self.uv[a:b],
            "error_bound": self.error_bound[a:b],
            "residual": self.residual[a:b],
        }

    def __repr__(self) -> str:
        return f"AllHits(method={self.method!r}, rays={len(self)}, hits={self.t.shape[0]})"
