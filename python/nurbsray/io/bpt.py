"""The text Bezier-patch format (``.bpt``).

Layout: the first line is the number of patches N; then, per patch, a line
``du dv`` (degrees) followed by ``(du + 1) (dv + 1)`` lines ``x y z``.
Points come in ``du + 1`` rows of ``dv + 1`` points (the second index runs
fastest).

Orientation: in the Newell tea set data (teapot, teacup, teaspoon) the
normal ``d/d(slow) x d/d(fast)`` points *inward*. So that normals point
outward, the reader makes the **fast** index the surface's u: the
:class:`~nurbsray.Surface` has ``points[a, b] = row b, column a``, degree
``(dv, du)``, knots ``[0]*(d+1) + [1]*(d+1)`` in each direction (Bezier).
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Tuple

import numpy as np

from ..scene import Scene
from ..surface import Surface

__all__ = ["read", "parse", "write_patches"]


def _bezier_knots(d: int) -> np.ndarray:
    return np.array([0.0] * (d + 1) + [1.0] * (d + 1))


def parse(text: str, name: str = "<string>") -> List[np.ndarray]:
    """Parse .bpt text into a list of control grids, each (du+1, dv+1, 3) in file order.

    Raises
    ------
    ValueError
        Naming ``name`` and the line of the first problem.
    """
    lines = text.splitlines()
    pos = 0

    def next_line() -> Tuple[int, List[str]]:
        nonlocal pos
        while pos < len(lines):
            pos += 1
            toks = lines[pos - 1].split()
            if toks:
                return pos, toks
        raise ValueError(f"{name}: truncated file (unexpected end after line {pos})")

    ln, toks = next_line()
    try:
        n = int(toks[0])
        if len(toks) != 1 or n < 0:
            raise ValueError
    except ValueError:
        raise ValueError(f"{name}: line {ln}: expected the patch count, got {' '.join(toks)!r}") from None
    grids = []
    for k in range(n):
        ln, toks = next_line()
        try:
            du, dv = (int(t) for t in toks)
            if du < 1 or dv < 1:
                raise ValueError
        except ValueError:
            raise ValueError(f"{name}: line {ln}: patch {k}: expected two degrees >= 1, got {' '.join(toks)!r}") from None
        g = np.empty(((du + 1) * (dv + 1), 3))
        for m in range(len(g)):
            ln, toks = next_line()
            try:
                if len(toks) != 3:
                    raise ValueError
                g[m] = [float(t) for t in toks]
            except ValueError:
                raise ValueError(f"{name}: line {ln}: patch {k}: expected 'x y z', got {' '.join(toks)!r}") from None
            if not np.isfinite(g[m]).all():
                raise ValueError(f"{name}: line {ln}: patch {k}: non-finite coordinate")
        grids.append(g.reshape(du + 1, dv + 1, 3))
    while pos < len(lines):
        pos += 1
        if lines[pos - 1].strip():
            raise ValueError(f"{name}: line {pos}: unexpected data after the {n} patches")
    return grids


def surfaces_from_grids(grids: List[np.ndarray]) -> List[Surface]:
    """Bezier surfaces from file-order grids (fast index = u, see module doc)."""
    out = []
    for g in grids:
        du, dv = g.shape[0] - 1, g.shape[1] - 1
        out.append(Surface(np.ascontiguousarray(g.transpose(1, 0, 2)), _bezier_knots(dv), _bezier_knots(du), dv, du))
    return out


def read(path: Path) -> Tuple[Scene, int]:
    """Read a .bpt file; returns ``(scene, 0)`` (the format has no trims)."""
    try:
        text = Path(path).read_text()
    except UnicodeDecodeError:
        raise ValueError(f"{Path(path).name}: not a text file") from None
    return Scene(surfaces_from_grids(parse(text, Path(path).name))), 0


def write_patches(grids: List[np.ndarray], path: Path) -> None:
    """Write file-order grids (du+1, dv+1, 3) as .bpt (coordinates with repr)."""
    out = [str(len(grids))]
    for g in grids:
        out.append(f"{g.shape[0] - 1} {g.shape[1] - 1}")
        for p in g.reshape(-1, 3):
            out.append(" ".join(repr(float(x)) for x in p))
    Path(path).write_text("\n".join(out) + "\n")
