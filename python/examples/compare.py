"""bvhrender.Mesh against embreex, Open3D and trimesh's intersectors on 640x480 camera rays.

    python python/examples/compare.py [--meshes DIR] [--rounds N] [--size WxH]

Loads the scanned meshes (``cgal-bunny00.obj``, ``cgal-armadillo.obj``) from ``DIR``
(default ``../shared/meshes`` next to the repository), casts one ray per pixel from the
renderer's automatic camera (looking at the box centre from +z, 45 degree field of view, the
bounding sphere just fitting the image), and times each library's closest-hit query on the
same float32 rays: best of ``--rounds`` runs. Prints a Markdown table per mesh, with the
fraction of rays on which each peer hits the same triangle as ``bvhrender.Mesh`` (a miss
counts as "no triangle"). Peers that are not installed are left out with a note.
"""

import argparse
import os
import sys
import time

import numpy as np

import bvhrender

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_MESHES = os.path.join(HERE, "..", "..", "..", "shared", "meshes")


def load_obj(path):
    """Vertices and triangulated faces of an OBJ file (positions only)."""
    v, f = [], []
    with open(path) as fh:
        for line in fh:
            if line.startswith("v "):
                v.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                idx = [int(x.split("/")[0]) for x in line.split()[1:]]
                idx = [i - 1 if i > 0 else len(v) + i for i in idx]
                f.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    return np.array(v, np.float32), np.array(f, np.int64)


def camera_rays(vertices, width, height, fov_degrees=45.0):
    """One ray per pixel centre, as the renderer's automatic framing makes them."""
    lo, hi = vertices.min(0).astype(np.float64), vertices.max(0).astype(np.float64)
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    tan_v = np.tan(np.radians(fov_degrees) / 2)
    tan_h = tan_v * (width - 1) / (height - 1)
    distance = radius / np.sin(np.arctan(min(tan_v, tan_h)))
    eye = centre + np.array([0, 0, distance])
    step = tan_v / ((height - 1) / 2)
    x = (np.arange(width) - (width - 1) / 2) * step
    y = ((height - 1) / 2 - np.arange(height)) * step
    xx, yy = np.meshgrid(x, y)
    d = np.stack([xx, yy, -np.ones_like(xx)], axis=-1).reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(eye, d.shape)
    return np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32)


#: Close views, where most rays hit (the framed view misses with 83-89 % of its rays): eye,
#: look-at point and vertical field of view, the views `benches/compare.rs` measures.
CLOSE_VIEWS = {
    "cgal-bunny00.obj": ((0.1, 0.15, 0.95), (0, 0, 0), 50.0),
    "cgal-armadillo.obj": ((30, 60, 90), (0, 30, 0), 50.0),
}


def look_at_rays(eye, at, width, height, fov_degrees):
    """One ray per pixel centre of a camera at `eye` looking at `at`, up = +y."""
    eye, at = np.asarray(eye, np.float64), np.asarray(at, np.float64)
    forward = (at - eye) / np.linalg.norm(at - eye)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    step = np.tan(np.radians(fov_degrees) / 2) / ((height - 1) / 2)
    x = (np.arange(width) - (width - 1) / 2) * step
    y = ((height - 1) / 2 - np.arange(height)) * step
    xx, yy = np.meshgrid(x, y)
    d = forward + xx[..., None] * right + yy[..., None] * up
    d = d.reshape(-1, 3) / np.linalg.norm(d.reshape(-1, 3), axis=1, keepdims=True)
    o = np.broadcast_to(eye, d.shape)
    return np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32)


def best_of(rounds, f):
    times = []
    out = None
    for _ in range(rounds):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def peers(v, f, o, d, threads):
    """(name, build, trace) for each peer that is installed, and notes on those that are not."""
    found, notes = [], []
    try:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        def build_embree():
            scene = rtcore_scene.EmbreeScene()
            TriangleMesh(scene, v, f.astype(np.int32))
            return scene

        def trace_embree(scene):
            return scene.run(o, d, output=1)["primID"]

        if threads == 1:
            found.append(("embreex `EmbreeScene.run(output=1)`", build_embree, trace_embree))
        else:
            from concurrent.futures import ThreadPoolExecutor

            n = bvhrender.pool_threads()

            def trace_embree_threads(scene):
                parts = np.array_split(np.arange(len(o)), n)
                with ThreadPoolExecutor(n) as ex:
                    res = ex.map(lambda p: scene.run(o[p], d[p], output=1)["primID"], parts)
                return np.concatenate(list(res))

            found.append((f"embreex `run` in {n} Python threads", build_embree,
                          trace_embree_threads))
    except ImportError as e:
        notes.append(f"embreex not installed ({e})")
    try:
        import open3d as o3d

        def build_o3d():
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(f.astype(np.uint32)))
            return scene

        rays = o3d.core.Tensor(np.hstack([o, d]))

        def trace_o3d(scene):
            prim = scene.cast_rays(rays, nthreads=threads or 0)["primitive_ids"].numpy()
            return np.where(prim == scene.INVALID_ID, -1, prim.astype(np.int64))

        found.append(("Open3D `RaycastingScene.cast_rays`", build_o3d, trace_o3d))
    except Exception as e:  # ImportError, or a missing system library
        notes.append(f"Open3D not usable here ({type(e).__name__}: {e})")
    return found, notes


def trimesh_rows(v, f, o, d, subset):
    """trimesh's intersectors on a subset of the rays: (name, seconds per ray, prim)."""
    rows = []
    try:
        import trimesh
    except ImportError:
        return rows
    mesh = trimesh.Trimesh(v, f, process=False)
    pick = np.linspace(0, len(o) - 1, subset).astype(np.int64)
    try:
        from trimesh.ray import ray_pyembree

        r = ray_pyembree.RayMeshIntersector(mesh)
        r.intersects_first(o[:10], d[:10])  # builds its scene
        t, prim = best_of(1, lambda: r.intersects_first(o, d))
        rows.append(("trimesh `ray_pyembree` `intersects_first`", t / len(o), prim, None))
    except Exception as e:
        print(f"  (trimesh ray_pyembree unavailable: {e})", file=sys.stderr)
    try:
        from trimesh.ray import ray_triangle

        r = ray_triangle.RayMeshIntersector(mesh)
        r.intersects_first(o[:2], d[:2])  # builds its r-tree
        t, prim = best_of(1, lambda: r.intersects_first(o[pick], d[pick]))
        rows.append((f"trimesh `ray_triangle` `intersects_first` ({subset} rays)",
                     t / subset, prim, pick))
    except Exception as e:
        print(f"  (trimesh ray_triangle unavailable: {e})", file=sys.stderr)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=DEFAULT_MESHES)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--names", default="cgal-bunny00.obj,cgal-armadillo.obj")
    ap.add_argument("--trimesh-rays", type=int, default=3168)
    ap.add_argument("--threads", default="1,all")
    ap.add_argument("--builder", default="binned", help="bvhrender.Mesh's builder")
    ap.add_argument("--views", default="framed,close",
                    help="framed (the renderer's automatic camera) and/or close")
    args = ap.parse_args()
    width, height = (int(x) for x in args.size.split("x"))
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} "
          f"{os.getloadavg()[2]:.2f}; {bvhrender.pool_threads()} threads in the pool; "
          f"{'8' if bvhrender.eight_wide() else '4'}-wide nodes")
    for name in args.names.split(","):
        path = os.path.join(args.meshes, name)
        if not os.path.exists(path):
            print(f"skipping {name}: {path} is absent")
            continue
        v, f = load_obj(path)
        for view in args.views.split(","):
            if view == "framed":
                o, d = camera_rays(v, width, height)
            elif name in CLOSE_VIEWS:
                o, d = look_at_rays(*CLOSE_VIEWS[name][:2], width, height, CLOSE_VIEWS[name][2])
            else:
                continue
            run_view(args, name, view, v, f, o, d, width, height)


def run_view(args, name, view, v, f, o, d, width, height):
    """Times every library on one view's rays and prints its table."""
    print(f"\n### {name}, {view} view: {len(f)} triangles, {len(o)} rays "
          f"({width}x{height})\n")
    t_build, mesh = best_of(1, lambda: bvhrender.Mesh(v, f, builder=args.builder))
    print(f"bvhrender.Mesh build: {t_build * 1e3:.1f} ms (layout {mesh.layout})\n")
    print("| threads | what | wall ms | CPU ms | Mrays/s (wall) | bvhrender speed-up | "
          "same triangle |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: |")
    ref_prim, t_all = None, None
    for th in args.threads.split(","):
        threads = None if th == "all" else int(th)
        label = th if th != "all" else f"all ({bvhrender.pool_threads()})"
        found, notes = peers(v, f, o, d, threads)
        ours = ("bvhrender `Mesh.intersect`", None,
                lambda _: mesh.intersect(o, d, threads=threads)["prim"])
        runs = [(what, build() if build else None, trace)
                for what, build, trace in [ours] + found]
        for _, scene, trace in runs:
            trace(scene)  # first-call costs (lazy commits, pools) out of the timing
        # Interleaved rounds, best of each: a change in the machine's load during the
        # run then hits every library alike.
        best = [np.inf] * len(runs)
        cpu = [np.inf] * len(runs)
        answers = [None] * len(runs)
        for _ in range(args.rounds):
            for k, (_, scene, trace) in enumerate(runs):
                t0, c0 = time.perf_counter(), time.process_time()
                answers[k] = trace(scene)
                best[k] = min(best[k], time.perf_counter() - t0)
                cpu[k] = min(cpu[k], time.process_time() - c0)
        prim = answers[0].astype(np.int64)
        prim[answers[0] == bvhrender.NO_HIT] = -1
        ref_prim, t_all = prim, best[0]
        # One thread: the ratio of CPU times (the process's, all its threads), which a
        # busy machine disturbs far less than wall time. All threads: wall time.
        clock = cpu if threads == 1 else best
        for k, (what, _, _) in enumerate(runs):
            same = (f"hit {np.mean(prim >= 0):.1%}" if k == 0 else
                    f"{np.mean(np.asarray(answers[k], np.int64) == prim):.4%}")
            print(f"| {label} | {what} | {best[k] * 1e3:.1f} | {cpu[k] * 1e3:.1f} | "
                  f"{len(o) / best[k] / 1e6:.2f} | {clock[k] / clock[0]:.2f} | {same} |")
        for n in notes:
            print(f"| {label} | {n} | | | | | |")
    for what, per_ray, theirs, pick in trimesh_rows(v, f, o, d, args.trimesh_rays):
        want = ref_prim if pick is None else ref_prim[pick]
        same = np.mean(np.asarray(theirs, np.int64) == want)
        print(f"| (its own) | {what} | {per_ray * len(o) * 1e3:.0f} (all rays) | | "
              f"{1 / per_ray / 1e6:.4f} | {per_ray * len(o) / t_all:.0f} (vs all "
              f"threads) | {same:.4%} |")


if __name__ == "__main__":
    main()
