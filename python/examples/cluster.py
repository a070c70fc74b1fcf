"""bvhrender.dask throughput on a LocalCluster of 1 and 2 worker processes.

    python python/examples/cluster.py [mesh.obj] [--rays 2000000] [--chunk 250000]
    python python/examples/cluster.py --scheduler tcp://host:8786   # a real cluster

Casts random rays through the mesh's box (`bvhrender.dask.intersect`) and asks closest
points of random points in it (`bvhrender.dask.closest_point`), each worker one thread, and
prints Mrays/s and Mpts/s (wall time of `dask.compute`, best of 3, the cluster warm: the
mesh already shipped once), beside the local call on one thread.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import bvhrender

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    import dask
    import dask.array as da
    import distributed
    import trimesh

    import bvhrender.dask as bd

    ap = argparse.ArgumentParser()
    ap.add_argument("mesh", nargs="?",
                    default=os.path.join(HERE, "..", "..", "..", "shared", "meshes",
                                         "cgal-bunny00.obj"))
    ap.add_argument("--rays", type=int, default=2_000_000)
    ap.add_argument("--points", type=int, default=400_000)
    ap.add_argument("--chunk", type=int, default=100_000)
    ap.add_argument("--scheduler", default=None, help="address of a running scheduler")
    args = ap.parse_args()

    m = trimesh.load(args.mesh, force="mesh", process=False)
    mesh = bvhrender.Mesh(m.vertices, m.faces)
    rng = np.random.default_rng(0)
    lo, hi = m.bounds
    o = rng.uniform(lo - (hi - lo), hi + (hi - lo), (args.rays, 3)).astype(np.float32)
    d = (rng.uniform(lo, hi, (args.rays, 3)) - o).astype(np.float32)
    p = rng.uniform(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo), (args.points, 3))
    print(f"load: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {len(m.faces)} triangles, "
          f"{args.rays} rays, {args.points} points, chunks of {args.chunk}")

    def best(f):
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            f()
            times.append(time.perf_counter() - t0)
        return min(times)

    t_local = best(lambda: mesh.intersect(o, d, threads=1))
    c_local = best(lambda: mesh.closest_point(p, threads=1))
    print("\n| where | intersect Mrays/s | closest_point Mpts/s |")
    print("| --- | ---: | ---: |")
    print(f"| local `Mesh` call, 1 thread | {args.rays / t_local / 1e6:.2f} | "
          f"{args.points / c_local / 1e6:.3f} |")
    setups = [(args.scheduler, None)] if args.scheduler else [(None, 1), (None, 2)]
    for address, workers in setups:
        if address:
            client = distributed.Client(address)
            cluster = None
        else:
            cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                               processes=True, dashboard_address=None)
            client = distributed.Client(cluster)
        do = da.from_array(o, chunks=(args.chunk, 3))
        dd = da.from_array(d, chunks=(args.chunk, 3))
        dp = da.from_array(p, chunks=(args.chunk // 4, 3))
        hits = bd.intersect(mesh, do, dd, threads=1)
        near = bd.closest_point(mesh, dp, threads=1)
        dask.compute(hits["t"], near["distance"])  # ship the mesh, warm the workers
        t = best(lambda: dask.compute(hits["t"], hits["prim"]))
        c = best(lambda: dask.compute(near["distance"]))
        built = client.run(lambda: bvhrender._bvhrender.builds())
        name = address or f"LocalCluster, {workers} worker process{'es' if workers > 1 else ''}"
        print(f"| {name} | {args.rays / t / 1e6:.2f} | {args.points / c / 1e6:.3f} |"
              f"  <!-- builds on the workers: {sorted(built.values())} -->")
        client.close()
        if cluster is not None:
            cluster.close()


if __name__ == "__main__":
    main()
