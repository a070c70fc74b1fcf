"""closest_point, signed_distance, contains, intersect_all and count_intersections against
brute force (tests/brute.py), on closed and open meshes, for points on, near and far from the
surface."""

import os
import sys

import numpy as np
import pytest

import bvhrender

sys.path.insert(0, os.path.dirname(__file__))
import brute  # noqa: E402

trimesh = pytest.importorskip("trimesh")

SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "meshes")


def sphere():
    m = trimesh.creation.icosphere(subdivisions=2)
    return m.vertices.astype(np.float32), m.faces


def box():
    m = trimesh.creation.box()
    return m.vertices.astype(np.float32), m.faces


def open_sphere():
    """The sphere with a cap of faces removed: an open mesh."""
    v, f = sphere()
    keep = v[f].mean(axis=1)[:, 2] < 0.7
    return v, f[keep]


def soup(n=200, seed=1):
    rng = np.random.default_rng(seed)
    tris = rng.random((n, 1, 3)) + 0.2 * (rng.random((n, 3, 3)) - 0.5)
    return tris.reshape(-1, 3).astype(np.float32), np.arange(3 * n).reshape(n, 3)


MESHES = {"sphere": sphere(), "box": box(), "open_sphere": open_sphere(), "soup": soup()}
CLOSED = ("sphere", "box")


def points_on_near_far(v, f, n=60, seed=3):
    """Points on the surface (inside faces, at vertices, on edges), near it (1e-3 off along the
    normal, both sides) and far from it."""
    rng = np.random.default_rng(seed)
    tri = v.astype(np.float64)[f]
    pick = rng.integers(0, len(f), n)
    w = rng.dirichlet([1, 1, 1], n)
    on = (tri[pick] * w[:, :, None]).sum(1)
    verts = v[f[pick[:10], 0]].astype(np.float64)
    edges = tri[pick[:10], :2].mean(1)
    nrm = np.cross(tri[pick, 1] - tri[pick, 0], tri[pick, 2] - tri[pick, 0])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    near = np.concatenate([on + 1e-3 * nrm, on - 1e-3 * nrm])
    lo, hi = v.min(0), v.max(0)
    far = rng.uniform(lo - 2 * (hi - lo), hi + 2 * (hi - lo), (n, 3))
    inner = rng.uniform(lo, hi, (n, 3))
    return {"on": np.concatenate([on, verts, edges]), "near": near, "far": far, "box": inner}


@pytest.mark.parametrize("name", MESHES)
@pytest.mark.parametrize("layout", ["wide", "generic"])
def test_closest_point_matches_brute_force(name, layout):
    v, f = MESHES[name]
    mesh = bvhrender.Mesh(v, f, layout=layout)
    for kind, p in points_on_near_far(v, f).items():
        got = mesh.closest_point(p)
        q, d, prim = brute.closest_point(v, f, p)
        np.testing.assert_allclose(got["distance"], d, rtol=1e-9, atol=1e-12, err_msg=kind)
        np.testing.assert_allclose(got["point"], q, rtol=0, atol=1e-9, err_msg=kind)
        # The triangle: brute force's wherever the nearest is not tied within rounding.
        tri = v.astype(np.float64)[f]
        on_tri = tri[got["prim"]]
        w = np.stack([1 - got["u"] - got["v"], got["u"], got["v"]], 1)
        np.testing.assert_allclose((on_tri * w[:, :, None]).sum(1), got["point"], atol=1e-9)
        assert (w >= -1e-12).all() and (w <= 1 + 1e-12).all()
        _, d_of_got, _ = brute.closest_point(v, f[got["prim"][:5]], p[:5])
        np.testing.assert_allclose(d_of_got, d[:5], rtol=1e-9, atol=1e-12)
        if kind == "on":
            assert (got["distance"] < 1e-6).all()


def test_closest_point_dtypes_and_threads():
    v, f = MESHES["sphere"]
    mesh = bvhrender.Mesh(v, f)
    p = points_on_near_far(v, f)["far"]
    one = mesh.closest_point(p, threads=1)
    assert one["point"].dtype == np.float64 and one["point"].shape == (len(p), 3)
    assert one["distance"].dtype == np.float64 and one["prim"].dtype == np.uint32
    assert one["u"].dtype == np.float64 and one["v"].dtype == np.float64
    for threads in (None, 2, 3):
        other = mesh.closest_point(p, threads=threads)
        for k in one:
            np.testing.assert_array_equal(one[k], other[k])
    # float32 and list input, many points (many chunks, the Morton order across them).
    many = np.random.default_rng(0).uniform(-2, 2, (5000, 3))
    a = mesh.closest_point(many.astype(np.float32))
    b = mesh.closest_point(many.astype(np.float32).astype(np.float64).tolist())
    np.testing.assert_array_equal(a["distance"], b["distance"])
    _, d, _ = brute.closest_point(v, f, many[:50].astype(np.float32))
    np.testing.assert_allclose(a["distance"][:50], d, rtol=1e-9)


def contains_case(name):
    """Mesh `name` (its arrays and the built mesh) and the points the inside tests ask about:
    on and near its surface, far from it, and over its box."""
    v, f = MESHES[name]
    pts = points_on_near_far(v, f)
    return v, f, bvhrender.Mesh(v, f), np.concatenate([pts["near"], pts["far"], pts["box"]])


@pytest.mark.parametrize("name", MESHES)
def test_contains_is_the_three_ray_vote(name):
    v, f, mesh, p = contains_case(name)
    np.testing.assert_array_equal(mesh.contains(p), brute.contains_by_vote(v, f, p))


@pytest.mark.parametrize("name", CLOSED)
def test_contains_matches_the_winding_number_on_closed_meshes(name):
    v, f, mesh, p = contains_case(name)
    w = brute.winding_number(v, f, p)
    np.testing.assert_array_equal(mesh.contains(p), np.abs(w) > 0.5)
    # Either orientation: the inside test is of |winding|.
    np.testing.assert_array_equal(bvhrender.Mesh(v, f[:, ::-1]).contains(p), np.abs(w) > 0.5)


def test_contains_on_a_box_along_edges_and_through_vertices():
    # Points on the box's axes and diagonal planes send the vote rays through its edges and
    # vertices often; the answer must still be the winding number's.
    v, f = MESHES["box"]
    mesh = bvhrender.Mesh(v, f)
    g = np.linspace(-0.75, 0.75, 7)
    p = np.stack(np.meshgrid(g, g, g), -1).reshape(-1, 3)
    inside = (np.abs(p) < 0.5).all(1)
    keep = (np.abs(np.abs(p) - 0.5) > 1e-9).all(1)
    np.testing.assert_array_equal(mesh.contains(p)[keep], inside[keep])


@pytest.mark.parametrize("name", MESHES)
def test_signed_distance_is_distance_with_the_inside_sign(name):
    v, f = MESHES[name]
    mesh = bvhrender.Mesh(v, f)
    pts = points_on_near_far(v, f)
    p = np.concatenate(list(pts.values()))
    sd = mesh.signed_distance(p)
    d = mesh.closest_point(p)["distance"]
    inside = mesh.contains(p)
    np.testing.assert_array_equal(np.abs(sd), d)
    np.testing.assert_array_equal(sd < 0, inside & (d > 0))
    if name in CLOSED:
        w = brute.winding_number(v, f, p)
        clear = d > 1e-4
        np.testing.assert_array_equal((sd < 0)[clear], (np.abs(w) > 0.5)[clear])


def brute_all(v, f, o, d, t_min=0.0, t_max=np.inf):
    rays, ts, prims = [], [], []
    for i in range(len(o)):
        t, prim, _ = brute.ray_hits(v, f, o[i].astype(np.float64), d[i].astype(np.float64),
                                    t_min, t_max)
        rays += [i] * len(t)
        ts += list(t)
        prims += list(prim)
    return np.array(rays, np.int64), np.array(ts), np.array(prims)


def random_rays(v, n=150, seed=5):
    rng = np.random.default_rng(seed)
    lo, hi = v.min(0), v.max(0)
    o = rng.uniform(lo - (hi - lo), hi + (hi - lo), (n, 3))
    d = rng.uniform(lo, hi, (n, 3)) - o
    return o.astype(np.float32), d.astype(np.float32)


@pytest.mark.parametrize("name", MESHES)
@pytest.mark.parametrize("layout", ["wide", "generic"])
def test_intersect_all_matches_brute_force(name, layout):
    v, f = MESHES[name]
    mesh = bvhrender.Mesh(v, f, layout=layout)
    o, d = random_rays(v)
    got = mesh.intersect_all(o, d)
    assert got["ray"].dtype == np.int64 and got["t"].dtype == np.float32
    assert got["prim"].dtype == np.uint32
    ray, t, prim = brute_all(v, f, o, d)
    np.testing.assert_array_equal(got["ray"], ray)
    np.testing.assert_array_equal(got["prim"], prim)
    np.testing.assert_allclose(got["t"], t, rtol=1e-5)
    # Sorted by ray, then t.
    key = np.lexsort((got["t"], got["ray"]))
    np.testing.assert_array_equal(key, np.arange(len(key)))
    counts = mesh.count_intersections(o, d)
    assert counts.dtype == np.int64
    np.testing.assert_array_equal(counts, np.bincount(got["ray"], minlength=len(o)))
    # The first crossing is intersect's closest hit.
    first = mesh.intersect(o, d)
    hit = first["prim"] != bvhrender.NO_HIT
    starts = np.searchsorted(got["ray"], np.flatnonzero(hit))
    np.testing.assert_array_equal(got["prim"][starts], first["prim"][hit])
    np.testing.assert_array_equal(got["t"][starts], first["t"][hit])


def test_intersect_all_interval():
    v, f = MESHES["sphere"]
    mesh = bvhrender.Mesh(v, f)
    o, d = random_rays(v)
    lo = np.linspace(0.0, 0.8, len(o))
    got = mesh.intersect_all(o, d, t_min=lo, t_max=1.5)
    ray, t, prim = [], [], []
    for i in range(len(o)):
        ti, pi, _ = brute.ray_hits(v, f, o[i], d[i], np.float32(lo[i]), 1.5)
        ray += [i] * len(ti)
        t += list(ti)
        prim += list(pi)
    np.testing.assert_array_equal(got["ray"], ray)
    np.testing.assert_array_equal(got["prim"], prim)
    np.testing.assert_array_equal(mesh.count_intersections(o, d, t_min=lo, t_max=1.5),
                                  np.bincount(got["ray"], minlength=len(o)))


def test_each_crossing_once_through_edges_and_vertices():
    v, f = MESHES["box"]  # [-0.5, 0.5]^3, two triangles per face
    mesh = bvhrender.Mesh(v, f)
    s = np.linspace(-0.45, 0.45, 9)
    # Along z through both diagonals of the z faces (one of them the shared edge), along the
    # box's edges' planes, and corner to corner through two vertices.
    o = np.concatenate([
        np.stack([s, s, np.full_like(s, -2)], 1),
        np.stack([s, -s, np.full_like(s, -2)], 1),
        [[-2, -2, -2], [2, -2, 2]],
    ]).astype(np.float32)
    d = np.concatenate([np.tile([0, 0, 1.0], (18, 1)), [[1, 1, 1], [-1, 1, -1]]])
    counts = mesh.count_intersections(o, d.astype(np.float32))
    np.testing.assert_array_equal(counts, 2)
    got = mesh.intersect_all(o, d)
    for r in range(len(o)):
        t = got["t"][got["ray"] == r]
        assert len(np.unique(t)) == len(t) == 2


def test_scanned_mesh_against_brute_force():
    path = os.path.join(SHARED, "cgal-armadillo.obj")
    if not os.path.exists(path):
        pytest.skip(f"{path} not found (the shared meshes are not checked out)")
    m = trimesh.load(path, force="mesh", process=False)
    v, f = m.vertices.astype(np.float32), m.faces
    mesh = bvhrender.Mesh(v, f)
    rng = np.random.default_rng(7)
    lo, hi = v.min(0), v.max(0)
    p = rng.uniform(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo), (40, 3))
    got = mesh.closest_point(p)
    _, d, _ = brute.closest_point(v, f, p)
    np.testing.assert_allclose(got["distance"], d, rtol=1e-9)
    w = brute.winding_number(v, f, p)
    clear = d > 1e-4 * np.linalg.norm(hi - lo)
    np.testing.assert_array_equal(mesh.contains(p)[clear], (np.abs(w) > 0.5)[clear])


def test_empty_mesh_and_no_points():
    mesh = bvhrender.Mesh(np.zeros((0, 3)), np.zeros((0, 3), int))
    c = mesh.closest_point([[0, 0, 0]])
    assert c["distance"][0] == np.inf and c["prim"][0] == bvhrender.NO_HIT
    assert np.isnan(c["point"]).all()
    assert not mesh.contains([[0, 0, 0]])[0]
    v, f = MESHES["sphere"]
    mesh = bvhrender.Mesh(v, f)
    assert mesh.closest_point(np.zeros((0, 3)))["point"].shape == (0, 3)
    assert mesh.signed_distance(np.zeros((0, 3))).shape == (0,)
    assert mesh.intersect_all(np.zeros((0, 3)), np.zeros((0, 3)))["ray"].shape == (0,)


def test_gil_is_released():
    import threading
    import time

    v, f = MESHES["sphere"]
    mesh = bvhrender.Mesh(v, f)
    p = np.random.default_rng(0).uniform(-2, 2, (200_000, 3))
    ticks = []
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    th = threading.Thread(target=tick)
    th.start()
    try:
        t0 = time.perf_counter()
        mesh.signed_distance(p, threads=1)
        t1 = time.perf_counter()
    finally:
        stop.set()
        th.join()
    during = [t for t in ticks if t0 < t < t1]
    assert len(during) >= 3, (len(during), t1 - t0)
