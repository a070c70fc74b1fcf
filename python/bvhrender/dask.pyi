from typing import Any


from . import Mesh

def intersect(
    mesh: Mesh,
    origins: Any,
    directions: Any,
    t_min: float = 0.0,
    t_max: float = ...,
    threads: int | None = None,
) -> dict[str, Any]: ...
def closest_point(mesh: Mesh, points: Any, threads: int | None = None) -> dict[str, Any]: ...
