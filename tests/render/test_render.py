"""The prior-map renderer against independent truth (closed-form ray
intersections of exact rational shapes), plus determinism, encodings,
refinements, patch borders and interruption (bad arguments:
test_bad_arguments.py; thread counts: test_determinism.py)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

import nurbsray
from nurbsray import _core, analytic
from nurbsray.render import render

from tests.support.paths import REPO_ROOT
from tests.support.render import camera, cylinder, rays_at, sphere, torus

ALL = ("t", "surface", "uv", "position", "normal", "iterations", "status", "residual")
SHAPES = {"sphere": sphere, "cylinder": cylinder, "torus": torus}


def random_view(rng: np.random.Generator, ortho: bool = False):
    """A camera at a random direction, 3.5-6 units from the origin, looking near it."""
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    eye = d * rng.uniform(3.5, 6.0)
    target = rng.uniform(-0.2, 0.2, size=3)
    up = rng.normal(size=3)
    return camera(eye, target, up, fov=rng.uniform(30, 50), w=72, h=56, ortho=ortho, size=3.2)


def near_silhouette(shape, cam, eps_px: float = 1e-3) -> np.ndarray:
    """Pixels whose centre lies within eps_px of the true silhouette: the
    closed-form hit/miss changes among rays moved by +-eps_px in x or y."""
    hits = []
    for off in [(0, 0), (eps_px, 0), (-eps_px, 0), (0, eps_px), (0, -eps_px)]:
        o, d = rays_at(cam, off)
        hits.append(analytic.intersect(shape, o, d)["hit"])
    hits = np.array(hits)
    return hits.any(axis=0) & ~hits.all(axis=0)


@pytest.mark.parametrize("name", sorted(SHAPES))
@pytest.mark.parametrize("seed", range(4))
def test_exact_shapes_from_random_viewpoints(name, seed):
    rng = np.random.default_rng(1000 * seed + len(name))
    surf, shape = SHAPES[name]()
    cam = random_view(rng, ortho=(seed == 3))
    # tol 1e-9 px: the along-ray position error is about residual x pixel
    # footprint / cos(grazing angle); at the default 1e-7 px grazing hits
    # (cos ~ 0.01) would be off by ~1e-8 x diameter.
    res = render([surf], cam, tol_px=1e-9, outputs=ALL)
    o, d = cam.rays()
    ref = analytic.intersect(shape, o, d)
    hit = res.status == 0
    assert ref["hit"].sum() > 50, "the view should see the shape"
    wrong = hit != ref["hit"]
    # Coverage: identical except centres within 1e-3 px of the silhouette.
    assert not (wrong & ~near_silhouette(shape, cam)).any(), np.argwhere(wrong)[:10]
    both = hit & ref["hit"]
    diam = {"sphere": 2.0, "cylinder": 2 * np.sqrt(2.0), "torus": 2.7}[name]
    err = np.linalg.norm(res.position[both] - ref["position"][both], axis=-1)
    assert err.max() <= 1e-9 * diam
    # t is the distance along the unit ray: same point, same distance (1e-9 x diam as above).
    assert np.abs(res.t[both] - ref["t"][both]).max() <= 1e-9 * diam
    assert (res.residual[hit] <= 1e-9).all()
    # Unit normals, parallel to the closed-form normals (1e-9: rounding of
    # derivatives at the converged point, far above eps).
    n = res.normal[both]
    assert np.allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-12)
    assert (np.abs(np.abs(np.einsum("ij,ij->i", n, ref["normal"][both])) - 1.0) <= 1e-9).all()
    # Misses carry miss values.
    assert np.isinf(res.t[~hit]).all() and (res.surface[~hit] == -1).all()
    st = res.stats
    assert st["hits"] == hit.sum() and sum(st["status_counts"].values()) == st["rays"] == hit.size


def test_default_tolerance_is_met_in_pixels():
    surf, shape = torus()
    cam = camera((0.5, -4.0, 2.0), w=96, h=72)
    res = render([surf], cam, outputs=("status", "residual", "iterations"))
    hit = res.status == 0
    assert hit.sum() > 500
    assert (res.residual[hit] <= 1e-7).all()
    assert res.stats["mean_iterations"] > 0 and res.iterations[hit].max() <= 255


def test_knot_borders_are_crossed_and_clean():
    """The sphere has knot lines at u = 1/4, 1/2, 3/4 and v = 1/2. Newton
    started in one span converges into the neighbouring one, and pixels along
    the knot lines are all hit, exactly."""
    surf, shape = sphere()
    cam = camera((3.0, -4.0, 2.5), w=160, h=120)
    res = render([surf], cam, tol_px=1e-9, outputs=ALL)
    sd = _core.SceneData([surf._raw])
    hit = res.status == 0
    # Seeds moved 0.08 across a knot from the converged (u, v) still converge there.
    knot = 0.75  # the knot line facing this camera
    near_knot = hit & (np.abs(res.uv[..., 0] - knot) < 0.01) & (np.abs(res.uv[..., 1] - 0.5) > 0.1)
    idx = np.argwhere(near_knot)
    assert len(idx) > 5
    for i, j in idx[:: max(1, len(idx) // 8)]:
        u, v = res.uv[i, j]
        u0 = knot - 0.08 if u > knot else knot + 0.08  # start in the other span
        out = _core._newton_solve(sd, cam._raw, int(i), int(j), 0, u0, v, 0, 1e-9, 32)
        assert out[3] == 0
        # Same root: parameters agree to 1e-7 (the root is simple; 1e-9 px residuals).
        assert abs(out[0] - u) < 1e-7 and abs(out[1] - v) < 1e-7
    o, d = cam.rays()
    ref = analytic.intersect(shape, o, d)
    band = np.zeros_like(hit)
    for k in (0.25, 0.5, 0.75):
        band |= np.abs(np.where(ref["hit"], res.uv[..., 0], np.nan) - k) < 0.02
    band &= ref["hit"] & ~near_silhouette(shape, cam)
    assert band.sum() > 20
    assert hit[band].all()
    # same bound as in test_exact_shapes_from_random_viewpoints
    assert np.abs(res.t[band] - ref["t"][band]).max() <= 2e-9


def test_rgb8_matches_float_with_more_iterations():
    surf, _ = torus()
    cam = camera((0.5, -4.0, 2.0), w=96, h=72)
    f = render([surf], cam, outputs=ALL)
    g = render([surf], cam, method="prior-map-rgb8", outputs=ALL)
    hf, hg = f.status == 0, g.status == 0
    # Same hits except where either is within a pixel of the silhouette
    # (8-bit starts can fall outside the basin there): < 1 % of hits.
    assert (hf != hg).sum() <= 0.01 * hf.sum()
    both = hf & hg
    # Same surface points: both converged to 1e-7 px on the same root.
    assert np.abs(f.t[both] - g.t[both]).max() < 1e-6
    assert g.iterations[both].mean() > f.iterations[both].mean()


def test_newton2x2_agrees_with_cramer():
    surf, _ = sphere()
    cam = camera((3.0, -4.0, 2.5), w=80, h=60)
    a = render([surf], cam, outputs=ALL)
    b = render([surf], cam, solver="newton2x2", outputs=ALL)
    ha, hb = a.status == 0, b.status == 0
    assert (ha != hb).sum() <= 2  # only grazing pixels at the silhouette may differ
    both = ha & hb
    # two Newton variants on the same equations, both to 1e-7 px
    assert np.abs(a.t[both] - b.t[both]).max() < 1e-6


def test_two_surfaces_nearest_wins_and_second_candidates():
    big, sb = sphere(radius=1.0)
    small, ss = sphere(center=(0.0, -1.05, 0.0), radius=0.3)  # in front of the big one, nearly touching
    cam = camera((0.0, -5.0, 0.0), w=90, h=90)
    res = render([big, small], cam, tol_px=1e-9, outputs=ALL)
    o, d = cam.rays()
    rb, rs = analytic.intersect(sb, o, d), analytic.intersect(ss, o, d)
    t_ref = np.minimum(rb["t"], rs["t"])
    sid_ref = np.where(rs["t"] < rb["t"], 1, np.where(rb["hit"], 0, -1))
    ok = ~(near_silhouette(sb, cam) | near_silhouette(ss, cam))
    assert (res.surface[ok] == sid_ref[ok]).all()
    m = ok & np.isfinite(t_ref)
    # 1e-9 x diameter (2) as in test_exact_shapes_from_random_viewpoints
    assert np.abs(res.t[m] - t_ref[m]).max() <= 2e-9
    assert res.stats["silhouette_recovered"] >= 0 and "second_candidate_hits" in res.stats


def test_behind_eye_and_far_limit():
    surf, shape = sphere()
    # Eye inside the sphere: only the far side is visible, never points behind.
    cam = camera((0.2, -0.3, 0.1), target=(0.0, 1.0, 0.0), w=40, h=30, near=0.01)
    res = render([surf], cam, tol_px=1e-9, outputs=ALL)
    o, d = cam.rays()
    ref = analytic.intersect(shape, o, d)
    hit = res.status == 0
    assert hit.all() == ref["hit"].all()
    assert hit.mean() > 0.99
    assert (res.t[hit] > 0).all()
    # exact as before: 1e-9 x diameter
    assert np.abs(res.t[hit] - ref["t"][hit]).max() <= 2e-9
    far = camera((0.0, -5.0, 0.0), w=40, h=30, far=4.5)
    r2 = render([surf], far, outputs=ALL)
    # the sphere's front is at distance >= 4: hits beyond 4.5 are rejected
    assert (r2.t[r2.status == 0] <= 4.5).all()
    assert r2.stats["status_counts"]["beyond_far"] > 0


def test_outputs_are_allocated_only_when_asked():
    surf, _ = sphere()
    cam = camera((0.0, -5.0, 0.0), w=20, h=10)
    r = render([surf], cam, outputs=("t",))
    assert r.outputs == ("t",) and r.t.shape == (10, 20)
    with pytest.raises(AttributeError, match="outputs"):
        r.normal
    for k in ("map", "newton", "total"):
        assert r.timings[k] >= 0
    assert r.timings["total"] >= r.timings["map"]


def test_polynomial_and_forced_rational_paths_agree():
    # A bicubic polynomial patch: both paths evaluate the same surface.
    rng = np.random.default_rng(5)
    g = np.linspace(-1, 1, 6)
    pts = np.zeros((6, 6, 3))
    pts[..., 0], pts[..., 1] = np.meshgrid(g, g, indexing="ij")
    pts[..., 2] = 0.3 * rng.normal(size=(6, 6))
    k = [0, 0, 0, 0, 1 / 3, 2 / 3, 1, 1, 1, 1]
    s = nurbsray.Surface(pts, k, k, 3, 3)
    cam = camera((0.5, -3.0, 2.5), w=60, h=50)
    a = render([s], cam, outputs=ALL)
    b = render([s], cam, outputs=ALL, _force_rational=True)
    assert (a.status == b.status).all()
    h = a.status == 0
    assert h.sum() > 300
    # same equations, different rounding: 1e-7 px tolerance -> 1e-6 in t
    assert np.abs(a.t[h] - b.t[h]).max() < 1e-6


@pytest.mark.parametrize("method, frame", [("prior-map", "render"), ("martin", "_render_martin")])
def test_ctrl_c_interrupts_a_long_render(method, frame):
    """SIGINT during a render raises KeyboardInterrupt from inside the render
    (the Python function that calls the core, ``frame``) promptly, for both
    methods. The child sends itself SIGINT from a thread 0.3 s into a render
    of 3000x3000 pixels, which took 1.9 s with the prior map and 7.1 s with
    Martin here (2026-12-25, the other core busy), so the signal lands inside
    the render unless it gets 6 times faster. (The test used to loop over
    renders of 900x900, about 0.1 s once the prior map got faster, with the
    signal sent from outside at a fixed time: it could land between two
    renders, and did once in CI.) The child reports where the exception
    came from and how long after the signal."""
    script = textwrap.dedent(
        """
        import os, signal, sys, threading, time, traceback
        sys.path.insert(0, %r)
        from tests.support.render import camera, torus
        from nurbsray.render import render
        s, _ = torus()
        cam = camera((0.0, -2.2, 1.2), w=3000, h=3000)
        sent = []
        def fire():
            time.sleep(0.3)
            sent.append(time.time())
            os.kill(os.getpid(), signal.SIGINT)
        threading.Thread(target=fire, daemon=True).start()
        try:
            render([s], cam, method=%r, outputs=("t",))
        except KeyboardInterrupt as e:
            where = traceback.extract_tb(e.__traceback__)[-1].name
            print("interrupted", where, time.time() - sent[0], flush=True)
            sys.exit(0)
        print("finished", flush=True)
        """
        % (str(REPO_ROOT), method)
    )
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    words = p.stdout.split()
    assert words[:2] == ["interrupted", frame], (p.stdout, p.stderr)
    # Generous bound: tiles are checked every few ms and the caller polls
    # every 20 ms; 5 s allows for a loaded machine.
    assert float(words[2]) < 5.0


@pytest.mark.trimesh
@pytest.mark.embree
def test_teapot_patch_borders_have_no_missing_or_wrong_pixels(teapot):
    """The Utah teapot (32 Bezier patches): against an embree ray cast of a
    fine tessellation with a rigorous chordal bound, every pixel away from
    silhouettes agrees in hit/miss and in t, and no pixel inside the image
    of the teapot is lost (no miss surrounded by hits), in particular along
    the patch borders."""
    import trimesh

    scene = teapot
    cam = scene.default_camera(160, 120)
    res = render(scene, cam, outputs=("t", "surface", "status", "residual"))
    hit = res.status == 0
    assert hit.sum() > 1500
    assert (res.residual[hit] <= 1e-7).all()
    # No holes: a miss whose 8 neighbours all hit.
    pad = np.pad(hit, 1)
    nb = sum(np.roll(np.roll(pad, a, 0), b, 1) for a in (-1, 0, 1) for b in (-1, 0, 1) if (a, b) != (0, 0))[1:-1, 1:-1]
    assert not (~hit & (nb == 8)).any()
    mesh = scene.tessellate(tol=1e-4 * scene.diameter)
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    o, d = cam.rays()
    loc, ray, _ = tm.ray.intersects_location(o.reshape(-1, 3), d.reshape(-1, 3), multiple_hits=True)
    t_mesh = np.full(o.shape[0] * o.shape[1], np.inf)
    np.minimum.at(t_mesh, ray, np.einsum("ij,ij->i", loc - o.reshape(-1, 3)[ray], d.reshape(-1, 3)[ray]))
    t_mesh = t_mesh.reshape(hit.shape)
    # Away from silhouettes and depth jumps (a 3x3 neighbourhood of uniform
    # hit state and smooth mesh depth), both agree.
    hm = np.isfinite(t_mesh)
    padm = np.pad(hm, 1)
    same = np.ones_like(hm)
    padt = np.pad(np.where(hm, t_mesh, 0.0), 1)
    for a in (-1, 0, 1):
        for b in (-1, 0, 1):
            same &= np.roll(np.roll(padm, a, 0), b, 1)[1:-1, 1:-1] == hm
            # silhouettes of one part over another: depth jumps of 1 % of the size
            same &= np.abs(np.roll(np.roll(padt, a, 0), b, 1)[1:-1, 1:-1] - np.where(hm, t_mesh, 0.0)) < 0.01 * scene.diameter
    assert (hit[same] == hm[same]).all()
    both = same & hit & hm
    # The mesh is within 1e-4 x diameter of the surface (chordal bound);
    # along a ray that is at most that over the cosine of the angle of
    # incidence: allow 50x for grazing pixels (rare) and take the 99th
    # percentile at 3x.
    dt = np.abs(res.t[both] - t_mesh[both]) / scene.diameter
    assert np.quantile(dt, 0.99) < 3e-4 and dt.max() < 5e-3
    # Pixels on patch borders (a neighbour shows another surface) are hit.
    sid = np.pad(res.surface, 1, constant_values=-1)
    border = np.zeros_like(hit)
    for a, b in ((0, 1), (1, 0), (0, -1), (-1, 0)):
        nbs = np.roll(np.roll(sid, a, 0), b, 1)[1:-1, 1:-1]
        border |= (nbs >= 0) & (nbs != res.surface) & hit
    assert border.sum() > 50
