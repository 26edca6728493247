"""What the Rust core's calls return, unpacked in one place: one function
per core function.

Each function here is the only place that knows how its core function lays
out its return value (the order of the tuple, the core's key names) and
hands back one layout: :class:`CoreOutput` (arrays, stats, timings, shape)
with the key names of :class:`nurbsray.result.Timings`, or a
:class:`~nurbsray.result.PriorMap`. The calls themselves stay in the public
functions (``render``, ``intersect``, ...), so that a traceback (e.g. of a
``KeyboardInterrupt``) ends in them. If the core changes its return
layout, only the function of that core call changes.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Dict, Mapping, NamedTuple, Tuple

import numpy as np

from .result import PriorMap

__all__ = [
    "CoreOutput",
    "render_prior_map",
    "martin_render",
    "martin_intersect",
    "clip_render",
    "clip_intersect",
    "prior_map",
]

class CoreOutput(NamedTuple):
    """One core call's results, in one order whatever the core's."""

    arrays: Dict[str, np.ndarray]
    stats: Dict[str, Any]
    timings: Dict[str, float]
    shape: Tuple[int, ...]


def render_prior_map(ret: Tuple[Any, ...]) -> CoreOutput:
    """Unpack ``_core.render_prior_map``: ``(arrays, stats, timings, (H, W))``."""
    arrays, stats, timings, shape = ret
    return CoreOutput(arrays, stats, dict(timings), tuple(shape))


def martin_render(ret: Tuple[Any, ...]) -> CoreOutput:
    """Unpack ``_core.martin_render``: ``(arrays, stats, timings, (H, W))``."""
    arrays, stats, timings, shape = ret
    return CoreOutput(arrays, stats, dict(timings), tuple(shape))


def martin_intersect(ret: Tuple[Any, ...], rays: int) -> CoreOutput:
    """Unpack ``_core.martin_intersect``: ``(arrays, stats, timings)``, for ``rays`` rays."""
    arrays, stats, timings = ret
    return CoreOutput(arrays, stats, dict(timings), (rays,))


def clip_render(ret: Tuple[Any, ...]) -> CoreOutput:
    """Unpack ``_core.clip_render``: ``(arrays, stats, timings, (H, W))``."""
    arrays, stats, timings, shape = ret
    return CoreOutput(arrays, stats, dict(timings), tuple(shape))


def clip_intersect(ret: Tuple[Any, ...], rays: int) -> CoreOutput:
    """Unpack ``_core.clip_intersect``: ``(arrays, stats, timings)``, for ``rays`` rays
    (with ``all_hits``, the arrays are the flat hit arrays and ``offsets``)."""
    arrays, stats, timings = ret
    return CoreOutput(arrays, stats, dict(timings), (rays,))


def prior_map(ret: Mapping[str, Any], encoding: str) -> PriorMap:
    """Unpack ``_core.prior_map``: a dict of the map's arrays and counts, plus
    ``image`` (the uint8 image) for ``"rgb8"``."""
    names = [f.name for f in dataclasses.fields(PriorMap) if f.name not in ("encoding", "rgb8")]
    return PriorMap(**{k: ret[k] for k in names}, encoding=encoding, rgb8=ret.get("image"))
