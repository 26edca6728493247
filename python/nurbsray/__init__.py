"""nurbsray: exact ray casting of NURBS surfaces.

The core (Rust) implements NURBS evaluation, the prior-values map of
Sisojevs & Glazs, Newton-Cramer refinement in the projection plane and the
Martin et al. (2000) baseline and Bézier clipping (Nishita et al. 1990,
Efremov et al. 2005), which also finds every hit along a ray. See the README for a tour.

``nurbsray.validate`` (references and comparisons), ``nurbsray.stress``
(the stiff and extreme cases), ``nurbsray.distributed`` (tiles, frames
and ray batches on Dask) and ``nurbsray.viewer`` (the Jupyter viewer) are
loaded on first use, not by ``import nurbsray``.
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import TYPE_CHECKING, List

from . import _core
from .intersect import intersect
from .surface import Surface, Tessellation
from .curve import Curve
from .trim import TrimmedSurface
from .camera import Camera
from .scene import Scene, SceneLike
from . import shapes
from .io import load, save
from . import scenes
from .render import render, prior_map
from .result import AllHits, PriorMap, RenderResult, RenderStats, Status, Timings
from .shade import shade, save_png, png_bytes

if TYPE_CHECKING:  # loaded lazily at run time (see __getattr__)
    from . import distributed, stress, validate, viewer

__all__ = [
    "Surface",
    "Tessellation",
    "Curve",
    "TrimmedSurface",
    "Camera",
    "Scene",
    "SceneLike",
    "load",
    "save",
    "shapes",
    "scenes",
    "render",
    "prior_map",
    "PriorMap",
    "AllHits",
    "RenderResult",
    "RenderStats",
    "Timings",
    "Status",
    "shade",
    "save_png",
    "png_bytes",
    "intersect",
    "validate",
    "stress",
    "distributed",
    "viewer",
]
__version__ = "0.1.0"

#: Subpackages imported on first attribute access (PEP 562).
_LAZY = ("validate", "stress", "distributed", "viewer")


def __getattr__(name: str) -> ModuleType:
    """Import ``nurbsray.validate`` / ``stress`` / ``distributed`` / ``viewer`` on first access (PEP 562)."""
    if name in _LAZY:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> List[str]:
    """Module attributes, including the lazily loaded subpackages."""
    return sorted(set(globals()) | set(_LAZY))
