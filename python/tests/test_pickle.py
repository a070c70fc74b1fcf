"""Pickles and saved files carry the built tree in the crate's saved-tree format, checked on
load; nothing is rebuilt."""

import pickle

import numpy as np
import pytest

import bvhrender
from bvhrender import _bvhrender


def soup(n=300, seed=1):
    rng = np.random.default_rng(seed)
    tris = rng.random((n, 1, 3)) + 0.15 * (rng.random((n, 3, 3)) - 0.5)
    return tris.reshape(-1, 3).astype(np.float32), np.arange(3 * n).reshape(n, 3)


V, F = soup()
RNG = np.random.default_rng(2)
O = (RNG.normal(size=(300, 3)) * 2 + 0.5).astype(np.float32)
D = (RNG.random((300, 3)) - O).astype(np.float32)

KINDS = [
    {},
    {"layout": "generic"},
    {"bv": "obb", "traverse": "dfs"},
    {"bv": "kdop14", "builder": "sah", "arity": 4},
    {"bv": "aabb,sphere", "traverse": "pqueue"},
    {"builder": "brute"},
]


def same(a, b):
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


@pytest.mark.parametrize("kwargs", KINDS)
def test_pickle_round_trip_does_not_rebuild(kwargs):
    mesh = bvhrender.Mesh(V, F, **kwargs)
    data = pickle.dumps(mesh)
    before = _bvhrender.builds()
    back = pickle.loads(data)
    assert _bvhrender.builds() == before  # read, not built
    assert back.layout == mesh.layout and back.stats() == mesh.stats()
    assert back.tree_bytes() == mesh.tree_bytes()
    same(back.intersect(O, D), mesh.intersect(O, D))
    np.testing.assert_array_equal(back.occluded(O, D), mesh.occluded(O, D))


def test_save_and_load(tmp_path):
    mesh = bvhrender.Mesh(V, F)
    path = tmp_path / "soup.bvh"
    mesh.save(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["soup.bvh"]  # nothing else written
    assert path.read_bytes() == mesh.tree_bytes()
    before = _bvhrender.builds()
    back = bvhrender.Mesh.load(path, V, F)
    assert _bvhrender.builds() == before
    same(back.intersect(O, D), mesh.intersect(O, D))
    generic = bvhrender.Mesh(V, F, bv="sphere", layout="generic")
    generic.save(path)
    same(bvhrender.Mesh.load(path, V, F, bv="sphere", layout="generic").intersect(O, D),
         generic.intersect(O, D))


def test_damaged_pickles_and_files_are_clear_errors(tmp_path):
    mesh = bvhrender.Mesh(V, F)
    data = mesh.tree_bytes()
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0x40
    for bad in (bytes(flipped), data[: len(data) // 3], b"", b"not a tree at all"):
        with pytest.raises(ValueError, match="saved tree"):
            bvhrender.Mesh.from_tree_bytes(bad, V, F)
    # A pickle whose tree bytes were damaged.
    blob = pickle.dumps(mesh)
    i = blob.find(data[40:80])
    assert i > 0
    damaged = bytearray(blob)
    damaged[i + 10] ^= 0x01
    with pytest.raises(ValueError, match="cannot unpickle bvhrender.Mesh: saved tree"):
        pickle.loads(bytes(damaged))
    # Another mesh's triangles, or another layout's tree.
    v2, f2 = soup(seed=9)
    with pytest.raises(ValueError, match="saved tree"):
        bvhrender.Mesh.from_tree_bytes(data, v2, f2)
    with pytest.raises(ValueError, match="saved tree"):
        bvhrender.Mesh.from_tree_bytes(data, V, F, layout="generic")
    with pytest.raises(ValueError, match="unknown option"):
        bvhrender.Mesh.from_tree_bytes(data, V, F, leafsize=3)
    with pytest.raises(ValueError, match="data must be bytes"):
        bvhrender.Mesh.from_tree_bytes("tree", V, F)
    with pytest.raises(FileNotFoundError):
        bvhrender.Mesh.load(tmp_path / "missing.bvh", V, F)
