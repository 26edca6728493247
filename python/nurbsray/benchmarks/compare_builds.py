"""Bitwise comparison of two builds of nurbsray on a fixed set of scenes.

A refactoring that claims to keep every output identical is checked with
this script: run ``dump`` under the previous build and under the new one,
then ``compare`` the two files. It uses the public API only (``render``,
``intersect``, ``prior_map``, ``shapes``, ``scenes``, ``stress``), so it
runs unchanged against either build.

Usage::

    python -m nurbsray.benchmarks.compare_builds dump OUT.npz [--size N]
    python -m nurbsray.benchmarks.compare_builds compare OLD.npz NEW.npz
    python -m nurbsray.benchmarks.compare_builds ab --python-a PY [--path-a DIR]
        --python-b PY [--path-b DIR] [--rounds 5] [--size 512]

(or run this file by path with the old build's interpreter). ``compare``
prints one line per array that differs and exits 1 if any does; equality
is bitwise (NaN payloads included), never within a tolerance.

``ab`` times the two builds interleaved in one run (A B, then B A, ...,
each timing in a fresh process with ``PYTHONPATH`` set to the build's
package folder, if given): the median end-to-end render time per scene and
method, and the ratio B / A. Absolute times on a shared machine are noisy
(about 20 %); the ratio of interleaved medians is the figure to read.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Dict, Iterator, List, Tuple

import numpy as np

ALL_OUTPUTS = ("t", "surface", "uv", "position", "normal", "iterations", "status", "residual")


def _scenes(size: int) -> Iterator[Tuple[str, object, object]]:
    import nurbsray
    from nurbsray import Camera, Scene, shapes

    yield "sphere", Scene([shapes.sphere((0.0, 0.0, 0.0), 1.0)]), Camera.look_at(
        (0.3, -3.0, 1.2), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 40.0, size, size
    )
    yield "torus_ortho", Scene([shapes.torus((0.0, 0.0, 0.0), (0.2, 0.1, 1.0), 1.0, 0.35)]), Camera.orthographic(
        (0.5, -3.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 3.2, size, size - 7
    )
    yield "sphere_torus", Scene(
        [shapes.sphere((0.8, 0.0, 0.0), 0.6), shapes.torus((-0.5, 0.2, 0.0), (0.0, 0.3, 1.0), 0.8, 0.25)]
    ), Camera.look_at((0.0, -4.0, 1.5), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 45.0, size + 5, size)
    for name in ("duck", "teapot", "teacup", "teaspoon"):
        sc = getattr(nurbsray.scenes, name)()
        yield name, sc, sc.default_camera(size, size)


def _stress(size: int) -> Iterator[Tuple[str, object, object]]:
    from nurbsray import stress

    for case in stress.cases(size=size):
        yield "stress/" + case.name, case.scene, case.camera


def _rays(scene: object, n: int, seed: int) -> Tuple[np.ndarray, np.ndarray]:
    lo, hi = scene.bounds  # type: ignore[attr-defined]
    rng = np.random.default_rng(seed)
    c = 0.5 * (lo + hi)
    r = 0.5 * float(np.linalg.norm(hi - lo)) + 1e-12
    o = c + rng.normal(size=(n, 3)) * 2.0 * r
    target = lo + rng.random((n, 3)) * (hi - lo)
    return o, target - o


def collect(size: int = 48, with_stress: bool = True) -> Dict[str, np.ndarray]:
    """Every output array of every method on the fixed scenes, by key."""
    import nurbsray

    out: Dict[str, np.ndarray] = {}

    def put(prefix: str, res: object) -> None:
        for k in ALL_OUTPUTS:
            a = getattr(res, k, None)
            if a is not None:
                out[f"{prefix}/{k}"] = np.asarray(a)

    items: List[Tuple[str, object, object]] = list(_scenes(size))
    if with_stress:
        items += list(_stress(size))
    for name, scene, camera in items:
        # the 8-bit map numbers at most 254 surfaces (stress/silhouette/spheres_300 has more)
        methods = ["prior-map", "martin"] + (["prior-map-rgb8"] if len(scene) <= 254 else [])  # type: ignore[arg-type]
        if "bezier-clip" in importlib.import_module("nurbsray.render").METHODS:  # builds before issue 17 lack it
            methods.append("bezier-clip")
        for method in methods:
            put(f"{name}/{method}", nurbsray.render(scene, camera, method=method, outputs=ALL_OUTPUTS))
        if not name.startswith("stress/"):
            put(f"{name}/prior-map/newton2x2", _render_2x2(nurbsray, scene, camera))
            put(f"{name}/prior-map/tol1e-3", nurbsray.render(scene, camera, tol_px=1e-3, max_iter=5, outputs=ALL_OUTPUTS))
            pm = nurbsray.prior_map(scene, camera)
            for k in ("surface", "uv0", "depth", "surface_layers", "uv0_layers", "depth_layers"):
                out[f"{name}/prior_map/{k}"] = np.asarray(_get(pm, k))
            out[f"{name}/prior_map/rgb8"] = np.asarray(_rgb8(nurbsray.prior_map(scene, camera, encoding="rgb8")))
            o, d = _rays(scene, 2000, seed=len(name))
            put(f"{name}/intersect", nurbsray.intersect(scene, o, d, outputs=ALL_OUTPUTS))
    return out


def _render_2x2(nurbsray: object, scene: object, camera: object) -> object:
    """The 2x2 variant, by whichever keyword the build has (``solver=``, or ``refine=`` before it)."""
    import inspect

    render = nurbsray.render  # type: ignore[attr-defined]
    kw = "solver" if "solver" in inspect.signature(render).parameters else "refine"
    return render(scene, camera, outputs=ALL_OUTPUTS, **{kw: "newton2x2"})


def _get(pm: object, k: str) -> object:
    return pm[k] if isinstance(pm, dict) else getattr(pm, k)


def _rgb8(img: object) -> object:
    return img if isinstance(img, np.ndarray) else getattr(img, "rgb8", getattr(img, "image", img))


def compare(old: Dict[str, np.ndarray], new: Dict[str, np.ndarray]) -> List[str]:
    """Lines naming every key whose arrays are not bitwise equal."""
    bad = []
    for k in sorted(set(old) | set(new)):
        if k not in old or k not in new:
            bad.append(f"{k}: only in {'old' if k in old else 'new'}")
            continue
        a, b = old[k], new[k]
        if a.shape != b.shape or a.dtype != b.dtype:
            bad.append(f"{k}: shape/dtype {a.shape} {a.dtype} vs {b.shape} {b.dtype}")
        elif a.tobytes() != b.tobytes():
            # an element differs if any of its bytes does
            n = int(np.count_nonzero((a.view(np.uint8).reshape(a.size, -1) != b.view(np.uint8).reshape(b.size, -1)).any(axis=1)))
            bad.append(f"{k}: {n} of {a.size} elements differ")
    return bad


TIMED = ("sphere", "torus_ortho", "duck", "teapot", "teacup")


def time_once(size: int) -> Dict[str, float]:
    """Seconds of one end-to-end render per timed scene and method (default outputs)."""
    import time

    import nurbsray

    out: Dict[str, float] = {}
    for name, scene, camera in _scenes(size):
        if name not in TIMED:
            continue
        for method in ("prior-map", "martin"):
            nurbsray.render(scene, camera, method=method)  # warm-up (page faults, pool start)
            t0 = time.perf_counter()
            nurbsray.render(scene, camera, method=method)
            out[f"{name}/{method}"] = time.perf_counter() - t0
        # Martin with its refinement and BVH build (a new Scene has no cached BVH)
        fresh = nurbsray.Scene(list(scene))  # type: ignore[call-overload]
        t0 = time.perf_counter()
        nurbsray.render(fresh, camera, method="martin")
        out[f"{name}/martin-cold"] = time.perf_counter() - t0
    return out


def ab(py_a: str, path_a: str, py_b: str, path_b: str, rounds: int, size: int) -> List[str]:
    """Interleaved A/B timing of two builds; lines of a table (median seconds, B / A)."""
    import json
    import os
    import statistics
    import subprocess

    runs: Dict[str, Dict[str, List[float]]] = {"A": {}, "B": {}}
    sides = {"A": (py_a, path_a), "B": (py_b, path_b)}
    for r in range(rounds):
        for side in ("AB" if r % 2 == 0 else "BA"):
            py, path = sides[side]
            env = dict(os.environ)
            env.pop("PYTHONPATH", None)
            if path:
                env["PYTHONPATH"] = path
            res = subprocess.run(
                [py, os.path.abspath(__file__), "time", "--size", str(size)],
                env=env, check=True, capture_output=True, text=True, cwd="/",
            )
            for k, v in json.loads(res.stdout.strip().splitlines()[-1]).items():
                runs[side].setdefault(k, []).append(v)
    lines = [f"{'scene/method':28s} {'A (s)':>9s} {'B (s)':>9s} {'B / A':>7s}"]
    for k in runs["A"]:
        a = statistics.median(runs["A"][k])
        b = statistics.median(runs["B"][k])
        lines.append(f"{k:28s} {a:9.4f} {b:9.4f} {b / a:7.3f}")
    return lines


def main(argv: List[str] | None = None) -> int:
    """Command line: ``dump`` or ``compare`` (see the module doc)."""
    p = argparse.ArgumentParser(prog="compare_builds", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump")
    d.add_argument("out")
    d.add_argument("--size", type=int, default=48)
    d.add_argument("--no-stress", action="store_true")
    c = sub.add_parser("compare")
    c.add_argument("old")
    c.add_argument("new")
    t = sub.add_parser("time")
    t.add_argument("--size", type=int, default=512)
    x = sub.add_parser("ab")
    x.add_argument("--python-a", required=True)
    x.add_argument("--path-a", default="")
    x.add_argument("--python-b", required=True)
    x.add_argument("--path-b", default="")
    x.add_argument("--rounds", type=int, default=5)
    x.add_argument("--size", type=int, default=512)
    a = p.parse_args(argv)
    if a.cmd == "time":
        import json

        print(json.dumps(time_once(a.size)))
        return 0
    if a.cmd == "ab":
        for line in ab(a.python_a, a.path_a, a.python_b, a.path_b, a.rounds, a.size):
            print(line)
        return 0
    if a.cmd == "dump":
        arrays = collect(a.size, not a.no_stress)
        np.savez_compressed(a.out, **arrays)
        print(f"{len(arrays)} arrays written to {a.out}")
        return 0
    old, new = dict(np.load(a.old)), dict(np.load(a.new))
    bad = compare(old, new)
    for line in bad:
        print(line)
    print(f"{len(old)} arrays compared: {len(bad)} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
