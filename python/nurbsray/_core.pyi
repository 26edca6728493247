"""Type stubs for the compiled core ``nurbsray._core`` (pyo3).

Each section belongs to one Rust bindings file; defaults mirror the
``#[pyo3(signature=...)]`` attributes.
"""

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]

MAX_DEGREE: int

# ---- src/bindings/surface.rs ----
class SurfaceData:
    def __init__(
        self,
        points: F64,
        knots_u: F64,
        knots_v: F64,
        degree_u: int,
        degree_v: int,
        weights: Optional[F64] = None,
    ) -> None: ...
    @property
    def needs_weights(self) -> bool: ...
    @property
    def points(self) -> F64: ...
    @property
    def weights(self) -> Optional[F64]: ...
    @property
    def knots_u(self) -> F64: ...
    @property
    def knots_v(self) -> F64: ...
    @property
    def degree(self) -> Tuple[int, int]: ...

def surface_evaluate(surface: SurfaceData, u: F64, v: F64) -> F64: ...
def surface_normal(surface: SurfaceData, u: F64, v: F64) -> F64: ...
def surface_derivatives(surface: SurfaceData, u: F64, v: F64, order: int = 1) -> F64: ...
def surface_insert_knot(surface: SurfaceData, direction: str, t: float, times: int = 1) -> SurfaceData: ...
def surface_refine(surface: SurfaceData, direction: str, knots: F64) -> SurfaceData: ...
def surface_bezier_patches(
    surface: SurfaceData,
) -> List[Tuple[SurfaceData, Tuple[Tuple[float, float], Tuple[float, float]]]]: ...
def surface_tessellate(
    surface: SurfaceData, segments: int = 8, tol: Optional[float] = None
) -> Tuple[F64, npt.NDArray[np.int64], F64, float, int]: ...

# ---- src/bindings/scene.rs ----
class SceneData:
    def __init__(self, surfaces: Sequence[SurfaceData]) -> None: ...
    def __len__(self) -> int: ...
    def control_bounds(self) -> Tuple[Tuple[float, float, float], Tuple[float, float, float]]: ...

class CameraData:
    def __init__(
        self,
        eye: F64,
        target: F64,
        up: F64,
        orthographic: bool,
        size_param: float,
        width: int,
        height: int,
        near: float = 0.0,
        far: float = ...,
    ) -> None: ...
    def basis(self) -> Tuple[Tuple[float, float, float], ...]: ...
    def extent(self) -> Tuple[float, float]: ...
    def project(self, points: F64) -> Tuple[F64, F64]: ...
    def pixel_size(self) -> float: ...
    def clip(self) -> Tuple[float, float]: ...
    def rays(self) -> Tuple[F64, F64]: ...

# ---- src/bindings/martin.rs ----
def martin_intersect(
    scene: SceneData,
    origins: F64,
    directions: F64,
    tol: Optional[float] = None,
    max_iter: int = 16,
    t_max: float = ...,
    t_min: Optional[float] = None,
    outputs: Optional[Sequence[str]] = None,
    flatness: float = 1e-3,
) -> Tuple[Dict[str, np.ndarray], Dict[str, Any], Dict[str, float]]: ...
def martin_render(
    scene: SceneData,
    camera: CameraData,
    tol_px: float = 1e-3,
    max_iter: int = 16,
    t_max: float = ...,
    outputs: Optional[Sequence[str]] = None,
    flatness: float = 1e-3,
) -> Tuple[Dict[str, np.ndarray], Dict[str, Any], Dict[str, float], Tuple[int, int]]: ...
def martin_accel_info(scene: SceneData, flatness: float = 1e-3) -> Tuple[int, int, bool]: ...

# ---- src/bindings/render.rs ----
PRIOR_MAP_LAYERS: int

def render_prior_map(
    scene: SceneData,
    camera: CameraData,
    encoding: str = "float",
    tol_px: float = 1e-7,
    max_iter: int = 16,
    refine: str = "cramer",
    outputs: Sequence[str] = [],
    threads: Optional[int] = None,
    force_rational: bool = False,
) -> Tuple[Dict[str, np.ndarray], Dict[str, float], Dict[str, Any], Tuple[int, int]]: ...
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
    refine: str = "cramer",
) -> Tuple[float, float, int, int, float, float]: ...
