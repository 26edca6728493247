"""Difference images of nurbsray against Mitsuba's render of a fine tessellation.

Run ``python -m nurbsray.benchmarks.validate_images [out.png]`` to write the
figure used by the notebooks (default ``notebooks/figures/validate_difference.png``).
It needs the ``test`` extra (mitsuba, matplotlib).
"""

from __future__ import annotations

import math
import pathlib
import sys
from typing import Any, Optional, Union

import numpy as np

__all__ = ["difference_rgb", "difference_image", "main"]


#: Colours of :func:`difference_rgb` for the report statuses (2 over tolerance, 3 hit/miss, 4 wrong
#: surface), failing and excused.
STATUS_RGB = {
    2: ((255, 0, 0), (255, 170, 170)),
    3: ((255, 140, 0), (255, 215, 160)),
    4: ((150, 0, 200), (215, 175, 235)),
}


def difference_rgb(report: Any) -> np.ndarray:
    """Pixel-exact RGB difference image of a :class:`nurbsray.validate.Report` for an image.

    Parameters
    ----------
    report : Report
        From :func:`nurbsray.validate.compare` on a 2-D (image) batch.

    Returns
    -------
    numpy.ndarray
        (H, W, 3) uint8. Both miss: black. Compared within tolerance: a
        blue-to-yellow ramp of log10(position error / tolerance) over
        [-4, 0]. Over tolerance red, hit/miss disagreement orange, wrong
        surface purple; pale versions of these where excused.
    """
    e = report.errors
    st = e["status"]
    if st.ndim != 2:
        raise ValueError(f"report: needs an image (2-D ray batch), got shape {st.shape}")
    img = np.zeros(st.shape + (3,), np.uint8)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.clip((np.log10(e["position_error"] / e["tolerance"]) + 4.0) / 4.0, 0.0, 1.0)
    v = np.nan_to_num(v, nan=0.0)
    ok = st == 1
    img[ok, 0] = (255 * v[ok]).astype(np.uint8)
    img[ok, 1] = (255 * v[ok]).astype(np.uint8)
    img[ok, 2] = (255 * (1 - v[ok])).astype(np.uint8)
    for code, (bad, pale) in STATUS_RGB.items():
        m = st == code
        img[m & ~e["excused"]] = bad
        img[m & e["excused"]] = pale
    return img


def difference_image(report: Any, path: Union[str, pathlib.Path], title: Optional[str] = None) -> pathlib.Path:
    """Write a PNG of a :class:`nurbsray.validate.Report` for an image.

    Three panels: the position error relative to its per-pixel tolerance
    (log scale), the normal angle (degrees), and the status of every pixel
    (within / over tolerance / hit mismatch / wrong surface, excused pixels
    hatched in a lighter shade).

    Parameters
    ----------
    report : Report
        From :func:`nurbsray.validate.compare` on a 2-D (image) batch.
    path : str or Path
        Output file.
    title : str, optional
        Figure title (default: the reference's name).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap, LogNorm
    except ImportError as e:  # pragma: no cover - the extra is installed in CI
        raise ImportError(f"difference_image needs matplotlib (pip install nurbsray[test]): {e}") from e
    e = report.errors
    if e["status"].ndim != 2:
        raise ValueError(f"report: needs an image (2-D ray batch), got shape {e['status'].shape}")
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ratio = e["position_error"] / e["tolerance"]
    ratio = np.where(np.isfinite(ratio), np.maximum(ratio, 1e-6), np.nan)
    status = e["status"].astype(float)
    status = np.where(e["excused"] & (status >= 2), status + 3, status)
    fig, ax = plt.subplots(1, 3, figsize=(12, 4.2), constrained_layout=True)
    im0 = ax[0].imshow(ratio, norm=LogNorm(1e-4, 1.0), cmap="viridis")
    ax[0].set_title("position error / tolerance")
    fig.colorbar(im0, ax=ax[0], shrink=0.8)
    im1 = ax[1].imshow(np.degrees(e["normal_angle"]), cmap="magma", vmin=0.0, vmax=5.0)
    ax[1].set_title("normal angle (deg, clipped at 5)")
    fig.colorbar(im1, ax=ax[1], shrink=0.8)
    cmap = ListedColormap(["white", "#9ecae1", "#d62728", "#ff7f0e", "#9467bd", "#f7b6b6", "#ffd8a8", "#d5c6e8"])
    ax[2].imshow(status, cmap=cmap, vmin=-0.5, vmax=7.5, interpolation="nearest")
    ax[2].set_title("status: blue ok; red over tol., orange hit/miss,\npurple wrong surface (pale: excused)",
                    fontsize=9)
    for a in ax:
        a.set_xticks([])
        a.set_yticks([])
    fig.suptitle(title or f"nurbsray vs {report.reference}: {report.failures} failing, {report.excused} excused")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main(argv: Optional[list] = None) -> int:
    """Render the exact-shapes scene with nurbsray and Mitsuba and save the difference image.

    Parameters
    ----------
    argv : list of str, optional
        ``[output.png]``.

    Returns
    -------
    int
        Exit status (0 if the comparison passes).
    """
    import nurbsray as nr
    from nurbsray import shapes
    from nurbsray import validate as V

    argv = sys.argv[1:] if argv is None else argv
    out = pathlib.Path(argv[0]) if argv else pathlib.Path("notebooks/figures/validate_difference.png")
    sc = nr.Scene([
        shapes.sphere((0.0, 0.0, 0.0), 1.0),
        shapes.cylinder((2.4, 0.0, -1.0), (2.4, 0.2, 1.0), 0.7),
        shapes.torus((-2.5, 0.3, 0.0), (0.3, 1.0, 1.0), 1.0, 0.35),
    ])
    lo, hi = sc.bounds
    c = 0.5 * (np.asarray(lo) + np.asarray(hi))
    r = 0.5 * sc.diameter
    d = np.array([math.cos(0.5) * math.cos(0.8), math.cos(0.5) * math.sin(0.8), math.sin(0.5)])
    cam = nr.Camera.look_at(c + 0.85 * r / math.tan(math.radians(17)) * d, c, (0, 0, 1), 34.0, 320, 240)
    outputs = ("t", "surface", "position", "normal", "status")
    if hasattr(nr, "render"):
        res = nr.render(sc, cam, method="prior-map", outputs=outputs)
    else:
        o, dd = cam.rays()
        res = nr.intersect(sc, o.reshape(-1, 3), dd.reshape(-1, 3), method="martin", outputs=outputs)
    rep = V.compare(res, V.mitsuba_render(sc, cam, resolution=32))
    print(rep)
    print(f"wrote {difference_image(rep, out)}")
    raw = out.with_name(out.stem + "_pixels.png")
    if hasattr(nr, "save_png"):
        nr.save_png(str(raw), difference_rgb(rep))
    else:  # pragma: no cover - before the renderer's PNG writer landed
        from PIL import Image

        Image.fromarray(difference_rgb(rep)).save(raw)
    print(f"wrote {raw}")
    return 0 if rep.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
