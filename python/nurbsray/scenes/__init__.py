"""Bundled models (package data in ``nurbsray/scenes/data``; credits in
``data/NOTICE``).

The teapot, teacup and duck are z-up; the teaspoon lies along y. The teapot, teacup and teaspoon have outward normals
(``Su x Sv``); the duck keeps the orientation of its source data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import bpt, json_format
from ..scene import Scene
from ..surface import Surface

__all__ = ["teapot", "teacup", "teaspoon", "duck", "DATA"]

#: Directory of the bundled files.
DATA = Path(__file__).resolve().parent / "data"


def teapot() -> Scene:
    """The Newell (Utah) teapot: 32 bicubic Bezier patches, with bottom.

    Generated from freeglut's MIT-licensed tables by ``data/make_teapot.py``.
    As in freeglut (and the original Newell data), the four patches of the
    lid knob's top have two control points offset by 0.002 from the pole
    instead of a fully collapsed edge.

    Returns
    -------
    Scene
    """
    return bpt.read(DATA / "teapot.bpt")[0]


def _reoriented(scene: Scene, z_up: bool) -> Scene:
    """Swap u and v (reversing the orientation) and, if ``z_up``, rotate
    +90 degrees about x: (x, y, z) -> (x, -z, y)."""
    out = []
    for s in scene:
        p = s.points
        if z_up:
            p = np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)
        q = p.transpose(1, 0, 2)
        (ku, kv), (du, dv) = s.knots, s.degree
        w = None if s.weights is None else s.weights.T
        out.append(Surface(np.ascontiguousarray(q), kv, ku, dv, du, None if w is None else np.ascontiguousarray(w)))
    return Scene(out)


def teacup() -> Scene:
    """Martin Newell's teacup: 26 bicubic Bezier patches (freeglut data).

    The data file is y-up and inward-oriented as read by
    :func:`nurbsray.load`; this function turns it z-up and outward.

    Returns
    -------
    Scene
    """
    return _reoriented(bpt.read(DATA / "teacup.bpt")[0], z_up=True)


def teaspoon() -> Scene:
    """Martin Newell's teaspoon: 16 bicubic Bezier patches (freeglut data;
    the original data, with its small gap at the top). It lies along the y
    axis; it is turned outward like :func:`teacup` (no rotation).

    Returns
    -------
    Scene
    """
    return _reoriented(bpt.read(DATA / "teaspoon.bpt")[0], z_up=False)


def duck() -> Scene:
    """The geomdl-examples duck: 3 bicubic NURBS surfaces (body rational).

    Returns
    -------
    Scene
    """
    return json_format.read(DATA / "duck.json")[0]
