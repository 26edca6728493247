"""NURBS surfaces (the Python face of the Rust core)."""

from __future__ import annotations

from typing import Any, Optional, Tuple

import numpy as np

from . import _core
from ._validate import as_float_array, as_int

__all__ = ["Surface"]


class Surface:
    """A NURBS (or polynomial B-spline) surface.

    Parameters
    ----------
    points : array_like, shape (n_u, n_v, 3)
        Control points; ``points[i, j]`` has index i along u and j along v.
    knots_u, knots_v : array_like, shape (n_u + degree_u + 1,), (n_v + degree_v + 1,)
        Non-decreasing knot vectors, clamped or unclamped. Interior knots may
        repeat up to the degree.
    degree_u, degree_v : int
        Degrees, ``1 <= degree < number of control points`` in that direction,
        at most ``nurbsray._core.MAX_DEGREE``.
    weights : array_like, shape (n_u, n_v), optional
        Finite, positive weights. ``None`` makes a polynomial surface, which
        evaluates without any weight arithmetic.

    Raises
    ------
    TypeError
        If an argument is not numeric (or a degree is not an integer).
    ValueError
        If a shape, a knot vector, a degree or a weight is invalid. The
        message names the argument.

    Notes
    -----
    The parameter domain is ``[knots_u[p], knots_u[n_u]] x [knots_v[q], knots_v[n_v]]``.
    """

    __slots__ = ("_points", "_knots", "_degree", "_weights", "_raw", "__weakref__")

    def __init__(
        self,
        points: Any,
        knots_u: Any,
        knots_v: Any,
        degree_u: int,
        degree_v: int,
        weights: Optional[Any] = None,
    ) -> None:
        pts = as_float_array(points, "points", ndim=3, shape=(None, None, 3))
        ku = as_float_array(knots_u, "knots_u", ndim=1)
        kv = as_float_array(knots_v, "knots_v", ndim=1)
        p = as_int(degree_u, "degree_u", minimum=1)
        q = as_int(degree_v, "degree_v", minimum=1)
        w = None
        if weights is not None:
            w = as_float_array(weights, "weights", ndim=2, shape=pts.shape[:2])
        self._raw = _core.SurfaceData(pts, ku, kv, p, q, w)
        for a in (pts, ku, kv) + ((w,) if w is not None else ()):
            a.setflags(write=False)
        self._points, self._knots, self._degree, self._weights = pts, (ku, kv), (p, q), w

    # ------------------------------------------------------------------ properties
    @property
    def degree(self) -> Tuple[int, int]:
        """Degrees ``(p, q)`` in u and v."""
        return self._degree

    @property
    def knots(self) -> Tuple[np.ndarray, np.ndarray]:
        """Knot vectors ``(knots_u, knots_v)`` (read-only arrays)."""
        return self._knots

    @property
    def points(self) -> np.ndarray:
        """Control points, shape (n_u, n_v, 3) (read-only)."""
        return self._points

    @property
    def weights(self) -> Optional[np.ndarray]:
        """Weights, shape (n_u, n_v), or ``None`` for a polynomial surface."""
        return self._weights

    @property
    def is_rational(self) -> bool:
        """True if the surface was given weights."""
        return self._weights is not None

    @property
    def shape(self) -> Tuple[int, int]:
        """Control-net size ``(n_u, n_v)``."""
        return self._points.shape[0], self._points.shape[1]

    @property
    def domain(self) -> Tuple[Tuple[float, float], Tuple[float, float]]:
        """Parameter domain ``((u0, u1), (v0, v1))``."""
        (ku, kv), (p, q) = self._knots, self._degree
        nu, nv = self.shape
        return (float(ku[p]), float(ku[nu])), (float(kv[q]), float(kv[nv]))

    def __repr__(self) -> str:
        nu, nv = self.shape
        kind = "rational" if self.is_rational else "polynomial"
        return f"Surface({kind}, degree={self._degree}, control net {nu}x{nv}, domain={self.domain})"

    # ------------------------------------------------------------------ evaluation
    @staticmethod
    def _uv(u: Any, v: Any) -> Tuple[np.ndarray, np.ndarray, Tuple[int, ...]]:
        ua = as_float_array(u, "u", finite=False)
        va = as_float_array(v, "v", finite=False)
        try:
            ub, vb = np.broadcast_arrays(ua, va)
        except ValueError:
            raise ValueError(f"u, v: shapes {ua.shape} and {va.shape} do not broadcast") from None
        shape = ub.shape
        return np.ascontiguousarray(ub).ravel(), np.ascontiguousarray(vb).ravel(), shape

    def evaluate(self, u: Any, v: Any) -> np.ndarray:
        """Evaluate S(u, v).

        Parameters
        ----------
        u, v : array_like
            Parameters; they broadcast against each other like NumPy arrays.

        Returns
        -------
        numpy.ndarray
            Points, shape ``broadcast(u, v).shape + (3,)``.

        Raises
        ------
        ValueError
            If a parameter is NaN or outside the domain.
        """
        uf, vf, shape = self._uv(u, v)
        return _core.surface_evaluate(self._raw, uf, vf).reshape(shape + (3,))

    def derivatives(self, u: Any, v: Any, order: int = 1) -> np.ndarray:
        """Partial derivatives up to ``order`` in each parameter.

        Parameters
        ----------
        u, v : array_like
            Parameters (broadcast).
        order : int
            Highest derivative order per parameter (0 to MAX_DEGREE).

        Returns
        -------
        numpy.ndarray
            Shape ``broadcast(u, v).shape + (order+1, order+1, 3)``; entry
            ``[..., k, l, :]`` is d^(k+l) S / du^k dv^l (rational surfaces by
            The NURBS Book, A4.4). Entry ``[..., 0, 0, :]`` is the point.
        """
        o = as_int(order, "order", minimum=0, maximum=_core.MAX_DEGREE)
        uf, vf, shape = self._uv(u, v)
        return _core.surface_derivatives(self._raw, uf, vf, o).reshape(shape + (o + 1, o + 1, 3))

    def normal(self, u: Any, v: Any) -> np.ndarray:
        """Unit normals ``Su x Sv / |Su x Sv|``.

        At degenerate points (collapsed edges, poles, where Su x Sv = 0) the
        limit normal approached from the domain interior is returned, from
        higher derivatives; never NaN.

        Parameters
        ----------
        u, v : array_like
            Parameters (broadcast).

        Returns
        -------
        numpy.ndarray
            Shape ``broadcast(u, v).shape + (3,)``.
        """
        uf, vf, shape = self._uv(u, v)
        return _core.surface_normal(self._raw, uf, vf).reshape(shape + (3,))
