"""Bad arguments of ``nurbsray.distributed``: each raises ValueError or
TypeError naming the argument, before any task runs (except the values of
render keywords, which the tasks check: see test_distributed.py)."""

from __future__ import annotations

import numpy as np
import pytest

from nurbsray import Camera, distributed

from tests.support.bad_input import Bad, check_bad, table
from tests.support.render import sphere

pytestmark = pytest.mark.dask

SURF, _ = sphere()
CAM = Camera.look_at((0.0, -5.0, 0.0), (0, 0, 0), (0, 0, 1), 40.0, 8, 8)
O, D = np.zeros((4, 3)), np.tile([0.0, 1.0, 0.0], (4, 1))

TARGETS = {
    "render": lambda scene=[SURF], camera=CAM, **kw: distributed.render(scene, camera, **kw),
    "render_frames": lambda scene=[SURF], cameras=(CAM,), **kw: distributed.render_frames(scene, cameras, **kw),
    "intersect": lambda scene=[SURF], origins=O, directions=D, **kw: distributed.intersect(scene, origins, directions, **kw),
    "tiles": lambda width=8, height=8, tile=4: distributed.tiles(width, height, tile),
}

ROWS = [
    Bad("render", "tile", 0, ValueError, "tile"),
    Bad("render", "tile", -4, ValueError, "tile"),
    Bad("render", "tile", 2.5, TypeError, "tile"),
    Bad("render", "tile", (4, 0), ValueError, "tile"),
    Bad("render", "tile", (4, 4, 4), ValueError, "tile"),
    Bad("render", "tile", "16", TypeError, "tile"),
    Bad("render", "window", (0, 0, 4, 4), TypeError, "window"),  # the tiles are its windows
    Bad("render", "camera", "cam", TypeError, "camera"),
    Bad("render", "colour", "red", TypeError, "colour"),  # not a keyword of nurbsray.render
    Bad("render", "progress", "yes", TypeError, "progress"),
    Bad("render", "client", 42, TypeError, "client"),
    Bad("render_frames", "cameras", CAM, TypeError, "cameras"),
    Bad("render_frames", "cameras", [CAM, "cam"], TypeError, r"cameras\[1\]"),
    Bad("render_frames", "window", (0, 0, 4, 4), TypeError, "window"),
    Bad("render_frames", "progress", 1, TypeError, "progress"),
    Bad("intersect", "all_hits", True, ValueError, "all_hits", dict(method="bezier-clip")),
    Bad("intersect", "chunk", 0, ValueError, "chunk"),
    Bad("intersect", "chunk", 1.5, TypeError, "chunk"),
    Bad("intersect", "origins", np.zeros((4, 2)), ValueError, "origins"),
    Bad("intersect", "directions", np.zeros((3, 3)), ValueError, "directions"),
    Bad("intersect", "origins", np.full((4, 3), np.nan), ValueError, "origins"),
    Bad("intersect", "client", object(), TypeError, "client"),
    Bad("tiles", "width", 0, ValueError, "width"),
    Bad("tiles", "height", -1, ValueError, "height"),
    Bad("tiles", "tile", 0, ValueError, "tile"),
]


@pytest.mark.parametrize("row", table(ROWS))
def test_bad_argument(row: Bad) -> None:
    check_bad(row, TARGETS)
