"""Ray casting and closest points on dask arrays: more than one machine.

>>> import dask.array as da, bvhrender, bvhrender.dask
>>> mesh = bvhrender.Mesh(vertices, faces)                       # built once, here
>>> hits = bvhrender.dask.intersect(mesh, da.from_array(o, chunks=(100_000, 3)),
...                                 da.from_array(d, chunks=(100_000, 3)))
>>> hits["t"].compute()

The mesh goes into the graph once, as one task; pickling a `bvhrender.Mesh` carries its
built tree in the crate's saved-tree format, so each worker receives those bytes once and
loads (checks) the tree instead of building it again (`bvhrender._bvhrender.builds()` counts
the builds of a process). Every block is answered by the very tree the caller built, so the
results are bit for bit those of calling `Mesh.intersect` / `Mesh.closest_point` locally.
Install with ``pip install bvhrender[dask]``.
"""

from __future__ import annotations

import numpy as np

try:
    import dask
    import dask.array as da
except ImportError as e:  # pragma: no cover - the optional extra is missing
    raise ImportError("bvhrender.dask needs dask: pip install bvhrender[dask]") from e

from . import Mesh

__all__ = ["intersect", "closest_point"]

#: The columns of a block of `intersect`'s packed output: t, prim, u, v, normal (3).
_HIT_COLUMNS = 7
#: The columns of a block of `closest_point`'s packed output: point (3), distance, prim, u, v.
_POINT_COLUMNS = 7


def _rows(x, name):
    if not isinstance(x, da.Array):
        x = da.from_array(np.asarray(x))
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"{name} must have shape (R, 3), got {x.shape}")
    # One chunk across the three columns: each block is whole rows.
    return x.rechunk({1: 3})


def _hit_block(o, d, mesh, t_min, t_max, threads):
    # Every field packed losslessly into float64 (float32 and uint32 values are exact there).
    h = mesh.intersect(o, d, t_min=t_min, t_max=t_max, threads=threads)
    out = np.empty((len(o), _HIT_COLUMNS))
    out[:, 0] = h["t"]
    out[:, 1] = h["prim"]
    out[:, 2] = h["u"]
    out[:, 3] = h["v"]
    out[:, 4:7] = h["normal"]
    return out


def _point_block(p, mesh, threads):
    c = mesh.closest_point(p, threads=threads)
    out = np.empty((len(p), _POINT_COLUMNS))
    out[:, 0:3] = c["point"]
    out[:, 3] = c["distance"]
    out[:, 4] = c["prim"]
    out[:, 5] = c["u"]
    out[:, 6] = c["v"]
    return out


def _shipped(mesh):
    if not isinstance(mesh, Mesh):
        raise ValueError(f"mesh must be a bvhrender.Mesh, got {type(mesh).__name__}")
    # One task holding the mesh: its pickle is the saved tree, sent to each worker once.
    return dask.delayed(mesh, pure=True, traverse=False)


def intersect(mesh, origins, directions, t_min=0.0, t_max=np.inf, threads=None):
    """`Mesh.intersect` on dask arrays of rays `(R, 3)` (chunked by rows): a dict of dask
    arrays ``t``, ``prim``, ``u``, ``v`` (R,) and ``normal`` (R, 3), as `Mesh.intersect`'s.
    `t_min` and `t_max` are numbers; `threads` is each block's `threads=` on its worker."""
    o = _rows(origins, "origins")
    d = _rows(directions, "directions")
    if d.shape != o.shape:
        raise ValueError(f"directions must have shape {o.shape} like origins, got {d.shape}")
    d = d.rechunk(o.chunks)
    packed = da.map_blocks(_hit_block, o, d, _shipped(mesh), float(t_min), float(t_max),
                           threads, dtype=np.float64, chunks=(o.chunks[0], (_HIT_COLUMNS,)),
                           meta=np.empty((0, _HIT_COLUMNS)))
    return {
        "t": packed[:, 0].astype(np.float32),
        "prim": packed[:, 1].astype(np.uint32),
        "u": packed[:, 2].astype(np.float32),
        "v": packed[:, 3].astype(np.float32),
        "normal": packed[:, 4:7].astype(np.float32),
    }


def closest_point(mesh, points, threads=None):
    """`Mesh.closest_point` on a dask array of points `(N, 3)` (chunked by rows): a dict of
    dask arrays ``point`` (N, 3), ``distance``, ``prim``, ``u``, ``v`` (N,), as
    `Mesh.closest_point`'s."""
    p = _rows(points, "points")
    packed = da.map_blocks(_point_block, p, _shipped(mesh), threads, dtype=np.float64,
                           chunks=(p.chunks[0], (_POINT_COLUMNS,)),
                           meta=np.empty((0, _POINT_COLUMNS)))
    return {
        "point": packed[:, 0:3],
        "distance": packed[:, 3],
        "prim": packed[:, 4].astype(np.uint32),
        "u": packed[:, 5],
        "v": packed[:, 6],
    }
