"""Martin et al. (2000) baseline on exact rational shapes, against closed forms.

The shapes are exact rational NURBS surfaces of revolution built here (the
classical 9-point rational quadratic circle, The NURBS Book section 7.5),
so the closed forms of :mod:`nurbsray.analytic` are their ground truth.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import nurbsray
from nurbsray import Surface, analytic, intersect
from nurbsray.result import Status

W = math.sqrt(0.5)
#: Knots of the full 9-point rational quadratic circle.
CIRCLE_KNOTS = np.array([0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1], float)
#: Unit circle control points (x, y) and weights, starting at (1, 0).
CIRCLE_XY = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1], [1, 0]], float)
CIRCLE_W = np.array([1, W, 1, W, 1, W, 1, W, 1], float)


def revolve(rho: np.ndarray, z: np.ndarray, w: np.ndarray, knots: np.ndarray, degree: int) -> Surface:
    """Surface of revolution about z of the profile (rho, z) with weights w (u: profile, v: angle)."""
    n = len(rho)
    pts = np.zeros((n, 9, 3))
    pts[:, :, 0] = rho[:, None] * CIRCLE_XY[None, :, 0]
    pts[:, :, 1] = rho[:, None] * CIRCLE_XY[None, :, 1]
    pts[:, :, 2] = z[:, None]
    weights = w[:, None] * CIRCLE_W[None, :]
    return Surface(pts, knots, CIRCLE_KNOTS, degree, 2, weights)


def sphere(r: float = 1.0) -> Surface:
    """Unit-radius sphere about the origin: a half circle (south to north pole) revolved."""
    rho = r * np.array([0, 1, 1, 1, 0], float)
    z = r * np.array([-1, -1, 0, 1, 1], float)
    w = np.array([1, W, 1, W, 1])
    return revolve(rho, z, w, np.array([0, 0, 0, 0.5, 0.5, 1, 1, 1], float), 2)


def cylinder(r: float = 1.0, h: float = 2.0) -> Surface:
    """Lateral surface of the cylinder rho = r, 0 <= z <= h."""
    return revolve(np.array([r, r]), np.array([0.0, h]), np.ones(2), np.array([0, 0, 1, 1.0]), 1)


def torus(R: float = 2.0, r: float = 0.5) -> Surface:
    """Torus about z: the circle of radius r about (R, 0) in the (rho, z) plane, revolved."""
    rho = R + r * CIRCLE_XY[:, 0]
    z = r * CIRCLE_XY[:, 1]
    return revolve(rho, z, CIRCLE_W, CIRCLE_KNOTS, 2)


SHAPES = {
    "sphere": (sphere, analytic.Sphere((0, 0, 0), 1.0)),
    "cylinder": (cylinder, analytic.Cylinder((0, 0, 0), (0, 0, 2), 1.0)),
    "torus": (torus, analytic.Torus((0, 0, 0), (0, 0, 1), 2.0, 0.5)),
}
