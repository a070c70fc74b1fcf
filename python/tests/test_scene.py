"""bvhrender.Scene against brute force over the flattened, transformed meshes."""

import numpy as np
import pytest

import bvhrender


def blob(n=120, seed=0):
    rng = np.random.default_rng(seed)
    c = rng.random((n, 1, 3))
    tris = c + 0.2 * (rng.random((n, 3, 3)) - 0.5)
    return tris.reshape(-1, 3).astype(np.float32), np.arange(3 * n).reshape(n, 3)


def rotation_z(a):
    m = np.eye(4)
    m[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    return m


def placed():
    (va, fa), (vb, fb) = blob(seed=1), blob(80, seed=2)
    a, b = bvhrender.Mesh(va, fa), bvhrender.Mesh(vb, fb)
    t1 = rotation_z(0.7)
    t1[:3, 3] = [1.5, 0.2, -0.3]
    t2 = np.diag([0.5, 2.0, 1.0, 1.0])
    t2[:3, 3] = [-1.0, 0.5, 0.4]
    parts = [(a, va, fa, None), (b, vb, fb, t1), (a, va, fa, t2)]
    return parts


def rays(targets, n=600, seed=4):
    """Rays from around the scene towards its vertices (jittered), so that most hit."""
    rng = np.random.default_rng(seed)
    o = rng.normal(size=(n, 3)) * 4
    d = targets[rng.integers(0, len(targets), n)] + 0.02 * rng.normal(size=(n, 3)) - o
    return o.astype(np.float32), d.astype(np.float32)


def test_scene_matches_brute_force_over_the_flattened_meshes():
    scene = bvhrender.Scene()
    parts = placed()
    verts, faces, geom, local = [], [], [], []
    base = 0
    for g, (mesh, v, f, m) in enumerate(parts):
        assert scene.add(mesh, transform=m) == g
        w = v.astype(np.float64)
        if m is not None:
            w = w @ m[:3, :3].T + m[:3, 3]
        verts.append(w)
        faces.append(f + base)
        base += len(v)
        geom += [g] * len(f)
        local += list(range(len(f)))
    assert len(scene) == 3
    brute = bvhrender.Mesh(np.concatenate(verts), np.concatenate(faces), builder="brute")
    o, d = rays(np.concatenate(verts))
    got = scene.intersect(o, d)
    want = brute.intersect(o, d)
    hit = want["prim"] != bvhrender.NO_HIT
    # The instanced rays are carried into each mesh's coordinates, so t and the triangle can
    # differ from the flattened scene's only by rounding: at near ties.
    same = (got["prim"] == np.where(hit, np.array(local)[np.minimum(want["prim"], len(local) - 1)],
                                    bvhrender.NO_HIT))
    same &= got["geom"] == np.where(hit, np.array(geom)[np.minimum(want["prim"], len(geom) - 1)],
                                    bvhrender.NO_HIT)
    assert same.mean() >= 0.995, same.mean()
    assert hit.sum() > 100
    np.testing.assert_allclose(got["t"][same & hit], want["t"][same & hit], rtol=1e-4)
    np.testing.assert_allclose(np.abs((got["normal"] * want["normal"]).sum(1))[same & hit],
                               1.0, atol=1e-4)
    assert (got["geom"][~hit] == bvhrender.NO_HIT).all()
    np.testing.assert_array_equal(scene.occluded(o, d), got["prim"] != bvhrender.NO_HIT)
    for threads in (1, 2):
        again = scene.intersect(o, d, threads=threads)
        for k in got:
            np.testing.assert_array_equal(again[k], got[k])


def test_scene_bad_input():
    v, f = blob()
    mesh = bvhrender.Mesh(v, f)
    scene = bvhrender.Scene()
    with pytest.raises(ValueError, match="mesh must be a bvhrender.Mesh"):
        scene.add((v, f))
    with pytest.raises(ValueError, match=r"transform must have shape \(4, 4\), got \(3, 3\)"):
        scene.add(mesh, np.eye(3))
    bad = np.eye(4)
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="transform must be finite"):
        scene.add(mesh, bad)
    bad = np.eye(4)
    bad[3, 0] = 1
    with pytest.raises(ValueError, match=r"transform must be affine"):
        scene.add(mesh, bad)
    scene.add(mesh, np.zeros((4, 4)) + np.diag([0, 0, 0, 1.0]))
    with pytest.raises(ValueError, match="singular"):
        scene.intersect([[0, 0, 0]], [[0, 0, 1]])
    ok = bvhrender.Scene()
    ok.add(mesh)
    o = np.array([[0.0, 0, -5], [np.nan, 0, 0]])
    with pytest.raises(ValueError, match=r"origins\[1\] = .* is not finite"):
        ok.intersect(o, [[0, 0, 1], [0, 0, 1]])
    with pytest.raises(ValueError, match="threads must be at least 1"):
        ok.occluded([[0, 0, 0]], [[0, 0, 1]], threads=0)


def test_empty_scene():
    h = bvhrender.Scene().intersect([[0, 0, 0]], [[0, 0, 1]])
    assert h["prim"][0] == bvhrender.NO_HIT and h["geom"][0] == bvhrender.NO_HIT
