"""``render(..., window=(x0, y0, x1, y1))``: a pixel window of a camera.

A window's arrays must be bitwise identical to ``full[y0:y1, x0:x1]`` of
the whole render, for every method and every output: that is what makes
tiles (``nurbsray.distributed.render``) exact. The windows cover odd
sizes, the image edges and corners, single pixels, single rows and
columns, and windows cut through silhouettes; the scenes cover perspective
and orthographic cameras, the silhouette margin (rescue and borrowing
reach ``margin`` pixels into the halo) and a tessellation error so large
(``camera/fov_1e-3_close``: margin 654 px) that the renderer builds the
window's map at once instead of band by band. Stats of the windows of a
tiling add up to the whole render's.
"""

from __future__ import annotations

import functools
from typing import List, Tuple

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import nurbsray
from nurbsray import Camera
from nurbsray.render import METHODS
from nurbsray.result import OUTPUTS

from tests.support.scenes import shapes_scene

Window = Tuple[int, int, int, int]


def _scenes():
    duck = nurbsray.scenes.duck()
    shp = shapes_scene()
    return {
        # a perspective view with silhouettes against the background and between surfaces
        "duck": (duck, duck.default_camera(73, 51)),
        # exact shapes, the surfaces overlapping in the image
        "shapes": (shp, Camera.look_at((0.0, -9.0, 3.0), (0.0, 0.0, 0.0), (0, 0, 1), 45.0, 61, 37)),
        # an orthographic view
        "shapes-ortho": (shp, Camera.orthographic((0.0, -9.0, 3.0), (0.0, 0.0, 0.0), (0, 0, 1), 5.0, 45, 29)),
    }


SCENES = _scenes()


@functools.lru_cache(maxsize=None)
def full(name: str, method: str) -> nurbsray.RenderResult:
    scene, cam = SCENES[name]
    return nurbsray.render(scene, cam, method=method, outputs=OUTPUTS)


def windows(w: int, h: int) -> List[Window]:
    """Edges, corners, single pixels, rows and columns, odd sizes, the whole image."""
    return [
        (0, 0, w, h),
        (0, 0, 1, 1),
        (w - 1, h - 1, w, h),
        (w - 1, 0, w, 1),
        (0, h - 1, 1, h),
        (w // 2, h // 2, w // 2 + 1, h // 2 + 1),
        (0, 0, w, 1),
        (0, h - 1, w, h),
        (0, 0, 1, h),
        (w - 1, 0, w, h),
        (3, 5, 3 + 17, 5 + 11),
        (1, 2, w - 1, h - 3),
        (w // 3, 0, w // 3 + 9, h),
        (0, h // 3, w, h // 3 + 7),
        (w - 13, h - 9, w, h),
    ]


def assert_same_pixels(win_res: nurbsray.RenderResult, ref: nurbsray.RenderResult, win: Window) -> None:
    x0, y0, x1, y1 = win
    assert win_res.shape == (y1 - y0, x1 - x0)
    assert win_res.window == win
    assert win_res.outputs == ref.outputs == OUTPUTS
    for k in OUTPUTS:
        a, b = getattr(win_res, k), getattr(ref, k)[y0:y1, x0:x1]
        assert a.dtype == b.dtype and a.shape == b.shape, k
        # bitwise: NaN payloads and signed zeros included
        assert a.tobytes() == b.tobytes(), f"{k} differs in window {win}"


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", sorted(SCENES))
def test_window_pixels_are_those_of_the_full_render(name: str, method: str) -> None:
    scene, cam = SCENES[name]
    ref = full(name, method)
    assert ref.hit.any() and (~ref.hit).any()  # silhouettes inside the image
    for win in windows(cam.width, cam.height):
        r = nurbsray.render(scene, cam, method=method, outputs=OUTPUTS, window=win)
        assert_same_pixels(r, ref, win)


@settings(max_examples=30)
@given(data=st.data())
def test_random_windows(data) -> None:
    """Arbitrary windows (hypothesis, derandomized in CI) of every method."""
    name = data.draw(st.sampled_from(sorted(SCENES)))
    method = data.draw(st.sampled_from(METHODS))
    scene, cam = SCENES[name]
    x0 = data.draw(st.integers(0, cam.width - 1))
    x1 = data.draw(st.integers(x0 + 1, cam.width))
    y0 = data.draw(st.integers(0, cam.height - 1))
    y1 = data.draw(st.integers(y0 + 1, cam.height))
    win = (x0, y0, x1, y1)
    assert_same_pixels(nurbsray.render(scene, cam, method=method, outputs=OUTPUTS, window=win), full(name, method), win)


@pytest.mark.parametrize("method", METHODS)
def test_window_of_a_map_held_at_once(method: str) -> None:
    """A tessellation error of hundreds of pixels (margin > MAX_HALO): the
    window's map is rasterized in one piece, with a halo of the whole margin."""
    case = nurbsray.stress.get_case("camera/fov_1e-3_close", 24)
    scene, cam = case.scene, case.camera
    ref = nurbsray.render(scene, cam, method=method, outputs=OUTPUTS)
    if method.startswith("prior-map"):  # the map methods (Martin and clipping have no map)
        assert ref.stats["margin_px"] > 64  # the renderer's MAX_HALO: the path under test
    for win in [(0, 0, 1, 1), (5, 7, 19, 12), (23, 0, 24, 24), (0, 20, 24, 24)]:
        assert_same_pixels(nurbsray.render(scene, cam, method=method, outputs=OUTPUTS, window=win), ref, win)


@pytest.mark.parametrize("method", METHODS)
def test_window_stats_add_up_to_the_full_render(method: str) -> None:
    """Per-pixel counts of a window are those of its pixels: over a tiling they sum to the whole render's."""
    scene, cam = SCENES["duck"]
    ref = full("duck", method)
    tiles = [(x, y, min(x + 20, cam.width), min(y + 16, cam.height)) for y in range(0, cam.height, 16) for x in range(0, cam.width, 20)]
    parts = [nurbsray.render(scene, cam, method=method, outputs=OUTPUTS, window=w).stats for w in tiles]
    for key in ("rays", "hits", "total_iterations", "certified", "z_fighting"):
        assert sum(p[key] for p in parts) == ref.stats[key], key
    for name, count in ref.stats["status_counts"].items():
        assert sum(p["status_counts"][name] for p in parts) == count, name
    if method == "bezier-clip":
        assert sum(p["clip_pieces"] for p in parts) == ref.stats["clip_pieces"]
    if method.startswith("prior-map"):
        for key in ("silhouette_recovered", "silhouette_tried", "second_candidate_hits", "rescued", "lost"):
            assert sum(p[key] for p in parts) == ref.stats[key], key
        # the map figures are the whole camera's, in every window
        for key in ("margin_px", "tessellation_error_px", "triangles", "spans", "culled_spans"):
            assert all(p[key] == ref.stats[key] for p in parts), key
    assert parts[0]["rays"] == 20 * 16


def test_lambert_shading_of_a_window_is_that_of_the_full_image() -> None:
    """``shade`` uses the window's own view directions (``RenderResult.window``)."""
    scene, cam = SCENES["duck"]
    ref = full("duck", "prior-map")
    win = (10, 7, 50, 40)
    r = nurbsray.render(scene, cam, outputs=OUTPUTS, window=win)
    assert np.array_equal(nurbsray.shade(r), nurbsray.shade(ref)[7:40, 10:50])


def test_window_may_be_a_list_or_numpy_integers() -> None:
    scene, cam = SCENES["shapes"]
    a = nurbsray.render(scene, cam, window=[2, 3, 9, 8])
    b = nurbsray.render(scene, cam, window=tuple(np.array([2, 3, 9, 8])))
    assert a.window == b.window == (2, 3, 9, 8) and a.t.tobytes() == b.t.tobytes()


@pytest.mark.parametrize("method", ["prior-map", "prior-map-rgb8"])
def test_windows_of_one_camera_share_its_map_geometry(method: str) -> None:
    """The second window of a camera reuses the first one's tessellation (``map_cached``), with the same pixels."""
    scene = shapes_scene()  # a scene of its own: no earlier window of it is cached
    cam = Camera.look_at((0.0, -9.0, 3.0), (0.0, 0.0, 0.0), (0, 0, 1), 45.0, 40, 30)
    ref = nurbsray.render(scene, cam, method=method, outputs=OUTPUTS)
    assert ref.stats["map_cached"] is False  # a whole image prepares its own
    a = nurbsray.render(scene, cam, method=method, outputs=OUTPUTS, window=(0, 0, 20, 30))
    b = nurbsray.render(scene, cam, method=method, outputs=OUTPUTS, window=(20, 0, 40, 30))
    assert a.stats["map_cached"] is False and a.timings["map"] > 0
    assert b.stats["map_cached"] is True and b.timings["map"] == 0.0
    assert_same_pixels(a, ref, (0, 0, 20, 30))
    assert_same_pixels(b, ref, (20, 0, 40, 30))
    # another camera, or the same camera bitwise different (one more pixel), prepares again
    other = Camera.look_at((0.0, -9.0, 3.0), (0.0, 0.0, 0.0), (0, 0, 1), 45.0, 41, 30)
    assert nurbsray.render(scene, other, method=method, window=(0, 0, 4, 4)).stats["map_cached"] is False
    # a copy of the scene is another scene (the cache is keyed by the scene object, never by equality)
    copy_ = nurbsray.Scene(list(scene))
    assert nurbsray.render(copy_, cam, method=method, window=(0, 0, 4, 4)).stats["map_cached"] is False
