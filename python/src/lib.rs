//! `bvhrender._bvhrender`: the native half of the `bvhrender` Python package.
//!
//! The Python layer (`bvhrender/__init__.py`) checks and converts the caller's arrays
//! (dtypes, shapes, index ranges) and allocates the output arrays; this module reads and
//! writes them in place through the buffer protocol — no copies — and traces with the GIL
//! released, on the crate's rayon pool.

mod batch;
mod info;
mod scene;
mod surface;
mod tree;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

use glam::Vec3;
use pyo3::buffer::PyBuffer;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use bvhrender::bvh::io::{scene_hash, Provenance};
use bvhrender::bvh::query::QueryTree;

use bvhrender::bvh::traverse::Counts;
use bvhrender::geometry::{Hit, Ray, Triangle};

use batch::{for_chunks, on_pool, CountOut, HitOut, Limit, Rays, View};
use tree::{Request, Resolved, Tree};

/// The miss value of `prim`.
const NO_HIT: u32 = u32::MAX;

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

/// The rays of a call, read from its buffers.
struct RayViews {
    origins: View<f32>,
    dirs: View<f32>,
    t_min: View<f32>,
    t_max: View<f32>,
    len: usize,
}

impl RayViews {
    fn new(
        origins: &PyBuffer<f32>,
        dirs: &PyBuffer<f32>,
        t_min: &PyBuffer<f32>,
        t_max: &PyBuffer<f32>,
    ) -> PyResult<Self> {
        let origins_view = View::new(origins, "origins", &[None, Some(3)], false)?;
        let len = origins.shape()[0];
        let dirs = View::new(dirs, "directions", &[Some(len), Some(3)], false)?;
        let bound = |b: &PyBuffer<f32>, name: &str| {
            let n = if b.item_count() == 1 { 1 } else { len };
            View::new(b, name, &[Some(n)], false)
        };
        Ok(Self {
            origins: origins_view,
            dirs,
            t_min: bound(t_min, "t_min")?,
            t_max: bound(t_max, "t_max")?,
            len,
        })
    }

    fn rays(&self) -> Rays<'_> {
        Rays {
            origins: self.origins.slice(),
            dirs: self.dirs.slice(),
            t_min: Limit(self.t_min.slice()),
            t_max: Limit(self.t_max.slice()),
        }
    }
}

impl MeshCore {
    /// The closest hits of `rays` into `out`; false if a ray had a non-finite component.
    fn trace_closest(&self, parallel: bool, rays: &Rays<'_>, out: HitOut<'_>) -> bool {
        fn fill(o: &mut HitOut<'_>, k: usize, hit: Option<Hit>) {
            match hit {
                Some(h) => {
                    o.t[k] = h.t;
                    o.prim[k] = h.prim;
                    o.u[k] = h.u;
                    o.v[k] = h.v;
                    o.normal[3 * k..3 * k + 3].copy_from_slice(&h.normal.to_array());
                }
                None => {
                    o.t[k] = f32::INFINITY;
                    o.prim[k] = NO_HIT;
                    o.u[k] = 0.0;
                    o.v[k] = 0.0;
                    o.normal[3 * k..3 * k + 3].fill(0.0);
                }
            }
        }
        fn run<F: Fn(&Ray) -> Option<Hit> + Sync>(
            parallel: bool,
            rays: &Rays<'_>,
            out: HitOut<'_>,
            query: F,
        ) -> bool {
            let finite = AtomicBool::new(true);
            for_chunks(parallel, out, |first, mut o| {
                let n = o.t.len();
                if !rays.each(first, n, |k, ray| fill(&mut o, k, query(ray))) {
                    finite.store(false, Ordering::Relaxed);
                }
            });
            finite.into_inner()
        }
        match &self.tree {
            Tree::Wide(w) => {
                // The crate's batch query on each chunk of consecutive rays: a camera's or a
                // scanline's rays stay together, so its packets fill.
                let finite = AtomicBool::new(true);
                for_chunks(parallel, out, |first, mut o| {
                    let n = o.t.len();
                    let mut batch = Vec::with_capacity(n);
                    let all = rays.each(first, n, |_, ray| batch.push(*ray));
                    if !all {
                        finite.store(false, Ordering::Relaxed);
                        return;
                    }
                    let mut hits = vec![None; n];
                    w.closest_hits(&batch, &mut hits);
                    for (k, h) in hits.into_iter().enumerate() {
                        fill(&mut o, k, h);
                    }
                });
                finite.into_inner()
            }
            Tree::Dyn(d) => run(parallel, rays, out, |r| d.closest(&self.tris, r)),
        }
    }

    /// Whether each ray hits anything, into `out`; false if a ray had a non-finite component.
    fn trace_any(&self, parallel: bool, rays: &Rays<'_>, out: &mut [u8]) -> bool {
        fn run<F: Fn(&Ray) -> bool + Sync>(
            parallel: bool,
            rays: &Rays<'_>,
            out: &mut [u8],
            f: F,
        ) -> bool {
            let finite = AtomicBool::new(true);
            for_chunks(parallel, out, |first, o: &mut [u8]| {
                if !rays.each(first, o.len(), |k, ray| o[k] = f(ray) as u8) {
                    finite.store(false, Ordering::Relaxed);
                }
            });
            finite.into_inner()
        }
        match &self.tree {
            Tree::Wide(w) => {
                let finite = AtomicBool::new(true);
                for_chunks(parallel, out, |first, o: &mut [u8]| {
                    let mut batch = Vec::with_capacity(o.len());
                    if !rays.each(first, o.len(), |_, ray| batch.push(*ray)) {
                        finite.store(false, Ordering::Relaxed);
                        return;
                    }
                    let mut hit = vec![false; o.len()];
                    w.any_hits(&batch, &mut hit);
                    for (slot, h) in o.iter_mut().zip(hit) {
                        *slot = h as u8;
                    }
                });
                finite.into_inner()
            }
            Tree::Dyn(d) => run(parallel, rays, out, |r| d.any(&self.tris, r)),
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
            let finite = AtomicBool::new(true);
            for_chunks(parallel, out, |first, o| {
                let ok = rays.each(first, o.prim.len(), |k, ray| {
                    let mut c = Counts::default();
                    o.prim[k] = query(ray, &mut c);
                    o.bv_tests[k] = c.bv_tests;
                    o.bv_hits[k] = c.bv_hits;
                    o.prim_tests[k] = c.prim_tests;
                });
                if !ok {
                    finite.store(false, Ordering::Relaxed);
                }
            });
            finite.into_inner()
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
}

impl MeshCore {
    /// The query tree, built on the first call that needs it.
    fn query_tree(&self) -> Result<&QueryTree, String> {
        self.query
            .get_or_init(|| surface::build_query_tree(&self.tris))
            .as_ref()
            .map_err(Clone::clone)
    }

    /// The `(N, 3)` float64 points of a point query, read and checked.
    fn points(points: &PyBuffer<f64>) -> PyResult<(View<f64>, usize)> {
        let view = View::new(points, "points", &[None, Some(3)], false)?;
        Ok((view, points.shape()[0]))
    }
}

/// `Ok` when every ray was finite, else the error naming the first that was not.
fn finite_or_error(finite: bool, rays: &Rays<'_>) -> Result<(), String> {
    if finite {
        Ok(())
    } else {
        rays.check()
    }
}

fn value_error(e: String) -> PyErr {
    PyValueError::new_err(e)
}

fn check_threads(threads: Option<usize>) -> PyResult<()> {
    if threads == Some(0) {
        return Err(value_error(
            "threads must be at least 1 (or None for the crate's pool)".into(),
        ));
    }
    Ok(())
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

    /// Closest hits of the rays into the given output arrays.
    #[pyo3(signature = (origins, directions, t_min, t_max, threads, t, prim, u, v, normal))]
    #[allow(clippy::too_many_arguments)]
    fn intersect(
        &self,
        py: Python<'_>,
        origins: PyBuffer<f32>,
        directions: PyBuffer<f32>,
        t_min: PyBuffer<f32>,
        t_max: PyBuffer<f32>,
        threads: Option<usize>,
        t: PyBuffer<f32>,
        prim: PyBuffer<u32>,
        u: PyBuffer<f32>,
        v: PyBuffer<f32>,
        normal: PyBuffer<f32>,
    ) -> PyResult<()> {
        check_threads(threads)?;
        let rv = RayViews::new(&origins, &directions, &t_min, &t_max)?;
        let r = Some(rv.len);
        let mut t = View::new(&t, "t", &[r], true)?;
        let mut prim = View::new(&prim, "prim", &[r], true)?;
        let mut u = View::new(&u, "u", &[r], true)?;
        let mut v = View::new(&v, "v", &[r], true)?;
        let mut normal = View::new(&normal, "normal", &[r, Some(3)], true)?;
        py.detach(|| {
            let rays = rv.rays();
            rays.check_bounds()?;
            let out = HitOut {
                t: t.slice_mut(),
                prim: prim.slice_mut(),
                u: u.slice_mut(),
                v: v.slice_mut(),
                normal: normal.slice_mut(),
            };
            let finite = on_pool(threads, |par| self.trace_closest(par, &rays, out));
            finite_or_error(finite, &rays)
        })
        .map_err(value_error)
    }

    /// Whether each ray hits anything in its interval, into `out` (uint8, viewed as bool).
    #[pyo3(signature = (origins, directions, t_min, t_max, threads, out))]
    #[allow(clippy::too_many_arguments)]
    fn occluded(
        &self,
        py: Python<'_>,
        origins: PyBuffer<f32>,
        directions: PyBuffer<f32>,
        t_min: PyBuffer<f32>,
        t_max: PyBuffer<f32>,
        threads: Option<usize>,
        out: PyBuffer<u8>,
    ) -> PyResult<()> {
        check_threads(threads)?;
        let rv = RayViews::new(&origins, &directions, &t_min, &t_max)?;
        let mut out = View::new(&out, "out", &[Some(rv.len)], true)?;
        py.detach(|| {
            let rays = rv.rays();
            rays.check_bounds()?;
            let out = out.slice_mut();
            let finite = on_pool(threads, |par| self.trace_any(par, &rays, out));
            finite_or_error(finite, &rays)
        })
        .map_err(value_error)
    }

    /// Per-ray counters of the closest-hit (`query="closest"`) or any-hit (`"any"`) query.
    #[pyo3(signature = (origins, directions, t_min, t_max, threads, query, bv_tests, bv_hits, prim_tests, prim))]
    #[allow(clippy::too_many_arguments)]
    fn counts(
        &self,
        py: Python<'_>,
        origins: PyBuffer<f32>,
        directions: PyBuffer<f32>,
        t_min: PyBuffer<f32>,
        t_max: PyBuffer<f32>,
        threads: Option<usize>,
        query: &str,
        bv_tests: PyBuffer<u64>,
        bv_hits: PyBuffer<u64>,
        prim_tests: PyBuffer<u64>,
        prim: PyBuffer<u32>,
    ) -> PyResult<()> {
        check_threads(threads)?;
        let any = match query {
            "closest" => false,
            "any" => true,
            other => {
                return Err(value_error(format!(
                    "unknown query '{other}' (one of: closest, any)"
                )))
            }
        };
        let rv = RayViews::new(&origins, &directions, &t_min, &t_max)?;
        let r = Some(rv.len);
        let mut a = View::new(&bv_tests, "bv_tests", &[r], true)?;
        let mut b = View::new(&bv_hits, "bv_hits", &[r], true)?;
        let mut c = View::new(&prim_tests, "prim_tests", &[r], true)?;
        let mut d = View::new(&prim, "prim", &[r], true)?;
        py.detach(|| {
            let rays = rv.rays();
            rays.check_bounds()?;
            let out = CountOut {
                bv_tests: a.slice_mut(),
                bv_hits: b.slice_mut(),
                prim_tests: c.slice_mut(),
                prim: d.slice_mut(),
            };
            let finite = on_pool(threads, |par| self.trace_counted(par, &rays, any, out));
            finite_or_error(finite, &rays)
        })
        .map_err(value_error)
    }

    /// Closest points of `points` `(N, 3)` float64 into the given outputs.
    #[pyo3(signature = (points, threads, point, distance, prim, u, v))]
    #[allow(clippy::too_many_arguments)]
    fn closest_point(
        &self,
        py: Python<'_>,
        points: PyBuffer<f64>,
        threads: Option<usize>,
        point: PyBuffer<f64>,
        distance: PyBuffer<f64>,
        prim: PyBuffer<u32>,
        u: PyBuffer<f64>,
        v: PyBuffer<f64>,
    ) -> PyResult<()> {
        check_threads(threads)?;
        let (pv, n) = Self::points(&points)?;
        let mut point = View::new(&point, "point", &[Some(n), Some(3)], true)?;
        let mut distance = View::new(&distance, "distance", &[Some(n)], true)?;
        let mut prim = View::new(&prim, "prim", &[Some(n)], true)?;
        let mut u = View::new(&u, "u", &[Some(n)], true)?;
        let mut v = View::new(&v, "v", &[Some(n)], true)?;
        py.detach(|| {
            let p = pv.slice();
            surface::check_points(p, "points")?;
            let bvh = self.query_tree()?;
            let out = surface::ClosestOut {
                point: point.slice_mut(),
                distance: distance.slice_mut(),
                prim: prim.slice_mut(),
                u: u.slice_mut(),
                v: v.slice_mut(),
            };
            on_pool(threads, |par| surface::closest_points(bvh, par, p, out));
            Ok(())
        })
        .map_err(value_error)
    }

    /// Signed distances (negative inside) of `points` into `out` float64.
    #[pyo3(signature = (points, threads, out))]
    fn signed_distance(
        &self,
        py: Python<'_>,
        points: PyBuffer<f64>,
        threads: Option<usize>,
        out: PyBuffer<f64>,
    ) -> PyResult<()> {
        check_threads(threads)?;
        let (pv, n) = Self::points(&points)?;
        let mut out = View::new(&out, "out", &[Some(n)], true)?;
        py.detach(|| {
            let p = pv.slice();
            surface::check_points(p, "points")?;
            let bvh = self.query_tree()?;
            let out = out.slice_mut();
            on_pool(threads, |par| surface::signed_distance(bvh, par, p, out));
            Ok(())
        })
        .map_err(value_error)
    }

    /// The inside test of `points` into `out` (uint8, viewed as bool).
    #[pyo3(signature = (points, threads, out))]
    fn contains(
        &self,
        py: Python<'_>,
        points: PyBuffer<f64>,
        threads: Option<usize>,
        out: PyBuffer<u8>,
    ) -> PyResult<()> {
        check_threads(threads)?;
        let (pv, n) = Self::points(&points)?;
        let mut out = View::new(&out, "out", &[Some(n)], true)?;
        py.detach(|| {
            let p = pv.slice();
            surface::check_points(p, "points")?;
            let bvh = self.query_tree()?;
            let out = out.slice_mut();
            on_pool(threads, |par| surface::contains(bvh, par, p, out));
            Ok(())
        })
        .map_err(value_error)
    }

    /// Every surface crossing of every ray: `(ray, t, prim)` as bytes of int64, float32 and
    /// uint32, sorted by ray then `t`.
    #[pyo3(signature = (origins, directions, t_min, t_max, threads))]
    fn intersect_all<'py>(
        &self,
        py: Python<'py>,
        origins: PyBuffer<f32>,
        directions: PyBuffer<f32>,
        t_min: PyBuffer<f32>,
        t_max: PyBuffer<f32>,
        threads: Option<usize>,
    ) -> PyResult<(
        Bound<'py, PyBytes>,
        Bound<'py, PyBytes>,
        Bound<'py, PyBytes>,
    )> {
        check_threads(threads)?;
        let rv = RayViews::new(&origins, &directions, &t_min, &t_max)?;
        let (ray, t, prim) = py
            .detach(|| {
                let rays = rv.rays();
                rays.check_bounds()?;
                let bvh = self.query_tree()?;
                let (ray, t, prim, finite) =
                    on_pool(threads, |par| surface::all_hits(bvh, par, &rays, rv.len));
                finite_or_error(finite, &rays)?;
                Ok((ray, t, prim))
            })
            .map_err(value_error)?;
        let bytes = |b: Vec<u8>| PyBytes::new(py, &b);
        Ok((
            bytes(ray.iter().flat_map(|x| x.to_ne_bytes()).collect()),
            bytes(t.iter().flat_map(|x| x.to_ne_bytes()).collect()),
            bytes(prim.iter().flat_map(|x| x.to_ne_bytes()).collect()),
        ))
    }

    /// The number of surface crossings of each ray, into `out` (uint32).
    #[pyo3(signature = (origins, directions, t_min, t_max, threads, out))]
    #[allow(clippy::too_many_arguments)]
    fn count_intersections(
        &self,
        py: Python<'_>,
        origins: PyBuffer<f32>,
        directions: PyBuffer<f32>,
        t_min: PyBuffer<f32>,
        t_max: PyBuffer<f32>,
        threads: Option<usize>,
        out: PyBuffer<u32>,
    ) -> PyResult<()> {
        check_threads(threads)?;
        let rv = RayViews::new(&origins, &directions, &t_min, &t_max)?;
        let mut out = View::new(&out, "out", &[Some(rv.len)], true)?;
        py.detach(|| {
            let rays = rv.rays();
            rays.check_bounds()?;
            let bvh = self.query_tree()?;
            let out = out.slice_mut();
            let finite = on_pool(threads, |par| {
                surface::count_crossings(bvh, par, &rays, out)
            });
            finite_or_error(finite, &rays)
        })
        .map_err(value_error)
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
