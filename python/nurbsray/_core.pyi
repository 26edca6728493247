"""Type stubs for the compiled core ``nurbsray._core`` (pyo3).

Each section belongs to one Rust bindings file; defaults mirror the
``#[pyo3(signature=...)]`` attributes (``...`` where pyo3's text signature
shows none: ``far`` and ``t_max`` are ``inf``, ``flatness`` is ``1e-3``,
``outputs`` of ``render_prior_map`` is ``[]``). Checked against the
extension with ``python -m mypy.stubtest nurbsray._core``.

The result dicts are heterogeneous (counts, floats, nested dicts and
lists); the Python layer gives them their types
(:class:`nurbsray.result.RenderStats`, :class:`nurbsray.result.Timings`).
"""

from typing import Any, Dict, List, Optional, Sequence, Tuple, final

import numpy as np
import numpy.typing as npt
from typing_extensions import TypeAlias

_F64: TypeAlias = npt.NDArray[np.float64]
_Arrays: TypeAlias = Dict[str, npt.NDArray[Any]]

__all__ = [
    "MAX_DEGREE",
    "SurfaceData",
    "CurveData",
    "TrimData",
    "surface_evaluate",
    "surface_normal",
    "surface_derivatives",
    "surface_insert_knot",
    "surface_refine",
    "surface_bezier_patches",
    "surface_tessellate",
    "SceneData",
    "CameraData",
    "martin_intersect",
    "martin_render",
    "martin_accel_info",
    "clip_intersect",
    "clip_render",
    "render_prior_map",
    "prior_map",
    "encode_png",
    "_newton_solve",
    "PRIOR_MAP_LAYERS",
]

MAX_DEGREE: int

# ---- src/bindings/surface.rs ----
@final
class SurfaceData:
    def __new__(
        cls,
        points: _F64,
        knots_u: _F64,
        knots_v: _F64,
        degree_u: int,
        degree_v: int,
        weights: Optional[_F64] = None,
    ) -> SurfaceData: ...
    @property
    def needs_weights(self) -> bool: ...
    @property
    def points(self) -> _F64: ...
    @property
    def weights(self) -> Optional[_F64]: ...
    @property
    def knots_u(self) -> _F64: ...
    @property
    def knots_v(self) -> _F64: ...
    @property
    def degree(self) -> Tuple[int, int]: ...

def surface_evaluate(surface: SurfaceData, u: _F64, v: _F64) -> _F64: ...
def surface_normal(surface: SurfaceData, u: _F64, v: _F64) -> _F64: ...
def surface_derivatives(surface: SurfaceData, u: _F64, v: _F64, order: int = 1) -> _F64: ...
def surface_insert_knot(surface: SurfaceData, direction: str, t: float, times: int = 1) -> SurfaceData: ...
def surface_refine(surface: SurfaceData, direction: str, knots: _F64) -> SurfaceData: ...
def surface_bezier_patches(
    surface: SurfaceData,
) -> List[Tuple[SurfaceData, Tuple[Tuple[float, float], Tuple[float, float]]]]: ...
def surface_tessellate(
    surface: SurfaceData, segments: int = 8, tol: Optional[float] = None
) -> Tuple[_F64, npt.NDArray[np.int64], _F64, float, int]: ...

# ---- src/bindings/scene.rs ----
@final
class SceneData:
    def __new__(cls, surfaces: Sequence[SurfaceData], trims: Optional[Sequence[Optional[TrimData]]] = None) -> SceneData: ...
    def __len__(self) -> int: ...
    def control_bounds(self) -> Tuple[List[float], List[float]]: ...
    @property
    def trimmed(self) -> bool: ...

# ---- src/bindings/trim.rs ----
@final
class CurveData:
    def __new__(
        cls, points: npt.NDArray[np.float64], knots: npt.NDArray[np.float64], degree: int,
        weights: Optional[npt.NDArray[np.float64]] = None,
    ) -> CurveData: ...
    @property
    def degree(self) -> int: ...
    @property
    def points(self) -> npt.NDArray[np.float64]: ...
    @property
    def weights(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def knots(self) -> npt.NDArray[np.float64]: ...
    @property
    def domain(self) -> Tuple[float, float]: ...
    def evaluate(self, t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
    def derivatives(self, t: npt.NDArray[np.float64], order: int) -> npt.NDArray[np.float64]: ...

@final
class TrimData:
    def __new__(
        cls, domain: Tuple[Tuple[float, float], Tuple[float, float]], loops: Sequence[Sequence[CurveData]], tol: float
    ) -> TrimData: ...
    def contains(self, u: npt.NDArray[np.float64], v: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]: ...
    def winding(self, u: npt.NDArray[np.float64], v: npt.NDArray[np.float64]) -> npt.NDArray[np.int32]: ...
    def bounds(self) -> Tuple[Tuple[float, float], Tuple[float, float]]: ...
    @property
    def tol(self) -> float: ...
    @property
    def keeps_domain(self) -> bool: ...
    @property
    def n_segments(self) -> int: ...

@final
class CameraData:
    def __new__(
        cls,
        eye: _F64,
        target: _F64,
        up: _F64,
        orthographic: bool,
        size_param: float,
        width: int,
        height: int,
        near: float = 0.0,
        far: float = ...,
    ) -> CameraData: ...
    def basis(self) -> List[List[float]]: ...
    def extent(self) -> Tuple[float, float]: ...
    def project(self, points: _F64) -> Tuple[_F64, _F64]: ...
    def pixel_size(self) -> float: ...
    def clip(self) -> Tuple[float, float]: ...
    def rays(self) -> Tuple[_F64, _F64]: ...

# ---- src/bindings/martin.rs ----
def martin_intersect(
    scene: SceneData,
    origins: _F64,
    directions: _F64,
    tol: Optional[float] = None,
    max_iter: int = 16,
    t_max: float = ...,
    t_min: Optional[float] = None,
    outputs: Optional[Sequence[str]] = None,
    flatness: float = ...,
    threads: Optional[int] = None,
) -> Tuple[_Arrays, Dict[str, Any], Dict[str, float]]: ...
def martin_render(
    scene: SceneData,
    camera: CameraData,
    tol_px: float = 1e-3,
    max_iter: int = 16,
    t_max: float = ...,
    outputs: Optional[Sequence[str]] = None,
    flatness: float = ...,
    threads: Optional[int] = None,
    window: Optional[Tuple[int, int, int, int]] = None,
) -> Tuple[_Arrays, Dict[str, Any], Dict[str, float], Tuple[int, int]]: ...
def martin_accel_info(scene: SceneData, flatness: float = ...) -> Tuple[int, int, bool]: ...

# ---- src/bindings/clip.rs ----
def clip_intersect(
    scene: SceneData,
    origins: _F64,
    directions: _F64,
    tol: Optional[float] = None,
    max_iter: int = 16,
    t_max: float = ...,
    t_min: Optional[float] = None,
    outputs: Optional[Sequence[str]] = None,
    all_hits: bool = False,
    threads: Optional[int] = None,
) -> Tuple[_Arrays, Dict[str, Any], Dict[str, float]]: ...
def clip_render(
    scene: SceneData,
    camera: CameraData,
    tol_px: float = 1e-3,
    max_iter: int = 16,
    t_max: float = ...,
    outputs: Optional[Sequence[str]] = None,
    threads: Optional[int] = None,
    window: Optional[Tuple[int, int, int, int]] = None,
) -> Tuple[_Arrays, Dict[str, Any], Dict[str, float], Tuple[int, int]]: ...

# ---- src/bindings/render.rs ----
PRIOR_MAP_LAYERS: int

def render_prior_map(
    scene: SceneData,
    camera: CameraData,
    encoding: str = "float",
    tol_px: float = 1e-7,
    max_iter: int = 16,
    solver: str = "cramer",
    outputs: Sequence[str] = ...,
    threads: Optional[int] = None,
    force_rational: bool = False,
    window: Optional[Tuple[int, int, int, int]] = None,
) -> Tuple[_Arrays, Dict[str, Any], Dict[str, float], Tuple[int, int]]: ...
def prior_map(
    scene: SceneData, camera: CameraData, encoding: str = "float", threads: Optional[int] = None
) -> Dict[str, Any]: ...
def encode_png(image: npt.NDArray[np.uint8]) -> bytes: ...
def _newton_solve(
    scene: SceneData,
    camera: CameraData,
    i: int,
    j: int,
    surface: int,
    u0: float,
    v0: float,
    sheet: int = 0,
    tol_px: float = 1e-7,
    max_iter: int = 16,
    solver: str = "cramer",
) -> Tuple[float, float, int, int, float, float]: ...
