"""bvhrender.dask on a two-process LocalCluster: bit-equal to the local calls, the tree built
once (in this process) and loaded on the workers."""

import numpy as np
import pytest

import bvhrender

dask = pytest.importorskip("dask", reason="dask is not installed (pip install bvhrender[dask])")
distributed = pytest.importorskip(
    "distributed", reason="distributed is not installed (pip install bvhrender[dask])")

import dask.array as da  # noqa: E402

import bvhrender.dask as bd  # noqa: E402
from bvhrender import _bvhrender  # noqa: E402


def soup(n=2000, seed=1):
    rng = np.random.default_rng(seed)
    tris = rng.random((n, 1, 3)) + 0.1 * (rng.random((n, 3, 3)) - 0.5)
    return tris.reshape(-1, 3).astype(np.float32), np.arange(3 * n).reshape(n, 3)


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_dask_intersect_and_closest_point_equal_the_local_calls(client):
    v, f = soup()
    before = _bvhrender.builds()
    mesh = bvhrender.Mesh(v, f)
    assert _bvhrender.builds() == before + 1
    rng = np.random.default_rng(3)
    o = (rng.normal(size=(20_000, 3)) * 2 + 0.5).astype(np.float32)
    d = (rng.random((20_000, 3)) - o).astype(np.float32)
    p = rng.uniform(-0.2, 1.2, (20_000, 3))
    hits = bd.intersect(mesh, da.from_array(o, chunks=(2_500, 3)),
                        da.from_array(d, chunks=(2_500, 3)))
    near = bd.closest_point(mesh, da.from_array(p, chunks=(2_500, 3)))
    got_h, got_c = dask.compute(hits, near)
    want_h, want_c = mesh.intersect(o, d), mesh.closest_point(p)
    for got, want in ((got_h, want_h), (got_c, want_c)):
        for k in want:
            assert got[k].dtype == want[k].dtype, k
            np.testing.assert_array_equal(got[k], want[k])
    assert (want_h["prim"] != bvhrender.NO_HIT).sum() > 1000
    # Both workers answered blocks, and neither built a tree: they loaded the shipped one.
    built = client.run(lambda: _bvhrender.builds())
    assert len(built) == 2 and all(n == 0 for n in built.values()), built
    assert _bvhrender.builds() == before + 1


def test_dask_bad_input():
    v, f = soup(50)
    mesh = bvhrender.Mesh(v, f)
    with pytest.raises(ValueError, match=r"origins must have shape \(R, 3\)"):
        bd.intersect(mesh, da.zeros((4, 2)), da.zeros((4, 2)))
    with pytest.raises(ValueError, match="directions must have shape"):
        bd.intersect(mesh, da.zeros((4, 3)), da.zeros((5, 3)))
    with pytest.raises(ValueError, match="mesh must be a bvhrender.Mesh"):
        bd.closest_point((v, f), da.zeros((4, 3)))
