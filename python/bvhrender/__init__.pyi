import os
from typing import Any, Literal, TypedDict

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import trimesh as trimesh

NO_HIT: int
BV_KINDS: tuple[str, ...]
BUILDERS: tuple[str, ...]
TRAVERSALS: tuple[str, ...]
LAYOUTS: tuple[str, ...]

def eight_wide() -> bool: ...
def pool_threads() -> int: ...

class Hits(TypedDict):
    t: NDArray[np.float32]
    prim: NDArray[np.uint32]
    u: NDArray[np.float32]
    v: NDArray[np.float32]
    normal: NDArray[np.float32]

class CountsResult(TypedDict):
    bv_tests: NDArray[np.uint64]
    bv_hits: NDArray[np.uint64]
    prim_tests: NDArray[np.uint64]
    prim: NDArray[np.uint32]

class ClosestPoints(TypedDict):
    point: NDArray[np.float64]
    distance: NDArray[np.float64]
    prim: NDArray[np.uint32]
    u: NDArray[np.float64]
    v: NDArray[np.float64]

class AllHits(TypedDict):
    ray: NDArray[np.int64]
    t: NDArray[np.float32]
    prim: NDArray[np.uint32]

class Mesh:
    vertices: NDArray[np.float32]
    faces: NDArray[np.uint32]
    def __init__(
        self,
        vertices: ArrayLike,
        faces: ArrayLike,
        bv: str = "aabb",
        builder: str = "binned",
        traverse: str = "ordered",
        arity: int = 2,
        leaf_size: int | None = None,
        layout: Literal["auto", "generic", "wide"] = "auto",
    ) -> None: ...
    @property
    def layout(self) -> Literal["wide", "generic", "brute"]: ...
    def __len__(self) -> int: ...
    def intersect(
        self,
        origins: ArrayLike,
        directions: ArrayLike,
        t_min: ArrayLike = 0.0,
        t_max: ArrayLike = ...,
        threads: int | None = None,
    ) -> Hits: ...
    def occluded(
        self,
        origins: ArrayLike,
        directions: ArrayLike,
        t_min: ArrayLike = 0.0,
        t_max: ArrayLike = ...,
        threads: int | None = None,
    ) -> NDArray[np.bool_]: ...
    def counts(
        self,
        origins: ArrayLike,
        directions: ArrayLike,
        t_min: ArrayLike = 0.0,
        t_max: ArrayLike = ...,
        threads: int | None = None,
        query: Literal["closest", "any"] = "closest",
    ) -> CountsResult: ...
    def closest_point(self, points: ArrayLike, threads: int | None = None) -> ClosestPoints: ...
    def contains(self, points: ArrayLike, threads: int | None = None) -> NDArray[np.bool_]: ...
    def signed_distance(
        self, points: ArrayLike, threads: int | None = None
    ) -> NDArray[np.float64]: ...
    def intersect_all(
        self,
        origins: ArrayLike,
        directions: ArrayLike,
        t_min: ArrayLike = 0.0,
        t_max: ArrayLike = ...,
        threads: int | None = None,
    ) -> AllHits: ...
    def count_intersections(
        self,
        origins: ArrayLike,
        directions: ArrayLike,
        t_min: ArrayLike = 0.0,
        t_max: ArrayLike = ...,
        threads: int | None = None,
    ) -> NDArray[np.int64]: ...
    def stats(self) -> dict[str, Any]: ...
    def tree_bytes(self) -> bytes: ...
    @classmethod
    def from_tree_bytes(
        cls, data: bytes | bytearray | memoryview, vertices: ArrayLike, faces: ArrayLike,
        **options: Any,
    ) -> Mesh: ...
    def save(self, path: str | os.PathLike[str]) -> None: ...
    @classmethod
    def load(
        cls, path: str | os.PathLike[str], vertices: ArrayLike, faces: ArrayLike, **options: Any
    ) -> Mesh: ...

# A mesh's hits plus the geometry id of each.
class SceneHits(Hits):
    geom: NDArray[np.uint32]

class Scene:
    def __init__(self) -> None: ...
    def add(self, mesh: Mesh, transform: ArrayLike | None = None) -> int: ...
    def __len__(self) -> int: ...
    def intersect(
        self,
        origins: ArrayLike,
        directions: ArrayLike,
        t_min: ArrayLike = 0.0,
        t_max: ArrayLike = ...,
        threads: int | None = None,
    ) -> SceneHits: ...
    def occluded(
        self,
        origins: ArrayLike,
        directions: ArrayLike,
        t_min: ArrayLike = 0.0,
        t_max: ArrayLike = ...,
        threads: int | None = None,
    ) -> NDArray[np.bool_]: ...
