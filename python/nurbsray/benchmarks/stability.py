"""Stability report: every stress case of :mod:`nurbsray.stress`, both methods.

Run ``python -m nurbsray.benchmarks.stability [--size 256] [--only GROUP ...]
[--big 8192]``. Per case and method it prints:

* ``wrong``: wrong pixels outside the silhouette margin (hit/miss or
  surface id differ from the reference) and their rate; ``wm``: the same
  inside the margin (counted separately); ``unfl``: wrong pixels outside
  the margin reporting CONVERGED (silent wrong answers);
* ``err``: max ``|t - t_ref|`` relative to the case's feature size;
* ``it``: iteration distribution per ray (median / p99 / max, and the
  documented bound);
* the status counts and the wall-clock time.

Then the observed support matrix (``S`` = no wrong pixel beyond the rate
1e-4 and error within the case tolerance; ``E(...)`` = the statuses the
wrong pixels carry), and, with ``--big N``, the peak memory of N x N
renders for several ``outputs`` sets, each in a fresh subprocess
(``VmHWM`` of ``/proc/self/status``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import textwrap
from typing import Dict, List, Optional, Sequence

import numpy as np

from ..stress import METHODS, Case, Evaluation, cases, run_case

__all__ = ["main", "observed_claim", "peak_memory"]

MAX_WRONG_RATE = 1e-4


def observed_claim(case: Case, ev: Evaluation) -> str:
    """``"S"`` if the case is handled correctly, else ``"E(statuses of the wrong pixels)"``.

    Parameters
    ----------
    case : Case
    ev : Evaluation

    Returns
    -------
    str
    """
    if ev.bad_values:
        return "FAIL(" + "; ".join(ev.bad_values) + ")"
    if ev.wrong_rate <= MAX_WRONG_RATE and ev.max_rel_err <= case.rel_tol:
        return "S"
    if ev.wrong_unflagged:
        return f"FAIL({ev.wrong_unflagged} silent wrong hits)"
    sts = [k for k, v in ev.status_counts.items() if k != "converged" and v]
    return "E(" + ",".join(sts) + ")"


def _pct(hist: np.ndarray, q: float) -> int:
    c = np.cumsum(hist)
    return int(np.searchsorted(c, q * c[-1])) if c[-1] else 0


_MEM = textwrap.dedent(
    """
    import sys, time

    def hwm():
        # VmHWM (KiB): peak RSS of this process image (unlike ru_maxrss, it
        # is not inherited from the parent across exec)
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1])

    from nurbsray import Camera, Scene, shapes
    from nurbsray.render import render
    n = int(sys.argv[1]); outs = tuple(x for x in sys.argv[2].split(",") if x)
    sc = Scene([shapes.sphere(), shapes.torus((0, 0, 0), (0, 0, 1), 1.6, 0.3)])
    cam = Camera.look_at((0, -4, 1.5), (0, 0, 0), (0, 0, 1), 45.0, n, n)
    base = hwm()
    t0 = time.perf_counter()
    r = render(sc, cam, outputs=outs)
    dt = time.perf_counter() - t0
    print(base, hwm(), dt)
    """
)


def peak_memory(n: int, outputs: Sequence[str]) -> Dict[str, float]:
    """Peak RSS of one n x n render in a fresh interpreter.

    Parameters
    ----------
    n : int
        Image side in pixels.
    outputs : sequence of str
        The ``outputs`` of the render.

    Returns
    -------
    dict
        ``base_mb`` (after imports), ``peak_mb``, ``seconds``.
    """
    r = subprocess.run([sys.executable, "-c", _MEM, str(n), ",".join(outputs)], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-2000:])
    base, peak, dt = r.stdout.split()[-3:]
    return {"base_mb": int(base) / 1024, "peak_mb": int(peak) / 1024, "seconds": float(dt)}


def main(argv: Optional[List[str]] = None) -> int:
    """Print the stability report (see the module docstring).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 if no case violates the contract (NaN/inf, iteration bound,
        silent wrong hits, or a claimed-supported case that is wrong).
    """
    ap = argparse.ArgumentParser(prog="python -m nurbsray.benchmarks.stability", description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=256, help="image side of every case (default 256)")
    ap.add_argument("--only", nargs="*", default=None, help="case names or group prefixes")
    ap.add_argument("--methods", nargs="*", default=list(METHODS))
    ap.add_argument("--max-iter", type=int, default=16)
    ap.add_argument("--big", type=int, default=0, help="also measure peak memory of BIG x BIG renders (e.g. 8192)")
    a = ap.parse_args(argv)
    bad = 0
    matrix: Dict[str, Dict[str, str]] = {}
    print(f"{'case':30s} {'method':9s} {'wrong':>6s} {'rate':>8s} {'wm':>5s} {'unfl':>4s} {'err':>8s} "
          f"{'it p50/p99/max (bound)':>22s} {'time s':>7s}  statuses")
    for c in cases(a.size, only=a.only):
        for m in a.methods:
            ev = run_case(c, m, max_iter=a.max_iter)
            oc = observed_claim(c, ev)
            matrix.setdefault(c.name, {})[m] = oc
            it = f"{_pct(ev.iterations, .5)}/{_pct(ev.iterations, .99)}/{ev.max_iterations} ({ev.iteration_bound})"
            sc = " ".join(f"{k}={v}" for k, v in ev.status_counts.items())
            if ev.wrong:
                sc += " | wrong: " + " ".join(f"{k}={v}" for k, v in ev.wrong_status_counts.items())
            zf = ev.stats.get("z_fighting")
            extra = f" z_fighting={zf}" if zf else ""
            print(f"{c.name:30s} {m:9s} {ev.wrong:6d} {ev.wrong_rate:8.1e} {ev.wrong_margin:5d} {ev.wrong_unflagged:4d} "
                  f"{ev.max_rel_err:8.1e} {it:>22s} {ev.seconds:7.3f}  {sc}{extra} [{oc}]", flush=True)
            claimed = c.claims.get(m, "supported")
            silent_ok = claimed == "known-silent" and oc.startswith("FAIL(") and "silent" in oc
            if (oc.startswith("FAIL") and not silent_ok) or ev.max_iterations > ev.iteration_bound or (
                claimed == "supported" and oc != "S"
            ):
                bad += 1
    print("\nObserved support matrix (S = supported, E(...) = explicit failure statuses)\n")
    print("| case | " + " | ".join(a.methods) + " |")
    print("|---|" + "---|" * len(a.methods))
    for name, row in matrix.items():
        print(f"| {name} | " + " | ".join(row.get(m, "") for m in a.methods) + " |")
    if a.big:
        print(f"\nPeak memory of {a.big}x{a.big} prior-map renders (fresh subprocess each, VmHWM)")
        full = ("t", "surface", "uv", "position", "normal", "iterations", "status", "residual")
        for outs in (("t",), ("t", "surface", "status"), full):
            r = peak_memory(a.big, outs)
            px = a.big * a.big
            print(f"  outputs={','.join(outs):55s} peak {r['peak_mb']:9.1f} MB (base {r['base_mb']:.1f}), "
                  f"{(r['peak_mb'] - r['base_mb']) * 2**20 / px:6.1f} B/pixel, {r['seconds']:.1f} s")
    print(f"\n{bad} contract violations")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
