"""bvhrender.trimesh.RayMeshIntersector against trimesh's own ray_triangle intersector."""

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh", reason="trimesh is not installed")
pytest.importorskip("rtree", reason="trimesh's ray_triangle intersector needs rtree")

import bvhrender  # noqa: E402
import bvhrender.trimesh  # noqa: E402
from trimesh.ray.ray_triangle import RayMeshIntersector as Reference  # noqa: E402


def small_mesh():
    """A closed mesh with a cavity-free but non-convex shape: a sphere and a box, unioned as
    two shells (so rays cross up to four walls)."""
    a = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    b = trimesh.creation.box(extents=(0.8, 0.8, 0.8))
    b.apply_translation((1.6, 0.0, 0.0))
    return trimesh.util.concatenate([a, b])


MESH = small_mesh()
RNG = np.random.default_rng(11)
R = 150
ORIGINS = RNG.uniform(-3, 3, (R, 3))
TARGETS = RNG.uniform(-1.0, 2.0, (R, 3)) * [1.0, 0.9, 0.9]
DIRS = TARGETS - ORIGINS
DIRS /= np.linalg.norm(DIRS, axis=1, keepdims=True)
OURS = bvhrender.trimesh.RayMeshIntersector(MESH)
THEIRS = Reference(MESH)


def test_attribute_access_without_explicit_import():
    import importlib

    mod = importlib.import_module("bvhrender")
    assert mod.trimesh.RayMeshIntersector is bvhrender.trimesh.RayMeshIntersector


def test_intersects_first():
    ours = OURS.intersects_first(ORIGINS, DIRS)
    theirs = THEIRS.intersects_first(ORIGINS, DIRS)
    assert ours.dtype == np.int64 and ours.shape == (R,)
    assert (theirs >= 0).mean() > 0.3 and (theirs < 0).any()
    np.testing.assert_array_equal(ours, theirs)


def test_intersects_any():
    ours = OURS.intersects_any(ORIGINS, DIRS)
    assert ours.dtype == np.bool_
    np.testing.assert_array_equal(ours, THEIRS.intersects_any(ORIGINS, DIRS))


def by_ray(index_ray, index_tri):
    out = {}
    for r, t in zip(index_ray.tolist(), index_tri.tolist()):
        out.setdefault(r, set()).add(t)
    return out


def test_intersects_id_multiple_hits():
    ours = OURS.intersects_id(ORIGINS, DIRS)
    theirs = THEIRS.intersects_id(ORIGINS, DIRS)
    assert all(a.dtype == np.int64 for a in ours)
    assert by_ray(ours[1], ours[0]) == by_ray(theirs[1], theirs[0])
    assert max(np.bincount(ours[1])) >= 4  # some rays cross both shells


def test_intersects_id_first_hits_with_locations():
    tri, ray, loc = OURS.intersects_id(ORIGINS, DIRS, multiple_hits=False,
                                       return_locations=True)
    ttri, tray, tloc = THEIRS.intersects_id(ORIGINS, DIRS, multiple_hits=False,
                                            return_locations=True)
    order, torder = np.argsort(ray), np.argsort(tray)
    np.testing.assert_array_equal(ray[order], tray[torder])
    np.testing.assert_array_equal(tri[order], ttri[torder])
    assert loc.dtype == np.float64
    np.testing.assert_allclose(loc[order], tloc[torder], atol=1e-5)


def test_intersects_location():
    loc, ray, tri = OURS.intersects_location(ORIGINS, DIRS)
    tloc, tray, ttri = THEIRS.intersects_location(ORIGINS, DIRS)
    assert len(loc) == len(tloc)
    key = lambda r, t: np.lexsort((t, r))  # noqa: E731
    a, b = key(ray, tri), key(tray, ttri)
    np.testing.assert_array_equal(ray[a], tray[b])
    np.testing.assert_array_equal(tri[a], ttri[b])
    np.testing.assert_allclose(loc[a], tloc[b], atol=1e-5)
    # Every location lies on its ray.
    along = np.einsum("ij,ij->i", loc - ORIGINS[ray], DIRS[ray])
    np.testing.assert_allclose(ORIGINS[ray] + along[:, None] * DIRS[ray], loc, atol=1e-5)


def test_contains_points():
    points = RNG.uniform(-1.5, 2.5, (400, 3))
    ours = OURS.contains_points(points)
    assert ours.dtype == np.bool_ and ours.any() and not ours.all()
    np.testing.assert_array_equal(ours, THEIRS.contains_points(points))
    # And against geometry: inside the unit sphere or the box.
    inside = (np.linalg.norm(points, axis=1) < 0.9) | np.all(
        np.abs(points - [1.6, 0, 0]) < 0.39, axis=1)
    outside = (np.linalg.norm(points, axis=1) > 1.01) & np.any(
        np.abs(points - [1.6, 0, 0]) > 0.41, axis=1)
    assert ours[inside].all() and not ours[outside].any()


def test_no_hits_and_empty_queries():
    far = np.tile([100.0, 100, 100], (3, 1))
    up = np.tile([0.0, 0, 1], (3, 1))
    assert OURS.intersects_first(far, up).tolist() == [-1, -1, -1]
    tri, ray = OURS.intersects_id(far, up)
    assert tri.shape == (0,) and ray.shape == (0,) and tri.dtype == np.int64
    loc, ray, tri = OURS.intersects_location(np.zeros((0, 3)), np.zeros((0, 3)))
    assert len(loc) == len(ray) == len(tri) == 0


def test_plugs_into_a_mesh_and_follows_its_changes():
    mesh = small_mesh()
    mesh.ray = bvhrender.trimesh.RayMeshIntersector(mesh, bv="obb", layout="generic")
    assert mesh.ray.bvh.layout == "generic"
    before = mesh.ray.intersects_first(ORIGINS, DIRS)
    np.testing.assert_array_equal(before, THEIRS.intersects_first(ORIGINS, DIRS))
    mesh.apply_translation((10.0, 0, 0))
    after = mesh.ray.intersects_first(ORIGINS, DIRS)
    np.testing.assert_array_equal(after, Reference(mesh).intersects_first(ORIGINS, DIRS))
    assert not np.array_equal(before, after)


def test_docstring_example():
    import doctest

    assert doctest.testmod(bvhrender.trimesh).failed == 0
