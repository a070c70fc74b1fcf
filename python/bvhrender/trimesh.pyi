from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import Mesh

class RayMeshIntersector:
    mesh: Any
    threads: int | None
    def __init__(
        self,
        mesh: Any = None,
        scale_to_box: bool = True,
        threads: int | None = None,
        geometry: Any = None,
        **mesh_kwargs: Any,
    ) -> None: ...
    @property
    def bvh(self) -> Mesh: ...
    def intersects_id(
        self,
        ray_origins: ArrayLike,
        ray_directions: ArrayLike,
        multiple_hits: bool = True,
        max_hits: int = 100,
        return_locations: bool = False,
        **kwargs: Any,
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]] | tuple[
        NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]
    ]: ...
    def intersects_location(
        self,
        ray_origins: ArrayLike,
        ray_directions: ArrayLike,
        multiple_hits: bool = True,
        **kwargs: Any,
    ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]: ...
    def intersects_first(
        self, ray_origins: ArrayLike, ray_directions: ArrayLike, **kwargs: Any
    ) -> NDArray[np.int64]: ...
    def intersects_any(
        self, ray_origins: ArrayLike, ray_directions: ArrayLike, **kwargs: Any
    ) -> NDArray[np.bool_]: ...
    def contains_points(self, points: ArrayLike) -> NDArray[np.bool_]: ...

class ProximityQuery:
    mesh: Any
    threads: int | None
    def __init__(self, mesh: Any, threads: int | None = None, **mesh_kwargs: Any) -> None: ...
    @property
    def bvh(self) -> Mesh: ...
    def on_surface(
        self, points: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]: ...
    def signed_distance(self, points: ArrayLike) -> NDArray[np.float64]: ...
    def vertex(self, points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.int64]]: ...

def closest_point(
    mesh: Any, points: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]: ...
def signed_distance(mesh: Any, points: ArrayLike) -> NDArray[np.float64]: ...
