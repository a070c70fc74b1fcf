"""Every bad input raises ValueError naming what is wrong (never a crash or a wrong answer)."""

import numpy as np
import pytest

import bvhrender

V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
F = np.array([[0, 1, 2], [0, 1, 3]])
O = np.array([[0.2, 0.2, -1.0], [5, 5, 5]])
D = np.array([[0, 0, 1.0], [0, 0, 1]])
MESH = bvhrender.Mesh(V, F)


def raises(match, f, *args, **kwargs):
    with pytest.raises(ValueError, match=match):
        f(*args, **kwargs)


@pytest.mark.parametrize("value,match", [
    (np.nan, r"vertices\[2\] = \[0\.0, NaN, 0\.0\] is not finite"),
    (np.inf, r"vertices\[2\] = .* is not finite"),
    (1e39, r"vertices\[2\] = .* is not finite"),  # beyond float32
])
def test_non_finite_vertex(value, match):
    v = V.astype(np.float64)
    v[2, 1] = value
    raises(match, bvhrender.Mesh, v, F)


@pytest.mark.parametrize("bad", [4, -1, 2**40])
def test_face_index_out_of_range(bad):
    f = F.copy()
    f[1, 2] = bad
    raises(r"faces\[1\] = .* names a vertex outside 0\.\.3 \(there are 4 vertices\)",
           bvhrender.Mesh, V, f)


@pytest.mark.parametrize("vertices,faces,match", [
    (V[:, :2], F, r"vertices must have shape \(R, 3\), got \(4, 2\)"),
    (V.ravel(), F, r"vertices must have shape .* got \(12,\)"),
    (V, F[:, :2], r"faces must have shape .* got \(2, 2\)"),
    (V, np.zeros((2, 3, 1), int), r"faces must have shape .* got \(2, 3, 1\)"),
    (V.astype(np.complex64), F, r"vertices must be an array of numbers, got dtype complex64"),
    (V.astype(str), F, r"vertices must be an array of numbers, got dtype <U"),
    (V, F.astype(np.float64), r"faces must be an array of integers, got dtype float64"),
    (V, F.astype(bool), r"faces must be an array of integers, got dtype bool"),
    ([[0, 0, 0], [1, 0]], F, r"vertices must be an array of numbers"),
])
def test_wrong_mesh_shapes_and_dtypes(vertices, faces, match):
    raises(match, bvhrender.Mesh, vertices, faces)


@pytest.mark.parametrize("kwargs,match", [
    ({"bv": "box"}, r"bv: unknown bounding volume 'box' \(one of: aabb, sphere"),
    ({"bv": 3}, r"bv must be a string"),
    ({"builder": "fast"}, r"builder: unknown builder 'fast' \(one of: .*\), or brute"),
    ({"traverse": "bfs"}, r"traverse: unknown traversal 'bfs' \(one of: dfs, ordered, pqueue\)"),
    ({"layout": "narrow"}, r"unknown layout 'narrow' \(one of: auto, generic, wide\)"),
    ({"arity": 1}, r"arity must be at least 2, got 1"),
    ({"arity": 2.5}, r"arity must be an integer"),
    ({"arity": True}, r"arity must be an integer"),
    ({"leaf_size": 0}, r"leaf_size must be at least 1, got 0"),
    ({"leaf_size": "4"}, r"leaf_size must be an integer or None"),
    ({"layout": "wide", "bv": "obb"}, r"layout=\"wide\" cannot be used: it holds boxes only"),
    ({"layout": "wide", "traverse": "dfs"}, r"layout=\"wide\" cannot be used: its traversal"),
    ({"layout": "wide", "arity": 6}, r"layout=\"wide\" cannot be used: its nodes are 4 or 8"),
    ({"layout": "wide", "builder": "brute"}, r"builder=\"brute\" builds none"),
])
def test_bad_mesh_options(kwargs, match):
    raises(match, bvhrender.Mesh, V, F, **kwargs)


@pytest.mark.parametrize("method", ["intersect", "occluded", "counts", "intersect_all",
                                    "count_intersections"])
@pytest.mark.parametrize("layout", ["wide", "generic"])
def test_bad_rays(method, layout):
    mesh = bvhrender.Mesh(V, F, layout=layout)
    f = getattr(mesh, method)
    o = O.copy()
    o[1, 0] = np.nan
    raises(r"origins\[1\] = \[NaN, 5\.0, 5\.0\] is not finite", f, o, D)
    d = D.copy()
    d[0, 2] = -np.inf
    raises(r"directions\[0\] = .* is not finite", f, O, d)
    raises(r"origins must have shape \(R, 3\), got \(3,\)", f, O[0], D[0])
    raises(r"directions must have shape \(2, 3\) like origins, got \(1, 3\)", f, O, D[:1])
    raises(r"directions must have shape \(2, 3\), got \(2, 4\)", f, O, np.ones((2, 4)))
    raises(r"origins must be an array of numbers, got dtype complex128", f, O + 0j, D)
    raises(r"t_min\[0\] is NaN", f, O, D, t_min=np.nan)
    raises(r"t_max\[1\] is NaN", f, O, D, t_max=np.array([1.0, np.nan]))
    raises(r"t_max must be a number or have shape \(2,\), got \(3,\)", f, O, D, t_max=[1, 2, 3])
    raises(r"threads must be at least 1, got 0", f, O, D, threads=0)
    raises(r"threads must be an integer or None", f, O, D, threads=1.5)


@pytest.mark.parametrize("method", ["closest_point", "signed_distance", "contains"])
def test_bad_points(method):
    f = getattr(MESH, method)
    p = np.array([[0.1, 0.1, 0.1], [2.0, 2.0, 2.0]])
    bad = p.copy()
    bad[1, 2] = np.nan
    raises(r"points\[1\] = \[2\.0, 2\.0, NaN\] is not finite", f, bad)
    bad[1, 2] = np.inf
    raises(r"points\[1\] = .* is not finite", f, bad)
    raises(r"points\[0\] = .* is not finite", f, [[1e400, 0, 0]])
    raises(r"points must have shape \(R, 3\), got \(3,\)", f, p[0])
    raises(r"points must have shape \(R, 3\), got \(2, 2\)", f, p[:, :2])
    raises(r"points must be an array of numbers, got dtype complex128", f, p + 0j)
    raises(r"points must be an array of numbers, got dtype bool", f, p > 0)
    raises(r"points must be an array of numbers, got dtype <U", f, p.astype(str))
    raises(r"points must be an array of numbers", f, [[0, 0, 0], [1, 0]])
    raises(r"threads must be at least 1, got 0", f, p, threads=0)
    raises(r"threads must be an integer or None", f, p, threads="2")


def test_unknown_query():
    raises(r"query must be a string", MESH.counts, O, D, query=None)
    raises(r"unknown query 'all' \(one of: closest, any\)",
           bvhrender.Mesh(V, F, layout="generic").counts, O, D, query="all")


def test_infinite_bounds_are_fine():
    h = MESH.intersect(O, D, t_min=-np.inf, t_max=np.inf)
    assert h["prim"][0] == 0 and h["prim"][1] == bvhrender.NO_HIT


def test_native_layer_checks_too():
    """The native class rejects what the Python layer would have caught, without crashing."""
    core = bvhrender._bvhrender.MeshCore
    f32 = np.float32
    with pytest.raises(ValueError, match=r"faces\[0\] = \[0, 1, 9\] names vertex 9"):
        core(V, np.array([[0, 1, 9]], np.uint32), "aabb", "binned", "ordered", 2, None, "auto")
    with pytest.raises(ValueError, match=r"vertices must have shape \(any, 3\)"):
        core(V[:, :2].copy(), F.astype(np.uint32), "aabb", "binned", "ordered", 2, None, "auto")
    with pytest.raises(ValueError, match=r"vertices must be C-contiguous"):
        core(np.asfortranarray(V), F.astype(np.uint32), "aabb", "binned", "ordered", 2, None,
             "auto")
    with pytest.raises(BufferError):  # float64 where float32 is wanted
        core(V.astype(np.float64), F.astype(np.uint32), "aabb", "binned", "ordered", 2, None,
             "auto")
    o, d, one = O.astype(f32), D.astype(f32), np.zeros(1, f32)
    out = [np.empty(2, f32), np.empty(2, np.uint32), np.empty(2, f32), np.empty(2, f32)]
    ro = np.empty((2, 3), f32)
    ro.flags.writeable = False
    with pytest.raises(ValueError, match=r"normal must be writable"):
        MESH._core.intersect(o, d, one, one + np.inf, None, *out, ro)
    with pytest.raises(ValueError, match=r"normal must have shape \(2, 3\)"):
        MESH._core.intersect(o, d, one, one + np.inf, None, *out, np.empty((3, 3), f32))
