"""Stiff and extreme cases, with hard assertions (issue 8).

Every case of :func:`nurbsray.stress.cases` is run with ``render``
(prior-map) and ``intersect`` (Martin) on its camera's pixel rays and
compared with an independent reference (closed forms, or the sampled
graph-surface reference of :mod:`nurbsray.stress`). (Thread-count
determinism of the stiff Moebius case: render/test_determinism.py.)
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from nurbsray.stress import METHODS, basis_matrix, cases, run_case

SIZE = 64
CASES = {c.name: c for c in cases(SIZE)}

# A wrong-pixel rate <= 1e-4 of 64 x 64 = 4096 pixels means no wrong pixel.
MAX_WRONG_RATE = 1e-4


@pytest.fixture(scope="module")
def evaluations():
    return {}


def _eval(evaluations, name, method):
    key = (name, method)
    if key not in evaluations:
        evaluations[key] = run_case(CASES[name], method)
    return evaluations[key]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", list(CASES))
def test_case(name, method, evaluations):
    case = CASES[name]
    ev = _eval(evaluations, name, method)
    # never NaN/inf outside the documented miss values
    assert ev.bad_values == [], ev.bad_values
    # every ray returns within its documented iteration bound
    assert ev.max_iterations <= ev.iteration_bound
    assert sum(ev.status_counts.values()) == ev.pixels
    # no silent wrong answer outside the silhouette margin: a wrong pixel
    # that reports CONVERGED is a hit where the reference has none / another
    claim = case.claims[method]
    if claim == "supported":
        assert ev.wrong_rate <= MAX_WRONG_RATE, (ev.wrong, ev.status_counts)
        # rel_tol (1e-6 of the feature size unless the case says otherwise)
        # is far above the f64 rounding of t (~1e-15 relative to the
        # distance) and far below any visible error
        assert ev.max_rel_err <= case.rel_tol, ev.max_rel_err
    else:
        # not supported: every wrong pixel carries an explicit failure status
        assert claim == "explicit", claim
        assert ev.wrong_unflagged == 0, (ev.wrong_unflagged, ev.status_counts)
    # never a silent wrong answer, on any case: a wrong pixel outside the
    # margin that reports CONVERGED is a farther root or a false hit
    assert ev.wrong_unflagged == 0, (ev.wrong_unflagged, ev.wrong_status_counts)
    # the failure map and the result agree with the counts
    assert ev.wrong_map.shape == ev.margin_map.shape == ev.result.shape == (case.camera.height, case.camera.width)
    assert int((ev.wrong_map & ~ev.margin_map).sum()) == ev.wrong
    assert int((ev.wrong_map & ev.margin_map).sum()) == ev.wrong_margin
    assert int(ev.margin_map.sum()) == ev.margin
    assert int((ev.result.status == 0).sum()) == ev.status_counts.get("converged", 0)


def test_reference_basis_is_partition_of_unity():
    # The reference's own Cox-de Boor (not the core): sums to 1 on the
    # domain, to rounding (1e-12 for degree 10), clamped and unclamped.
    for knots, p in ((np.array([0, 0, 0, 0.3, 0.3, 1, 1, 1.0]), 2), (np.arange(-3.0, 8.0), 3),
                     (np.r_[np.zeros(11), np.linspace(0, 1, 31)[1:-1], np.ones(11)], 10)):
        n = len(knots) - p - 1
        x = np.linspace(knots[p], knots[n], 1001)
        B = basis_matrix(knots, p, n, x)
        assert np.allclose(B.sum(axis=1), 1.0, atol=1e-12)
        assert (B >= -1e-15).all()


def test_graph_reference_against_closed_form_plane():
    # A degree-(3,3) graph with constant heights is the plane z = 0.2: the
    # sampled reference must agree with the ray/plane distance to 1e-12
    # (bisection to 2^-64 of the segment; the rest is rounding).
    from nurbsray.stress import _Graph, _clamped

    k = _clamped(5, 3)
    g = _Graph(k, k, 3, 3, np.full((5, 5), 0.2))
    rng = np.random.default_rng(1)
    o = np.c_[rng.uniform(0.1, 0.9, (50, 2)), np.full(50, 2.0)]
    d = np.c_[rng.uniform(-0.2, 0.2, (50, 2)), -np.ones(50)]
    t = g.reference(o, d)
    dn = d / np.linalg.norm(d, axis=1, keepdims=True)
    exact = (2.0 - 0.2) / -dn[:, 2]
    inside = np.all((o[:, :2] + exact[:, None] * dn[:, :2] >= 0) & (o[:, :2] + exact[:, None] * dn[:, :2] <= 1), axis=1)
    assert np.allclose(t[inside], exact[inside], rtol=0, atol=1e-12)


def test_coincident_nearest_wins_both_orders(evaluations):
    # The nearer of two planes 1e-9 of the diameter apart wins on every
    # pixel, whatever the order of the scene (surface id of the upper plane).
    for method in METHODS:
        for name in ("coincident/planes_near_first", "coincident/planes_far_first"):
            ev = _eval(evaluations, name, method)
            assert ev.wrong == 0 and ev.wrong_margin == 0, (name, method, ev.wrong, ev.wrong_margin)


@pytest.mark.parametrize("method", METHODS)
def test_coincident_z_fighting_reported(evaluations, method):
    # z-fighting (two surfaces converged within 1e-6 relative distance of
    # each other: which one wins is decided by rounding) is reported in
    # stats["z_fighting"] as a pixel count, by both methods: the planes
    # 1e-9 of the diameter apart cover most of the image (> 1000 of the
    # 4096 pixels), a single sphere has none.
    ev = _eval(evaluations, "coincident/planes_near_first", method)
    assert ev.stats.get("z_fighting", 0) > 1000, ev.stats
    ev = _eval(evaluations, "camera/inside_sphere", method)
    assert ev.stats.get("z_fighting", -1) == 0, ev.stats


def test_memory_proportional_to_outputs():
    # Peak RSS (VmHWM, fresh subprocess each) of a 1024^2 render above the
    # RSS after imports, for outputs=("t",) and for all outputs. The render
    # holds the map one tile (+ halo) at a time, so the peak is the hit
    # records (48 B/px) plus the outputs: 8 B/px for "t", 86 B/px for all.
    # Asserted with slack for the allocator and the interpreter: "t" below
    # 100 B/px, and all outputs above "t" by at least 3/4 of the 78 B/px
    # they add (a full-size map, ~200 B/px whatever the outputs, fails both).
    code = textwrap.dedent(
        """
        import sys
        def hwm():  # peak RSS (KiB) of this process image; not inherited across exec
            return int(next(l for l in open("/proc/self/status") if l.startswith("VmHWM:")).split()[1])
        from nurbsray import Camera, Scene, shapes
        from nurbsray.render import render
        outs = tuple(sys.argv[1].split(","))
        sc = Scene([shapes.sphere(), shapes.torus((0, 0, 0), (0, 0, 1), 1.6, 0.3)])
        cam = Camera.look_at((0, -4, 1.5), (0, 0, 0), (0, 0, 1), 45.0, 1024, 1024)
        base = hwm()
        r = render(sc, cam, outputs=outs)
        assert r.t.shape == (1024, 1024)
        print(base, hwm())
        """
    )
    per_px = {}
    for outs in ("t", "t,surface,uv,position,normal,iterations,status,residual"):
        r = subprocess.run([sys.executable, "-c", code, outs], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
        base, peak = (int(x) * 1024 for x in r.stdout.split()[-2:])  # KiB
        per_px[outs] = (peak - base) / 1024**2
    all_outs = per_px["t,surface,uv,position,normal,iterations,status,residual"]
    assert per_px["t"] < 100, per_px
    assert all_outs - per_px["t"] > 0.75 * 78, per_px


# Bézier clipping has no Newton start to fail, hence no second chance: its
# every hit comes from clipping (stats["certified"] is 0); test_case holds it
# to the same claims.
@pytest.mark.parametrize("method", [m for m in METHODS if m != "bezier-clip"])
def test_stiff_cases_need_and_get_the_certified_search(evaluations, method):
    # The Moebius torus is the case that was silently wrong before the
    # certified search (up to 137 of 65536 pixels for Martin at 256^2):
    # its Newton starts do fail in front of accepted hits, so the search
    # runs (certified > 0), and every pixel is then right (test_case).
    # On a plain sphere (seen from inside) it stays the exception, which
    # is what keeps its cost small: under 5 % of the hits (measured at
    # 64^2: Martin 2.5 %, neighbouring sub-patches whose Newton failed in
    # front of the hit; the prior map less).
    ev = _eval(evaluations, "weights/torus_mobius", method)
    assert ev.stats["certified"] > 0, ev.stats
    assert ev.wrong == 0 and ev.wrong_unflagged == 0
    ev = _eval(evaluations, "camera/inside_sphere", method)
    assert ev.stats["certified"] <= 0.05 * ev.status_counts.get("converged", 0), ev.stats


# Every case (those with a closed form, and the sampled references too):
# Bézier clipping reports hits and NO_SEED misses only, never a failure
# status (it excludes or clips every part; no case reaches its limit of
# 65,536 pieces per ray).
@pytest.mark.parametrize("name", list(CASES))
def test_bezier_clip_has_no_failure_status(name, evaluations):
    ev = _eval(evaluations, name, "bezier-clip")
    assert set(ev.status_counts) <= {"converged", "no_seed"}, ev.status_counts
