"""Bézier clipping (``method="bezier-clip"``): every hit along a ray against
closed forms and dense sampling, nearest hits against the other two methods,
trims, the all-hits layout and determinism (bad arguments:
test_bad_arguments.py; the stress cases: tests/stability)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import nurbsray as nr
from nurbsray import AllHits, Status, intersect, render, shapes

from tests.support.meshcast import Mesh
from tests.support.trims import plane_with_holes

RNG = np.random.default_rng(17)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _cos(scene: nr.Scene, a: AllHits, i: int, d: np.ndarray) -> np.ndarray:
    """|cos| of the incidence angle of each hit of ray ``i`` (from the surfaces' own normals)."""
    h = a.ray(i)
    return np.array([abs(scene.surfaces[s].normal(u, v) @ d) for s, (u, v) in zip(h["surface"], h["uv"])])


def _check_layout(a: AllHits, n: int) -> None:
    assert len(a) == n and a.offsets.shape == (n + 1,) and a.offsets[0] == 0 and a.offsets[-1] == a.t.shape[0]
    assert np.all(np.diff(a.offsets) >= 0)
    assert a.uv.shape == (a.t.shape[0], 2) and a.surface.dtype == np.int32 and a.error_bound.shape == a.t.shape
    for i in range(n):
        t = a.ray(i)["t"]
        assert np.all(np.diff(t) > 0), t  # sorted, no root twice
    assert set(np.unique(a.status)) <= {Status.CONVERGED, Status.NO_SEED}
    assert np.array_equal(a.status == Status.CONVERGED, a.counts > 0)


# --------------------------------------------------------------------------- closed forms
def test_sphere_rays_have_two_hits_at_the_closed_form() -> None:
    c, r = np.array([0.3, -0.2, 0.1]), 1.5
    scene = nr.Scene([shapes.sphere(c, r)])
    n = 400
    o = c + _unit(RNG.normal(size=(n, 3))) * 6.0
    aim = c + RNG.uniform(-1.6, 1.6, size=(n, 3))  # some rays miss
    d = _unit(aim - o)
    tol = 1e-9 * 2 * r
    a = intersect(scene, o, d, method="bezier-clip", tol=tol, all_hits=True)
    _check_layout(a, n)
    q = o - c
    b = np.einsum("ij,ij->i", q, d)
    disc = b * b - (np.einsum("ij,ij->i", q, q) - r * r)
    two = 0
    for i in range(n):
        t = a.ray(i)["t"]
        if disc[i] < -1e-6:
            assert t.size == 0, (i, t)
        elif disc[i] > 1e-6:  # off the tangent (|cos| > ~1e-3)
            ref = np.array([-b[i] - math.sqrt(disc[i]), -b[i] + math.sqrt(disc[i])])
            assert t.size == 2, (i, t, ref)
            # each root within tol of the ray: along it within tol / |cos|
            cos = np.sqrt(disc[i]) / r
            assert np.all(np.abs(t - ref) <= tol / cos + 1e-12), (t - ref, cos)
            # and within its own error bound
            assert np.all(np.abs(t - ref) <= a.ray(i)["error_bound"] + 1e-12)
            two += 1
    assert two > 100


def test_grazing_rays_have_t_within_tol_along_the_ray() -> None:
    # The tolerance is a distance from the ray; at incidence cos a root
    # that only meets it leaves t off by up to tol / cos (1000 tol at cos
    # 1e-3; 584 tol on these rays before the polish). Clipping polishes a
    # grazing root to a residual of tol * cos,
    # so t is within tol as well: bound 2 tol (first order tol, plus the
    # rounding of the plane residuals, 4 eps * 6 ~ 5e-15, far below tol).
    rng = np.random.default_rng(5)
    c, r = np.array([0.3, -0.2, 0.1]), 1.5
    scene = nr.Scene([shapes.sphere(c, r)])
    n = 200
    cos = np.exp(rng.uniform(math.log(1e-3), math.log(5e-2), n))
    d = _unit(rng.normal(size=(n, 3)))
    side = _unit(np.cross(d, rng.normal(size=(n, 3))))
    o = c + side * (r * np.sqrt(1.0 - cos**2))[:, None] - 6.0 * d
    tol = 1e-9 * 2 * r
    h = intersect(scene, o, d, method="bezier-clip", tol=tol)
    assert np.all(h.status == Status.CONVERGED)
    q = o - c
    b = np.einsum("ij,ij->i", q, d)
    ref = -b - np.sqrt(b * b - (np.einsum("ij,ij->i", q, q) - r * r))
    err = np.abs(h.t - ref)
    assert np.all(err <= 2 * tol), (err.max() / tol, cos[np.argmax(err)])


def _torus_roots(tor: "nr.analytic.Torus", o: np.ndarray, d: np.ndarray) -> np.ndarray:
    """All crossings of the ray with the torus: sign changes of the implicit
    on a fine sampling (step 1e-3 of R + r), then bisection to 1e-14."""
    g = tor.implicit
    ts = np.linspace(0.0, 20.0, 40001)
    f = g(o + ts[:, None] * d)
    out = []
    for k in np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0):
        lo, hi = ts[k], ts[k + 1]
        for _ in range(60):
            m = 0.5 * (lo + hi)
            if np.sign(g(o + m * d)) == np.sign(g(o + lo * d)):
                lo = m
            else:
                hi = m
        out.append(0.5 * (lo + hi))
    return np.array(out)


def test_torus_rays_have_up_to_four_hits() -> None:
    R, r = 2.0, 0.5
    tor = shapes.torus((0.0, 0.0, 0.0), (0.0, 0.2, 1.0), R, r)
    scene = nr.Scene([tor])
    n = 120
    # rays across the torus, many through the hole (4 hits)
    o = np.column_stack([RNG.uniform(-8, -6, n), RNG.uniform(-0.6, 0.6, n), RNG.uniform(-0.5, 0.5, n)])
    p = np.column_stack([np.full(n, 8.0), RNG.uniform(-0.6, 0.6, n), RNG.uniform(-0.5, 0.5, n)])
    d = _unit(p - o)
    tol = 1e-9 * 2 * (R + r)
    a = intersect(scene, o, d, method="bezier-clip", tol=tol, all_hits=True)
    _check_layout(a, n)
    four = 0
    for i in range(n):
        ref = _torus_roots(tor.analytic, o[i], d[i])
        cos = _cos(scene, a, i, d[i])
        if ref.size and (np.min(np.abs(np.diff(ref))) < 1e-2 if ref.size > 1 else False):
            continue  # a near-tangent pair (closer than the sampling can separate)
        t = a.ray(i)["t"]
        assert t.size == ref.size, (i, t, ref)
        if t.size:
            # tol / |cos| along the ray, as for the sphere (grazing rays skipped above)
            assert np.all(np.abs(t - ref) <= tol / np.maximum(cos, 1e-3) + 1e-9), (t - ref, cos)
        four += t.size == 4
    assert four > 20, four


def test_a_tangent_ray_has_one_double_root() -> None:
    r = 2.0
    scene = nr.Scene([shapes.sphere((0, 0, 0), r)])
    # tangent to the sphere at (2, 0, 0), and at a generic point of it
    n = _unit(np.array([0.3, -0.5, 0.8]))
    side = _unit(np.cross(n, [1.0, 0.0, 0.0]))
    o = np.array([[r, 0.0, 10.0], r * n - 7.0 * side])
    d = np.array([[0.0, 0.0, -1.0], side])
    tol = 1e-9 * 2 * r
    a = intersect(scene, o, d, method="bezier-clip", tol=tol, all_hits=True)
    ref = np.array([10.0, 7.0])
    assert list(a.counts) == [1, 1], a.t
    # the double root lies within its error bound of the touching point; the
    # bound is about the width sqrt(2 tol r) of the band within tol of the ray
    assert np.all(np.abs(a.t - ref) <= a.error_bound + 1e-12), (a.t - ref, a.error_bound)
    assert np.all(a.error_bound < 1e-3)
    # the nearest hit is that root too
    h = intersect(scene, o, d, method="bezier-clip", tol=tol)
    assert np.all(h.status == Status.CONVERGED) and np.allclose(h.t, a.t, rtol=0, atol=1e-3)
    # a torus touched on the top of its tube at two points: two double roots
    tor = nr.Scene([shapes.torus((0, 0, 0), (0, 0, 1), 2.0, 0.5)])
    a = intersect(tor, [[-5.0, 0.0, 0.5]], [[1.0, 0.0, 0.0]], method="bezier-clip", all_hits=True)
    assert a.counts[0] == 2 and np.all(np.abs(a.t - [3.0, 7.0]) <= a.error_bound + 1e-12), (a.t, a.error_bound)


# --------------------------------------------------------------------------- dense sampling
def _against_mesh(scene: nr.Scene, o: np.ndarray, d: np.ndarray, segments: int) -> dict:
    """All hits of clipping vs a dense tessellation's ray casts: counts equal
    and t within the mesh's chordal error over |cos| (doubled for curvature),
    on rays that meet nothing at grazing incidence (|cos| < 0.05, where a
    mesh gains or loses a pair of crossings)."""
    mesh = Mesh(scene.surfaces, segments)
    a = intersect(scene, o, d, method="bezier-clip", all_hits=True)
    _check_layout(a, len(o))
    tally = {"rays": 0, "multi": 0, "three": 0}
    for i in range(len(o)):
        mh = mesh.hits(o[i], d[i], t_min=1e-9)
        cos = _cos(scene, a, i, d[i])
        if (cos.size and cos.min() < 0.05) or any(c < 0.05 for _, _, c in mh):
            continue
        t = a.ray(i)["t"]
        tm = np.array([x[0] for x in mh])
        assert t.size == tm.size, (i, t, tm)
        if t.size:
            tolt = 2 * mesh.chordal_error / np.minimum(cos, [x[2] for x in mh])
            assert np.all(np.abs(t - tm) <= tolt), (i, t - tm, tolt)
            assert list(a.ray(i)["surface"]) == [x[1] for x in mh], i
        tally["rays"] += 1
        tally["multi"] += t.size >= 2
        tally["three"] += t.size >= 3
    return tally


def test_folded_surface_all_hits_match_dense_sampling() -> None:
    case = nr.stress.get_case("degenerate/fold_multi_hit", 48)
    o, d = case.rays()
    o, d = o.reshape(-1, 3)[::3], d.reshape(-1, 3)[::3]
    tally = _against_mesh(case.scene, o, d, segments=96)
    # the property is tested on many rays, some of which cross the fold 3 times
    assert tally["rays"] > 300 and tally["three"] > 10, tally


def test_teapot_spout_body_overlap_matches_dense_sampling() -> None:
    scene = nr.scenes.teapot()
    # horizontal and slanted rays through the spout's root, where it enters
    # the body: they cross body and spout, inside each other
    n = 150
    x = RNG.uniform(1.55, 2.2, n)
    z = RNG.uniform(0.7, 1.6, n)
    o = np.column_stack([x, np.full(n, -4.0), z])
    d = _unit(np.column_stack([RNG.uniform(-0.2, 0.2, n), np.ones(n), RNG.uniform(-0.2, 0.2, n)]))
    tally = _against_mesh(scene, o, d, segments=64)
    assert tally["rays"] > 100 and tally["multi"] > 50, tally
    # some rays cross the spout inside the body (4 crossings: body, spout, spout, body)
    a = intersect(scene, o, d, method="bezier-clip", all_hits=True)
    spout = {16, 17}
    inside = sum(1 for i in range(n) if a.counts[i] >= 4 and set(a.ray(i)["surface"][1:-1]) & spout)
    assert inside > 5, inside


# --------------------------------------------------------------------------- nearest hits vs the others
@pytest.mark.parametrize("name", ["duck", "teapot"])
def test_nearest_hits_agree_with_prior_map_and_martin(name: str) -> None:
    scene = getattr(nr.scenes, name)()
    cam = scene.default_camera(96, 80)
    outs = ("t", "surface", "uv", "normal", "iterations", "status", "residual")
    res = {m: render(scene, cam, method=m, tol_px=1e-7, outputs=outs) for m in ("prior-map", "martin", "bezier-clip")}
    clip, mart, pm = res["bezier-clip"], res["martin"], res["prior-map"]
    assert not np.any(clip.status == Status.UNRESOLVED)
    # same rays, same tolerance: Martin and clipping find the same nearest
    # roots; t within 1e-6 relative (tol 1e-7 px over |cos| >= ~1e-2 is
    # below 1e-6 of t; coincident patches may swap surfaces at one t)
    assert np.array_equal(clip.hit, mart.hit)
    both = clip.hit
    assert np.all(np.abs(clip.t[both] - mart.t[both]) <= 1e-6 * mart.t[both])
    # the prior map differs from clipping only where it differs from Martin
    # (its few documented wrong-root pixels next to silhouettes)
    with np.errstate(invalid="ignore"):
        differ_pm = (clip.hit != pm.hit) | (both & (np.abs(np.where(both, clip.t - pm.t, 0)) > 1e-6 * clip.t))
        differ_mp = (mart.hit != pm.hit) | (both & (np.abs(np.where(both, mart.t - pm.t, 0)) > 1e-6 * mart.t))
    assert np.array_equal(differ_pm, differ_mp)
    # and those are few (the README lists 2 to 26 of 262,144 at 512^2)
    assert differ_pm.sum() <= 1e-3 * differ_pm.size, int(differ_pm.sum())


def test_render_has_the_outputs_stats_and_windows_of_the_other_methods() -> None:
    scene = nr.scenes.teapot()
    cam = scene.default_camera(40, 32)
    outs = nr.result.OUTPUTS
    c = render(scene, cam, method="bezier-clip", outputs=outs)
    m = render(scene, cam, method="martin", outputs=outs)
    assert c.method == "bezier-clip" and c.shape == (32, 40)
    assert set(c.outputs) == set(m.outputs)
    for k in outs:
        assert getattr(c, k).shape == getattr(m, k).shape and getattr(c, k).dtype == getattr(m, k).dtype, k
    assert set(c.stats) == set(m.stats) and set(c.timings) == set(m.timings)
    assert c.stats["clip_pieces"] > 0 and m.stats["clip_pieces"] is None
    assert c.stats["rays"] == 32 * 40 and c.stats["hits"] == int(c.hit.sum())
    assert c.timings["trace"] is not None and c.timings["map"] is None
    # a window is bitwise those pixels of the whole image
    w = render(scene, cam, method="bezier-clip", outputs=outs, window=(5, 3, 29, 21))
    for k in outs:
        assert np.array_equal(getattr(w, k), getattr(c, k)[3:21, 5:29], equal_nan=True), k


def test_nearest_is_the_first_of_all_hits() -> None:
    scene = nr.scenes.duck()
    o, d = scene.default_camera(48, 40).rays()
    o, d = o.reshape(-1, 3), d.reshape(-1, 3)
    h = intersect(scene, o, d, method="bezier-clip")
    a = intersect(scene, o, d, method="bezier-clip", all_hits=True)
    assert np.array_equal(h.status == Status.CONVERGED, a.counts > 0)
    first = a.t[a.offsets[:-1][a.counts > 0]]
    # the nearest search prunes by the best root, the enumeration does not:
    # the same root, found from possibly different pieces (tol 1e-9 x diam)
    diam = scene.diameter
    assert np.all(np.abs(h.t[h.hit] - first) <= 1e-6 * diam)


# --------------------------------------------------------------------------- trims
def test_trimmed_holes_are_passed_through() -> None:
    centres, radii = np.array([[0.3, 0.4], [0.7, 0.6]]), np.array([0.15, 0.2])
    top = plane_with_holes(centres, radii)  # z = 0, [-1, 1]^2
    bottom = shapes.plane((-2, -2, -1), (4, 0, 0), (0, 4, 0))
    scene = nr.Scene([top, bottom])
    n = 600
    xy = RNG.uniform(-1.2, 1.2, size=(n, 2))
    o = np.column_stack([xy, np.full(n, 3.0)])
    d = np.tile([0.0, 0.0, -1.0], (n, 1))
    a = intersect(scene, o, d, method="bezier-clip", all_hits=True)
    h = intersect(scene, o, d, method="bezier-clip")
    uv = (xy + 1.0) / 2.0
    in_square = np.all((uv > 0) & (uv < 1), axis=1)
    dist = np.linalg.norm(uv[:, None] - centres[None], axis=2) - radii[None]
    in_hole = (dist < 0).any(axis=1)
    edge = (np.abs(dist).min(axis=1) < 1e-6) | (np.abs(uv - 0.5).max(axis=1) > 0.5 - 1e-6) & (np.abs(uv - 0.5).max(axis=1) < 0.5 + 1e-6)
    kept = in_square & ~in_hole
    for i in np.flatnonzero(~edge):
        s = list(a.ray(i)["surface"])
        assert s == ([0, 1] if kept[i] else [1]), (i, s, uv[i])
        assert h.surface[i] == (0 if kept[i] else 1)
        # planes at z = 0 and -1 seen from z = 3: exact up to tol (1e-9 diam)
        assert np.allclose(a.ray(i)["t"], [3.0, 4.0][-len(s):], atol=1e-8)
    assert kept.sum() > 100 and (in_hole & in_square).sum() > 30


# --------------------------------------------------------------------------- determinism, defaults
def test_all_hits_do_not_depend_on_the_thread_count() -> None:
    scene = nr.scenes.teapot()
    o, d = scene.default_camera(40, 30).rays()
    o, d = o.reshape(-1, 3), d.reshape(-1, 3)
    a1 = intersect(scene, o, d, method="bezier-clip", all_hits=True, threads=1)
    a2 = intersect(scene, o, d, method="bezier-clip", all_hits=True, threads=2)
    for k in ("t", "surface", "uv", "error_bound", "offsets", "status"):
        assert np.array_equal(getattr(a1, k), getattr(a2, k)), k
    h1 = intersect(scene, o, d, method="bezier-clip", threads=1)
    h2 = intersect(scene, o, d, method="bezier-clip", threads=2)
    assert np.array_equal(h1.t, h2.t) and np.array_equal(h1.uv, h2.uv, equal_nan=True)


def test_result_types_and_stats() -> None:
    s = shapes.sphere((0, 0, 0), 1.0)
    o = np.array([[0.0, 0.0, 5.0], [3.0, 3.0, 5.0]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    a = intersect(s, o, d, method="bezier-clip", all_hits=True)
    assert isinstance(a, AllHits) and repr(a).startswith("AllHits(")
    assert list(a.offsets) == [0, 2, 2] and list(a.status) == [Status.CONVERGED, Status.NO_SEED]
    # t = 4 and 6 through the unit sphere's poles; default tol 1e-9 x the control-net diameter (~3.5e-9)
    assert np.allclose(a.t, [4.0, 6.0], atol=1e-8)
    assert a.stats["rays"] == 2 and a.stats["hits"] == 1 and a.stats["certified"] == 0
    assert a.timings["build"] is not None and a.timings["total"] is not None
    with pytest.raises(IndexError, match="i"):
        a.ray(2)
    h = intersect(s, o, d, method="bezier-clip")
    assert h.method == "bezier-clip" and h.stats["patches"] == 8 and h.stats["flatness"] is None
    assert h.status[1] == Status.NO_SEED and h.t[1] == math.inf
    # a second call reuses the cached patches and BVH
    s2 = nr.Scene([s])
    intersect(s2, o, d, method="bezier-clip")
    assert intersect(s2, o, d, method="bezier-clip").stats["bvh_cached"] is True
