"""Per-ray results shared by every intersector (prior map, Martin, ...)."""

from __future__ import annotations

import enum
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

__all__ = ["Status", "RenderResult", "OUTPUTS", "DEFAULT_OUTPUTS"]

#: Every output an intersector can produce.
OUTPUTS: Tuple[str, ...] = ("t", "surface", "uv", "position", "normal", "iterations", "status", "residual")
#: What ``render``/``intersect`` produce when ``outputs`` is not given.
DEFAULT_OUTPUTS: Tuple[str, ...] = ("t", "surface", "uv", "normal", "iterations", "status")


class Status(enum.IntEnum):
    """Outcome of one ray (the ``status`` output, uint8).

    Only ``CONVERGED`` is a hit; every other value is a miss with its reason.
    """

    #: Converged onto a surface inside its domain (a hit).
    CONVERGED = 0
    #: No candidate surface for the ray (no map entry, no box hit).
    NO_SEED = 1
    #: The iteration diverged (residual grew, singular system, NaN).
    DIVERGED = 2
    #: The iteration left the parameter domain (or the sub-patch interval).
    LEFT_DOMAIN = 3
    #: ``max_iter`` reached before the tolerance.
    MAX_ITER = 4
    #: Converged behind the eye (projected weight w <= 0, or t <= 0).
    BEHIND_EYE = 5
    #: Converged beyond the camera's far limit / ``t_max``.
    BEYOND_FAR = 6
    #: A nearer part of a surface could be neither excluded nor solved by
    #: the certified subdivision search (its limits were reached): the
    #: farther hit is withheld rather than reported as the nearest.
    UNRESOLVED = 7


class RenderResult:
    """Per-pixel (or per-ray) intersection results.

    Attributes are NumPy arrays, present only for the outputs that were
    requested (see :data:`OUTPUTS`); asking for another raises
    ``AttributeError`` naming the ``outputs`` argument.

    Miss values: ``t`` = inf, ``surface`` = -1, ``uv``/``position``/
    ``normal``/``residual`` = NaN. No other NaN or inf appears.

    Attributes
    ----------
    t : ndarray of float64
        Distance along the (unit) ray.
    surface : ndarray of int32
        Surface index in the scene.
    uv : ndarray of float64, shape (..., 2)
    position : ndarray of float64, shape (..., 3)
    normal : ndarray of float64, shape (..., 3)
        Unit normal, computed for final hits only.
    iterations : ndarray of uint8
        Newton iterations spent on the ray (saturates at 255).
    status : ndarray of uint8
        A :class:`Status` value.
    residual : ndarray of float64
        Final residual: pixels for the prior map (``residual_px``), scene
        units for Martin.
    timings : dict
        Seconds per stage (e.g. ``map``, ``refine``, ``build``, ``trace``, ``total``).
    stats : dict
        ``rays``, ``hits``, ``mean_iterations``, ``status_counts`` and more.
    method : str
        The method that produced it.
    """

    def __init__(
        self,
        arrays: Mapping[str, np.ndarray],
        timings: Optional[Dict[str, float]] = None,
        stats: Optional[Dict[str, Any]] = None,
        method: str = "",
        shape: Optional[Tuple[int, ...]] = None,
        camera: Any = None,
    ) -> None:
        self._arrays: Dict[str, np.ndarray] = dict(arrays)
        self.timings: Dict[str, float] = dict(timings or {})
        self.stats: Dict[str, Any] = dict(stats or {})
        self.method = method
        if shape is None:
            shape = next(iter(self._arrays.values())).shape[:1] if self._arrays else (0,)
        self.shape: Tuple[int, ...] = tuple(shape)
        self.camera = camera

    @property
    def outputs(self) -> Tuple[str, ...]:
        """Names of the outputs present."""
        return tuple(k for k in OUTPUTS if k in self._arrays)

    @property
    def residual_px(self) -> np.ndarray:
        """Alias of ``residual`` for image renders (pixel units)."""
        return self.__getattr__("residual")

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        arrays = self.__dict__.get("_arrays", {})
        if name in arrays:
            return arrays[name]
        if name in OUTPUTS:
            raise AttributeError(
                f"output {name!r} was not computed; pass outputs=(..., {name!r}) to request it "
                f"(present: {tuple(arrays)})"
            )
        raise AttributeError(name)

    def __contains__(self, name: str) -> bool:
        return name in self._arrays

    @property
    def hit(self) -> np.ndarray:
        """Boolean mask of accepted hits."""
        if "status" in self._arrays:
            return self._arrays["status"] == Status.CONVERGED
        if "surface" in self._arrays:
            return self._arrays["surface"] >= 0
        if "t" in self._arrays:
            return np.isfinite(self._arrays["t"])
        raise AttributeError("hit mask needs one of the outputs 'status', 'surface' or 't'")

    def __repr__(self) -> str:
        s = self.stats
        return (
            f"RenderResult(method={self.method!r}, shape={self.shape}, outputs={self.outputs}, "
            f"hits={s.get('hits')}, rays={s.get('rays')}, mean_iterations={s.get('mean_iterations', 0):.3g}, "
            f"timings={ {k: round(v, 4) for k, v in self.timings.items()} })"
        )

    def _repr_png_(self) -> Optional[bytes]:
        """PNG of the default shading, so that a result shows as a picture in Jupyter."""
        if len(self.shape) != 2:
            return None
        from .shade import png_bytes, shade

        return png_bytes(shade(self))
