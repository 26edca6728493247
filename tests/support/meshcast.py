"""Every hit of a ray with a dense tessellation (the tests' own Möller–Trumbore
in NumPy, not the code under test): the "dense sampling" reference of the
all-hits tests."""

from __future__ import annotations

from typing import List, Sequence, Tuple

import numpy as np

import nurbsray as nr


class Mesh:
    """The triangles of a scene's dense tessellation, with their surface ids.

    ``chordal_error`` is the largest bound of the surfaces' tessellations:
    every mesh point lies within it of its surface, and conversely.
    """

    def __init__(self, surfaces: Sequence[nr.Surface], segments: int) -> None:
        tris, ids, err = [], [], 0.0
        for k, s in enumerate(surfaces):
            m = s.tessellate(segments=segments)
            tris.append(m.vertices[m.faces])
            ids.append(np.full(len(m.faces), k))
            err = max(err, float(m.chordal_error))
        self.tris = np.concatenate(tris)
        self.ids = np.concatenate(ids)
        self.chordal_error = err
        a, b, c = self.tris[:, 0], self.tris[:, 1], self.tris[:, 2]
        n = np.cross(b - a, c - a)
        self.normals = n / np.linalg.norm(n, axis=1, keepdims=True)

    def hits(self, o: np.ndarray, d: np.ndarray, t_min: float = 0.0) -> List[Tuple[float, int, float]]:
        """``(t, surface, |cos|)`` of every crossing of the ray ``o + t d`` (unit ``d``), sorted by t."""
        a, b, c = self.tris[:, 0], self.tris[:, 1], self.tris[:, 2]
        e1, e2 = b - a, c - a
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        ok = np.abs(det) > 1e-300
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = o - a
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = (q @ d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        sel = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > t_min)
        idx = np.flatnonzero(sel)
        order = np.argsort(t[idx])
        return [(float(t[i]), int(self.ids[i]), float(abs(self.normals[i] @ d))) for i in idx[order]]
