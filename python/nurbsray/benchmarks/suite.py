"""``nurbsray bench``: error against run time, side by side, in one run.

Every method traces the same rays (``camera.rays()``) of the same scenes on
the same machine in one process, so the figures are comparable; absolute
times on a shared 2-core machine are noisy, ratios much less so.

Methods
-------
``prior-map`` (float map), ``prior-map-rgb8`` (the paper's 8-bit map),
``martin`` (Martin et al. 2000), ``bezier-clip`` (Bézier clipping, Nishita
et al. 1990 / Efremov et al. 2005; its Bézier patches and BVH are rebuilt
every run, as Martin's), ``trimesh`` (trimesh + embreex on
tessellations of increasing resolution) and ``mitsuba`` (Mitsuba 3
``ray_intersect`` on the same tessellations).

Error
-----
Position error of each hit against a reference, as a fraction of the
scene's diameter (max, p99, median over pixels where both hit the same
surface), plus the number of wrong-surface pixels and of hit/miss
disagreements. The reference is the closed form (f64) for the exact
shapes and OpenCascade's exact ray/B-rep intersection
(``IntCurvesFace_ShapeIntersector``, f64) for the trimmed CAD part
(``cadpart-step``, ``cadpart-iges``: :mod:`nurbsray.benchmarks.cad_part`
written to STEP and IGES and loaded back; needs cadquery-ocp). For the other
real models both nurbsray methods are run at ``tol_px=1e-10``:
each reports only converged roots (residual <= 1e-10 px, so every hit is a
true intersection to ~1e-12 of the diameter), and the reference keeps, per
pixel, the nearer of the two roots (the first hit along the ray). How often
the two disagree is printed (a bound on how often either misses the first
root), and the reference is cross-checked against OpenCascade's exact
curve/surface intersection (``GeomAPI_IntCS``) on a sample of pixels; the
figures go to ``reference.csv``.

Output (in ``--out``, default ``bench-out/``)
--------------------------------------------
``results.csv``, one row per (scene, method, setting); ``reference.csv``,
one row per scene (the reference, its cross-checks, the number of faces and
the load time per face, ``load_s_per_face``, also printed while running).
``results.csv`` columns:

=================  ==========================================================
scene              scene name
method             method name
setting            the accuracy knob (``tol_px=...`` or ``n=...`` segments)
width, height      image size
rays               number of rays
prep_s             preparation: map build / BVH build / tessellation + BVH
trace_s            tracing: Martin's trace / the prior map's Newton stage
total_s            end to end (wall clock of the whole call, median)
rays_per_s         rays / total_s
err_max, err_p99,  position error / scene diameter over common hits
err_median
wrong_surface      pixels where both hit, on different surfaces, at points more
                   than 1e-6 of the diameter apart (coincident untrimmed
                   faces at the same point count as agreeing)
hit_miss           pixels where exactly one of method and reference hits
mean_iter          mean Newton iterations per ray (nurbsray methods)
runs               number of timed runs (median reported)
=================  ==========================================================

plus ``ratios.csv``: per scene, the prior map and Martin at ``tol_px=1e-7``
timed in turn, ``ratio_pairs`` rounds of one call each (A B, B A, ...:
:func:`interleaved`), so that a burst of load on a shared machine slows
both alike; columns ``scene``, ``pairs``, ``prior_s`` and ``martin_s``
(medians), ``ratio`` (the median of the rounds' Martin / prior-map
ratios), ``ratio_min``, ``ratio_max``; plus ``scaling.csv`` (time against
pixels, surfaces and degree) and the
plots ``pareto_<scene>.png`` (error against time, log-log, one line per
method), ``scaling_pixels.png``, ``scaling_surfaces.png`` and
``iterations.png``.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import math
import os
import statistics
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

__all__ = ["Row", "run", "main"]


@dataclass
class Row:
    """One measured (scene, method, setting)."""

    scene: str
    method: str
    setting: str
    width: int
    height: int
    rays: int
    prep_s: float
    trace_s: float
    total_s: float
    rays_per_s: float
    err_max: float
    err_p99: float
    err_median: float
    wrong_surface: int
    hit_miss: int
    mean_iter: float
    runs: int


# --------------------------------------------------------------------------- progress
class _Progress:
    def __init__(self, total: int, enabled: bool) -> None:
        self._bar = None
        self._n, self._total, self._enabled = 0, total, enabled
        if enabled:
            try:
                from tqdm import tqdm

                self._bar = tqdm(total=total, unit="case", file=sys.stderr, leave=False)
            except ImportError:
                self._bar = None

    def step(self, label: str) -> None:
        self._n += 1
        if self._bar is not None:
            self._bar.set_description(label[:40])
            self._bar.update(1)
        elif self._enabled:
            print(f"[{self._n}/{self._total}] {label}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


# --------------------------------------------------------------------------- scenes
def _scene_factories(quick: bool) -> Dict[str, Callable[[], Any]]:
    import nurbsray
    from nurbsray import shapes

    def shared(name: str) -> Callable[[], Any]:
        def f() -> Any:
            return nurbsray.load(_shared_dir() / name)

        return f

    d: Dict[str, Callable[[], Any]] = {
        "sphere": lambda: nurbsray.Scene([shapes.sphere((0, 0, 0), 1.0)]),
        "duck": nurbsray.scenes.duck,
    }
    if quick:
        return d
    d.update(
        {
            "torus": lambda: nurbsray.Scene([shapes.torus((0, 0, 0), (0, 0, 1), 1.0, 0.35)]),
            "teapot": nurbsray.scenes.teapot,
            "teacup": nurbsray.scenes.teacup,
            "mechpart": shared("rhino_v4_MechPartA.3dm"),
            "humanhead": shared("rhino_v3_HumanHead1.3dm"),
        }
    )
    if importlib.util.find_spec("OCP") is not None:
        # the trimmed CAD part (nurbsray.benchmarks.cad_part), written to STEP and IGES
        d["cadpart-step"] = lambda: nurbsray.load(_cad_part_file(".step"))
        d["cadpart-iges"] = lambda: nurbsray.load(_cad_part_file(".igs"))
    return d


_CAD_DIR: Dict[str, Path] = {}


def _cad_part_file(ext: str) -> Path:
    """The benchmark's CAD part written once per run to a temporary folder."""
    import tempfile

    from . import cad_part

    if "dir" not in _CAD_DIR:
        _CAD_DIR["dir"] = Path(tempfile.mkdtemp(prefix="nurbsray-bench-"))
    path = _CAD_DIR["dir"] / f"cadpart{ext}"
    if not path.is_file():
        cad_part.write(cad_part.issue_part(), path)
    return path


def _cad_reference(ext: str, o: np.ndarray, d: np.ndarray) -> Dict[str, Any]:
    """OpenCascade's exact ray/B-rep intersection (IntCurvesFace_ShapeIntersector) of the rays."""
    from ..io import occ
    from . import cad_part

    t = cad_part.shape_intersect(occ.read_shape(_cad_part_file(ext)), o, d)
    hit = np.isfinite(t)
    pos = np.where(hit[:, None], o + np.where(hit, t, 0.0)[:, None] * d, np.nan)
    return {"hit": hit, "position": pos, "surface": None}


def _shared_dir() -> Path:
    env = os.environ.get("NURBSRAY_SHARED")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for p in [Path.cwd()] + list(here.parents):
        cand = p.parent / "shared" / "scenes"
        if cand.is_dir():
            return cand
    raise FileNotFoundError("shared/scenes not found: set NURBSRAY_SHARED to the folder with the test models")


# --------------------------------------------------------------------------- errors
def _errors(ref: Dict[str, np.ndarray], pos: np.ndarray, surf: Optional[np.ndarray], hit: np.ndarray, diam: float):
    rh = ref["hit"]
    both = rh & hit
    hit_miss = int((rh != hit).sum())
    wrong = 0
    if surf is not None and ref.get("surface") is not None:
        # a different surface at the same point (within 1e-6 of the diameter) is a
        # coincident/overlapping pair of (untrimmed) faces, not an error: such
        # pixels count as common hits; a different surface elsewhere is wrong
        ws = both & (surf != ref["surface"])
        far = np.zeros_like(ws)
        far[ws] = np.linalg.norm(pos[ws] - ref["position"][ws], axis=-1) > 1e-6 * diam
        wrong = int(far.sum())
        both = both & ~far
    if both.any():
        e = np.linalg.norm(pos[both] - ref["position"][both], axis=-1) / diam
        return float(e.max()), float(np.percentile(e, 99)), float(np.median(e)), wrong, hit_miss
    return math.nan, math.nan, math.nan, wrong, hit_miss


def _timed(fn: Callable[[], Any], repeat: int) -> Tuple[Any, float, List[Any]]:
    """``repeat`` timed calls of ``fn`` (:func:`interleaved` with one
    callable): the last output, the median time and every output."""
    outs: List[Any] = []
    times = interleaved([lambda: outs.append(fn())], repeat)[0]
    return outs[-1], statistics.median(times), outs


# --------------------------------------------------------------------------- methods
#: what every timed nurbsray render of the bench asks for
_OUTPUTS = ("t", "surface", "position", "status", "iterations")


def _render_call(scene, camera, method: str, tol_px: float, cold: bool = True) -> Callable[[], Any]:
    """One frame of ``method`` as a callable. ``cold``: a fresh Scene per
    call, so that Martin rebuilds its BVH (the per-scene cache is empty), as
    a single frame costs; the prior map is always built per frame."""
    import nurbsray

    def call():
        sc = nurbsray.Scene(list(scene)) if cold else scene
        return nurbsray.render(sc, camera, method=method, tol_px=tol_px, outputs=_OUTPUTS)

    return call


def _nurbsray_method(scene, camera, method: str, tol_px: float, repeat: int, cold: bool = True):
    """Time one nurbsray method (``cold``: see :func:`_render_call`)."""
    call = _render_call(scene, camera, method, tol_px, cold)
    res, total, outs = _timed(call, repeat)
    tm = [o.timings for o in outs]

    def med(*keys: str) -> float:
        vals = [sum(t.get(k) or 0.0 for k in keys) for t in tm]
        return statistics.median(vals)

    prep = med("map", "build")
    trace = med("newton", "trace")
    hit = res.status == 0
    return res, prep, trace, total, hit


def _mesh_for(scene, n: int):
    m = scene.tessellate(segments=n)
    return m


def _trimesh_method(scene, o, d, n: int, repeat: int):
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    preps, traces, totals = [], [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        m = _mesh_for(scene, n)
        tm = trimesh.Trimesh(m.vertices, m.faces, process=False)
        inter = RayMeshIntersector(tm)
        inter.intersects_first(o[:1], d[:1])  # builds the Embree scene
        t1 = time.perf_counter()
        tri = inter.intersects_first(o, d)
        t2 = time.perf_counter()
        preps.append(t1 - t0)
        traces.append(t2 - t1)
        totals.append(t2 - t0)
    hit = tri >= 0
    # location recomputed in float64 on the hit triangle (plane of the triangle)
    pos = np.full(o.shape, np.nan)
    if hit.any():
        f = m.faces[tri[hit]]
        a, b, c = m.vertices[f[:, 0]], m.vertices[f[:, 1]], m.vertices[f[:, 2]]
        nrm = np.cross(b - a, c - a)
        oo, dd = o[hit], d[hit]
        t = np.einsum("ij,ij->i", a - oo, nrm) / np.einsum("ij,ij->i", dd, nrm)
        pos[hit] = oo + t[:, None] * dd
    surf = np.where(hit, m.surface[np.maximum(tri, 0)], -1)
    return pos, surf, hit, statistics.median(preps), statistics.median(traces), statistics.median(totals)


def _mitsuba_variant():
    import mitsuba as mi

    for v in ("llvm_ad_rgb", "scalar_rgb"):
        if v in mi.variants():
            try:
                mi.set_variant(v)
                return mi, v
            except Exception:  # missing libLLVM
                continue
    raise ImportError("no usable Mitsuba variant (llvm_ad_rgb or scalar_rgb)")


def _mitsuba_method(scene, o, d, n: int, repeat: int):
    mi, variant = _mitsuba_variant()
    import drjit as dr

    preps, traces, totals = [], [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        m = _mesh_for(scene, n)
        mesh = mi.Mesh("m", vertex_count=len(m.vertices), face_count=len(m.faces), has_vertex_normals=False, has_vertex_texcoords=False)
        params = mi.traverse(mesh)
        params["vertex_positions"] = dr.ravel(mi.Point3f(*[m.vertices[:, k].astype(np.float32) for k in range(3)]))
        params["faces"] = dr.ravel(mi.Vector3u(*[m.faces[:, k].astype(np.uint32) for k in range(3)]))
        params.update()
        # robust (watertight) Embree triangle tests, as in nurbsray.validate
        sc = mi.load_dict({"type": "scene", "m": mesh, "embree_use_robust_intersections": True})
        t1 = time.perf_counter()
        ray = mi.Ray3f(mi.Point3f(*[o[:, k].astype(np.float32) for k in range(3)]), mi.Vector3f(*[d[:, k].astype(np.float32) for k in range(3)]))
        si = sc.ray_intersect(ray)
        tt = np.array(si.t, dtype=np.float64)
        prim = np.array(si.prim_index, dtype=np.int64)
        valid = np.array(si.is_valid(), dtype=bool)
        t2 = time.perf_counter()
        preps.append(t1 - t0)
        traces.append(t2 - t1)
        totals.append(t2 - t0)
    hit = valid & np.isfinite(tt)
    pos = np.where(hit[:, None], o + np.where(hit, tt, 0)[:, None] * d, np.nan)
    surf = np.where(hit, m.surface[np.clip(prim, 0, len(m.surface) - 1)], -1)
    return pos, surf, hit, statistics.median(preps), statistics.median(traces), statistics.median(totals), variant


# --------------------------------------------------------------------------- reference
def _reference(name: str, scene, camera, o, d) -> Tuple[Dict[str, Any], str]:
    """Reference hits: closed form for exact shapes; otherwise the nearer of
    the converged prior-map and Martin hits at tol_px=1e-10."""
    import nurbsray
    from nurbsray import analytic

    if name.startswith("cadpart-"):
        ref = _cad_reference(".step" if name.endswith("step") else ".igs", o, d)
        return ref, "OpenCascade IntCurvesFace_ShapeIntersector (exact, f64)"
    if len(scene) == 1 and getattr(scene[0], "analytic", None) is not None:
        r = analytic.intersect(scene[0].analytic, o, d)
        return {"hit": r["hit"], "position": r["position"], "surface": np.where(r["hit"], 0, -1)}, "closed form (f64)"
    out = ("t", "surface", "position", "status")
    pm = nurbsray.render(scene, camera, method="prior-map", tol_px=1e-10, max_iter=64, outputs=out)
    mt = nurbsray.render(scene, camera, method="martin", tol_px=1e-10, max_iter=64, outputs=out)
    # Both methods report only converged roots (residual <= 1e-10 px), so each
    # hit is a true intersection; the first hit along the ray is the nearer one.
    # Where they disagree, the nearer root is kept.
    tp, tmr = pm.t.reshape(-1), mt.t.reshape(-1)
    use_m = tmr < tp
    pos = np.where(use_m[:, None], mt.position.reshape(-1, 3), pm.position.reshape(-1, 3))
    surf = np.where(use_m, mt.surface.reshape(-1), pm.surface.reshape(-1))
    hit = np.isfinite(np.minimum(tp, tmr))
    # a pixel disagrees if one method hits and the other misses, or if both
    # hit at depths apart by more than 1e-6 of the diameter (no inf - inf)
    both = np.isfinite(tp) & np.isfinite(tmr)
    dz = np.zeros_like(tp)
    dz[both] = tp[both] - tmr[both]
    differ = (np.isfinite(tp) != np.isfinite(tmr)) | (np.abs(dz) > 1e-6 * float(scene.diameter))
    ref = {"hit": hit, "position": pos, "surface": surf,
           "disagree": int(differ.sum()),
           "martin_nearer": int((tmr < tp - 1e-6 * float(scene.diameter)).sum()),
           "prior_nearer": int((tp < tmr - 1e-6 * float(scene.diameter)).sum())}
    return ref, "nearer of prior-map and Martin at tol_px=1e-10"


def _occ_crosscheck(scene, ref, o, d, n_sample: int = 40, seed: int = 0) -> Tuple[float, int]:
    """Max distance (scene units) between reference hits and OpenCascade's
    exact line/surface intersection (GeomAPI_IntCS) on sampled hit pixels,
    and how many samples OCP confirmed."""
    try:
        from OCP.Geom import Geom_Line
        from OCP.GeomAPI import GeomAPI_IntCS
        from OCP.gp import gp_Dir, gp_Lin, gp_Pnt

        from nurbsray.io.occ import bspline_from_surface
    except ImportError:
        return math.nan, 0
    from nurbsray import TrimmedSurface
    idx = np.flatnonzero(ref["hit"])
    if len(idx) == 0:
        return math.nan, 0
    rng = np.random.default_rng(seed)
    idx = rng.choice(idx, size=min(n_sample, len(idx)), replace=False)
    cache: Dict[int, Any] = {}

    def occ_surface(k: int):
        if k not in cache:
            try:
                cache[k] = bspline_from_surface(scene[k])
            except Exception:  # OCCT refuses some knot layouts (e.g. unclamped): not cross-checked
                cache[k] = None
        return cache[k]

    worst, confirmed = 0.0, 0
    for i in idx:
        g = occ_surface(int(ref["surface"][i]))
        if g is None:
            continue
        line = Geom_Line(gp_Lin(gp_Pnt(*map(float, o[i])), gp_Dir(*map(float, d[i]))))
        inter = GeomAPI_IntCS(line, g)
        if not inter.IsDone() or inter.NbPoints() == 0:
            continue
        best = None
        face = scene[int(ref["surface"][i])]
        for k in range(1, inter.NbPoints() + 1):
            pnt = inter.Point(k)
            x = np.array([pnt.X(), pnt.Y(), pnt.Z()])
            t = float(np.dot(x - o[i], d[i]))
            # IntCS intersects the untrimmed surface: on a trimmed face only a
            # point of the kept region is a hit (classified by the face's own
            # trim loops, which tests/io/test_trims.py checks against
            # OpenCascade's BRepClass_FaceClassifier)
            if isinstance(face, TrimmedSurface):
                u, v, _ = inter.Parameters(k)
                if not bool(face.contains(u, v)):
                    continue
            if t > 0 and (best is None or t < best[0]):
                best = (t, x)
        if best is None:
            continue
        confirmed += 1
        worst = max(worst, float(np.linalg.norm(best[1] - ref["position"][i])))
    return worst, confirmed


# --------------------------------------------------------------------------- the run
@dataclass
class Config:
    """What one ``run`` measures."""

    quick: bool = False
    size: int = 512
    repeat: int = 3
    tols: Sequence[float] = (1e-1, 1e-2, 1e-4, 1e-7, 1e-10)
    rgb8_tols: Sequence[float] = (1e-4, 1e-7)
    mesh_n: Sequence[int] = (4, 8, 16, 32, 64, 128, 256, 512)
    scenes: Optional[Sequence[str]] = None
    scaling: bool = True
    meshes: bool = True
    #: largest tessellation traced (triangles); finer meshes are not built
    max_triangles: int = 6_000_000
    #: rounds of the interleaved prior-map / Martin timing (``ratios.csv``)
    ratio_pairs: int = 7

    @classmethod
    def quick_config(cls) -> "Config":
        return cls(quick=True, size=128, repeat=1, tols=(1e-2, 1e-7), rgb8_tols=(1e-7,), mesh_n=(8, 32), scaling=True,
                   ratio_pairs=2)


def run(config: Config, out: Path, progress: bool = True) -> List[Row]:
    """Run the benchmark; write CSV files and plots into ``out``; return the rows."""
    import nurbsray

    out.mkdir(parents=True, exist_ok=True)
    factories = _scene_factories(config.quick)
    names = list(config.scenes) if config.scenes else list(factories)
    unknown = [n for n in names if n not in factories]
    if unknown:
        raise ValueError(f"scenes: unknown {unknown}; choose from {sorted(factories)}")
    per_scene = (len(config.tols) * 3 + len(config.rgb8_tols) + 2 + (2 * len(config.mesh_n) if config.meshes else 0)
                 + (1 if config.ratio_pairs > 0 else 0))
    bar = _Progress(len(names) * per_scene, progress)
    rows: List[Row] = []
    refs: List[Dict[str, Any]] = []
    ratios: List[Dict[str, Any]] = []
    hists: Dict[str, List[int]] = {}
    W = H = config.size
    for name in names:
        t_load = time.perf_counter()
        scene = factories[name]()
        t_load = time.perf_counter() - t_load
        print(f"{name}: loaded {len(scene)} faces in {t_load:.3f} s ({1e3 * t_load / max(len(scene), 1):.1f} ms per face)",
              file=sys.stderr)
        camera = scene.default_camera(W, H)
        o, d = camera.rays()
        o, d = o.reshape(-1, 3), d.reshape(-1, 3)
        diam = float(scene.diameter)
        ref, how = _reference(name, scene, camera, o, d)
        bar.step(f"{name}: reference")
        # cross-checks of the reference (real models only)
        if how.startswith("nearer"):
            occ_err, occ_n = _occ_crosscheck(scene, ref, o, d)
            refs.append({"scene": name, "reference": how, "disagree": ref["disagree"],
                         "martin_nearer": ref["martin_nearer"], "prior_nearer": ref["prior_nearer"],
                         "occ_err_max": occ_err / diam if occ_n else math.nan, "occ_samples": occ_n,
                         "faces": len(scene), "load_s_per_face": t_load / max(len(scene), 1)})
        else:
            refs.append({"scene": name, "reference": how, "disagree": 0, "martin_nearer": 0, "prior_nearer": 0,
                         "occ_err_max": math.nan, "occ_samples": 0,
                         "faces": len(scene), "load_s_per_face": t_load / max(len(scene), 1)})
        methods: List[Tuple[str, float]] = [("prior-map", t) for t in config.tols]
        methods += [("prior-map-rgb8", t) for t in config.rgb8_tols]
        methods += [("martin", t) for t in config.tols]
        methods += [("martin (warm BVH)", 1e-7)]
        methods += [("bezier-clip", t) for t in config.tols]
        for method, tol in methods:
            warm = method.startswith("martin (warm")
            res, prep, trace, total, hit = _nurbsray_method(scene, camera, "martin" if warm else method, tol,
                                                            config.repeat, cold=not warm)
            e = _errors(ref, res.position.reshape(-1, 3), res.surface.reshape(-1), hit.reshape(-1), diam)
            rows.append(Row(name, method, f"tol_px={tol:g}", W, H, W * H, prep, trace, total, W * H / total,
                            *e, float(res.stats.get("mean_iterations", math.nan)), config.repeat))
            if tol == 1e-7:
                hists[f"{name}/{method}"] = list(res.stats.get("iteration_histogram", []))
            bar.step(f"{name}: {method} {tol:g}")
        if config.ratio_pairs > 0:
            ratios.append(_interleaved_ratio(name, scene, camera, config.ratio_pairs))
            bar.step(f"{name}: interleaved prior-map / Martin")
        if config.meshes:
            spans = sum(len(np.unique(sf.knots[0])) * len(np.unique(sf.knots[1])) for sf in scene)
            for n in config.mesh_n:
                if 2 * spans * n * n > config.max_triangles:
                    print(f"{name}: mesh curves end before n={n} (~{2 * spans * n * n:.1e} triangles > "
                          f"{config.max_triangles:.0e}, the memory budget of this run)", file=sys.stderr)
                    for _ in range(2):
                        bar.step(f"{name}: n={n} over budget")
                    continue
                for kind in ("trimesh", "mitsuba"):
                    try:
                        if kind == "trimesh":
                            pos, surf, hit, prep, trace, total = _trimesh_method(scene, o, d, n, config.repeat)
                            label = kind
                        else:
                            pos, surf, hit, prep, trace, total, variant = _mitsuba_method(scene, o, d, n, config.repeat)
                            label = f"mitsuba[{variant}]"
                    except ImportError as exc:
                        print(f"skipping {kind}: {exc}", file=sys.stderr)
                        bar.step(f"{name}: {kind} n={n} (unavailable)")
                        continue
                    e = _errors(ref, pos, surf, hit, diam)
                    rows.append(Row(name, label, f"n={n}", W, H, W * H, prep, trace, total, W * H / total, *e,
                                    math.nan, config.repeat))
                    bar.step(f"{name}: {kind} n={n}")
    bar.close()
    _write_csv(out / "results.csv", [asdict(r) for r in rows])
    _write_csv(out / "reference.csv", refs)
    _write_csv(out / "ratios.csv", ratios)
    if not ratios:
        # no interleaved timing in this run: no file from an earlier one
        (out / "ratios.csv").unlink(missing_ok=True)
    scaling = _scaling(config) if config.scaling else []
    if scaling:
        _write_csv(out / "scaling.csv", scaling)
    _plots(rows, scaling, hists, out)
    _print_tables(rows, refs)
    _targets(rows)
    _print_ratios(ratios)
    _scaling_growth(scaling)
    return rows


def interleaved(fns: Sequence[Callable[[], Any]], rounds: int,
                clock: Callable[[], float] = time.perf_counter) -> List[List[float]]:
    """Time the callables ``fns`` in turn, ``rounds`` times, the order
    reversed every other round (A B, B A, A B, ...).

    Parameters
    ----------
    fns : sequence of callables
        What to time, each called once per round.
    rounds : int
        Number of rounds (at least 1).
    clock : callable, optional
        The clock (seconds), ``time.perf_counter`` by default.

    Returns
    -------
    list of list of float
        Per callable (in the order of ``fns``), its time in each round.

    Raises
    ------
    ValueError
        If ``rounds`` is below 1.

    Notes
    -----
    On a shared machine a burst of load then falls on neighbouring calls
    of every callable alike, and the reversal keeps any advantage of
    going first or second (caches, the allocator) from always falling on
    the same one. A call's return value is dropped after its clock has
    stopped, so freeing its output is not timed.
    """
    if rounds < 1:
        raise ValueError(f"rounds: must be at least 1, got {rounds}")
    times: List[List[float]] = [[] for _ in fns]
    for r in range(rounds):
        order = range(len(fns)) if r % 2 == 0 else reversed(range(len(fns)))
        for k in order:
            t0 = clock()
            out = fns[k]()
            times[k].append(clock() - t0)
            del out
    return times


def _interleaved_ratio(name: str, scene, camera, pairs: int) -> Dict[str, Any]:
    """Prior map and (cold) Martin at ``tol_px=1e-7``, timed in turn (``ratios.csv``)."""
    # the prior map on the scene as given (a full frame keeps nothing per
    # scene: a fresh Scene measured the same to 1 %), Martin cold (its BVH
    # rebuilt every call, as one frame costs)
    prior = _render_call(scene, camera, "prior-map", 1e-7, cold=False)
    martin = _render_call(scene, camera, "martin", 1e-7)
    prior()  # one untimed call of each first (thread pool, caches)
    martin()
    tp, tm = interleaved([prior, martin], pairs)
    r = [b / a for a, b in zip(tp, tm)]
    return {"scene": name, "pairs": pairs, "prior_s": statistics.median(tp), "martin_s": statistics.median(tm),
            "ratio": statistics.median(r), "ratio_min": min(r), "ratio_max": max(r)}


def _print_ratios(ratios: List[Dict[str, Any]]) -> None:
    if not ratios:
        return
    print(f"\n== Martin / prior-map at tol_px=1e-7, timed in turn ({ratios[0]['pairs']} rounds; median, min-max)")
    for r in ratios:
        print(f"{r['scene']:<14}{r['prior_s']:9.4f} s {r['martin_s']:9.4f} s  ratio {r['ratio']:5.2f}x "
              f"({r['ratio_min']:.2f}-{r['ratio_max']:.2f})")


def _write_csv(path: Path, rows: List[Dict[str, Any]]) -> None:
    if not rows:
        return
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


# --------------------------------------------------------------------------- scaling
def _grid_scene(n_surf: int, degree: int = 3):
    """``n_surf`` small bicubic (or degree-``degree``) height-field patches tiling a square."""
    import nurbsray

    k = int(math.ceil(math.sqrt(n_surf)))
    m = degree + 1
    rng = np.random.default_rng(n_surf * 31 + degree)
    surfs = []
    knots = np.r_[np.zeros(m), np.ones(m)]
    for idx in range(n_surf):
        i, j = divmod(idx, k)
        x = (i + np.linspace(0, 1, m)) / k
        y = (j + np.linspace(0, 1, m)) / k
        X, Y = np.meshgrid(x, y, indexing="ij")
        Z = 0.05 * np.sin(6 * X) * np.cos(5 * Y) + 0.002 * rng.standard_normal(X.shape)
        surfs.append(nurbsray.Surface(np.stack([X, Y, Z], -1), knots, knots, degree, degree))
    return nurbsray.Scene(surfs)


def _scaling(config: Config) -> List[Dict[str, Any]]:
    import nurbsray

    out: List[Dict[str, Any]] = []
    sizes = (64, 128, 256) if config.quick else (256, 512, 1024, 2048)
    counts = (10, 100, 1000) if config.quick else (10, 100, 1000, 10000)
    duck = nurbsray.scenes.duck()
    for method in ("prior-map", "martin", "bezier-clip"):
        for s in sizes:
            cam = duck.default_camera(s, s)
            _, tot, _ = _timed(lambda: nurbsray.render(nurbsray.Scene(list(duck)), cam, method=method, tol_px=1e-7, outputs=("t",)), config.repeat)
            out.append({"series": "pixels", "method": method, "x": s * s, "total_s": tot})
        for n in counts:
            sc = _grid_scene(n)
            cam = sc.default_camera(256 if config.quick else 512, 256 if config.quick else 512)
            _, tot, _ = _timed(lambda: nurbsray.render(nurbsray.Scene(list(sc)), cam, method=method, tol_px=1e-7, outputs=("t",)), config.repeat)
            out.append({"series": "surfaces", "method": method, "x": n, "total_s": tot})
        for deg in (3, 7):
            sc = _grid_scene(16, degree=deg)
            cam = sc.default_camera(256 if config.quick else 512, 256 if config.quick else 512)
            _, tot, _ = _timed(lambda: nurbsray.render(nurbsray.Scene(list(sc)), cam, method=method, tol_px=1e-7, outputs=("t",)), config.repeat)
            out.append({"series": "degree", "method": method, "x": deg, "total_s": tot})
    return out


# --------------------------------------------------------------------------- report
def _print_tables(rows: List[Row], refs: List[Dict[str, Any]]) -> None:
    scenes = list(dict.fromkeys(r.scene for r in rows))
    hdr = f"{'method':<22}{'setting':<14}{'prep s':>9}{'trace s':>9}{'total s':>9}{'Mray/s':>8}{'err max':>10}{'err p99':>10}{'err med':>10}{'wrong':>7}{'hit/miss':>9}{'iters':>7}"
    for sc in scenes:
        ref = next((x for x in refs if x["scene"] == sc), {})
        print(f"\n== {sc}  (reference: {ref.get('reference')}; errors are fractions of the scene diameter)")
        if ref.get("reference", "").startswith("nearer"):
            print(f"   reference: the two methods disagree at {ref['disagree']} pixels (Martin nearer {ref['martin_nearer']}, "
                  f"prior-map nearer {ref['prior_nearer']}); OpenCascade IntCS vs reference: max {ref['occ_err_max']:.2e} "
                  f"of the diameter on {ref['occ_samples']} sampled pixels")
        print(hdr)
        for r in rows:
            if r.scene != sc:
                continue
            print(f"{r.method:<22}{r.setting:<14}{r.prep_s:9.4f}{r.trace_s:9.4f}{r.total_s:9.4f}{r.rays_per_s / 1e6:8.2f}"
                  f"{r.err_max:10.2e}{r.err_p99:10.2e}{r.err_median:10.2e}{r.wrong_surface:7d}{r.hit_miss:9d}{r.mean_iter:7.2f}")
    # the paper's Table 2 (times) and Table 3 (percentage), at tol_px = 1e-7,
    # with Bézier clipping (the paper's other family) beside them
    print("\n== Table 2/3 (paper layout): proposed (prior-map) vs Martin vs Bézier clipping at tol_px=1e-7, "
          "end-to-end seconds (and max error / diameter)")
    print(f"{'scene':<14}{'proposed':>10}{'Martin':>10}{'clipping':>10}{'faster by':>11}{'vs clip':>9}"
          f"{'err prop':>10}{'err Mart':>10}{'err clip':>10}")
    for sc in scenes:
        p = next((r for r in rows if r.scene == sc and r.method == "prior-map" and r.setting == "tol_px=1e-07"), None)
        m = next((r for r in rows if r.scene == sc and r.method == "martin" and r.setting == "tol_px=1e-07"), None)
        c = next((r for r in rows if r.scene == sc and r.method == "bezier-clip" and r.setting == "tol_px=1e-07"), None)
        if p and m:
            line = f"{sc:<14}{p.total_s:10.4f}{m.total_s:10.4f}"
            line += f"{c.total_s:10.4f}" if c else f"{'-':>10}"
            line += f"{100 * (m.total_s - p.total_s) / m.total_s:10.1f}%"
            line += f"{100 * (c.total_s - p.total_s) / c.total_s:8.1f}%" if c else f"{'-':>9}"
            line += f"{p.err_max:10.1e}{m.err_max:10.1e}" + (f"{c.err_max:10.1e}" if c else "")
            print(line)


def _scaling_growth(scaling: List[Dict[str, Any]]) -> None:
    """Print how time per pixel grows from the fewest to the most surfaces
    (the same image size, so the ratio of total times)."""
    for method in ("prior-map", "martin"):
        s = sorted((r for r in scaling if r["series"] == "surfaces" and r["method"] == method), key=lambda r: r["x"])
        if len(s) >= 2:
            print(f"   {method}: time per pixel from {s[0]['x']} to {s[-1]['x']} surfaces grows "
                  f"{s[-1]['total_s'] / s[0]['total_s']:.2f}x ({s[0]['total_s']:.4f} s to {s[-1]['total_s']:.4f} s)")


def _targets(rows: List[Row]) -> None:
    """The issue's targets: prior-map vs Martin at equal accuracy, and prior-map
    vs the coarsest mesh reaching a max error of 1e-5 of the diameter."""
    print("\n== Targets (end-to-end seconds)")
    for sc in dict.fromkeys(r.scene for r in rows):
        p = next((r for r in rows if r.scene == sc and r.method == "prior-map" and r.setting == "tol_px=1e-07"), None)
        m = next((r for r in rows if r.scene == sc and r.method == "martin" and r.setting == "tol_px=1e-07"), None)
        line = f"{sc:<10}"
        if p and m:
            line += f" Martin/prior-map time ratio {m.total_s / p.total_s:5.2f}x;"
        for attr, label in (("err_max", "max"), ("err_p99", "p99")):
            good = [r for r in rows if r.scene == sc and r.method.startswith(("trimesh", "mitsuba"))
                    and getattr(r, attr) <= 1e-5]
            for kind in ("trimesh", "mitsuba"):
                k = sorted((r for r in good if r.method.startswith(kind)), key=lambda r: int(r.setting[2:]))
                if not k:
                    line += f" {kind} {label}<=1e-5: never (curve ends);"
                elif p:
                    line += (f" {kind} {label}<=1e-5 at n={k[0].setting[2:]}: {k[0].total_s:.3f}s"
                             f" = {k[0].total_s / p.total_s:.1f}x prior-map;")
        print(line)


def _plots(rows: List[Row], scaling: List[Dict[str, Any]], hists: Dict[str, List[int]], out: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plots (pip install nurbsray[bench])", file=sys.stderr)
        return
    for sc in dict.fromkeys(r.scene for r in rows):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharex=True)
        for ax, attr, label in ((axes[0], "err_max", "max"), (axes[1], "err_p99", "99th percentile")):
            for method in dict.fromkeys(r.method for r in rows if r.scene == sc):
                # in the order measured (accuracy knob from coarse to fine); a zero error is
                # the reference itself and cannot be drawn on a log axis
                pts = [(r.total_s, getattr(r, attr)) for r in rows if r.scene == sc and r.method == method
                       and np.isfinite(getattr(r, attr)) and getattr(r, attr) > 0]
                if not pts:
                    continue
                ax.loglog(*zip(*pts), marker="o", label=method)
                ax.annotate("end", pts[-1], fontsize=7, alpha=0.6)
            ax.set_xlabel("end-to-end time (s)")
            ax.set_ylabel(f"{label} position error / scene diameter")
            ax.grid(True, which="both", alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.suptitle(f"{sc}: error against run time (each curve ends at its finest setting)")
        fig.tight_layout()
        fig.savefig(out / f"pareto_{sc}.png", dpi=100)
        plt.close(fig)
    for series, xlabel in (("pixels", "pixels"), ("surfaces", "surfaces")):
        pts = [s for s in scaling if s["series"] == series]
        if not pts:
            continue
        fig, ax = plt.subplots(figsize=(5.5, 4))
        for method in dict.fromkeys(p["method"] for p in pts):
            xs = [(p["x"], p["total_s"]) for p in pts if p["method"] == method]
            ax.loglog(*zip(*xs), marker="o", label=method)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("end-to-end time (s)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / f"scaling_{series}.png", dpi=110)
        plt.close(fig)
    if hists:
        fig, ax = plt.subplots(figsize=(6, 4))
        for k, h in hists.items():
            if sum(h):
                ax.plot(range(len(h)), np.asarray(h) / sum(h), marker=".", label=k)
        ax.set_xlabel("Newton iterations per ray")
        ax.set_ylabel("fraction of rays")
        ax.set_yscale("log")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "iterations.png", dpi=110)
        plt.close(fig)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``nurbsray bench`` and ``python -m nurbsray.benchmarks.suite``."""
    ap = argparse.ArgumentParser(prog="nurbsray bench", description="error against run time for every method, in one run")
    add_arguments(ap)
    return run_from_args(ap.parse_args(argv))


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """Add the bench options to an argument parser (used by the CLI)."""
    ap.add_argument("--quick", action="store_true", help="reduced set, under 2 minutes")
    ap.add_argument("--out", default="bench-out", help="output folder (CSV and plots)")
    ap.add_argument("--size", type=int, default=None, help="image size (default 512, quick 128)")
    ap.add_argument("--repeat", type=int, default=None, help="timed runs per case (median reported)")
    ap.add_argument("--scenes", nargs="+", default=None, help="subset of scenes")
    ap.add_argument("--no-meshes", action="store_true", help="skip trimesh and Mitsuba")
    ap.add_argument("--no-scaling", action="store_true", help="skip the scaling series")
    ap.add_argument("--no-progress", action="store_true")


def run_from_args(a: argparse.Namespace) -> int:
    """Run with parsed arguments (see :func:`add_arguments`)."""
    cfg = Config.quick_config() if a.quick else Config()
    if a.size:
        cfg.size = a.size
    if a.repeat:
        cfg.repeat = a.repeat
    cfg.scenes = a.scenes
    cfg.meshes = not a.no_meshes
    cfg.scaling = not a.no_scaling
    t0 = time.perf_counter()
    run(cfg, Path(a.out), progress=not a.no_progress)
    print(f"\nwrote {a.out}/results.csv and plots; {time.perf_counter() - t0:.1f} s in all "
          f"({cfg.repeat} timed run(s) per case, median reported; machine: {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
