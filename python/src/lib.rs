//! `bvhrender._bvhrender`: the native half of the `bvhrender` Python package.
//!
//! The Python layer (`bvhrender/__init__.py`) checks and converts the caller's arrays
//! (dtypes, shapes, index ranges) and allocates the output arrays; this module reads and
//! writes them in place through the buffer protocol — no copies — and traces with the GIL
//! released, on the crate's rayon pool.

mod batch;
mod call;
mod info;
mod scene;
mod surface;
mod tree;

use std::sync::OnceLock;

use glam::Vec3;
use pyo3::buffer::PyBuffer;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};

use bvhrender::bvh::io::{scene_hash, Provenance};
use bvhrender::bvh::query::QueryTree;

use bvhrender::bvh::traverse::Counts;
use bvhrender::geometry::{Hit, Ray, Triangle};

use batch::{
    any_batched, closest_batched, each_ray, on_pool, CountOut, CountViews, HitOut, HitViews, Rays,
    View, NO_HIT,
};
use call::{value_error, Call, Inputs, PointViews, RayViews};
use surface::{ClosestOut, ClosestViews};
use tree::{Request, Resolved, Tree};

/// A triangle mesh with a tree built over it. Made by `bvhrender.Mesh`, which checks the
/// arrays first; the checks here are the last line (a bad array never reaches the crate).
#[pyclass(frozen, module = "bvhrender._bvhrender")]
struct MeshCore {
    tris: Vec<Triangle>,
    tree: Tree,
    resolved: Resolved,
    /// The box tree of the point and all-hits queries (`surface.rs`), built on first use.
    query: OnceLock<Result<QueryTree, String>>,
}

impl MeshCore {
    /// The closest hits of `rays` into `out`; false if a ray had a non-finite component.
    fn trace_closest(&self, parallel: bool, rays: &Rays<'_>, out: HitOut<'_>) -> bool {
        match &self.tree {
            Tree::Wide(w) => closest_batched(
                parallel,
                rays,
                out,
                |b, h| w.closest_hits(b, h),
                HitOut::set,
            ),
            Tree::Dyn(d) => each_ray(parallel, rays, out, |o, k, r| {
                o.set(k, d.closest(&self.tris, r))
            }),
        }
    }

    /// Whether each ray hits anything, into `out`; false if a ray had a non-finite component.
    fn trace_any(&self, parallel: bool, rays: &Rays<'_>, out: &mut [u8]) -> bool {
        match &self.tree {
            Tree::Wide(w) => any_batched(parallel, rays, out, |b, h| w.any_hits(b, h)),
            Tree::Dyn(d) => each_ray(parallel, rays, out, |o, k, r| {
                o[k] = d.any(&self.tris, r) as u8
            }),
        }
    }

    /// Per-ray counters of the tree `intersect` traces into `out`; false if a ray had a
    /// non-finite component.
    fn trace_counted(&self, parallel: bool, rays: &Rays<'_>, any: bool, out: CountOut<'_>) -> bool {
        fn run<F: Fn(&Ray, &mut Counts) -> u32 + Sync>(
            parallel: bool,
            rays: &Rays<'_>,
            out: CountOut<'_>,
            query: F,
        ) -> bool {
            each_ray(parallel, rays, out, |o, k, ray| {
                let mut c = Counts::default();
                o.prim[k] = query(ray, &mut c);
                o.bv_tests[k] = c.bv_tests;
                o.bv_hits[k] = c.bv_hits;
                o.prim_tests[k] = c.prim_tests;
            })
        }
        let any_prim = |hit: bool| if hit { 0 } else { NO_HIT };
        let prim = |hit: Option<Hit>| hit.map_or(NO_HIT, |h| h.prim);
        match (&self.tree, any) {
            (Tree::Wide(w), false) => run(parallel, rays, out, |r, c| {
                prim(w.closest_hit_counted(r, c))
            }),
            (Tree::Wide(w), true) => run(parallel, rays, out, |r, c| {
                any_prim(w.any_hit_counted(r, c))
            }),
            (Tree::Dyn(d), false) => run(parallel, rays, out, |r, c| {
                prim(d.closest_counted(&self.tris, r, c))
            }),
            (Tree::Dyn(d), true) => run(parallel, rays, out, |r, c| {
                any_prim(d.any_counted(&self.tris, r, c))
            }),
        }
    }

    /// The query tree, built on the first call that needs it.
    fn query_tree(&self) -> Result<&QueryTree, String> {
        self.query
            .get_or_init(|| surface::build_query_tree(&self.tris))
            .as_ref()
            .map_err(Clone::clone)
    }
}

#[pymethods]
impl MeshCore {
    /// Builds the tree over `vertices` `(N, 3)` float32 and `faces` `(M, 3)` uint32.
    ///
    /// With `saved` (the bytes of `tree_bytes`: the crate's saved-tree format), the tree is
    /// read from them instead, checked in full and against these triangles as the crate's
    /// readers check a file; a damaged or foreign one is a `ValueError` saying what is wrong.
    #[new]
    #[pyo3(signature = (vertices, faces, bv, builder, traverse, arity, leaf_size, layout, saved=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        vertices: PyBuffer<f32>,
        faces: PyBuffer<u32>,
        bv: &str,
        builder: &str,
        traverse: &str,
        arity: usize,
        leaf_size: Option<usize>,
        layout: &str,
        saved: Option<&[u8]>,
    ) -> PyResult<Self> {
        let vview = View::new(&vertices, "vertices", &[None, Some(3)], false)?;
        let fview = View::new(&faces, "faces", &[None, Some(3)], false)?;
        let req = Request {
            bv,
            builder,
            traverse,
            arity,
            leaf_size,
            layout,
        };
        let (tris, built) = py
            .detach(|| {
                let v = vview.slice();
                let f = fview.slice();
                let n = v.len() / 3;
                if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                    return Err(format!(
                        "vertices[{}] = {:?} is not finite (NaN or infinite)",
                        i / 3,
                        &v[i / 3 * 3..i / 3 * 3 + 3]
                    ));
                }
                if let Some(i) = f.iter().position(|&x| x as usize >= n) {
                    return Err(format!(
                        "faces[{}] = {:?} names vertex {}, but there are {n} vertices",
                        i / 3,
                        &f[i / 3 * 3..i / 3 * 3 + 3],
                        f[i]
                    ));
                }
                let vert = |k: u32| Vec3::from_slice(&v[3 * k as usize..3 * k as usize + 3]);
                let tris: Vec<Triangle> = f
                    .chunks_exact(3)
                    .map(|c| Triangle::new(vert(c[0]), vert(c[1]), vert(c[2])))
                    .collect();
                let built = match saved {
                    Some(bytes) => tree::load(&tris, &req, bytes)?,
                    None => tree::build(&tris, &req)?,
                };
                Ok((tris, built))
            })
            .map_err(value_error)?;
        let (tree, resolved) = built;
        Ok(Self {
            tris,
            tree,
            resolved,
            query: OnceLock::new(),
        })
    }

    // The ray and point methods take their arguments as `*args` (see `call.rs`): the
    // Python layer's positional order, `(origins, directions, t_min, t_max, threads, ...)` or
    // `(points, threads, ...)`, then the outputs named in each method's `Call::new`.

    /// Closest hits of the rays into the given output arrays: `(origins, directions, t_min,
    /// t_max, threads, t, prim, u, v, normal)`.
    #[pyo3(signature = (*args))]
    fn intersect(&self, py: Python<'_>, args: &Bound<'_, PyTuple>) -> PyResult<()> {
        let call = Call::<RayViews, HitViews>::new(args, 0, HitOut::ARRAYS)?;
        call.run(py, |rays, out, threads| {
            Ok(on_pool(threads, |par| {
                self.trace_closest(par, rays, HitOut::from(out))
            }))
        })
    }

    /// Whether each ray hits anything in its interval, into `out` (uint8, viewed as bool):
    /// `(origins, directions, t_min, t_max, threads, out)`.
    #[pyo3(signature = (*args))]
    fn occluded(&self, py: Python<'_>, args: &Bound<'_, PyTuple>) -> PyResult<()> {
        let call = Call::<RayViews, (View<u8>,)>::new(args, 0, &[("out", 1)])?;
        call.run(py, |rays, (out,), threads| {
            Ok(on_pool(threads, |par| self.trace_any(par, rays, out)))
        })
    }

    /// Per-ray counters of the closest-hit (`query="closest"`) or any-hit (`"any"`) query:
    /// `(origins, directions, t_min, t_max, threads, query, bv_tests, bv_hits, prim_tests,
    /// prim)`.
    #[pyo3(signature = (*args))]
    fn counts(&self, py: Python<'_>, args: &Bound<'_, PyTuple>) -> PyResult<()> {
        let query: String = args.get_item(RayViews::ARGS + 1)?.extract()?;
        let call = Call::<RayViews, CountViews>::new(args, 1, CountOut::ARRAYS)?;
        let any = match query.as_str() {
            "closest" => false,
            "any" => true,
            other => {
                return Err(value_error(format!(
                    "unknown query '{other}' (one of: closest, any)"
                )))
            }
        };
        call.run(py, |rays, out, threads| {
            Ok(on_pool(threads, |par| {
                self.trace_counted(par, rays, any, CountOut::from(out))
            }))
        })
    }

    /// Closest points of `points` `(N, 3)` float64 into the given outputs: `(points,
    /// threads, point, distance, prim, u, v)`.
    #[pyo3(signature = (*args))]
    fn closest_point(&self, py: Python<'_>, args: &Bound<'_, PyTuple>) -> PyResult<()> {
        let call = Call::<PointViews, ClosestViews>::new(args, 0, ClosestOut::ARRAYS)?;
        call.run(py, |p, out, threads| {
            let bvh = self.query_tree()?;
            on_pool(threads, |par| {
                surface::closest_points(bvh, par, p, ClosestOut::from(out))
            });
            Ok(())
        })
    }

    /// Signed distances (negative inside) of `points` into `out` float64: `(points,
    /// threads, out)`.
    #[pyo3(signature = (*args))]
    fn signed_distance(&self, py: Python<'_>, args: &Bound<'_, PyTuple>) -> PyResult<()> {
        let call = Call::<PointViews, (View<f64>,)>::new(args, 0, &[("out", 1)])?;
        call.run(py, |p, (out,), threads| {
            let bvh = self.query_tree()?;
            on_pool(threads, |par| surface::signed_distance(bvh, par, p, out));
            Ok(())
        })
    }

    /// The inside test of `points` into `out` (uint8, viewed as bool): `(points, threads,
    /// out)`.
    #[pyo3(signature = (*args))]
    fn contains(&self, py: Python<'_>, args: &Bound<'_, PyTuple>) -> PyResult<()> {
        let call = Call::<PointViews, (View<u8>,)>::new(args, 0, &[("out", 1)])?;
        call.run(py, |p, (out,), threads| {
            let bvh = self.query_tree()?;
            on_pool(threads, |par| surface::contains(bvh, par, p, out));
            Ok(())
        })
    }

    /// Every surface crossing of every ray: `(ray, t, prim)` as bytes of int64, float32 and
    /// uint32, sorted by ray then `t`. `(origins, directions, t_min, t_max, threads)`.
    #[pyo3(signature = (*args))]
    fn intersect_all<'py>(
        &self,
        py: Python<'py>,
        args: &Bound<'py, PyTuple>,
    ) -> PyResult<(
        Bound<'py, PyBytes>,
        Bound<'py, PyBytes>,
        Bound<'py, PyBytes>,
    )> {
        let call = Call::<RayViews, ()>::new(args, 0, &[])?;
        let mut found = Default::default();
        call.run(py, |rays, (), threads| {
            let bvh = self.query_tree()?;
            let n = rays.origins.len() / 3;
            let (ray, t, prim, finite) =
                on_pool(threads, |par| surface::all_hits(bvh, par, rays, n));
            found = (ray, t, prim);
            Ok(finite)
        })?;
        let (ray, t, prim): (Vec<i64>, Vec<f32>, Vec<u32>) = found;
        let bytes = |b: Vec<u8>| PyBytes::new(py, &b);
        Ok((
            bytes(ray.iter().flat_map(|x| x.to_ne_bytes()).collect()),
            bytes(t.iter().flat_map(|x| x.to_ne_bytes()).collect()),
            bytes(prim.iter().flat_map(|x| x.to_ne_bytes()).collect()),
        ))
    }

    /// The number of surface crossings of each ray, into `out` (uint32): `(origins,
    /// directions, t_min, t_max, threads, out)`.
    #[pyo3(signature = (*args))]
    fn count_intersections(&self, py: Python<'_>, args: &Bound<'_, PyTuple>) -> PyResult<()> {
        let call = Call::<RayViews, (View<u32>,)>::new(args, 0, &[("out", 1)])?;
        call.run(py, |rays, (out,), threads| {
            let bvh = self.query_tree()?;
            Ok(on_pool(threads, |par| {
                surface::count_crossings(bvh, par, rays, out)
            }))
        })
    }

    /// The tree's statistics (`nodes`, `sah`, `bytes`, …) and how it was resolved.
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let p = &self.resolved.params;
        let pairs = match &self.tree {
            Tree::Wide(w) => tree::wide_stats(w, p),
            Tree::Dyn(t) => t.stats(p),
        };
        for (k, v) in pairs {
            if v.fract() == 0.0 && v.abs() < 9.0e15 && k != "sah" && !k.starts_with("mean_") {
                d.set_item(k, v as i64)?;
            } else {
                d.set_item(k, v)?;
            }
        }
        d.set_item("triangles", self.tris.len())?;
        d.set_item("layout", self.resolved.layout)?;
        d.set_item("bv", self.resolved.bv.map(|k| k.name()))?;
        d.set_item("builder", self.resolved.builder.map(|k| k.name()))?;
        d.set_item("traverse", self.resolved.traverse.map(|k| k.name()))?;
        d.set_item("leaf_size", p.max_leaf_size)?;
        if let Tree::Dyn(_) = &self.tree {
            d.set_item("arity", p.arity)?;
        }
        Ok(d)
    }

    /// The tree in the crate's saved-tree format (`WideBvh::write_to` / `Bvh::write_to`);
    /// empty for brute force, which has none.
    fn tree_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let bytes = py.detach(|| {
            // The builder, parameters and scene hash are recorded, so that loading checks
            // the tree against the very triangles it was built over.
            let provenance = Provenance {
                builder: self.resolved.builder,
                params: Some(self.resolved.params),
                prim_count: self.tris.len() as u64,
                scene_hash: Some(scene_hash(&self.tris)),
            };
            match &self.tree {
                Tree::Wide(w) => {
                    let mut out = Vec::new();
                    // Writing to a Vec cannot fail.
                    let _ = w.write_with_provenance(&mut out, &provenance);
                    out
                }
                Tree::Dyn(d) => d.save(&provenance),
            }
        });
        PyBytes::new(py, &bytes)
    }

    /// `"wide"`, `"generic"` or `"brute"`: which tree traces.
    #[getter]
    fn layout(&self) -> &'static str {
        self.resolved.layout
    }

    /// Number of triangles.
    fn __len__(&self) -> usize {
        self.tris.len()
    }
}

/// The native module.
#[pymodule]
fn _bvhrender(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<MeshCore>()?;
    m.add_class::<scene::SceneCore>()?;
    m.add_function(wrap_pyfunction!(info::eight_wide, m)?)?;
    m.add_function(wrap_pyfunction!(info::pool_threads, m)?)?;
    m.add_function(wrap_pyfunction!(info::builds, m)?)?;
    m.add_function(wrap_pyfunction!(info::names, m)?)?;
    m.add("NO_HIT", NO_HIT)?;
    m.add("BRUTE", tree::BRUTE)?;
    Ok(())
}
