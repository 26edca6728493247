"""Bad arguments of the intersection layer: nurbsray.intersect (both
methods, and ``all_hits``), the Martin and Bézier-clipping renderers on
camera rays (``_render_martin``, ``_render_clip``) and the core bindings
``_core.martin_intersect`` and ``_core.clip_intersect``, which validate on
their own (for callers of _core). Invalid input raises ValueError/TypeError naming the argument;
random malformed input never crashes.

The table lists (call, argument, bad value, exception, message pattern);
the property-based test below it calls intersect with generated malformed
input (tests/support/bad_input.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given

import nurbsray
from nurbsray import _core, intersect
from nurbsray.intersect import _render_clip, _render_martin

from tests.support.bad_input import CFG, SCENE, Bad, check_bad, check_call, malformed, post_result, table
from tests.support.martin import core_camera, sphere

O = np.array([[0.0, 0.0, 5.0], [3.0, 3.0, 5.0]])
D = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
SURF = sphere()
CORE_SCENE = _core.SceneData([SURF._raw])
CAMERA = core_camera()

TARGETS = {
    "intersect": lambda scene=SURF, origins=O, directions=D, **kw: intersect(scene, origins, directions, **kw),
    "_render_martin": lambda camera=CAMERA, **kw: _render_martin(sphere(), camera, **kw),
    "_core.martin_intersect": lambda origins=O, directions=D, **kw: _core.martin_intersect(
        CORE_SCENE, origins, directions, **kw
    ),
    "_render_clip": lambda camera=CAMERA, **kw: _render_clip(sphere(), camera, **kw),
    "_core.clip_intersect": lambda origins=O, directions=D, **kw: _core.clip_intersect(
        CORE_SCENE, origins, directions, **kw
    ),
}
CLIP = dict(method="bezier-clip")

ROWS = [
    Bad("intersect", "origins", np.zeros((2, 2)), ValueError, "origins"),
    Bad("intersect", "origins", np.zeros(3), ValueError, "origins"),
    Bad("intersect", "origins", [[0, 0, np.nan], [0, 0, 1]], ValueError, "origins"),
    Bad("intersect", "origins", [[0, 0, np.inf], [0, 0, 1]], ValueError, "origins"),
    Bad("intersect", "origins", "abc", TypeError, "origins"),
    Bad("intersect", "origins", np.zeros((2, 3), dtype=complex), TypeError, "origins"),
    Bad("intersect", "directions", np.zeros((3, 3)), ValueError, "directions"),
    Bad("intersect", "directions", [[0, 0, 0], [0, 0, 1]], ValueError, "directions"),
    Bad("intersect", "directions", [[0, 0, np.nan], [0, 0, 1]], ValueError, "directions"),
    Bad("intersect", "directions", [[1e308, 1e308, 0], [0, 0, 1]], ValueError, "directions"),
    Bad("intersect", "directions", None, TypeError, "directions"),
    Bad("intersect", "method", "prior-map", ValueError, "method"),
    Bad("intersect", "method", "newton", ValueError, "method"),
    Bad("intersect", "method", 3, TypeError, "method"),
    Bad("intersect", "tol", 0.0, ValueError, "tol"),
    Bad("intersect", "tol", -1e-3, ValueError, "tol"),
    Bad("intersect", "tol", np.nan, ValueError, "tol"),
    Bad("intersect", "tol", "x", TypeError, "tol"),
    Bad("intersect", "max_iter", 0, ValueError, "max_iter"),
    Bad("intersect", "max_iter", 2.5, TypeError, "max_iter"),
    Bad("intersect", "max_iter", True, TypeError, "max_iter"),
    Bad("intersect", "max_iter", 10**6, ValueError, "max_iter"),
    Bad("intersect", "t_max", 0.0, ValueError, "t_max"),
    Bad("intersect", "t_max", -1.0, ValueError, "t_max"),
    Bad("intersect", "t_max", np.nan, ValueError, "t_max"),
    Bad("intersect", "t_max", 1e-3, ValueError, "t_max", dict(t_min=1e-2)),  # t_max <= t_min
    Bad("intersect", "t_min", -1.0, ValueError, "t_min"),
    Bad("intersect", "t_min", np.inf, ValueError, "t_min"),
    Bad("intersect", "outputs", ("t", "colour"), ValueError, "outputs"),
    Bad("intersect", "outputs", (1,), TypeError, "outputs"),
    Bad("intersect", "outputs", 5, TypeError, "outputs"),
    Bad("intersect", "flatness", 0.0, ValueError, "flatness"),
    Bad("intersect", "flatness", np.inf, ValueError, "flatness"),
    Bad("intersect", "flatness", "x", TypeError, "flatness"),
    *(Bad("intersect", "scene", scene, TypeError, "scene") for scene in (None, 3, "sphere", [1, 2], object())),
    Bad("_render_martin", "tol_px", 0.0, ValueError, "tol_px"),
    Bad("_render_martin", "camera", "cam", TypeError, "camera"),
    Bad("_render_martin", "max_iter", 0, ValueError, "max_iter"),
    Bad("_core.martin_intersect", "directions", np.zeros((2, 3)), ValueError, "directions"),
    Bad("_core.martin_intersect", "origins", np.full((2, 3), np.nan), ValueError, "origins"),
    Bad("_core.martin_intersect", "directions", D[:1], ValueError, "directions"),
    Bad("_core.martin_intersect", "outputs", ["bogus"], ValueError, "outputs"),
    # every hit along a ray: Bézier clipping only, named in the message
    Bad("intersect", "all_hits", True, ValueError, "all_hits.*bezier-clip", dict(method="martin")),
    Bad("intersect", "all_hits", True, ValueError, "all_hits.*bezier-clip", dict(method="prior-map")),
    Bad("intersect", "all_hits", "yes", TypeError, "all_hits", CLIP),
    Bad("intersect", "all_hits", 1, TypeError, "all_hits", CLIP),
    Bad("intersect", "tol", 0.0, ValueError, "tol", CLIP),
    Bad("intersect", "tol", np.inf, ValueError, "tol", dict(CLIP, all_hits=True)),
    Bad("intersect", "t_max", 1e-3, ValueError, "t_max", dict(CLIP, t_min=1e-2)),
    Bad("intersect", "t_min", -1.0, ValueError, "t_min", dict(CLIP, all_hits=True)),
    Bad("intersect", "max_iter", 0, ValueError, "max_iter", CLIP),
    Bad("intersect", "outputs", ("t", "colour"), ValueError, "outputs", CLIP),
    Bad("intersect", "directions", [[0, 0, 0], [0, 0, 1]], ValueError, "directions", dict(CLIP, all_hits=True)),
    Bad("intersect", "origins", [[0, 0, np.nan], [0, 0, 1]], ValueError, "origins", dict(CLIP, all_hits=True)),
    Bad("intersect", "threads", 0, ValueError, "threads", CLIP),
    Bad("_render_clip", "tol_px", 0.0, ValueError, "tol_px"),
    Bad("_render_clip", "camera", "cam", TypeError, "camera"),
    Bad("_render_clip", "max_iter", 0, ValueError, "max_iter"),
    Bad("_render_clip", "window", (0, 0, 10**6, 4), ValueError, "window"),
    Bad("_core.clip_intersect", "directions", np.zeros((2, 3)), ValueError, "directions"),
    Bad("_core.clip_intersect", "directions", D[:1], ValueError, "directions", dict(all_hits=True)),
    Bad("_core.clip_intersect", "tol", -1.0, ValueError, "tol"),
    Bad("_core.clip_intersect", "t_max", 0.0, ValueError, "t_max"),
    Bad("_core.clip_intersect", "outputs", ["bogus"], ValueError, "outputs"),
]


@pytest.mark.parametrize("row", table(ROWS))
def test_bad_argument(row: Bad) -> None:
    check_bad(row, TARGETS)


# --------------------------------------------------------------------------- property-based
RAYS_O = np.array([[2.5, -3.0, 2.0], [0.0, -5.0, 0.0], [0, 0, 0.0]])
RAYS_D = np.array([[-2.5, 3.0, -2.0], [0.0, 1.0, 0.0], [0, 0, 1.0]])
INT_KW = dict(scene=SCENE, origins=RAYS_O, directions=RAYS_D, method="martin", tol=None, max_iter=16,
              t_max=math.inf, outputs=("t", "surface", "uv", "normal", "iterations", "status"), t_min=None,
              flatness=2e-3)


CLIP_KW = dict(INT_KW, method="bezier-clip", all_hits=False)


@CFG
@given(malformed(CLIP_KW, arrays=("origins", "directions")))
def test_intersect_clip(kw):
    """Malformed input to Bézier clipping (nearest or every hit) raises or returns, never crashes."""
    def post(r):
        if isinstance(r, nurbsray.AllHits):
            assert r.offsets[0] == 0 and np.all(np.diff(r.offsets) >= 0) and r.offsets[-1] == r.t.shape[0]
        elif "status" in r:
            post_result(r)
    check_call(nurbsray.intersect, kw, CLIP_KW, post)


@CFG
@given(malformed(INT_KW, arrays=("origins", "directions")))
def test_intersect(kw):
    if isinstance(kw["flatness"], float) and 0 < kw["flatness"] < 1e-6:
        return  # legal: an extremely fine (slow) refinement, not malformed
    def post(r):
        if "status" in r:
            post_result(r)
    check_call(nurbsray.intersect, kw, INT_KW, post)
