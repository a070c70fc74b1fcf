"""Ray casting against triangle meshes from numpy, over the bvhrender crate.

>>> import numpy as np, bvhrender
>>> vertices = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], dtype=np.float32)
>>> mesh = bvhrender.Mesh(vertices, np.array([[0, 1, 2]]))
>>> hits = mesh.intersect(np.array([[0.0, 0.0, -5.0]]), np.array([[0.0, 0.0, 1.0]]))
>>> float(hits["t"][0]), int(hits["prim"][0])
(5.0, 0)

`Mesh` builds the tree with any of the crate's bounding volumes (`bv`), builders (`builder`,
or ``"brute"`` for none) and traversals (`traverse`); ``layout="auto"`` traces the crate's
wide SIMD tree where it applies (boxes, ordered traversal). `Mesh.counts` gives the lecture's
per-ray `n` (BV tests), `m` (BV hits) and primitive tests of the tree that `intersect` traces.
`bvhrender.trimesh.RayMeshIntersector` plugs a mesh into trimesh's ray interface.
"""

from __future__ import annotations

import numbers

import numpy as np

from . import _bvhrender
from ._bvhrender import eight_wide, names, pool_threads

__all__ = ["Mesh", "Scene", "NO_HIT", "BV_KINDS", "BUILDERS", "TRAVERSALS", "LAYOUTS",
           "eight_wide", "pool_threads"]

#: The ``prim`` of a ray that hit nothing (``4294967295``).
NO_HIT = _bvhrender.NO_HIT

_NAMES = names()
#: Every ``bv=`` name.
BV_KINDS = tuple(_NAMES["bv"])
#: Every ``builder=`` name, ``"brute"`` (no tree) last.
BUILDERS = tuple(_NAMES["builder"]) + (_bvhrender.BRUTE,)
#: Every ``traverse=`` name.
TRAVERSALS = tuple(_NAMES["traverse"])
#: Every ``layout=`` name.
LAYOUTS = ("auto", "generic", "wide")


def _array(x, name, kinds, what):
    try:
        a = np.asarray(x)
    except Exception as e:  # ragged lists and the like
        raise ValueError(f"{name} must be an array of {what}: {e}") from None
    if a.dtype.kind not in kinds:
        raise ValueError(f"{name} must be an array of {what}, got dtype {a.dtype}")
    return a


def _rows3(x, name, rows=None, kinds="fiu", what="numbers"):
    a = _array(x, name, kinds, what)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape ({'R' if rows is None else rows}, 3), "
                         f"got {a.shape}")
    if rows is not None and a.shape[0] != rows:
        raise ValueError(f"{name} must have shape ({rows}, 3) like origins, got {a.shape}")
    return a


def _native(a, dtype):
    # C-contiguous and aligned, as the native layer reads it: arrays rebuilt from network
    # buffers (Dask, pickles) can be unaligned, which the buffer protocol refuses.
    return np.require(a, dtype=dtype, requirements=["C", "A"])


def _floats3(x, name, rows=None):
    # float32 C-contiguous input passes through without a copy. A value beyond float32's
    # range becomes inf here, which the native layer then reports with its index.
    a = _rows3(x, name, rows)
    with np.errstate(over="ignore"):
        return _native(a, np.float32)


def _limit(x, name, rows):
    a = _array(x, name, "fiu", "numbers")
    if a.ndim == 0:
        a = a.reshape(1)
    elif a.shape != (rows,):
        raise ValueError(f"{name} must be a number or have shape ({rows},), got {a.shape}")
    return _native(a, np.float32)


def _empty(n, *fields):
    # The output arrays of `n` rays or points, for the native layer to fill: each field is
    # (name, dtype) for an (n,) array or (name, dtype, columns). The dict keeps the fields'
    # order, which is the order the native method takes them in (`*out.values()`).
    return {name: np.empty((n, *columns), dtype) for name, dtype, *columns in fields}


#: The closest-hit outputs of `Mesh.intersect`; `Scene.intersect` adds ``geom`` after ``prim``.
_HITS = (("t", np.float32), ("prim", np.uint32), ("u", np.float32), ("v", np.float32),
         ("normal", np.float32, 3))


def _int(x, name, low, allow_none=False):
    if x is None and allow_none:
        return None
    if isinstance(x, bool) or not isinstance(x, numbers.Integral):
        raise ValueError(f"{name} must be an integer{' or None' if allow_none else ''}, "
                         f"got {x!r}")
    if x < low:
        raise ValueError(f"{name} must be at least {low}, got {x}")
    return int(x)


def _name(x, name, choices):
    if not isinstance(x, str):
        raise ValueError(f"{name} must be a string (one of: {', '.join(choices)}), got {x!r}")
    return x


class Mesh:
    """A triangle mesh with a bounding-volume hierarchy built over it.

    Parameters
    ----------
    vertices : (N, 3) float array
        Vertex positions (converted to float32; a float32 C-contiguous array is not copied).
    faces : (M, 3) integer array
        Vertex indices of each triangle, each in ``0..N``.
    bv : str
        The bounding-volume kind: one of `BV_KINDS` (``"aabb"``, ``"sphere"``, ``"obb"``,
        ``"kdop14"``, ..., ``"aabb,sphere"`` for an intersection of two).
    builder : str
        The builder: one of `BUILDERS`; ``"brute"`` builds no tree (every ray tests every
        triangle: the oracle).
    traverse : str
        The traversal: ``"dfs"``, ``"ordered"`` or ``"pqueue"``.
    arity : int
        Children per inner node of the generic tree (at least 2). The wide layout takes 2 as
        "the CPU's widest" (8 with AVX2, else 4), or 4 or 8 explicitly.
    leaf_size : int or None
        Most triangles per leaf; ``None`` takes the layout's default (4 for the generic tree,
        16 for the wide one, whose leaves are tested four triangles at a time).
    layout : str
        ``"wide"`` (the crate's SIMD tree: ``bv="aabb"``, ``traverse="ordered"``),
        ``"generic"`` (any volume and traversal), or ``"auto"``: wide where it applies.

    Raises
    ------
    ValueError
        Naming the problem: a NaN or infinite vertex, a face index out of range, a wrong shape
        or dtype, an unknown name.
    """

    def __init__(self, vertices, faces, bv="aabb", builder="binned", traverse="ordered",
                 arity=2, leaf_size=None, layout="auto"):
        self._setup(vertices, faces, (bv, builder, traverse, arity, leaf_size, layout), None)

    def _setup(self, vertices, faces, options, saved):
        bv, builder, traverse, arity, leaf_size, layout = options
        v = _floats3(vertices, "vertices")
        f = _rows3(faces, "faces", kinds="iu", what="integers")
        if f.size:
            low, high = f.min(), f.max()
            if low < 0 or high >= len(v):
                bad = int(np.argmax(((f < 0) | (f >= len(v))).any(axis=1)))
                raise ValueError(f"faces[{bad}] = {f[bad].tolist()} names a vertex outside "
                                 f"0..{len(v) - 1} (there are {len(v)} vertices)")
        if len(f) >= NO_HIT:
            raise ValueError(f"{len(f)} faces: at most {NO_HIT - 1} fit a uint32 index")
        f = _native(f, np.uint32)
        self._core = _bvhrender.MeshCore(
            v, f,
            _name(bv, "bv", BV_KINDS),
            _name(builder, "builder", BUILDERS),
            _name(traverse, "traverse", TRAVERSALS),
            _int(arity, "arity", 2),
            _int(leaf_size, "leaf_size", 1, allow_none=True),
            _name(layout, "layout", LAYOUTS),
            saved,
        )
        self._options = tuple(options)
        #: The vertices as traced (float32).
        self.vertices = v
        #: The faces as traced (uint32).
        self.faces = f

    def tree_bytes(self) -> bytes:
        """The built tree in the crate's saved-tree format (``docs/bvh-format.md``: what
        `WideBvh::write_to` / `Bvh::write_to` write); empty for ``builder="brute"``."""
        return self._core.tree_bytes()

    @classmethod
    def from_tree_bytes(cls, data, vertices, faces, **options):
        """The mesh over `vertices` and `faces` with its tree read from `data` (what
        `tree_bytes` gave) instead of built. `options` are `Mesh`'s (``bv``, ``traverse``,
        ``layout``, ...) and must name the tree that was saved (the defaults name the
        default tree). The bytes are checked in full — format, checksum, every node — and
        against these triangles; a damaged, truncated or foreign tree is a `ValueError`
        saying what is wrong."""
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise ValueError(f"data must be bytes, got {type(data).__name__}")
        mesh = cls.__new__(cls)
        names = ("bv", "builder", "traverse", "arity", "leaf_size", "layout")
        unknown = set(options) - set(names)
        if unknown:
            raise ValueError(f"unknown option(s) {sorted(unknown)} (one of: {', '.join(names)})")
        defaults = dict(bv="aabb", builder="binned", traverse="ordered", arity=2,
                        leaf_size=None, layout="auto")
        defaults.update(options)
        mesh._setup(vertices, faces, tuple(defaults[k] for k in names), bytes(data))
        return mesh

    def save(self, path):
        """Writes the built tree to the file `path` (and nothing else), in the crate's
        saved-tree format: the file the renderer's ``--load-bvh`` and `load` read."""
        with open(path, "wb") as f:
            f.write(self.tree_bytes())

    @classmethod
    def load(cls, path, vertices, faces, **options):
        """The mesh over `vertices` and `faces` with the tree `save` wrote to `path`, checked
        on load (see `from_tree_bytes`; `options` as there)."""
        with open(path, "rb") as f:
            data = f.read()
        return cls.from_tree_bytes(data, vertices, faces, **options)

    def __reduce__(self):
        # Pickles carry the built tree, not a rebuild: the saved-tree bytes, checked on load.
        names = ("bv", "builder", "traverse", "arity", "leaf_size", "layout")
        return (_unpickle_mesh, (self.vertices, self.faces, dict(zip(names, self._options)),
                                 self.tree_bytes()))

    @property
    def layout(self):
        """Which tree traces: ``"wide"``, ``"generic"`` or ``"brute"``."""
        return self._core.layout

    def __len__(self):
        return len(self._core)

    def __repr__(self):
        s = self.stats()
        return (f"<bvhrender.Mesh {s['triangles']} triangles, layout={s['layout']}, "
                f"bv={s['bv']}, builder={s['builder']}, traverse={s['traverse']}>")

    def _rays(self, origins, directions, t_min, t_max, threads):
        o = _floats3(origins, "origins")
        d = _floats3(directions, "directions", rows=len(o))
        threads = _int(threads, "threads", 1, allow_none=True)
        return o, d, _limit(t_min, "t_min", len(o)), _limit(t_max, "t_max", len(o)), threads

    def intersect(self, origins, directions, t_min=0.0, t_max=np.inf, threads=None):
        """The closest hit of each ray ``origin + t * direction``, ``t_min <= t <= t_max``.

        `t_min` and `t_max` are numbers or per-ray ``(R,)`` arrays. `threads`: ``None`` uses
        the crate's thread pool (all cores), 1 this thread alone, ``n`` a pool of ``n``.
        The GIL is released while tracing.

        Returns a dict of arrays: ``t`` (R,) float32, ``inf`` on a miss, in units of
        ``|direction|``; ``prim`` (R,) uint32, `NO_HIT` on a miss; ``u``, ``v`` (R,) float32
        barycentric weights of the triangle's second and third vertex; ``normal`` (R, 3)
        float32 unit geometric normal (not flipped towards the ray; zero on a miss).
        """
        o, d, lo, hi, threads = self._rays(origins, directions, t_min, t_max, threads)
        out = _empty(len(o), *_HITS)
        self._core.intersect(o, d, lo, hi, threads, *out.values())
        return out

    def occluded(self, origins, directions, t_min=0.0, t_max=np.inf, threads=None):
        """Whether each ray hits anything with ``t_min <= t <= t_max``: a (R,) bool array."""
        o, d, lo, hi, threads = self._rays(origins, directions, t_min, t_max, threads)
        out = np.empty(len(o), np.uint8)
        self._core.occluded(o, d, lo, hi, threads, out)
        return out.view(np.bool_)

    def counts(self, origins, directions, t_min=0.0, t_max=np.inf, threads=None,
               query="closest"):
        """The lecture's per-ray counters of the tree `intersect` traces.

        ``query="closest"`` counts the closest-hit query, ``"any"`` the any-hit (shadow ray)
        query of `occluded`. Returns a dict of (R,) uint64 arrays ``bv_tests`` (``n``),
        ``bv_hits`` (``m``) and ``prim_tests``, and ``prim`` (uint32: the primitive hit, or
        `NO_HIT`; for ``query="any"`` 0 on a hit).
        """
        o, d, lo, hi, threads = self._rays(origins, directions, t_min, t_max, threads)
        out = _empty(len(o), ("bv_tests", np.uint64), ("bv_hits", np.uint64),
                     ("prim_tests", np.uint64), ("prim", np.uint32))
        self._core.counts(o, d, lo, hi, threads, _name(query, "query", ("closest", "any")),
                          *out.values())
        return out

    def _points(self, points, threads):
        a = _rows3(points, "points")
        with np.errstate(over="ignore"):
            a = _native(a, np.float64)
        return a, _int(threads, "threads", 1, allow_none=True)

    def closest_point(self, points, threads=None):
        """The point of the mesh closest to each of `points` (N, 3).

        Returns a dict: ``point`` (N, 3) float64, on the triangle; ``distance`` (N,) float64;
        ``prim`` (N,) uint32, the triangle (the lowest index among equally near ones);
        ``u``, ``v`` (N,) float64, the barycentric weights of its second and third vertex.
        Exactly what testing every triangle gives (in float64 against the float32 vertices).
        An empty mesh gives NaN points, ``inf`` distances and `NO_HIT`.
        """
        p, threads = self._points(points, threads)
        out = _empty(len(p), ("point", np.float64, 3), ("distance", np.float64),
                     ("prim", np.uint32), ("u", np.float64), ("v", np.float64))
        self._core.closest_point(p, threads, *out.values())
        return out

    def contains(self, points, threads=None):
        """Whether each of `points` (N, 3) is inside the mesh: (N,) bool.

        Three rays from the point (fixed directions) vote; a ray says "inside" when its
        winding number — its surface crossings, each +1 leaving through a face and -1
        entering, hits at the same distance along it counted once — is not zero. On a
        closed mesh every ray agrees away from edges and vertices, whatever the faces'
        orientation; on an open one the vote estimates whether most directions see the
        point enclosed (see docs/python.md). The point is tested as rounded to float32.
        """
        p, threads = self._points(points, threads)
        out = np.empty(len(p), np.uint8)
        self._core.contains(p, threads, out)
        return out.view(np.bool_)

    def signed_distance(self, points, threads=None):
        """The distance from each of `points` (N, 3) to the mesh, negative inside: (N,)
        float64. The distance is `closest_point`'s, the sign `contains`'s (0 on the
        surface)."""
        p, threads = self._points(points, threads)
        out = np.empty(len(p), np.float64)
        self._core.signed_distance(p, threads, out)
        return out

    def intersect_all(self, origins, directions, t_min=0.0, t_max=np.inf, threads=None):
        """Every surface crossing of every ray with ``t_min <= t <= t_max``, in one traversal
        per ray.

        Returns a dict of flat arrays sorted by ray, then ``t``: ``ray`` (H,) int64, ``t``
        (H,) float32, ``prim`` (H,) uint32. Hits at exactly the same ``t`` along a ray (a ray
        through an edge or vertex shared by several triangles) are one crossing, reported as
        the lowest-indexed triangle.
        """
        o, d, lo, hi, threads = self._rays(origins, directions, t_min, t_max, threads)
        ray, t, prim = self._core.intersect_all(o, d, lo, hi, threads)
        return {
            "ray": np.frombuffer(ray, np.int64),
            "t": np.frombuffer(t, np.float32),
            "prim": np.frombuffer(prim, np.uint32),
        }

    def count_intersections(self, origins, directions, t_min=0.0, t_max=np.inf,
                            threads=None):
        """The number of surface crossings of each ray, as `intersect_all` reports them:
        (R,) int64."""
        o, d, lo, hi, threads = self._rays(origins, directions, t_min, t_max, threads)
        out = np.empty(len(o), np.uint32)
        self._core.count_intersections(o, d, lo, hi, threads, out)
        return out.astype(np.int64)

    def stats(self):
        """The tree: ``nodes``, ``sah`` (its SAH cost), ``bytes``, and more per layout
        (leaves, depth, arity, ...), with the names it was built with."""
        return dict(self._core.stats())


def _unpickle_mesh(vertices, faces, options, data):
    try:
        return Mesh.from_tree_bytes(data, vertices, faces, **options)
    except ValueError as e:
        raise ValueError(f"cannot unpickle bvhrender.Mesh: {e}") from None


def _transform(x):
    """A 4x4 affine transform (last row 0, 0, 0, 1) as the 12 floats of its columns."""
    if x is None:
        return [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0, 0, 0, 0]
    m = _array(x, "transform", "fiu", "numbers").astype(np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"transform must have shape (4, 4), got {m.shape}")
    if not np.isfinite(m).all():
        raise ValueError("transform must be finite (no NaN or infinite entries)")
    if not np.array_equal(m[3], [0, 0, 0, 1]):
        raise ValueError(f"transform must be affine (last row [0, 0, 0, 1]), got {m[3].tolist()}")
    return [float(m[r, c]) for c in range(4) for r in range(3)]


class Scene:
    """Several meshes, each placed by an optional 4x4 affine transform, traced through the
    crate's two-level tree (one wide BLAS per distinct mesh, a TLAS over the placements).

    >>> import numpy as np, bvhrender
    >>> tri = bvhrender.Mesh([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], [[0, 1, 2]])
    >>> scene = bvhrender.Scene()
    >>> up = np.eye(4)
    >>> up[2, 3] = 2.0  # two units along z
    >>> scene.add(tri), scene.add(tri, transform=up)
    (0, 1)
    >>> h = scene.intersect([[0, 0, 5], [0, 0, -5]], [[0, 0, -1], [0, 0, 1]])
    >>> h["geom"].tolist(), h["t"].tolist()
    ([1, 0], [3.0, 5.0])

    The tree is built on the first query after an `add`.
    """

    def __init__(self):
        self._meshes = []  # distinct meshes, in BLAS order
        self._blas_of = {}  # id(mesh) -> BLAS index
        self._instances = []  # (BLAS index, 12 floats)
        self._core = None

    def add(self, mesh, transform=None) -> int:
        """Places `mesh` (a `bvhrender.Mesh`) by `transform` (4x4, mesh -> world; ``None``:
        the identity) and returns its geometry id (0, 1, ... in the order added). A mesh
        placed several times shares one BLAS."""
        if not isinstance(mesh, Mesh):
            raise ValueError(f"mesh must be a bvhrender.Mesh, got {type(mesh).__name__}")
        m = _transform(transform)
        key = id(mesh)
        if key not in self._blas_of:
            self._blas_of[key] = len(self._meshes)
            self._meshes.append(mesh)
        self._instances.append((self._blas_of[key], m))
        self._core = None
        return len(self._instances) - 1

    def __len__(self):
        return len(self._instances)

    def _built(self):
        if self._core is None:
            self._core = _bvhrender.SceneCore([m._core for m in self._meshes], self._instances)
        return self._core

    def intersect(self, origins, directions, t_min=0.0, t_max=np.inf, threads=None):
        """The closest hit of each ray, as `Mesh.intersect`, with ``geom`` (R,) uint32: the
        geometry id of the placement hit (`NO_HIT` on a miss). ``prim`` is the triangle's
        index in its own mesh, ``t`` the world distance (units of ``|direction|``), ``normal``
        the world-space unit geometric normal."""
        o, d, lo, hi, threads = Mesh._rays(None, origins, directions, t_min, t_max, threads)
        out = _empty(len(o), *_HITS[:2], ("geom", np.uint32), *_HITS[2:])
        self._built().intersect(o, d, lo, hi, threads, *out.values())
        return out

    def occluded(self, origins, directions, t_min=0.0, t_max=np.inf, threads=None):
        """Whether each ray hits anything with ``t_min <= t <= t_max``: (R,) bool."""
        o, d, lo, hi, threads = Mesh._rays(None, origins, directions, t_min, t_max, threads)
        out = np.empty(len(o), np.uint8)
        self._built().occluded(o, d, lo, hi, threads, out)
        return out.view(np.bool_)


def __getattr__(name):
    # `bvhrender.trimesh` without an explicit import (trimesh itself stays optional).
    if name == "trimesh":
        import importlib

        return importlib.import_module(".trimesh", __name__)
    raise AttributeError(f"module 'bvhrender' has no attribute {name!r}")
