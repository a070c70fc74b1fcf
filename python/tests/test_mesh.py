"""bvhrender.Mesh against the crate's brute force (builder="brute") and an f64 numpy oracle."""

import os
import sys

import numpy as np
import pytest

import bvhrender

# The examples' OBJ reader (positions and triangulated faces), the one the comparisons load
# the scanned meshes with.
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "examples"))
from compare import load_obj  # noqa: E402

SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "meshes")


def soup(n=300, seed=1):
    """n small random triangles in the unit cube, as an indexed mesh."""
    rng = np.random.default_rng(seed)
    centers = rng.random((n, 1, 3))
    tris = centers + 0.15 * (rng.random((n, 3, 3)) - 0.5)
    return tris.reshape(-1, 3).astype(np.float32), np.arange(3 * n).reshape(n, 3)


def rays(r=400, seed=2):
    """Rays from a sphere around the cube towards random points inside it."""
    rng = np.random.default_rng(seed)
    o = rng.normal(size=(r, 3))
    o = 0.5 + 2.0 * o / np.linalg.norm(o, axis=1, keepdims=True)
    d = rng.random((r, 3)) - o
    return o.astype(np.float32), d.astype(np.float32)


V, F = soup()
O, D = rays()
BRUTE = bvhrender.Mesh(V, F, builder="brute")
EXPECT = BRUTE.intersect(O, D)


def same_hits(got, want):
    np.testing.assert_array_equal(got["prim"], want["prim"])
    np.testing.assert_array_equal(got["t"], want["t"])
    np.testing.assert_array_equal(got["u"], want["u"])
    np.testing.assert_array_equal(got["v"], want["v"])
    np.testing.assert_array_equal(got["normal"], want["normal"])


def f64_closest(v, f, o, d):
    """Möller–Trumbore in float64 over every triangle: (t, prim) per ray, inf/-1 on a miss."""
    tri = v.astype(np.float64)[f]
    a, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    o, d = o.astype(np.float64)[:, None], d.astype(np.float64)[:, None]
    p = np.cross(d, e2)
    det = np.einsum("rtk,tk->rt", p, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o - a
        u = np.einsum("rtk,rtk->rt", s, p) * inv
        q = np.cross(s, e1)
        w = np.einsum("rtk,rtk->rt", np.broadcast_to(d, q.shape), q) * inv
        t = np.einsum("rtk,tk->rt", q, e2) * inv
    ok = (u >= 0) & (w >= 0) & (u + w <= 1) & (t >= 0) & np.isfinite(t)
    t = np.where(ok, t, np.inf)
    best = t.argmin(axis=1)
    tbest = t[np.arange(len(t)), best]
    return tbest, np.where(np.isfinite(tbest), best, -1)


def test_hits_some_and_misses_some():
    hit = EXPECT["prim"] != bvhrender.NO_HIT
    assert 0.2 < hit.mean() < 0.98
    assert np.all(np.isinf(EXPECT["t"][~hit]))


def test_brute_force_agrees_with_f64_oracle():
    t, prim = f64_closest(V, F, O, D)
    got = EXPECT["prim"].astype(np.int64)
    got[EXPECT["prim"] == bvhrender.NO_HIT] = -1
    # The watertight f32 test and f64 Möller–Trumbore may disagree only on grazing rays.
    assert (got == prim).mean() > 0.995
    both = (got == prim) & (prim >= 0)
    np.testing.assert_allclose(EXPECT["t"][both], t[both], rtol=1e-5)
    n = EXPECT["normal"][both]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-5)


@pytest.mark.parametrize("bv", bvhrender.BV_KINDS)
@pytest.mark.parametrize("traverse", bvhrender.TRAVERSALS)
def test_generic_tree_matches_brute_force(bv, traverse):
    mesh = bvhrender.Mesh(V, F, bv=bv, traverse=traverse, layout="generic")
    assert mesh.layout == "generic"
    same_hits(mesh.intersect(O, D), EXPECT)


@pytest.mark.parametrize("builder", bvhrender.BUILDERS[:-1])
@pytest.mark.parametrize("layout", ["generic", "wide"])
def test_every_builder_matches_brute_force(builder, layout):
    mesh = bvhrender.Mesh(V, F, builder=builder, layout=layout)
    assert mesh.layout == layout
    same_hits(mesh.intersect(O, D), EXPECT)


@pytest.mark.parametrize("arity,leaf_size", [(2, None), (4, 1), (8, 3)])
def test_wide_widths_and_generic_arities(arity, leaf_size):
    for layout in ("wide", "generic"):
        mesh = bvhrender.Mesh(V, F, arity=arity, leaf_size=leaf_size, layout=layout)
        same_hits(mesh.intersect(O, D), EXPECT)
        if layout == "generic":
            assert mesh.stats()["max_arity"] <= arity


def test_auto_layout_is_wide_for_boxes_and_ordered_only():
    assert bvhrender.Mesh(V, F).layout == "wide"
    assert bvhrender.Mesh(V, F, bv="sphere").layout == "generic"
    assert bvhrender.Mesh(V, F, traverse="pqueue").layout == "generic"
    assert bvhrender.Mesh(V, F, arity=3).layout == "generic"
    assert BRUTE.layout == "brute"


@pytest.mark.parametrize("threads", [None, 1, 2, 3])
def test_threads_give_the_same_answers(threads):
    mesh = bvhrender.Mesh(V, F)
    same_hits(mesh.intersect(O, D, threads=threads), EXPECT)
    np.testing.assert_array_equal(mesh.occluded(O, D, threads=threads),
                                  EXPECT["prim"] != bvhrender.NO_HIT)


def test_many_rays_span_many_chunks():
    o, d = rays(5000, seed=7)
    want = BRUTE.intersect(o, d)
    for layout in ("wide", "generic"):
        same_hits(bvhrender.Mesh(V, F, layout=layout).intersect(o, d), want)


def test_interval_scalar_and_per_ray():
    rng = np.random.default_rng(3)
    t_min = (rng.random(len(O)) * 2).astype(np.float32)
    t_max = t_min + rng.random(len(O)).astype(np.float32)
    want = BRUTE.intersect(O, D, t_min=t_min, t_max=t_max)
    for layout in ("wide", "generic"):
        mesh = bvhrender.Mesh(V, F, layout=layout)
        got = mesh.intersect(O, D, t_min=t_min, t_max=t_max)
        same_hits(got, want)
        hit = got["prim"] != bvhrender.NO_HIT
        assert np.all((got["t"][hit] >= t_min[hit]) & (got["t"][hit] <= t_max[hit]))
        np.testing.assert_array_equal(mesh.occluded(O, D, t_min=t_min, t_max=t_max), hit)
        # A scalar bound is the same as that bound for every ray.
        same_hits(mesh.intersect(O, D, t_max=0.9),
                  mesh.intersect(O, D, t_max=np.full(len(O), 0.9)))


def test_occluded_matches_closest_hit_within_t_max():
    for t_max in (0.5, 1.0, np.inf):
        want = BRUTE.intersect(O, D, t_max=t_max)["prim"] != bvhrender.NO_HIT
        for kw in ({}, {"layout": "generic", "bv": "kdop14"}, {"builder": "brute"}):
            got = bvhrender.Mesh(V, F, **kw).occluded(O, D, t_max=t_max)
            assert got.dtype == np.bool_
            np.testing.assert_array_equal(got, want)


def test_counts_of_brute_force_test_every_triangle():
    c = BRUTE.counts(O, D)
    assert np.all(c["prim_tests"] == len(F))
    assert np.all(c["bv_tests"] == 0)
    np.testing.assert_array_equal(c["prim"], EXPECT["prim"])


@pytest.mark.parametrize("bv", ["aabb", "sphere", "obb"])
def test_counts_of_a_tree(bv):
    mesh = bvhrender.Mesh(V, F, bv=bv, layout="generic")
    c = mesh.counts(O, D)
    np.testing.assert_array_equal(c["prim"], EXPECT["prim"])
    assert c["bv_tests"].dtype == np.uint64
    assert np.all(c["bv_hits"] <= c["bv_tests"])
    # Every ray tests at least the root; the tree tests far fewer triangles than brute force.
    assert np.all(c["bv_tests"] >= 1)
    assert c["prim_tests"].mean() < 0.5 * len(F)
    # The same counts on any thread count, and for shadow rays no more than for closest.
    for threads in (1, 2):
        c2 = mesh.counts(O, D, threads=threads)
        for k in c:
            np.testing.assert_array_equal(c[k], c2[k])
    a = mesh.counts(O, D, query="any")
    np.testing.assert_array_equal(a["prim"] != bvhrender.NO_HIT,
                                  EXPECT["prim"] != bvhrender.NO_HIT)
    assert a["prim_tests"].sum() <= c["prim_tests"].sum()


def test_counts_count_the_traced_tree():
    """`counts` on an auto mesh counts the tree `intersect` traces, whichever layout it is."""
    mesh = bvhrender.Mesh(V, F)
    c = mesh.counts(O, D)
    np.testing.assert_array_equal(c["prim"], mesh.intersect(O, D)["prim"])
    hit = c["prim"] != bvhrender.NO_HIT
    assert np.all(c["bv_tests"] >= 1) and np.all(c["bv_hits"] <= c["bv_tests"])
    assert np.all(c["prim_tests"][hit] >= 1)
    # Counting never changes the answer, on any thread count.
    np.testing.assert_array_equal(mesh.counts(O, D, threads=2)["bv_tests"], c["bv_tests"])


def test_stats():
    for kw in ({}, {"layout": "generic"}, {"builder": "brute"}):
        s = bvhrender.Mesh(V, F, **kw).stats()
        for k in ("nodes", "sah", "bytes", "triangles", "layout"):
            assert k in s, (kw, k)
        assert s["triangles"] == len(F)
    g = bvhrender.Mesh(V, F, layout="generic", leaf_size=2).stats()
    assert g["max_leaf_size"] <= 2 and g["nodes"] >= 2 * len(F) / 2 - 1
    assert g["sah"] > 0 and g["bytes"] > 0


def test_float64_and_noncontiguous_inputs():
    mesh = bvhrender.Mesh(V.astype(np.float64), F.astype(np.int32))
    o = np.asfortranarray(O.astype(np.float64))
    d = np.repeat(D, 2, axis=0)[::2]
    same_hits(mesh.intersect(o, d), EXPECT)


def test_empty_mesh_and_no_rays():
    empty = bvhrender.Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    h = empty.intersect(O, D)
    assert np.all(h["prim"] == bvhrender.NO_HIT) and np.all(np.isinf(h["t"]))
    assert not empty.occluded(O, D).any()
    h = BRUTE.intersect(np.zeros((0, 3)), np.zeros((0, 3)))
    assert h["t"].shape == (0,) and h["normal"].shape == (0, 3)


def test_zero_direction_misses():
    d = D.copy()
    d[:5] = 0
    h = bvhrender.Mesh(V, F).intersect(O, d)
    assert np.all(h["prim"][:5] == bvhrender.NO_HIT)


def test_gil_is_released_while_tracing():
    import threading
    import time

    o, d = rays(200_000, seed=9)
    mesh = bvhrender.Mesh(V, F)
    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    th = threading.Thread(target=ticker)
    th.start()
    t0 = time.perf_counter()
    mesh.intersect(o, d, threads=1)
    t1 = time.perf_counter()
    stop.set()
    th.join()
    during = [t for t in ticks if t0 < t < t1]
    # With the GIL held, the ticker could not run at all during the call.
    if t1 - t0 > 0.05:
        assert len(during) >= 3, (t1 - t0, len(during))


def test_scanned_mesh_wide_and_generic_match_brute_force():
    path = os.path.join(SHARED, "cgal-bunny00.obj")
    if not os.path.exists(path):
        pytest.skip(f"{path} is absent (the shared meshes are not next to the repository)")
    v, f = load_obj(path)
    lo, hi = v.min(0), v.max(0)
    rng = np.random.default_rng(5)
    o = np.tile((lo + hi) / 2 + np.array([0, 0, 2.5]) * (hi - lo).max(), (300, 1))
    d = lo + rng.random((300, 3)) * (hi - lo) - o
    want = bvhrender.Mesh(v, f, builder="brute").intersect(o, d)
    assert (want["prim"] != bvhrender.NO_HIT).mean() > 0.3
    for kw in ({}, {"layout": "generic", "bv": "obb", "traverse": "pqueue"}):
        same_hits(bvhrender.Mesh(v, f, **kw).intersect(o, d), want)


def test_float32_contiguous_arrays_are_not_copied():
    f32 = np.ascontiguousarray(F, dtype=np.uint32)
    mesh = bvhrender.Mesh(V, f32)
    assert np.shares_memory(mesh.vertices, V) and np.shares_memory(mesh.faces, f32)
    o, d, *_ = mesh._rays(O, D, 0.0, np.inf, None)
    assert np.shares_memory(o, O) and np.shares_memory(d, D)


def test_the_extension_is_abi3():
    assert ".abi3." in os.path.basename(bvhrender._bvhrender.__file__)


def test_docstring_example():
    import doctest

    assert doctest.testmod(bvhrender).failed == 0


def test_type_stubs_ship_with_the_package():
    here = os.path.dirname(bvhrender.__file__)
    for name in ("py.typed", "__init__.pyi", "trimesh.pyi", "dask.pyi"):
        assert os.path.exists(os.path.join(here, name)), name
