"""trimesh's ray intersector interface over a `bvhrender.Mesh`.

>>> import trimesh, bvhrender.trimesh
>>> mesh = trimesh.creation.icosphere()
>>> mesh.ray = bvhrender.trimesh.RayMeshIntersector(mesh)
>>> mesh.ray.intersects_first([[0, 0, -5]], [[0, 0, 1]]).tolist() != [-1]
True

Return conventions are those of ``trimesh.ray.ray_triangle.RayMeshIntersector``: int64
indices, float64 locations, -1 for a ray that hits nothing. Multiple hits are found by
tracing each ray again from just past its last hit, so two triangles hit at the very same
distance (a ray through a shared edge) are reported once, as the lower-indexed one.
"""

from __future__ import annotations

import numpy as np
from trimesh import grouping as _grouping
from trimesh.ray.ray_util import contains_points as _contains_points

from . import NO_HIT, Mesh

__all__ = ["RayMeshIntersector"]


class RayMeshIntersector:
    """Answers trimesh's ray queries on `mesh` with a bvhrender tree.

    The tree is built on first use, and again whenever the mesh's vertices or faces change
    (as trimesh's own intersectors track the mesh by its hash). Keyword arguments go to
    `bvhrender.Mesh` (``bv``, ``builder``, ``traverse``, ``layout``, ...); ``threads`` is
    passed to every query.
    """

    def __init__(self, mesh, threads=None, **mesh_kwargs):
        self.mesh = mesh
        self.threads = threads
        self._kwargs = mesh_kwargs
        self._key = None
        self._bvh = None

    @property
    def bvh(self) -> Mesh:
        """The `bvhrender.Mesh` over the current vertices and faces."""
        key = self.mesh.__hash__()
        if self._bvh is None or key != self._key:
            self._bvh = Mesh(self.mesh.vertices, self.mesh.faces, **self._kwargs)
            self._key = key
        return self._bvh

    def _rays(self, ray_origins, ray_directions):
        o = np.asanyarray(ray_origins, dtype=np.float64)
        d = np.asanyarray(ray_directions, dtype=np.float64)
        return o, d

    def _first(self, o, d):
        h = self.bvh.intersect(o, d, threads=self.threads)
        index_ray = np.flatnonzero(h["prim"] != NO_HIT)
        return h["prim"][index_ray].astype(np.int64), index_ray, h["t"][index_ray]

    def _all(self, o, d, max_hits=None):
        # Trace again from just past the last hit until every ray has left the mesh: each
        # pass moves t_min strictly forward, so a triangle is reported once per ray.
        tris, rays, ts = [], [], []
        active = np.arange(len(o))
        t_min = np.zeros(len(o), np.float32)
        passes = 0
        while len(active) and (max_hits is None or passes < max_hits):
            h = self.bvh.intersect(o[active], d[active], t_min=t_min, threads=self.threads)
            hit = h["prim"] != NO_HIT
            active = active[hit]
            t = h["t"][hit]
            tris.append(h["prim"][hit].astype(np.int64))
            rays.append(active)
            ts.append(t)
            t_min = np.nextafter(t, np.float32(np.inf))
            passes += 1
        if not tris:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.float32)
        tri, ray, t = np.concatenate(tris), np.concatenate(rays), np.concatenate(ts)
        order = np.lexsort((t, ray))
        return tri[order], ray[order].astype(np.int64), t[order]

    def intersects_id(self, ray_origins, ray_directions, return_locations=False,
                      multiple_hits=True, max_hits=None, **kwargs):
        """Triangles hit by the rays, as trimesh's ``intersects_id``.

        Returns ``index_tri`` (h,) int64 and ``index_ray`` (h,) int64, and with
        `return_locations` also ``locations`` (h, 3) float64 (unique per ray). With
        `multiple_hits` every triangle along each ray (at most `max_hits` per ray), sorted by
        ray and then distance; without, the first hit of each ray that hits.
        """
        o, d = self._rays(ray_origins, ray_directions)
        if multiple_hits:
            index_tri, index_ray, t = self._all(o, d, max_hits)
        else:
            index_tri, index_ray, t = self._first(o, d)
        if not return_locations:
            return index_tri, index_ray
        locations = o[index_ray] + d[index_ray] * t.astype(np.float64)[:, None]
        if len(index_tri) == 0:
            return index_tri, index_ray, locations
        unique = _grouping.unique_rows(np.column_stack((locations, index_ray)))[0]
        return index_tri[unique], index_ray[unique], locations[unique]

    def intersects_location(self, ray_origins, ray_directions, **kwargs):
        """``locations`` (h, 3), ``index_ray`` (h,) and ``index_tri`` (h,), as trimesh's
        ``intersects_location`` (every hit along each ray unless ``multiple_hits=False``)."""
        index_tri, index_ray, locations = self.intersects_id(
            ray_origins, ray_directions, return_locations=True, **kwargs)
        return locations, index_ray, index_tri

    def intersects_first(self, ray_origins, ray_directions, **kwargs):
        """The first triangle each ray hits: (n,) int64, -1 for a miss."""
        o, d = self._rays(ray_origins, ray_directions)
        prim = self.bvh.intersect(o, d, threads=self.threads)["prim"]
        result = prim.astype(np.int64)
        result[prim == NO_HIT] = -1
        return result

    def intersects_any(self, ray_origins, ray_directions, **kwargs):
        """Whether each ray hits any triangle: (n,) bool."""
        o, d = self._rays(ray_origins, ray_directions)
        return self.bvh.occluded(o, d, threads=self.threads)

    def contains_points(self, points):
        """Whether each point lies inside the (watertight) mesh: (n,) bool, by trimesh's own
        ray-parity test (``trimesh.ray.ray_util.contains_points``) over this intersector."""
        return _contains_points(self, points)
