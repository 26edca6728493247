"""What trimming costs, and what it looks like.

Renders trimmed models and the same surfaces untrimmed (the same camera,
interleaved, medians), prints the time ratio per method, and writes a
picture of each trimmed model beside its untrimmed rendering::

    python -m nurbsray.benchmarks.trim_bench [--size 512] [--repeat 7] [--out notebooks/figures]

Models: the CAD part of the trimming tests (a filleted box with a hole and
a revolved free-form face, built with cadquery-ocp and read back from STEP)
and openNURBS' MechPartA (``../shared/scenes/rhino_v4_MechPartA.3dm``),
when the ``io`` extra and the file are there. The untrimmed scene has the
same surfaces and the trimmed scene's camera, so both render the same view;
their visible surfaces differ (that is what trimming is for), so the ratio
also contains the cost of what the trims uncover.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

import nurbsray
from nurbsray.scene import Scene

__all__ = ["models", "measure", "main"]


def models() -> List[Tuple[str, Scene]]:
    """The trimmed models available here: (name, scene)."""
    out: List[Tuple[str, Scene]] = []
    try:
        from nurbsray.benchmarks import cad_part

        d = Path(tempfile.mkdtemp())
        out.append(("cad part (STEP)", nurbsray.load(cad_part.write(cad_part.issue_part(), d / "part.step"))))
    except ImportError:
        pass
    here = Path(__file__).resolve()
    for root in [here.parents[k] for k in range(2, 6)]:
        f = root / "shared" / "scenes" / "rhino_v4_MechPartA.3dm"
        if f.exists():
            try:
                out.append(("MechPartA (.3dm)", nurbsray.load(f)))
            except ImportError:
                pass
            break
    return out


def untrimmed(scene: Scene) -> Scene:
    """The same surfaces without their trims."""
    return Scene([getattr(s, "surface", s) for s in scene])


def measure(scene: Scene, size: int, repeat: int) -> Dict[str, Tuple[float, float]]:
    """Median seconds (trimmed, untrimmed) per method, interleaved runs."""
    cam = scene.default_camera(size, size)
    plain = untrimmed(scene)
    out = {}
    for method in ("prior-map", "martin"):
        runs: Dict[str, List[float]] = {"trimmed": [], "untrimmed": []}
        for k in range(repeat + 1):
            for name, sc in (("trimmed", scene), ("untrimmed", plain)) if k % 2 == 0 else (("untrimmed", plain), ("trimmed", scene)):
                fresh = Scene(list(sc))  # Martin: refinement and BVH in every run
                t0 = time.perf_counter()
                nurbsray.render(fresh, cam, method=method)
                if k:  # the first round warms up
                    runs[name].append(time.perf_counter() - t0)
        out[method] = (statistics.median(runs["trimmed"]), statistics.median(runs["untrimmed"]))
    return out


def picture(scene: Scene, size: int) -> np.ndarray:
    """The trimmed rendering beside the untrimmed one (same camera), RGB."""
    cam = scene.default_camera(size, size)
    a = nurbsray.shade(nurbsray.render(scene, cam))
    b = nurbsray.shade(nurbsray.render(untrimmed(scene), cam))
    gap = np.full((size, 8, 3), 255, np.uint8)
    return np.concatenate([a, gap, b], axis=1)


def main(argv: Optional[List[str]] = None) -> int:
    """Command line (see the module doc)."""
    p = argparse.ArgumentParser(prog="trim_bench", description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--out", default=None, help="folder for the pictures (none if omitted)")
    a = p.parse_args(argv)
    for name, scene in models():
        for method, (t, u) in measure(scene, a.size, a.repeat).items():
            print(f"{name:18s} {method:10s} trimmed {t:.4f} s  untrimmed {u:.4f} s  ratio {t / u:.3f}")
        if a.out:
            Path(a.out).mkdir(parents=True, exist_ok=True)
            path = Path(a.out) / ("trimmed_" + name.split()[0].lower().replace("(", "") + ".png")
            nurbsray.save_png(path, picture(scene, min(a.size, 384)))
            print(f"{name:18s} picture {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
