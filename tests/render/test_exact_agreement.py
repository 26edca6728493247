"""Issue 14, exactness goal 2: the prior map and Martin agree at every pixel
at ``tol_px=1e-10`` on the bundled models (hit/miss, and depth within 1e-8
of the scene's diameter), at several image sizes: the map's tessellation,
margin and layers change with the size, so agreement at one size says
little about another. The same check on the bench's scaling grids and the
Rhino mechanical part, below."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import nurbsray

OUTS = ("t", "surface", "status")


def _depths(scene: Any, size: int, method: str) -> np.ndarray:
    """The (size, size) ray distances of ``method`` at ``tol_px=1e-10`` (inf: miss)."""
    cam = scene.default_camera(size, size)
    return np.asarray(nurbsray.render(scene, cam, method=method, tol_px=1e-10, max_iter=64, outputs=OUTS).t)


def _disagreements_of(a: np.ndarray, b: np.ndarray, diameter: float) -> list:
    """Pixels where depth maps ``a`` and ``b`` differ in hit/miss or in depth."""
    ha, hb = np.isfinite(a), np.isfinite(b)
    both = ha & hb
    # Depth within 1e-8 of the diameter is the figure. Both methods
    # converge to within 1e-10 px of the pixel centre, so two hits of the
    # same root differ by ~1e-11 of the diameter (measured: at most 5e-11);
    # a different root differs by far more than 1e-8.
    off = np.zeros_like(both)
    off[both] = np.abs(a[both] - b[both]) > 1e-8 * diameter
    return [(int(y), int(x)) for y, x in np.argwhere((ha != hb) | off)]


def _disagreements(name: str, size: int) -> list:
    scene = getattr(nurbsray.scenes, name)()
    a, b = (_depths(scene, size, m) for m in ("prior-map", "martin"))
    return _disagreements_of(a, b, float(scene.diameter))


CASES = [
    (n, s)
    for n in ("duck", "teapot", "teacup", "teaspoon")
    for s in (48, 64, 96, 192, 384, 512, 640, 768)
] + [("teapot", s) for s in (256, 320, 448)]


@pytest.mark.parametrize(("name", "size"), CASES)
def test_prior_map_agrees_with_martin_at_every_pixel(name: str, size: int) -> None:
    assert _disagreements(name, size) == []


@pytest.mark.parametrize(("n_patches", "size"), [(100, 512), (1000, 256), (1000, 512), (1000, 768)])
def test_the_scaling_grids_of_100_and_1000_patches_agree_with_martin_and_clipping(n_patches: int, size: int) -> None:
    """The bench's scaling grids of 100 and 1,000 bicubic patches, each
    perturbed on its own (every seam a small step where one patch's edge
    may stand in front of its neighbour): the prior map agrees at every
    pixel with Martin and with Bézier clipping, which excludes every part
    of every patch by convex hulls (an answer independent of both Newton
    intersectors). On the 1,000 grid the prior map once reported the
    farther patch at one pixel at 256², 512² and 768², where the nearer
    patch's layer beside the pixel lay 0.42 footprints behind the hit
    (`BORROWED_BEHIND_FOOT`). The 10,000-patch grid is a known gap
    (README, "Accuracy")."""
    from nurbsray.benchmarks.suite import _grid_scene

    scene = _grid_scene(n_patches)
    t = {m: _depths(scene, size, m) for m in ("prior-map", "martin", "bezier-clip")}
    # the grid fills a sixth of the image or more (about 50,000 of 262,144
    # pixels at 512² for 100 patches, 45,000 for 1,000)
    assert np.isfinite(t["martin"]).sum() > 0.15 * size * size
    for m in ("prior-map", "bezier-clip"):
        # hit/miss, and depth within 1e-8 of the diameter, as above
        assert _disagreements_of(t[m], t["martin"], float(scene.diameter)) == [], m


@pytest.mark.parametrize(("n_patches", "size"), [(1000, 512), (10000, 512), (3000, 96), (3000, 160)])
def test_the_crowded_scaling_grids_lose_no_hit(n_patches: int, size: int) -> None:
    """Exactness goal 1 in part, on the bench's scaling grids (each patch
    perturbed on its own) where patches are 1 to 7 pixels wide: the prior
    map reports a hit exactly where Bézier clipping does (and Martin, on the
    1,000 grid; on larger grids Martin alone takes seconds). Here a pixel
    without a layer of its own sees more surfaces in its window than its cap
    of borrowed candidates; when the hulls excluded those candidates but not
    every surface around the pixel, the miss once stood unproven (1 and 2
    lost hits at 512², 32 and 27 on the 3,000 grid at 96² and 160²).
    Hit/miss only: the farther root that the prior map still reports at a
    few pixels of the 3,000 and 10,000 grids is a known gap (README,
    "Accuracy")."""
    from nurbsray.benchmarks.suite import _grid_scene

    scene = _grid_scene(n_patches)
    methods = ("prior-map", "bezier-clip") + (("martin",) if n_patches <= 1000 else ())
    hit = {m: np.isfinite(_depths(scene, size, m)) for m in methods}
    ref = hit["bezier-clip"]
    # the grid covers about a sixth of the image (45,000 pixels at 512²)
    assert ref.sum() > 0.15 * size * size
    for m in methods:
        lost = np.argwhere(ref & ~hit[m]).tolist()
        extra = np.argwhere(~ref & hit[m]).tolist()
        assert lost == [] and extra == [], (m, lost, extra)


def _grid_block(centre: int) -> tuple:
    """The 7x7 patches of the bench's 10,000-patch grid about patch
    ``centre``, rendered by the prior map and Bézier clipping at
    ``tol_px=1e-10`` with the whole grid's default camera at 512²: the two
    depth maps and the block's diameter."""
    from nurbsray.benchmarks.suite import _grid_scene

    full = _grid_scene(10000)
    cam = full.default_camera(512, 512)
    surfs = list(full)
    i0, j0 = divmod(centre, 100)
    scene = nurbsray.Scene([surfs[i * 100 + j] for i in range(i0 - 3, i0 + 4) for j in range(j0 - 3, j0 + 4)])
    a, b = (np.asarray(nurbsray.render(scene, cam, method=m, tol_px=1e-10, max_iter=64, outputs=OUTS).t) for m in ("prior-map", "bezier-clip"))
    return a, b, float(scene.diameter)


@pytest.mark.parametrize("centre", [4755, 1895])
def test_a_patch_edge_standing_in_front_by_a_sliver_is_found(centre: int) -> None:
    """The 7x7 patches of the bench's 10,000-patch grid about patch
    ``centre`` (``_grid_block``; patches about 2 pixels wide there): the
    prior map agrees with Bézier clipping at every pixel. At one pixel of each, a neighbouring patch's edge stands in front
    of the hit over a sliver narrower than the tessellation's chord error
    (0.02 and 0.014 px from that patch's boundary, 7e-4 and 2e-3 of the
    grid's diameter in front): no layer shows it and Newton from the
    neighbour's layer leaves the domain or diverges, which once left the
    farther root standing. A failed candidate about the hit's depth whose
    surface the hulls do not exclude in front of the hit is now searched."""
    prior, clip, diameter = _grid_block(centre)
    # 49 patches of 3 to 4 pixels each (150 and 188 hit pixels): more than 2
    assert np.isfinite(clip).sum() > 100
    # hit/miss, and depth within 1e-8 of the (sub-scene's) diameter, as above
    assert _disagreements_of(prior, clip, diameter) == []


@pytest.mark.parametrize("centre", [1604, 5716])
def test_the_other_sheet_of_the_hits_own_patch_is_found(centre: int) -> None:
    """As above, about patch ``centre``. At one pixel of each, the nearest
    root lies on the hit's own patch, on its other sheet: the patch turns
    away from the camera just before its edge (the reference root is at
    u = 0.995 of patch 1604, v = 0.999 of patch 5716), so its back shows in
    front of the hit over a sliver that no layer of the map holds. Newton
    keeps to the sheet of its start, which once left the farther root
    standing. Unless the exact Bernstein form of the projection's Jacobian
    proves every piece that the ray may meet in front of the hit to lie on
    the hit's sheet, the patch is now searched in front of the hit."""
    prior, clip, diameter = _grid_block(centre)
    # 49 patches, about 2 pixels wide here (91 and 197 hit pixels): the
    # block is in view, not a handful of stray pixels
    assert np.isfinite(clip).sum() > 60
    # hit/miss, and depth within 1e-8 of the (sub-scene's) diameter, as above
    assert _disagreements_of(prior, clip, diameter) == []


@pytest.mark.rhino3dm
def test_the_rhino_mechanical_part_agrees_with_martin_at_every_pixel(mechpart: Any) -> None:
    """Exactness goal 2's check on a model that is not bundled: the trimmed
    Rhino mechanical part (41 faces) at 512², tol_px 1e-10. Where a
    neighbouring face's edge stands in front of the hit by a hair, the prior
    map once reported the farther root (4 pixels); now the cap's left-out
    faces nearer than the hit are solved from their layers."""
    a, b = (_depths(mechpart, 512, m) for m in ("prior-map", "martin"))
    assert np.isfinite(b).sum() > 40_000  # the part covers about 44,600 pixels
    # hit/miss, and depth within 1e-8 of the diameter, as above
    assert _disagreements_of(a, b, float(mechpart.diameter)) == []


@pytest.mark.parametrize("size", [64, 256])
def test_spheres_smaller_than_a_pixel_lose_no_hit(size: int) -> None:
    """Exactness goal 1 on the stress case of 24 spheres of radius 0.3
    pixel (point sampling: a pixel is hit if its centre ray hits). At 256²
    no triangle of one sphere's tessellation holds a pixel centre, so the
    map had no layer anywhere near it and the pixel its centre ray hits
    was a miss without a solve (1 lost hit). Such spans now mark the
    pixels about their image for the certified search. Every pixel off
    the ±1e-3 px band must agree with the closed form, for all three
    intersectors."""
    from nurbsray.stress import get_case, run_case

    case = get_case("tiny/subpixel_spheres", size)
    for method in ("prior-map", "martin", "bezier-clip"):
        ev = run_case(case, method)
        # a few spheres' centre rays hit (3 pixels at 256², 4 at 64²)
        assert ev.status_counts.get("converged", 0) >= 2, (method, ev.status_counts)
        assert ev.wrong == 0, (method, ev.wrong_status_counts)
