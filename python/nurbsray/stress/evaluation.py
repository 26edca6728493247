"""Running a method on a stress case and measuring it against the case's
reference: :func:`run_case` and its :class:`Evaluation`, the miss-value
contract (:func:`check_values`) and the iteration bound."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..result import RenderResult, RenderStats, Status, make_stats
from .catalog import Case

__all__ = ["METHODS", "Evaluation", "run_case", "check_values", "silhouette_band", "iteration_bound"]

#: The intersectors every case is run with.
METHODS: Tuple[str, ...] = ("prior-map", "martin", "bezier-clip")


@dataclass
class Evaluation:
    """The outcome of one method on one case.

    Attributes
    ----------
    case, method : str
    pixels : int
        Number of rays.
    margin : int
        Wrong pixels within the ±``band_px`` (1e-3 px) band around the
        true silhouettes and trim edges (:func:`silhouette_band`, which is
        evaluated at the wrong pixels only), plus the ambiguous rays: not
        counted as wrong.
    wrong : int
        Pixels outside the margin where hit/miss or the surface differ
        from the reference, or the hit is on the right surface but farther
        than ``rel_tol`` (relative to the feature size) from the reference
        (another root).
    wrong_margin : int
        The same inside the band.
    wrong_unflagged : int
        Wrong pixels outside the margin that report ``CONVERGED``: a hit
        where the reference has none, another surface, or another root (a
        silent wrong answer; a wrong miss carries its non-converged status).
    max_rel_err : float
        Largest ``|t - t_ref| / feature_size`` over pixels where both hit
        the same surface, outside the margin (0 if none).
    iterations : numpy.ndarray
        Histogram of the per-ray iteration counts (index = count).
    status_counts : dict
    seconds : float
    bad_values : list of str
        Violations of the miss-value contract (NaN/inf where not allowed).
    max_iterations : int
    iteration_bound : int
        The documented bound that ``max_iterations`` must respect.
    stats : RenderStats
        The result's own ``stats`` (a copy).
    wrong_status_counts : dict
        Statuses of the wrong pixels outside the margin (``no_seed`` there
        is a miss the map gave no candidate for: the least explicit failure).
    wrong_map : numpy.ndarray or None
        (H, W) bool: the wrong pixels (inside and outside the margin), the
        failure map of the case.
    margin_map : numpy.ndarray or None
        (H, W) bool: the wrong pixels within the ±1e-3 px band (and the
        ambiguous rays), which ``wrong`` does not count.
    result : RenderResult or None
        The method's result on the case's pixels (every output).
    """

    case: str
    method: str
    pixels: int
    margin: int
    wrong: int
    wrong_margin: int
    wrong_unflagged: int
    max_rel_err: float
    iterations: np.ndarray
    status_counts: Dict[str, int]
    seconds: float
    bad_values: List[str]
    max_iterations: int
    iteration_bound: int
    stats: RenderStats
    wrong_status_counts: Dict[str, int] = field(default_factory=dict)
    wrong_map: Optional[np.ndarray] = field(default=None, repr=False)
    margin_map: Optional[np.ndarray] = field(default=None, repr=False)
    result: Optional[RenderResult] = field(default=None, repr=False)

    @property
    def wrong_rate(self) -> float:
        """``wrong / (pixels - margin)``."""
        n = self.pixels - self.margin
        return self.wrong / n if n > 0 else 0.0


def _offset_rays(case: Case, dx: float, dy: float) -> Tuple[np.ndarray, np.ndarray]:
    """The case's pixel rays through the image points ``(dx, dy)`` pixels
    (x right, y down) off the pixel centres, shape (H, W, 3) each."""
    cam = case.camera
    o, d = case.rays()
    px = cam.pixel_size
    r, up = cam.right, cam.up_vector
    off = dx * px * r - dy * px * up
    if cam.is_perspective:
        # d = normalize(f + Xr r + Yr u): the plane point at unit depth
        q = d / (d @ cam.forward)[..., None] + off
        return o, q / np.linalg.norm(q, axis=-1, keepdims=True)
    return o + off, d


def silhouette_band(case: Case, ref: Dict[str, np.ndarray], where: Optional[np.ndarray] = None,
                    jump: float = 1e-2) -> np.ndarray:
    """Pixels whose centre lies within ``case.band_px`` of a true silhouette
    or trim edge: (H, W) bool.

    The reference is evaluated on the 8 image points at distance
    ``band_px`` around each pixel centre (axes and diagonals); the pixel is
    in the band if one of them sees another surface (or hit/miss), or a
    depth more than ``jump`` feature sizes away (an occluding fold of the
    same surface). A silhouette curve passing within ``0.92 band_px`` of
    the centre (and not curling round it) separates it from one of the 8
    points; so the band is at most the ±``band_px`` one, never wider.
    ``where`` (H, W) bool limits the test to those pixels (the others are
    reported outside the band), since the references can be costly.
    """
    rs, rt = ref["surface"], ref["t"]
    h, w = rs.shape
    band = np.zeros(rs.shape, dtype=bool)
    sel = np.ones(rs.shape, dtype=bool) if where is None else np.asarray(where, dtype=bool)
    b = case.band_px
    if b <= 0 or not sel.any():
        return band
    for k in range(8):
        a = k * math.pi / 4
        o, d = _offset_rays(case, b * math.cos(a), b * math.sin(a))
        r = case.reference(o[sel].reshape(-1, 3), d[sel].reshape(-1, 3))
        s2, t2 = r["surface"], r["t"]
        r0, t0 = rs[sel], rt[sel]
        both = np.isfinite(t0) & np.isfinite(t2)
        dt = np.abs(np.where(both, t2, 0.0) - np.where(both, t0, 0.0))
        band[sel] |= (s2 != r0) | (np.isfinite(t0) != np.isfinite(t2)) | (dt > jump * case.feature_size)
    return band


ALL_OUTPUTS = ("t", "surface", "uv", "position", "normal", "iterations", "status", "residual")


def check_values(r: RenderResult) -> List[str]:
    """Violations of the miss-value contract in a RenderResult (empty = fine)."""
    bad: List[str] = []
    hit = r.status == Status.CONVERGED
    for name in ("t",):
        if name in r:
            t = r.t
            if np.isnan(t).any():
                bad.append("t has NaN")
            if not np.isfinite(t[hit]).all():
                bad.append("t not finite on a hit")
            if not np.all(np.isposinf(t[~hit])):
                bad.append("t of a miss is not +inf")
            if (t[hit] <= 0).any():
                bad.append("t <= 0 on a hit")
    if "surface" in r:
        if (r.surface[hit] < 0).any() or (r.surface[~hit] != -1).any():
            bad.append("surface id inconsistent with status")
    for name in ("uv", "position", "normal", "residual"):
        if name in r:
            a = getattr(r, name)
            if not np.isfinite(a[hit]).all():
                bad.append(f"{name} not finite on a hit")
            if name != "residual" and not np.isnan(a[~hit]).all():
                bad.append(f"{name} of a miss is not NaN")
            if name == "residual" and np.isinf(a[~hit]).any():
                bad.append("residual of a miss is inf")
    if "normal" in r and hit.any():
        nl = np.linalg.norm(r.normal[hit], axis=-1)
        if not np.allclose(nl, 1.0, atol=1e-9):
            bad.append("normal not unit on a hit")
    return bad


def _run(case: Case, method: str, max_iter: int, outputs: Sequence[str], threads: Optional[int] = None
         ) -> RenderResult:
    import nurbsray

    if method == "prior-map" or method == "prior-map-rgb8":
        from ..render import render

        kw: Dict[str, Any] = {}
        if threads is not None:
            kw["threads"] = threads
        if case.tol_px is not None:
            kw["tol_px"] = case.tol_px
        return render(case.scene, case.camera, method=method, max_iter=max_iter, outputs=tuple(outputs), **kw)
    if method in ("martin", "bezier-clip"):
        # arbitrary rays (the camera's own), at the case's tolerance in scene units
        o, d = case.rays()
        h, w = o.shape[:2]
        r = nurbsray.intersect(case.scene, o.reshape(-1, 3), d.reshape(-1, 3), method=method, max_iter=max_iter,
                               outputs=tuple(outputs), tol=case.martin_tol)
        arrays = {k: getattr(r, k).reshape((h, w) + getattr(r, k).shape[1:]) for k in r.outputs}
        return RenderResult(arrays, r.timings, r.stats, method=method, shape=(h, w), camera=case.camera)
    raise ValueError(f"method: unknown method {method!r}")


def iteration_bound(method: str, max_iter: int) -> int:
    """The documented per-ray bound on ``iterations`` (uint8 output saturates at 255).

    prior-map: at most ``2 * LAYERS = 6`` candidates per pixel (its own map
    layers and borrowed ones near silhouettes), each tried on at most two
    sheets near folds (12 solves), plus, when the nearest sheet was lost, up
    to ``8 * LAYERS = 24`` second starts from the neighbouring pixels (36
    solves), then one certified search of at most ``MAX_NODES = 4096``
    pieces with one solve each; every solve is capped at ``max_iter``.
    Martin: ``max_iter`` per seed, up to five seeds per box hit, and one
    certified search per failed sub-patch in front of the hit. Bézier
    clipping: ``max_iter`` per Newton finish, at most one per clipped piece,
    and at most 65,536 pieces per ray. All totals
    are finite but far above 255, so the bound that applies to the output
    is its saturation at 255; the work itself is bounded by these caps
    (no ray can loop).
    """
    if method not in ("prior-map", "prior-map-rgb8", "martin", "bezier-clip"):
        raise ValueError(f"method: unknown method {method!r}")
    return 255


def run_case(case: Case, method: str, max_iter: int = 16, threads: Optional[int] = None) -> Evaluation:
    """Run ``method`` on ``case`` and compare it with the reference.

    Parameters
    ----------
    case : Case
    method : {"prior-map", "prior-map-rgb8", "martin", "bezier-clip"}
    max_iter : int
        Newton iteration cap per candidate / seed.
    threads : int, optional
        Thread pool size for ``render``.

    Returns
    -------
    Evaluation
    """
    ref = case.reference_image()
    t0 = time.perf_counter()
    r = _run(case, method, max_iter, ALL_OUTPUTS, threads)
    secs = time.perf_counter() - t0
    hit = r.status == Status.CONVERGED
    rs, rt = ref["surface"], ref["t"]
    # which pixels are wrong, before the band (evaluated on them only)
    same0 = (r.surface == rs) & hit & (rs >= 0) & np.isfinite(rt)
    err0 = np.where(same0, np.abs(np.where(same0, r.t, 0) - np.where(same0, rt, 0)) / case.feature_size, 0.0)
    m = silhouette_band(case, ref, where=(r.surface != rs) | (err0 > case.rel_tol))
    if case.ambiguous is not None:
        o, d = case.rays()
        m = m | case.ambiguous(o.reshape(-1, 3), d.reshape(-1, 3)).reshape(m.shape)
    same = (r.surface == rs) & hit & (rs >= 0) & np.isfinite(rt)
    err_all = np.where(same, np.abs(np.where(same, r.t, 0) - np.where(same, rt, 0)) / case.feature_size, 0.0)
    # wrong: hit/miss or surface id differ, or a hit on the right surface
    # at the wrong place (another root: error above the case tolerance)
    wrong = (r.surface != rs) | (err_all > case.rel_tol)
    err = err_all[same & ~m]
    it = r.iterations.astype(np.int64).ravel()
    counts = {Status(k).name.lower(): int(v) for k, v in zip(*np.unique(r.status, return_counts=True))}
    wsel = r.status[wrong & ~m]
    wcounts = {Status(k).name.lower(): int(v) for k, v in zip(*np.unique(wsel, return_counts=True))}
    return Evaluation(
        case=case.name,
        method=method,
        pixels=int(rs.size),
        margin=int(m.sum()),
        wrong=int((wrong & ~m).sum()),
        wrong_margin=int((wrong & m).sum()),
        wrong_unflagged=int((wrong & hit & ~m).sum()),
        max_rel_err=float(err.max()) if err.size else 0.0,
        iterations=np.bincount(it, minlength=1),
        status_counts=counts,
        seconds=secs,
        bad_values=check_values(r),
        max_iterations=int(it.max()) if it.size else 0,
        iteration_bound=iteration_bound(method, max_iter),
        stats=make_stats(r.stats),
        wrong_status_counts=wcounts,
        wrong_map=wrong,
        margin_map=m,
        result=r,
    )
