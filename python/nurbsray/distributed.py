"""Rendering beyond one machine, on Dask (``dask.distributed``).

Three kinds of work spread over a cluster:

* :func:`render`: one (huge) image, split into tiles of ``tile`` x
  ``tile`` pixels, one task per tile (``nurbsray.render(...,
  window=...)``), assembled into one :class:`~nurbsray.RenderResult`;
* :func:`render_frames`: many frames (an animation, a turntable: see
  :meth:`nurbsray.Camera.turntable`), one task per frame;
* :func:`intersect`: a batch of arbitrary rays (NumPy or Dask arrays),
  one task per ``chunk`` rays.

The scene is sent to every worker once (a task holding it, replicated to
all workers: a broadcast that Dask can recompute if its holders die) and
unpickled there once; its prepared data (the Martin baseline's BVH, the prior map's
geometry of the camera being tiled) is built on each worker by its first
task and reused by the others. Results travel as raw array frames (a Dask
serializer for :class:`~nurbsray.RenderResult`, registered on the client
and in every task). Every result is
bitwise identical to the single-process call, because a window's pixels
and a chunk's rays are computed exactly as in the whole call. If a worker
dies, Dask reruns its tasks elsewhere; each tile, frame or chunk is placed
in the result exactly once, and a missing or repeated one is an error.

``client=None`` starts a :class:`dask.distributed.LocalCluster` (one
worker process per core, one thread each) for the call and closes it
afterwards; pass a :class:`dask.distributed.Client` (or a scheduler
address) to use a running cluster. Each task runs the core on one thread
(Dask runs one task per worker thread) unless ``threads=`` is given.

Needs the ``distributed`` extra (``pip install nurbsray[distributed]``).
"""

from __future__ import annotations

import contextlib
import inspect
import math
import sys
import time
import uuid
from typing import TYPE_CHECKING, Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from ._args import as_float_array, as_int
from .result import RenderResult

if TYPE_CHECKING:
    from dask.distributed import Client, Future

    from .camera import Camera
    from .scene import SceneLike

__all__ = ["render", "render_frames", "intersect", "tiles", "merge_stats", "merge_timings", "LONG_RUN"]

#: With ``progress=None``, a run of at least this many tasks shows Dask's
#: progress bar when the output is a terminal.
LONG_RUN = 16

Window = Tuple[int, int, int, int]

_SUMMED = (
    "rays",
    "hits",
    "total_iterations",
    "certified",
    "z_fighting",
    "silhouette_recovered",
    "silhouette_tried",
    "second_candidate_hits",
    "rescued",
    "lost",
)


def _dask() -> Any:
    try:
        import dask.distributed as dd
    except ImportError as e:  # pragma: no cover - the extra is installed wherever the tests run
        raise ImportError(
            "nurbsray.distributed needs dask.distributed: pip install nurbsray[distributed]"
        ) from e
    _register_serializers()
    return dd


_REGISTERED = False


def _register_serializers() -> None:
    """Teach Dask to move a RenderResult as its header and raw array frames (Dask's "dask"
    serializer family), which it sends faster than the same bytes through pickle. Called in
    the client (:func:`_dask`) and at the start of every task (the worker side); idempotent."""
    global _REGISTERED
    if _REGISTERED:
        return
    import pickle

    from distributed.protocol import dask_deserialize, dask_serialize

    from . import _pickle

    @dask_serialize.register(RenderResult)
    def _serialize_result(r: RenderResult) -> Tuple[Dict[str, Any], List[Any]]:
        header, arrays = _pickle.pack(_pickle.RESULT, [(k, r._arrays[k]) for k in r._arrays])
        meta = pickle.dumps((dict(r.timings), dict(r.stats), r.method, r.shape, r.camera, r.window), protocol=4)
        return {}, [header, meta] + [a.reshape(-1).view(np.uint8) for a in arrays]

    @dask_deserialize.register(RenderResult)
    def _deserialize_result(header: Dict[str, Any], frames: List[Any]) -> RenderResult:
        return _pickle.load_result(frames[0], frames[2:], *pickle.loads(frames[1]))

    _REGISTERED = True


# --------------------------------------------------------------------------- helpers
def tiles(width: int, height: int, tile: Union[int, Tuple[int, int]] = 256) -> List[Window]:
    """The windows that cover a ``width`` x ``height`` image, row by row.

    Parameters
    ----------
    width, height : int
        Image size (> 0).
    tile : int or (int, int)
        Tile width and height in pixels (one int: square tiles). Tiles on
        the right and bottom edges are cut to the image.

    Returns
    -------
    list of (x0, y0, x1, y1)
        Half-open pixel windows (columns ``x0..x1``, rows ``y0..y1``),
        disjoint, covering every pixel once.

    Raises
    ------
    TypeError, ValueError
        For a size or tile that is not a positive integer (the message
        names ``tile``, ``width`` or ``height``).
    """
    w = as_int(width, "width", minimum=1)
    h = as_int(height, "height", minimum=1)
    if isinstance(tile, (tuple, list)):
        if len(tile) != 2:
            raise ValueError(f"tile: expected an int or (width, height), got {tile!r}")
        tw, th = (as_int(t, "tile", minimum=1) for t in tile)
    else:
        tw = th = as_int(tile, "tile", minimum=1)
    return [(x, y, min(x + tw, w), min(y + th, h)) for y in range(0, h, th) for x in range(0, w, tw)]


def _check_kwargs(fn: Callable[..., Any], args: Tuple[Any, ...], kwargs: Dict[str, Any], reserved: Sequence[str]) -> None:
    """Raise TypeError for keywords ``fn`` does not take, or that the distributed call sets itself."""
    for k in reserved:
        if k in kwargs:
            raise TypeError(f"{k}: set by nurbsray.distributed itself, not accepted here")
    try:
        inspect.signature(fn).bind(*args, **kwargs)
    except TypeError as e:
        raise TypeError(f"{fn.__module__}.{fn.__name__}: {e}") from None


def _show_progress(progress: Optional[bool], n: int) -> bool:
    if progress is not None:
        if not isinstance(progress, bool):
            raise TypeError(f"progress: expected True, False or None, got {progress!r}")
        return progress
    return n >= LONG_RUN and bool(getattr(sys.stdout, "isatty", lambda: False)())


@contextlib.contextmanager
def _client(client: Union["Client", str, None]) -> Iterator["Client"]:
    """The client to use: ``client`` itself, one connected to the address ``client``, or a new LocalCluster's."""
    dd = _dask()
    if isinstance(client, dd.Client):
        yield client
    elif isinstance(client, str):
        with dd.Client(client) as c:
            yield c
    elif client is None:
        with dd.LocalCluster(processes=True, threads_per_worker=1, dashboard_address=":0") as cluster:
            with dd.Client(cluster) as c:
                yield c
    else:
        raise TypeError(f"client: expected a dask.distributed.Client, a scheduler address or None, got {type(client).__name__}")


def _results(client: "Client", futures: List["Future[Any]"], progress: bool) -> Iterator[Tuple[int, Any]]:
    """``(index, result)`` of every future, as they complete, each index exactly once."""
    dd = _dask()
    index = {f.key: k for k, f in enumerate(futures)}
    if progress:
        dd.progress(futures, notebook=False)
    seen = set()
    for fut, res in dd.as_completed(futures, with_results=True):
        if isinstance(res, BaseException):  # as_completed hands a cancelled future's error over as its result
            raise res
        k = index[fut.key]
        if k in seen:  # a rerun reported twice: the same deterministic result, kept once
            continue
        seen.add(k)
        fut.release()
        yield k, res
    missing = sorted(set(range(len(futures))) - seen)
    if missing:
        raise RuntimeError(f"nurbsray.distributed: tasks {missing[:10]} returned no result")


def _identity(x: Any) -> Any:
    return x


def _broadcast(client: "Client", scene: Any) -> "Future[Any]":
    """The scene on every worker, once: the result of a task that holds it (so that Dask
    recomputes it from its graph if every worker holding it dies, which scattered data
    cannot survive), replicated to all workers; a worker that joins later fetches it with
    its first task."""
    f = client.submit(_identity, scene, key=_keys("scene", 1)[0], pure=False)
    try:
        client.replicate([f])
    except Exception:  # best effort (workers coming and going): tasks fetch what they lack
        pass
    return f


def _keys(kind: str, n: int) -> List[str]:
    token = uuid.uuid4().hex[:12]
    return [f"nurbsray-{kind}-{token}-{k}" for k in range(n)]


def merge_stats(parts: Sequence[Any]) -> Dict[str, Any]:
    """The ``stats`` of one call from those of its tiles (or chunks).

    Parameters
    ----------
    parts : sequence of RenderStats
        The tiles' ``stats``, in any order.

    Returns
    -------
    dict
        Counts of rays (``rays``, ``hits``, ``total_iterations``,
        ``status_counts``, ``iteration_histogram``, ``certified``,
        ``z_fighting``, ``silhouette_*``, ``second_candidate_hits``,
        ``rescued``, ``lost``) summed; ``mean_iterations`` =
        ``total_iterations / rays`` (as the core computes it); the figures
        of the whole map or BVH and the settings (``margin_px``,
        ``triangles``, ``patches``, ``solver``, ...) taken from the first
        tile (every tile has the same); ``bvh_cached`` true only if every
        tile reused a BVH; ``tiles``, the number of parts.
    """
    if not parts:
        raise ValueError("parts: no stats to merge")
    out = dict(parts[0])
    for k in _SUMMED:
        vals = [p.get(k) for p in parts]
        out[k] = None if any(v is None for v in vals) else sum(vals)
    counts: Dict[str, int] = {}
    for p in parts:
        for name, c in (p.get("status_counts") or {}).items():
            counts[name] = counts.get(name, 0) + c
    out["status_counts"] = counts
    hist: List[int] = []
    for p in parts:
        h = p.get("iteration_histogram") or []
        hist.extend([0] * (len(h) - len(hist)))
        for i, c in enumerate(h):
            hist[i] += c
    while len(hist) > 1 and hist[-1] == 0:
        hist.pop()
    out["iteration_histogram"] = hist
    rays, iters = out.get("rays"), out.get("total_iterations")
    if rays is not None and iters is not None:
        out["mean_iterations"] = iters / rays if rays > 0 else 0.0
    for k in ("bvh_cached", "map_cached"):
        if any(p.get(k) is not None for p in parts):
            out[k] = all(bool(p.get(k)) for p in parts)
    out["tiles"] = len(parts)
    return out


def merge_timings(parts: Sequence[Any], wall: float) -> Dict[str, Optional[float]]:
    """The ``timings`` of one call from those of its tiles (or chunks, frames).

    Parameters
    ----------
    parts : sequence of Timings
        The tasks' ``timings``.
    wall : float
        Wall-clock seconds of the whole distributed call (scatter, tasks,
        gather and assembly).

    Returns
    -------
    dict
        Every stage (``map``, ``newton``, ``build``, ``trace``,
        ``geometry``, ``total``) summed over the tasks: seconds of work on
        the workers (``None`` where the method has no such stage), plus
        ``wall``.
    """
    out: Dict[str, Optional[float]] = {}
    for k in parts[0] if parts else ():
        vals = [p.get(k) for p in parts]
        out[k] = None if any(v is None for v in vals) else float(sum(vals))
    out["wall"] = float(wall)
    return out


# --------------------------------------------------------------------------- tasks (run on the workers)
def _render_window(scene: Any, camera: "Camera", window: Optional[Window], kwargs: Dict[str, Any]) -> RenderResult:
    from .render import render as _render

    _register_serializers()
    kw = dict(kwargs)
    kw.setdefault("threads", 1)
    return _render(scene, camera, window=window, **kw)


def _intersect_chunk(scene: Any, origins: np.ndarray, directions: np.ndarray, start: int, kwargs: Dict[str, Any]) -> RenderResult:
    from .intersect import intersect as _intersect

    _register_serializers()
    kw = dict(kwargs)
    kw.setdefault("threads", 1)
    try:
        return _intersect(scene, origins, directions, **kw)
    except ValueError as e:
        raise ValueError(f"{e} (row numbers within rays {start}..{start + len(origins)} of the batch)") from None


# --------------------------------------------------------------------------- the API
def render(
    scene: SceneLike,
    camera: Camera,
    *,
    client: Union["Client", str, None] = None,
    tile: Union[int, Tuple[int, int]] = 256,
    progress: Optional[bool] = None,
    **render_kwargs: Any,
) -> RenderResult:
    """Render one image as tiles on a Dask cluster; the same arrays as :func:`nurbsray.render`.

    Parameters
    ----------
    scene : Scene, Surface or sequence of Surface
        Sent to every worker once (see :func:`_broadcast`).
    camera : Camera
        The whole image; it is split into the :func:`tiles` of ``tile``
        pixels, one task each (``nurbsray.render(..., window=tile)``).
    client : dask.distributed.Client, str or None
        The cluster (a client, or a scheduler address); ``None`` starts a
        ``LocalCluster`` for this call and closes it.
    tile : int or (int, int)
        Tile size in pixels (default 256: see the README's benchmark for
        the per-tile overhead behind it).
    progress : bool, optional
        Show Dask's progress bar. Default: for runs of at least
        :data:`LONG_RUN` tiles, when the output is a terminal.
    **render_kwargs
        Passed to :func:`nurbsray.render` (``method``, ``tol_px``,
        ``outputs``, ``solver``, ``threads`` (default 1 per task), ...).

    Returns
    -------
    RenderResult
        Arrays of shape (H, W[, k]), bitwise identical to those of
        ``nurbsray.render(scene, camera, **render_kwargs)``. ``stats``:
        :func:`merge_stats` of the tiles (the pixel counts are those of the
        whole render; ``tiles`` is the tile count); ``timings``:
        :func:`merge_timings` (stages summed over the tiles, ``wall`` the
        call's wall-clock time).

    Raises
    ------
    TypeError, ValueError
        For a bad argument (checked before any task runs where possible;
        a bad value of a render keyword is raised by the first tile).
    """
    from .camera import Camera as _Camera
    from .render import render as _render

    if not isinstance(camera, _Camera):
        raise TypeError(f"camera: expected a nurbsray.Camera, got {type(camera).__name__}")
    _check_kwargs(_render, (scene, camera), render_kwargs, ("window",))
    wins = tiles(camera.width, camera.height, tile)
    show = _show_progress(progress, len(wins))
    t0 = time.perf_counter()
    with _client(client) as c:
        scene_f = _broadcast(c, scene)
        futs = [
            c.submit(_render_window, scene_f, camera, w, render_kwargs, key=k, pure=False)
            for w, k in zip(wins, _keys("tile", len(wins)))
        ]
        parts: List[Optional[RenderResult]] = [None] * len(wins)
        arrays: Dict[str, np.ndarray] = {}
        cover = np.zeros((camera.height, camera.width), dtype=np.int32)
        for k, res in _results(c, futs, show):
            x0, y0, x1, y1 = wins[k]
            for name in res.outputs:
                a = getattr(res, name)
                if name not in arrays:
                    arrays[name] = np.empty((camera.height, camera.width) + a.shape[2:], dtype=a.dtype)
                arrays[name][y0:y1, x0:x1] = a
            cover[y0:y1, x0:x1] += 1
            # keep the figures, not the arrays (they are copied in)
            parts[k] = RenderResult({}, res.timings, res.stats, method=res.method, shape=res.shape)
        scene_f.release()
    if not (cover == 1).all():  # every pixel from exactly one tile
        raise RuntimeError("nurbsray.distributed.render: tiles overlap or leave pixels out")
    done = [p for p in parts if p is not None]
    stats = merge_stats([p.stats for p in done])
    timings = merge_timings([p.timings for p in done], time.perf_counter() - t0)
    return RenderResult(arrays, timings, stats, method=done[0].method, shape=(camera.height, camera.width), camera=camera)


def render_frames(
    scene: SceneLike,
    cameras: Sequence[Camera],
    *,
    client: Union["Client", str, None] = None,
    progress: Optional[bool] = None,
    **render_kwargs: Any,
) -> List[RenderResult]:
    """Render many frames on a Dask cluster, one task per camera.

    Parameters
    ----------
    scene : Scene, Surface or sequence of Surface
        Sent to every worker once (see :func:`_broadcast`).
    cameras : sequence of Camera
        One frame each (e.g. :meth:`nurbsray.Camera.turntable`).
    client : dask.distributed.Client, str or None
        The cluster; ``None`` starts a ``LocalCluster`` for this call.
    progress : bool, optional
        Show Dask's progress bar (default: for at least :data:`LONG_RUN`
        frames, when the output is a terminal).
    **render_kwargs
        Passed to :func:`nurbsray.render` (``threads`` defaults to 1 per task).

    Returns
    -------
    list of RenderResult
        In the order of ``cameras``, each bitwise identical to
        ``nurbsray.render(scene, camera, **render_kwargs)`` (its own
        ``stats`` and ``timings``).

    Raises
    ------
    TypeError, ValueError
        For a bad argument.
    """
    from .camera import Camera as _Camera
    from .render import render as _render

    if isinstance(cameras, _Camera) or not isinstance(cameras, (list, tuple)):
        raise TypeError(f"cameras: expected a sequence of nurbsray.Camera, got {type(cameras).__name__}")
    for i, cam in enumerate(cameras):
        if not isinstance(cam, _Camera):
            raise TypeError(f"cameras[{i}]: expected a nurbsray.Camera, got {type(cam).__name__}")
    if not cameras:
        return []
    _check_kwargs(_render, (scene, cameras[0]), render_kwargs, ("window",))
    show = _show_progress(progress, len(cameras))
    with _client(client) as c:
        scene_f = _broadcast(c, scene)
        futs = [
            c.submit(_render_window, scene_f, cam, None, render_kwargs, key=k, pure=False)
            for cam, k in zip(cameras, _keys("frame", len(cameras)))
        ]
        out: List[Optional[RenderResult]] = [None] * len(cameras)
        for k, res in _results(c, futs, show):
            res.camera = cameras[k]
            out[k] = res
        scene_f.release()
    return [r for r in out if r is not None]


def _is_dask(x: object) -> bool:
    return type(x).__module__.startswith("dask.") and hasattr(x, "to_delayed")


def intersect(
    scene: SceneLike,
    origins: Union[npt.ArrayLike, Any],
    directions: Union[npt.ArrayLike, Any],
    *,
    client: Union["Client", str, None] = None,
    chunk: int = 1_000_000,
    progress: Optional[bool] = None,
    **kw: Any,
) -> RenderResult:
    """Intersect a batch of arbitrary rays on a Dask cluster, ``chunk`` rays per task.

    Parameters
    ----------
    scene : Scene, Surface or sequence of Surface
        Sent to every worker once (the BVH is built once per worker).
    origins, directions : array_like or dask.array.Array, shape (N, 3)
        The rays. NumPy inputs are checked here and travel inside their
        tasks (so that Dask can rerun a chunk whose worker died); Dask
        arrays are rechunked to ``chunk`` rows and computed on the cluster
        (their rows are checked by the tasks, whose errors name the rows
        within the chunk).
    client : dask.distributed.Client, str or None
        The cluster; ``None`` starts a ``LocalCluster`` for this call.
    chunk : int
        Rays per task (default one million).
    progress : bool, optional
        Show Dask's progress bar (default: for at least :data:`LONG_RUN`
        chunks, when the output is a terminal).
    **kw
        Passed to :func:`nurbsray.intersect` (``method``, ``tol``,
        ``max_iter``, ``t_max``, ``outputs``, ``t_min``, ``flatness``,
        ``threads`` (default 1 per task)); not ``all_hits=True``
        (``ValueError``).

    Returns
    -------
    RenderResult
        Arrays of shape (N, ...), bitwise identical to
        ``nurbsray.intersect(scene, origins, directions, **kw)``; ``stats``
        and ``timings`` merged over the chunks (:func:`merge_stats`,
        :func:`merge_timings`).

    Raises
    ------
    TypeError, ValueError
        For a bad argument.
    """
    from .intersect import intersect as _intersect

    if kw.get("all_hits"):
        raise ValueError(
            "all_hits: every hit per ray (method='bezier-clip') is not merged over chunks here; "
            "call nurbsray.intersect(..., all_hits=True) on each batch"
        )
    n_chunk = as_int(chunk, "chunk", minimum=1)
    lazy = _is_dask(origins) or _is_dask(directions)
    if lazy:
        import dask.array as da

        o_l, d_l = da.asarray(origins), da.asarray(directions)
        for name, a in (("origins", o_l), ("directions", d_l)):
            if a.ndim != 2 or a.shape[1] != 3:
                raise ValueError(f"{name}: expected shape (n, 3), got {a.shape}")
            if a.dtype.kind not in "iuf":
                raise TypeError(f"{name}: expected a real numeric array, got dtype {a.dtype}")
        if any(math.isnan(s) for s in o_l.shape + d_l.shape):
            raise ValueError("origins: dask arrays of unknown length; call .compute_chunk_sizes() first")
        if o_l.shape[0] != d_l.shape[0]:
            raise ValueError(f"directions: has {d_l.shape[0]} rows but origins has {o_l.shape[0]}")
        n = int(o_l.shape[0])
        probe = (np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))
    else:
        o = as_float_array(origins, "origins", ndim=2, shape=(None, 3))
        d = as_float_array(directions, "directions", ndim=2, shape=(None, 3))
        if o.shape[0] != d.shape[0]:
            raise ValueError(f"directions: has {d.shape[0]} rows but origins has {o.shape[0]}")
        n = o.shape[0]
        probe = (o[:1], d[:1])
    _check_kwargs(_intersect, (scene,) + probe, kw, ())
    if n == 0:
        return _intersect(scene, np.zeros((0, 3)), np.zeros((0, 3)), **kw)
    starts = list(range(0, n, n_chunk))
    show = _show_progress(progress, len(starts))
    t0 = time.perf_counter()
    with _client(client) as c:
        scene_f = _broadcast(c, scene)
        keys = _keys("rays", len(starts))
        if lazy:
            # the blocks are tasks of the arrays' own graph: Dask recomputes a lost one
            o_blocks = c.compute(list(o_l.rechunk((n_chunk, 3)).astype(np.float64).to_delayed().ravel()))
            d_blocks = c.compute(list(d_l.rechunk((n_chunk, 3)).astype(np.float64).to_delayed().ravel()))
            futs = [
                c.submit(_intersect_chunk, scene_f, ob, db, s, kw, key=k, pure=False)
                for ob, db, s, k in zip(o_blocks, d_blocks, starts, keys)
            ]
        else:
            # NumPy rays travel inside their tasks, not scattered: the scheduler
            # can then rerun a chunk whose worker died (scattered data that dies
            # with its only worker cannot be recomputed)
            import dask

            with dask.config.set({"distributed.admin.large-graph-warning-threshold": "16GB"}):
                futs = [
                    c.submit(_intersect_chunk, scene_f, o[s : s + n_chunk], d[s : s + n_chunk], s, kw, key=k, pure=False)
                    for s, k in zip(starts, keys)
                ]
            o_blocks = d_blocks = []
        parts: List[Optional[RenderResult]] = [None] * len(starts)
        for k, res in _results(c, futs, show):
            parts[k] = res
        for f in list(o_blocks) + list(d_blocks) + [scene_f]:
            f.release()
    done = [p for p in parts if p is not None]
    if sum(p.shape[0] for p in done) != n:
        raise RuntimeError("nurbsray.distributed.intersect: chunks lost or repeated rays")
    arrays = {name: np.concatenate([getattr(p, name) for p in done]) for name in done[0].outputs}
    stats = merge_stats([p.stats for p in done])
    timings = merge_timings([p.timings for p in done], time.perf_counter() - t0)
    return RenderResult(arrays, timings, stats, method=done[0].method, shape=(n,))
