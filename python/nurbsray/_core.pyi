"""Type stubs for the compiled core ``nurbsray._core`` (pyo3).

Each section belongs to one Rust bindings file; defaults mirror the
``#[pyo3(signature=...)]`` attributes.
"""

from typing import Optional, Sequence, Tuple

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

def surface_evaluate(surface: SurfaceData, u: F64, v: F64) -> F64: ...
def surface_normal(surface: SurfaceData, u: F64, v: F64) -> F64: ...
def surface_derivatives(surface: SurfaceData, u: F64, v: F64, order: int = 1) -> F64: ...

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
