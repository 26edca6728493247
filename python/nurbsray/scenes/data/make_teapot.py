"""Generate ``teapot.bpt`` (32 bicubic Bezier patches) from freeglut's tables.

Source: freeglut, ``src/fg_teapot_data.h`` (MIT/X11-style licence, see
NOTICE): the compiled ``patchdata_teapot`` (10 input patches of 16 control
point indices, 0-based) and ``cpdata_teapot`` (127 control points, z up)
tables, transcribed below. As freeglut's comment says, the rim, body, lid
and bottom patches are repeated in all four quadrants (rotations by -90
degrees about z, ``(x, y, z) -> (y, -x, z)``) and the handle and spout
patches are mirrored across the x-z plane (``y -> -y``). The mirrored copies
have their columns reversed so that every patch keeps the outward
orientation of the original data. The bottom (patch 6 here) was added by
freeglut; the classic Newell data has 28 patches and no bottom.

Run ``python make_teapot.py`` in this directory to rewrite ``teapot.bpt``.
The output order matches the classic 32-patch .bpt layout: rim x4, upper
body x4, lower body x4, handle x4, spout x4, lid x8, bottom x4.
"""

from __future__ import annotations

from pathlib import Path

PATCHES = [
    [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15],  # rim
    [12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27],  # body
    [24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39],
    [40, 41, 42, 40, 43, 44, 45, 46, 47, 47, 47, 47, 48, 49, 50, 51],  # lid
    [48, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59, 60, 61, 62, 63],
    [64, 64, 64, 64, 65, 66, 67, 68, 69, 70, 71, 72, 39, 38, 37, 36],  # bottom
    [73, 74, 75, 76, 77, 78, 79, 80, 81, 82, 83, 84, 85, 86, 87, 88],  # handle
    [85, 86, 87, 88, 89, 90, 91, 92, 93, 94, 95, 96, 97, 98, 99, 100],
    [101, 102, 103, 104, 105, 106, 107, 108, 109, 110, 111, 112, 113, 114, 115, 116],  # spout
    [113, 114, 115, 116, 117, 118, 119, 120, 121, 122, 123, 124, 125, 126, 127, 128],
]

POINTS = """
1.4 0 2.4; 1.4 -0.784 2.4; 0.784 -1.4 2.4; 0 -1.4 2.4;
1.3375 0 2.53125; 1.3375 -0.749 2.53125; 0.749 -1.3375 2.53125; 0 -1.3375 2.53125;
1.4375 0 2.53125; 1.4375 -0.805 2.53125; 0.805 -1.4375 2.53125; 0 -1.4375 2.53125;
1.5 0 2.4; 1.5 -0.84 2.4; 0.84 -1.5 2.4; 0 -1.5 2.4;
1.75 0 1.875; 1.75 -0.98 1.875; 0.98 -1.75 1.875; 0 -1.75 1.875;
2 0 1.35; 2 -1.12 1.35; 1.12 -2 1.35; 0 -2 1.35;
2 0 0.9; 2 -1.12 0.9; 1.12 -2 0.9; 0 -2 0.9;
2 0 0.45; 2 -1.12 0.45; 1.12 -2 0.45; 0 -2 0.45;
1.5 0 0.225; 1.5 -0.84 0.225; 0.84 -1.5 0.225; 0 -1.5 0.225;
1.5 0 0.15; 1.5 -0.84 0.15; 0.84 -1.5 0.15; 0 -1.5 0.15;
0 0 3.15; 0 -0.002 3.15; 0.002 0 3.15; 0.8 0 3.15;
0.8 -0.45 3.15; 0.45 -0.8 3.15; 0 -0.8 3.15; 0 0 2.85;
0.2 0 2.7; 0.2 -0.112 2.7; 0.112 -0.2 2.7; 0 -0.2 2.7;
0.4 0 2.55; 0.4 -0.224 2.55; 0.224 -0.4 2.55; 0 -0.4 2.55;
1.3 0 2.55; 1.3 -0.728 2.55; 0.728 -1.3 2.55; 0 -1.3 2.55;
1.3 0 2.4; 1.3 -0.728 2.4; 0.728 -1.3 2.4; 0 -1.3 2.4;
0 0 0; 0 -1.425 0; 0.798 -1.425 0; 1.425 -0.798 0;
1.425 0 0; 0 -1.5 0.075; 0.84 -1.5 0.075; 1.5 -0.84 0.075;
1.5 0 0.075; -1.6 0 2.025; -1.6 -0.3 2.025; -1.5 -0.3 2.25;
-1.5 0 2.25; -2.3 0 2.025; -2.3 -0.3 2.025; -2.5 -0.3 2.25;
-2.5 0 2.25; -2.7 0 2.025; -2.7 -0.3 2.025; -3 -0.3 2.25;
-3 0 2.25; -2.7 0 1.8; -2.7 -0.3 1.8; -3 -0.3 1.8;
-3 0 1.8; -2.7 0 1.575; -2.7 -0.3 1.575; -3 -0.3 1.35;
-3 0 1.35; -2.5 0 1.125; -2.5 -0.3 1.125; -2.65 -0.3 0.9375;
-2.65 0 0.9375; -2 0 0.9; -2 -0.3 0.9; -1.9 -0.3 0.6;
-1.9 0 0.6; 1.7 0 1.425; 1.7 -0.66 1.425; 1.7 -0.66 0.6;
1.7 0 0.6; 2.6 0 1.425; 2.6 -0.66 1.425; 3.1 -0.66 0.825;
3.1 0 0.825; 2.3 0 2.1; 2.3 -0.25 2.1; 2.4 -0.25 2.025;
2.4 0 2.025; 2.7 0 2.4; 2.7 -0.25 2.4; 3.3 -0.25 2.4;
3.3 0 2.4; 2.8 0 2.475; 2.8 -0.25 2.475; 3.525 -0.25 2.49375;
3.525 0 2.49375; 2.9 0 2.475; 2.9 -0.15 2.475; 3.45 -0.15 2.5125;
3.45 0 2.5125; 2.8 0 2.4; 2.8 -0.15 2.4; 3.2 -0.15 2.4;
3.2 0 2.4
"""


def control_points():
    """The 129 control points as (x, y, z) float tuples."""
    return [tuple(float(t) for t in p.split()) for p in POINTS.replace("\n", " ").split(";")]


def patches():
    """The 32 patches, each a 4 x 4 list of (x, y, z) rows, in .bpt order."""
    cp = control_points()

    def grid(k):
        idx = PATCHES[k]
        return [[cp[idx[4 * r + c]] for c in range(4)] for r in range(4)]

    def rotate(g, times):
        for _ in range(times):
            g = [[(y, -x, z) for (x, y, z) in row] for row in g]
        return g

    def mirror(g):
        return [[(x, -y, z) for (x, y, z) in reversed(row)] for row in g]

    out = []
    for k in (0, 1, 2):  # rim, upper body, lower body
        out += [rotate(grid(k), t) for t in range(4)]
    for k in (6, 7, 8, 9):  # handle, spout: original and mirror
        out += [grid(k), mirror(grid(k))]
    for k in (3, 4):  # lid
        out += [rotate(grid(k), t) for t in range(4)]
    out += [rotate(grid(5), t) for t in range(4)]  # bottom
    return out


def write(path):
    """Write the teapot as .bpt to ``path``."""
    ps = patches()
    lines = [str(len(ps))]
    for g in ps:
        lines.append("3 3")
        for row in g:
            for p in row:
                lines.append(" ".join(repr(v + 0.0) for v in p))  # + 0.0 turns -0.0 into 0.0
    Path(path).write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    write(Path(__file__).with_name("teapot.bpt"))
