"""trimesh's ray and proximity interfaces over a `bvhrender.Mesh`.

>>> import trimesh, bvhrender.trimesh
>>> mesh = trimesh.creation.icosphere()
>>> mesh.ray = bvhrender.trimesh.RayMeshIntersector(mesh)
>>> mesh.ray.intersects_first([[0, 0, -5]], [[0, 0, 1]]).tolist() != [-1]
True

`RayMeshIntersector` takes the arguments of trimesh's embree intersector
(``trimesh.ray.ray_pyembree.RayMeshIntersector``) and returns what it returns, in its order:
int64 indices, float64 locations on the hit triangle's plane, -1 for a ray that hits
nothing, every hit of a ray found in one traversal (`Mesh.intersect_all`) and reported once
per surface crossing. `ProximityQuery` answers `trimesh.proximity`'s closest points and
signed distances (positive inside, trimesh's convention).
"""

from __future__ import annotations

import numpy as np
from trimesh.proximity import ProximityQuery as _TrimeshProximity
from trimesh.ray.ray_util import contains_points as _contains_points

from . import NO_HIT, Mesh

__all__ = ["RayMeshIntersector", "ProximityQuery", "closest_point", "signed_distance"]


class _Cached:
    """A `bvhrender.Mesh` over a trimesh mesh, rebuilt when the mesh's hash changes (as
    trimesh's own intersectors track their mesh)."""

    def __init__(self, mesh, mesh_kwargs):
        self.mesh = mesh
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


def _on_planes(mesh, tri, o, d, t):
    """Hit locations in float64 on each hit triangle's plane: ``o + s·d`` with ``s`` from the
    plane through the triangle's first vertex (trimesh's own locations), ``o + t·d`` where the
    ray is too close to parallel to the plane for that to be stable."""
    if len(tri) == 0:
        return np.zeros((0, 3))
    n = mesh.face_normals[tri]
    a = mesh.vertices[mesh.faces[tri, 0]]
    den = (n * d).sum(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = ((a - o) * n).sum(1) / den
    ok = np.isfinite(s) & (np.abs(den) > 1e-12 * np.linalg.norm(d, axis=1))
    s = np.where(ok, s, t)
    return o + d * s[:, None]


class RayMeshIntersector(_Cached):
    """Answers trimesh's ray queries on `mesh` with a bvhrender tree.

    `scale_to_box` is accepted for trimesh's embree intersector's signature; the crate's
    watertight float32 test needs no rescaling, so it changes nothing. `threads` goes to every
    query; other keyword arguments go to `bvhrender.Mesh` (``bv``, ``builder``, ...).
    """

    def __init__(self, mesh=None, scale_to_box=True, threads=None, geometry=None,
                 **mesh_kwargs):
        super().__init__(mesh if mesh is not None else geometry, mesh_kwargs)
        self.threads = threads
        self._scale_to_box = scale_to_box

    def _rays(self, ray_origins, ray_directions):
        o = np.array(ray_origins, dtype=np.float64)
        d = np.array(ray_directions, dtype=np.float64)
        if o.shape != d.shape:
            raise ValueError("Ray origin and direction don't match!")
        return o.reshape(-1, 3), d.reshape(-1, 3)

    def _near(self, o, d):
        """The rays' origins moved along them in float64, the shift (in units of ``|d|``)
        and the `t_min` to trace with. A ray from outside the mesh's box starts just before
        it (far origins lose the float32 test its precision: a 1 mm box seen from 10 m). A
        ray from inside starts a thousandth of the box's diagonal back, with `t_min` just
        short of its real origin: the crate's test takes only hits certainly in front of
        the origin, which rejects a hit a hair's breadth in front of it (a point 1e-4 from a
        face 40 units wide), and embree's, and so trimesh's, takes one starting on the
        surface."""
        lo, hi = self.mesh.bounds
        scale = float(np.linalg.norm(hi - lo)) or 1.0
        length = np.linalg.norm(d, axis=1)
        unit = 1.0 / np.where(length > 0, length, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            a, b = (lo - o) * inv, (hi - o) * inv
            entry = np.nanmax(np.minimum(a, b), axis=1)
        pad = 1e-3 * scale * unit
        outside = np.isfinite(entry) & (entry > pad)
        shift = np.where(outside, entry - pad, -pad)
        t_min = np.where(outside, 0.0, pad - 3e-7 * scale * unit)
        return o + d * shift[:, None], shift, t_min

    def intersects_id(self, ray_origins, ray_directions, multiple_hits=True, max_hits=100,
                      return_locations=False, **kwargs):
        """Triangles hit by the rays, as trimesh's ``intersects_id``: ``index_tri`` (h,) int64,
        ``index_ray`` (h,) int64 and, with `return_locations`, ``locations`` (h, 3) float64.

        With `multiple_hits`, every crossing of each ray (at most `max_hits`), in trimesh's
        order: every ray's first hit (by ray), then every second hit, and so on. Without, the
        first hit of each ray that hits.
        """
        o, d = self._rays(ray_origins, ray_directions)
        near, shift, t_min = self._near(o, d)
        if multiple_hits:
            h = self.bvh.intersect_all(near, d, t_min=t_min, threads=self.threads)
            ray, tri, t = h["ray"], h["prim"].astype(np.int64), h["t"].astype(np.float64)
            # The hit's rank along its ray (the list is sorted by ray, then t).
            start = np.searchsorted(ray, ray, side="left")
            rank = np.arange(len(ray)) - start
            keep = rank < max_hits
            order = np.lexsort((ray[keep], rank[keep]))
            ray, tri, t = ray[keep][order], tri[keep][order], t[keep][order]
        else:
            h = self.bvh.intersect(near, d, t_min=t_min, threads=self.threads)
            ray = np.flatnonzero(h["prim"] != NO_HIT)
            tri = h["prim"][ray].astype(np.int64)
            t = h["t"][ray].astype(np.float64)
        ray = ray.astype(np.int64)
        t = t + shift[ray]
        if not return_locations:
            return tri, ray
        return tri, ray, _on_planes(self.mesh, tri, o[ray], d[ray], t)

    def intersects_location(self, ray_origins, ray_directions, multiple_hits=True,
                            **kwargs):
        """``locations`` (h, 3), ``index_ray`` (h,) and ``index_tri`` (h,), as trimesh's
        ``intersects_location``."""
        index_tri, index_ray, locations = self.intersects_id(
            ray_origins, ray_directions, multiple_hits=multiple_hits, return_locations=True,
            **kwargs)
        return locations, index_ray, index_tri

    def intersects_first(self, ray_origins, ray_directions, **kwargs):
        """The first triangle each ray hits: (n,) int64, -1 for a miss."""
        o, d = self._rays(ray_origins, ray_directions)
        near, _, t_min = self._near(o, d)
        prim = self.bvh.intersect(near, d, t_min=t_min, threads=self.threads)["prim"]
        result = prim.astype(np.int64)
        result[prim == NO_HIT] = -1
        return result

    def intersects_any(self, ray_origins, ray_directions, **kwargs):
        """Whether each ray hits any triangle: (n,) bool."""
        o, d = self._rays(ray_origins, ray_directions)
        near, _, t_min = self._near(o, d)
        return self.bvh.occluded(near, d, t_min=t_min, threads=self.threads)

    def contains_points(self, points):
        """Whether each point lies inside the mesh: (n,) bool, by trimesh's own ray-parity
        test (``trimesh.ray.ray_util.contains_points``) over this intersector, as trimesh's
        embree intersector answers it (`bvhrender.Mesh.contains` is the winding-number vote)."""
        return _contains_points(self, points)

    def __copy__(self, *args):
        return RayMeshIntersector(self.mesh, scale_to_box=self._scale_to_box,
                                  threads=self.threads, **self._kwargs)

    def __deepcopy__(self, *args):
        return self.__copy__()


def _closest_on_triangles(tri, p):
    """Ericson's closest point of each point on its own triangle, in float64 (vectorised)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac = b - a, c - a
    ap, bp, cp = p - a, p - b, p - c
    d1, d2 = (ab * ap).sum(1), (ac * ap).sum(1)
    d3, d4 = (ab * bp).sum(1), (ac * bp).sum(1)
    d5, d6 = (ab * cp).sum(1), (ac * cp).sum(1)
    vc, vb, va = d1 * d4 - d3 * d2, d5 * d2 - d1 * d6, d3 * d6 - d5 * d4
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        q = a + ab * (vb / denom)[:, None] + ac * (vc / denom)[:, None]
        regions = [
            ((d1 <= 0) & (d2 <= 0), a),
            ((d3 >= 0) & (d4 <= d3), b),
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * (d1 / (d1 - d3))[:, None]),
            ((d6 >= 0) & (d5 <= d6), c),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * (d2 / (d2 - d6))[:, None]),
            ((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0),
             b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[:, None]),
        ]
    done = np.zeros(len(p), bool)
    for cond, pt in regions:
        m = cond & ~done
        q[m] = pt[m]
        done |= m
    return q


class ProximityQuery(_Cached):
    """trimesh's ``ProximityQuery`` over a bvhrender tree: `on_surface` and `signed_distance`
    with trimesh's shapes and sign (positive inside); `vertex` is trimesh's own."""

    def __init__(self, mesh, threads=None, **mesh_kwargs):
        super().__init__(mesh, mesh_kwargs)
        self.threads = threads

    def on_surface(self, points):
        """``closest`` (m, 3) float64, ``distance`` (m,) and ``triangle_id`` (m,) int64, as
        ``trimesh.proximity.closest_point``: the nearest triangle is found on the float32
        tree, its point measured again in float64 against the mesh's own vertices; where the
        point lies on an edge or at a vertex, the triangles around it are measured too and
        near ties (squared distances within 1e-8) go, as in trimesh, to the face whose normal
        points most towards the query point."""
        p = np.asanyarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError("points must be (n,3)!")
        c = self.bvh.closest_point(p, threads=self.threads)
        tid = c["prim"].astype(np.int64)
        q = _closest_on_triangles(self.mesh.triangles[tid], p)
        w = np.stack([1 - c["u"] - c["v"], c["u"], c["v"]], 1)
        border = np.flatnonzero((w <= 1e-9).any(axis=1))
        if len(border):
            self._break_ties(p, q, tid, border)
        return q, np.linalg.norm(q - p, axis=1), tid

    def _break_ties(self, p, q, tid, rows):
        """trimesh's rule on the points `rows` (closest point on an edge or vertex of
        ``tid``): of the two nearest faces around ``tid``'s vertices, when their squared
        distances are within 1e-8 (and both above it), the face whose normal makes the most
        positive angle with the direction to the point."""
        m = self.mesh
        vf = m.vertex_faces[m.faces[tid[rows]]].reshape(len(rows), -1)  # -1 padded
        cand = np.sort(np.where(vf < 0, tid[rows][:, None], vf), axis=1)
        k = cand.shape[1]
        pr = np.repeat(p[rows], k, axis=0)
        qc = _closest_on_triangles(m.triangles[cand.ravel()], pr).reshape(len(rows), k, 3)
        vec = p[rows][:, None, :] - qc
        d2 = (vec * vec).sum(2)
        d2[:, 1:][cand[:, 1:] == cand[:, :-1]] = np.inf  # each face once
        best2 = np.argsort(d2, axis=1, kind="stable")[:, :2]
        r = np.arange(len(rows))[:, None]
        two = d2[r, best2]
        first = best2[:, 0]
        pick = first.copy()
        amb = (np.ptp(two, axis=1) < 1e-8) & (np.abs(two) > 1e-8).all(axis=1)
        if amb.any():
            normals = m.face_normals[cand[r, best2][amb]]
            dirs = vec[r, best2][amb] / np.sqrt(two[amb])[:, :, None]
            choice = (normals * dirs).sum(2).argmax(axis=1)
            pick[amb] = best2[amb, choice]
        rr = np.arange(len(rows))
        tid[rows] = cand[rr, pick]
        q[rows] = qc[rr, pick]

    def signed_distance(self, points):
        """(n,) float64: the distance to the surface, positive inside (trimesh's sign)."""
        p = np.asanyarray(points, dtype=np.float64)
        _, d, _ = self.on_surface(p)
        inside = self.bvh.contains(p, threads=self.threads)
        return np.where(inside & (d > 0), d, -d)

    def vertex(self, points):
        """The nearest vertex: trimesh's own answer (a k-d tree over the vertices)."""
        return _TrimeshProximity(self.mesh).vertex(points)


def closest_point(mesh, points):
    """``trimesh.proximity.closest_point`` over a bvhrender tree."""
    return ProximityQuery(mesh).on_surface(points)


def signed_distance(mesh, points):
    """``trimesh.proximity.signed_distance`` over a bvhrender tree (positive inside)."""
    return ProximityQuery(mesh).signed_distance(points)
