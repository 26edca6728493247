"""Evaluation throughput of ``Surface.evaluate`` / ``Surface.derivatives`` against geomdl.

Run ``python -m nurbsray.benchmarks.eval_bench [--points N] [--geomdl-points M]``.
Prints points per second for bicubic and degree-7 surfaces, rational and
polynomial, single-span (Bezier) and multi-span, for nurbsray (N points in
one batch) and geomdl (M points, one call per point; it is pure Python).
"""

from __future__ import annotations

import argparse
import time
from typing import Callable, List, Optional, Tuple

import numpy as np

from nurbsray import Surface


def make_surface(degree: int, spans: int, rational: bool, seed: int = 0) -> Surface:
    """A random surface of the given degree with ``spans`` knot spans per direction.

    Parameters
    ----------
    degree : int
        Degree in both directions.
    spans : int
        Number of (simple-knot) spans; 1 gives a Bezier patch.
    rational : bool
        Random weights in [0.5, 2] if True.
    seed : int
        Random seed.

    Returns
    -------
    Surface
    """
    rng = np.random.default_rng(seed)
    n = degree + spans
    knots = np.concatenate([np.zeros(degree), np.linspace(0, 1, spans + 1), np.ones(degree)])
    pts = rng.normal(size=(n, n, 3))
    w = rng.uniform(0.5, 2.0, size=(n, n)) if rational else None
    return Surface(pts, knots, knots, degree, degree, w)


def rate(f: Callable[[], object], n: int, repeat: int = 3) -> float:
    """Best-of-``repeat`` points per second of ``f`` evaluating ``n`` points."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return n / best


def geomdl_surface(s: Surface):  # type: ignore[no-untyped-def]
    """The same surface as a geomdl object, or None if geomdl is missing."""
    try:
        from geomdl import BSpline, NURBS
    except ImportError:
        return None
    p, q = s.degree
    nu, nv = s.shape
    g = NURBS.Surface(normalize_kv=False) if s.is_rational else BSpline.Surface(normalize_kv=False)
    g.degree_u, g.degree_v = p, q
    g.ctrlpts_size_u, g.ctrlpts_size_v = nu, nv
    P = s.points.reshape(-1, 3)
    if s.weights is not None:
        W = s.weights.reshape(-1)
        g.ctrlptsw = [list(np.append(P[k] * W[k], W[k])) for k in range(nu * nv)]
    else:
        g.ctrlpts = [list(P[k]) for k in range(nu * nv)]
    g.knotvector_u, g.knotvector_v = list(s.knots[0]), list(s.knots[1])
    return g


def main(argv: Optional[List[str]] = None) -> None:
    """Run the benchmark and print a table.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default: ``sys.argv[1:]``).
    """
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--geomdl-points", type=int, default=2000)
    a = ap.parse_args(argv)
    rng = np.random.default_rng(1)
    u, v = rng.uniform(0, 1, a.points), rng.uniform(0, 1, a.points)
    gu, gv = u[: a.geomdl_points], v[: a.geomdl_points]
    rows: List[Tuple[str, ...]] = []
    for degree in (3, 7):
        for rational in (False, True):
            for spans in (1, 8):
                s = make_surface(degree, spans, rational)
                ev = rate(lambda: s.evaluate(u, v), a.points)
                d1 = rate(lambda: s.derivatives(u, v, order=1), a.points)
                g = geomdl_surface(s)
                if g is not None:
                    pairs = list(zip(gu.tolist(), gv.tolist()))
                    gev = rate(lambda: g.evaluate_list(pairs), len(pairs), repeat=1)
                    gd1 = rate(lambda: [g.derivatives(x, y, order=1) for x, y in pairs], len(pairs), repeat=1)
                    ratio = f"{ev / gev:9.0f}x"
                else:
                    gev = gd1 = float("nan")
                    ratio = "      n/a"
                rows.append((
                    f"{degree}", "rational" if rational else "polynomial", "Bezier" if spans == 1 else f"{spans}x{spans} spans",
                    f"{ev / 1e6:8.2f}", f"{d1 / 1e6:8.2f}", f"{gev / 1e3:8.1f}", f"{gd1 / 1e3:8.1f}", ratio,
                ))
    head = ("deg", "kind", "spans", "eval Mpt/s", "d1 Mpt/s", "geomdl eval kpt/s", "geomdl d1 kpt/s", "eval speedup")
    widths = [max(len(h), max(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    print(f"nurbsray: {a.points} points per batch; geomdl: {a.geomdl_points} points, one call each")
    print("  ".join(h.rjust(w) for h, w in zip(head, widths)))
    for r in rows:
        print("  ".join(c.rjust(w) for c, w in zip(r, widths)))


if __name__ == "__main__":
    main()
