# %% [markdown]
# # `n` and `m` per bounding-volume kind
#
# The lecture's cost model of a ray query is `T = n·B + m·l`: `n` ray–BV tests at `B` each,
# and, for the `m` BVs that are hit, the work `l` below them (here: primitive tests). A
# tighter volume lowers `m` and the primitive tests, at a higher `B`. This notebook-style
# script (cells marked `# %%`, runnable as a plain script too) builds one tree per BV kind
# over one mesh, counts `n`, `m` and the primitive tests of 160×120 camera rays with
# `Mesh.counts`, and plots them with matplotlib if it is installed (else prints the table).
#
#     python python/examples/bv_counts.py [mesh.obj] [--out bv_counts.png]

# %%
import argparse
import os
import sys

import numpy as np

import bvhrender

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compare import DEFAULT_MESHES, camera_rays, load_obj  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("mesh", nargs="?", default=os.path.join(DEFAULT_MESHES, "npm-bunny.obj"))
ap.add_argument("--size", default="160x120")
ap.add_argument("--builder", default="binned")
ap.add_argument("--traverse", default="ordered")
ap.add_argument("--out", default="bv_counts.png")
args, _ = ap.parse_known_args()

if os.path.exists(args.mesh):
    vertices, faces = load_obj(args.mesh)
    name = os.path.basename(args.mesh)
else:
    # No shared meshes here: a sphere-ish blob of our own (an icosahedron, subdivided).
    t = (1 + 5**0.5) / 2
    vertices = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t],
                         [0, 1, t], [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1],
                         [-t, 0, -1], [-t, 0, 1]], np.float64)
    faces = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                      [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                      [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                      [8, 6, 7], [9, 8, 1]])
    for _ in range(4):
        a, b, c = faces.T
        mids = {}

        def mid(i, j):
            key = (min(i, j), max(i, j))
            if key not in mids:
                mids[key] = len(vertices) + len(mids)
            return mids[key]

        ab = [mid(i, j) for i, j in zip(a, b)]
        bc = [mid(i, j) for i, j in zip(b, c)]
        ca = [mid(i, j) for i, j in zip(c, a)]
        new = np.array([vertices[list(k)].mean(0) for k in mids])
        vertices = np.vstack([vertices, new])
        vertices /= np.linalg.norm(vertices, axis=1, keepdims=True)
        faces = np.vstack([np.column_stack(x) for x in
                           ([a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca])])
    vertices = vertices * (1 + 0.1 * np.sin(5 * vertices[:, :1]))
    name = "subdivided icosahedron"

width, height = (int(x) for x in args.size.split("x"))
origins, directions = camera_rays(np.asarray(vertices, np.float32), width, height)

# %% [markdown]
# One tree per kind, the same builder and traversal; the counts are means over all rays.

# %%
rows = []
for bv in bvhrender.BV_KINDS:
    mesh = bvhrender.Mesh(vertices, faces, bv=bv, builder=args.builder,
                          traverse=args.traverse, layout="generic")
    c = mesh.counts(origins, directions)
    rows.append((bv, c["bv_tests"].mean(), c["bv_hits"].mean(), c["prim_tests"].mean(),
                 mesh.stats()["sah"]))
brute = bvhrender.Mesh(vertices, faces, builder="brute").counts(origins, directions)

print(f"{name}: {len(faces)} triangles, {len(origins)} rays, builder={args.builder}, "
      f"traverse={args.traverse} (brute force: {brute['prim_tests'].mean():.0f} "
      "primitive tests per ray)\n")
print(f"| bv | n (BV tests) | m (BV hits) | primitive tests | SAH |")
print("| --- | ---: | ---: | ---: | ---: |")
for bv, n, m, p, sah in rows:
    print(f"| {bv} | {n:.1f} | {m:.1f} | {p:.1f} | {sah:.1f} |")

# %% [markdown]
# The plot: `n` and `m` side by side per kind, primitive tests as a line.

# %%
try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("\n(matplotlib is not installed: the table above is the result)")
else:
    kinds = [r[0] for r in rows]
    x = np.arange(len(kinds))
    fig, ax = plt.subplots(figsize=(10, 4.5))
    ax.bar(x - 0.2, [r[1] for r in rows], 0.4, label="n: BV tests")
    ax.bar(x + 0.2, [r[2] for r in rows], 0.4, label="m: BV hits")
    ax.plot(x, [r[3] for r in rows], "ko-", label="primitive tests")
    ax.set_xticks(x, kinds, rotation=40, ha="right")
    ax.set_ylabel("per ray (mean)")
    ax.set_title(f"{name}: n and m per bounding-volume kind ({args.builder}, {args.traverse})")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"\nwrote {args.out}")
