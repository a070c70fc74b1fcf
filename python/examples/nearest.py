"""Closest points, signed distance and inside tests against Open3D, libigl and trimesh.

    python python/examples/nearest.py [mesh.obj ...] [--points 100000] [--rounds 3]

The points are uniform in the mesh's box padded by 10 % on every side. Every library answers
the same points, interleaved round by round; the best round counts. One thread is timed by
CPU time (``time.process_time``: the machine is shared), all threads by wall time. trimesh
answers a sample of the points (``--trimesh-points``), scaled to all of them. The sign is
compared with libigl's winding-number sign on the points farther than 1e-4 of the box's
diagonal from the surface.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import bvhrender

HERE = os.path.dirname(os.path.abspath(__file__))
SHARED = os.path.join(HERE, "..", "..", "..", "shared", "meshes")


def load(path):
    import trimesh

    m = trimesh.load(path, force="mesh", process=False)
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def timed(f, one_thread):
    c0, w0 = time.process_time(), time.perf_counter()
    r = f()
    c1, w1 = time.process_time(), time.perf_counter()
    return r, (c1 - c0) if one_thread else (w1 - w0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("meshes", nargs="*",
                    default=[os.path.join(SHARED, "cgal-bunny00.obj"),
                             os.path.join(SHARED, "cgal-armadillo.obj")])
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--trimesh-points", type=int, default=300)
    args = ap.parse_args()

    import igl
    import open3d as o3d
    import trimesh

    print(f"load: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; "
          f"{bvhrender.pool_threads()} threads in the pool")
    for path in args.meshes:
        v, f = load(path)
        rng = np.random.default_rng(0)
        lo, hi = v.min(0), v.max(0)
        pad = 0.1 * (hi - lo)
        p = rng.uniform(lo - pad, hi + pad, (args.points, 3))
        p32 = o3d.core.Tensor(p.astype(np.float32))
        mesh = bvhrender.Mesh(v, f)
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(v.astype(np.float32)),
                            o3d.core.Tensor(f.astype(np.uint32)))
        tm = trimesh.Trimesh(v, f, process=False)
        sample = p[: args.trimesh_points]
        mesh.closest_point(p[:10])  # the query tree is built on first use
        n = len(p)

        rows = {}
        results = {}
        for _ in range(args.rounds):
            for threads in (1, 2):
                one = threads == 1
                jobs = {
                    ("closest point", "bvhrender `Mesh.closest_point`"):
                        lambda: mesh.closest_point(p, threads=threads)["distance"],
                    ("closest point", "Open3D `compute_closest_points`"):
                        lambda: scene.compute_closest_points(p32, nthreads=threads),
                    ("signed distance", "bvhrender `Mesh.signed_distance`"):
                        lambda: mesh.signed_distance(p, threads=threads),
                    ("signed distance", "Open3D `compute_signed_distance`"):
                        lambda: scene.compute_signed_distance(p32, nthreads=threads).numpy(),
                    ("inside", "bvhrender `Mesh.contains`"):
                        lambda: mesh.contains(p, threads=threads),
                    ("inside", "Open3D `compute_occupancy`"):
                        lambda: scene.compute_occupancy(p32, nthreads=threads).numpy(),
                }
                if one:
                    jobs[("signed distance", "libigl `signed_distance` (fast winding number, "
                          "its own threads)")] = lambda: igl.signed_distance(
                        p, v, f, sign_type=igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER)[0]
                    jobs[("closest point", f"trimesh `proximity.closest_point` "
                          f"({len(sample)} points, scaled)")] = lambda: trimesh.proximity \
                        .closest_point(tm, sample)[1]
                for key, job in jobs.items():
                    r, s = timed(job, one and "own threads" not in key[1])
                    if "trimesh" in key[1]:
                        s *= n / len(sample)
                    k = (threads,) + key
                    rows[k] = min(rows.get(k, np.inf), s)
                    results[k] = r

        name = os.path.basename(path)
        print(f"\n#### {name}: {len(f)} triangles, {n} points (box + 10 %)\n")
        print("| threads | query | what | s (CPU for 1 thread, wall for 2) | Mpts/s | "
              "bvhrender speed-up |")
        print("| --- | --- | --- | ---: | ---: | ---: |")
        for (threads, query, what), s in rows.items():
            ours = [t for (th, q, w), t in rows.items()
                    if th == threads and q == query and w.startswith("bvhrender")][0]
            print(f"| {threads} | {query} | {what} | {s:.3f} | {n / s / 1e6:.4f} | "
                  f"{s / ours:.2f} |")

        # Agreement.
        d = results[(1, "closest point", "bvhrender `Mesh.closest_point`")]
        o3d_d = results[(1, "closest point", "Open3D `compute_closest_points`")]
        o3d_d = np.linalg.norm(o3d_d["points"].numpy().astype(np.float64) - p, axis=1)
        sd = results[(1, "signed distance", "bvhrender `Mesh.signed_distance`")]
        igl_sd = [r for k, r in results.items() if "libigl" in k[2]][0]
        inside = results[(1, "inside", "bvhrender `Mesh.contains`")]
        occ = results[(1, "inside", "Open3D `compute_occupancy`")]
        diag = np.linalg.norm(hi - lo)
        far = d > 1e-4 * diag
        print(f"\nclosest distance: max |bvhrender - libigl| = "
              f"{np.abs(d - np.abs(igl_sd)).max():.3g}, max |bvhrender - Open3D| = "
              f"{np.abs(d - o3d_d).max():.3g} (diagonal {diag:.3g})")
        print(f"sign equal to libigl's winding-number sign on "
              f"{100 * np.mean((sd < 0)[far] == (igl_sd < 0)[far]):.4f} % of the "
              f"{far.sum()} points farther than 1e-4 diagonal; contains equal to it on "
              f"{100 * np.mean(inside[far] == (igl_sd < 0)[far]):.4f} %; Open3D's occupancy "
              f"on {100 * np.mean((occ > 0.5)[far] == (igl_sd < 0)[far]):.4f} %")


if __name__ == "__main__":
    main()
