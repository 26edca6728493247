"""Shared helpers of the render tests (no tests here).

Exact rational sphere, cylinder and torus built directly as
``nurbsray.Surface`` (circle arcs of degree 2 with weights sqrt(2)/2), with
their closed-form descriptions from :mod:`nurbsray.analytic`, and cameras.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

import nurbsray
from nurbsray import _core
from nurbsray import analytic

S = np.sqrt(0.5)
CIRCLE = np.array([(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0)], float)
CIRCLE_W = np.array([1, S, 1, S, 1, S, 1, S, 1])
CIRCLE_K = [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1]
SEMI = np.array([(0, -1), (1, -1), (1, 0), (1, 1), (0, 1)], float)  # (rho, z)
SEMI_W = np.array([1, S, 1, S, 1])
SEMI_K = [0, 0, 0, 0.5, 0.5, 1, 1, 1]


def sphere(center=(0.0, 0.0, 0.0), radius: float = 1.0) -> Tuple[nurbsray.Surface, analytic.Sphere]:
    """Exact sphere, degree (2, 2), 9 x 5 control points."""
    c = np.asarray(center, float)
    pts = np.zeros((9, 5, 3))
    pts[..., 0] = CIRCLE[:, None, 0] * SEMI[None, :, 0]
    pts[..., 1] = CIRCLE[:, None, 1] * SEMI[None, :, 0]
    pts[..., 2] = SEMI[None, :, 1]
    s = nurbsray.Surface(c + radius * pts, CIRCLE_K, SEMI_K, 2, 2, CIRCLE_W[:, None] * SEMI_W[None, :])
    return s, analytic.Sphere(tuple(c), radius)


def cylinder(radius: float = 1.0, height: float = 2.0, z0: float = -1.0):
    """Exact open cylinder about z, degree (2, 1), 9 x 2 control points."""
    pts = np.zeros((9, 2, 3))
    pts[..., 0] = radius * CIRCLE[:, None, 0]
    pts[..., 1] = radius * CIRCLE[:, None, 1]
    pts[:, 0, 2] = z0
    pts[:, 1, 2] = z0 + height
    s = nurbsray.Surface(pts, CIRCLE_K, [0, 0, 1, 1], 2, 1, np.repeat(CIRCLE_W[:, None], 2, axis=1))
    return s, analytic.Cylinder((0.0, 0.0, z0), (0.0, 0.0, z0 + height), radius)


def torus(R: float = 1.0, r: float = 0.35):
    """Exact ring torus about z, degree (2, 2), 9 x 9 control points."""
    pts = np.zeros((9, 9, 3))
    rho = R + r * CIRCLE[None, :, 0]
    pts[..., 0] = CIRCLE[:, None, 0] * rho
    pts[..., 1] = CIRCLE[:, None, 1] * rho
    pts[..., 2] = r * CIRCLE[None, :, 1]
    s = nurbsray.Surface(pts, CIRCLE_K, CIRCLE_K, 2, 2, CIRCLE_W[:, None] * CIRCLE_W[None, :])
    return s, analytic.Torus((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), R, r)


def camera(eye, target=(0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0), fov=40.0, w=64, h=48, ortho=False, size=None, near=0.0, far=np.inf):
    """A CameraData (perspective by default; ``size`` = view height for orthographic)."""
    a = lambda x: np.asarray(x, dtype=np.float64)
    return _core.CameraData(a(eye), a(target), a(up), ortho, size if ortho else fov, w, h, near, far)


def rays_at(cam, offsets=(0.0, 0.0)):
    """Rays of every pixel with its centre moved by ``offsets`` = (dcol, drow) pixels."""
    right, upv, fwd = (np.asarray(v) for v in cam.basis())
    ex, ey = cam.extent()
    o, d = cam.rays()
    h, w = d.shape[:2]
    j = np.arange(w)[None, :] + 0.5 + offsets[0]
    i = np.arange(h)[:, None] + 0.5 + offsets[1]
    sx = 2.0 * j / w - 1.0
    sy = 1.0 - 2.0 * i / h
    X = (sx * ex)[..., None] * np.ones((h, 1, 1))
    Y = (sy * ey)[..., None] * np.ones((1, w, 1))
    eye = o[0, 0] if np.allclose(d, d[0, 0]) is False else None
    persp = not np.allclose(d, d[0, 0])
    if persp:
        dd = fwd + X * right + Y * upv
        dd /= np.linalg.norm(dd, axis=-1, keepdims=True)
        oo = np.broadcast_to(o[0, 0], dd.shape)
        return np.array(oo), dd
    centre = o[h // 2, w // 2] - (((2.0 * (w // 2 + 0.5) / w - 1) * ex) * right + ((1 - 2.0 * (h // 2 + 0.5) / h) * ey) * upv)
    del eye
    oo = centre + X * right + Y * upv
    return oo, np.broadcast_to(fwd, oo.shape).copy()
