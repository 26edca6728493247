"""nurbsray: exact ray casting of NURBS surfaces.

The core (Rust) implements NURBS evaluation, the prior-values map of
Sisojevs & Glazs, Newton-Cramer refinement in the projection plane and the
Martin et al. (2000) baseline. See the README for a tour.
"""

from __future__ import annotations

from . import _core
from .intersect import intersect
from .surface import Surface, Tessellation
from .camera import Camera
from .scene import Scene
from . import shapes
from .io import load, save
from . import scenes
from .render import render, prior_map
from .shade import shade, save_png, png_bytes
from . import stress

from . import validate

__all__ = ["Surface", "Tessellation", "Camera", "Scene", "load", "save", "shapes", "scenes", "render", "prior_map", "shade", "save_png", "png_bytes", "intersect", "validate"]
__version__ = "0.1.0"
