//! `bvhrender.Scene`'s native half: several meshes, each placed by an affine transform, traced
//! through the crate's two-level tree (`TwoLevelBvh<WideBlas>`: one wide BLAS per distinct
//! mesh, a TLAS over the placements' world boxes).

use std::sync::atomic::{AtomicBool, Ordering};

use glam::Affine3A;
use pyo3::prelude::*;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::instance::{Instance, TwoLevelBvh, WideBlas};
use bvhrender::bvh::wide;
use bvhrender::geometry::Hit;

use crate::batch::{for_chunks, on_pool, Chunked, HitOut};
use crate::{check_threads, finite_or_error, value_error, MeshCore, RayViews, NO_HIT};

/// A built scene: the two-level tree and, per flat triangle id, nothing more — the ids are
/// taken apart by [`TwoLevelBvh::locate`].
#[pyclass(frozen, module = "bvhrender._bvhrender")]
pub struct SceneCore {
    tree: TwoLevelBvh<WideBlas>,
}

/// The closest-hit outputs of a scene: a mesh's, plus the geometry id of each hit.
struct SceneOut<'a> {
    hit: HitOut<'a>,
    geom: &'a mut [u32],
}

impl Chunked for SceneOut<'_> {
    fn chunks(self, n: usize) -> Vec<Self> {
        self.hit
            .chunks(n)
            .into_iter()
            .zip(self.geom.chunks_mut(n))
            .map(|(hit, geom)| SceneOut { hit, geom })
            .collect()
    }
}

#[pymethods]
impl SceneCore {
    /// Builds the scene: `meshes` the distinct meshes, `instances` `(mesh index, 12 floats:
    /// the transform's columns x, y, z and the translation)` in geometry-id order.
    #[new]
    fn new(
        py: Python<'_>,
        meshes: Vec<PyRef<'_, MeshCore>>,
        instances: Vec<(u32, [f32; 12])>,
    ) -> PyResult<Self> {
        let tris: Vec<_> = meshes.iter().map(|m| m.tris.clone()).collect();
        py.detach(|| {
            let blases = tris
                .iter()
                .map(|t| WideBlas::build(t, &wide::WideParams::fast_build().build_params))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| e.to_string())?;
            let placed: Vec<Instance> = instances
                .iter()
                .map(|(blas, m)| Instance {
                    blas: *blas,
                    transform: Affine3A::from_cols_array(m),
                })
                .collect();
            let tree =
                TwoLevelBvh::build(blases, &placed, BuilderKind::BinnedSah, &BuildParams::new())
                    .map_err(|e| e.to_string())?;
            Ok(Self { tree })
        })
        .map_err(value_error)
    }

    /// Closest hits into the outputs; `prim` is the triangle's index in its own mesh.
    #[pyo3(signature = (origins, directions, t_min, t_max, threads, t, prim, geom, u, v, normal))]
    #[allow(clippy::too_many_arguments)]
    fn intersect(
        &self,
        py: Python<'_>,
        origins: pyo3::buffer::PyBuffer<f32>,
        directions: pyo3::buffer::PyBuffer<f32>,
        t_min: pyo3::buffer::PyBuffer<f32>,
        t_max: pyo3::buffer::PyBuffer<f32>,
        threads: Option<usize>,
        t: pyo3::buffer::PyBuffer<f32>,
        prim: pyo3::buffer::PyBuffer<u32>,
        geom: pyo3::buffer::PyBuffer<u32>,
        u: pyo3::buffer::PyBuffer<f32>,
        v: pyo3::buffer::PyBuffer<f32>,
        normal: pyo3::buffer::PyBuffer<f32>,
    ) -> PyResult<()> {
        use crate::batch::View;
        check_threads(threads)?;
        let rv = RayViews::new(&origins, &directions, &t_min, &t_max)?;
        let r = Some(rv.len);
        let mut t = View::new(&t, "t", &[r], true)?;
        let mut prim = View::new(&prim, "prim", &[r], true)?;
        let mut geom = View::new(&geom, "geom", &[r], true)?;
        let mut u = View::new(&u, "u", &[r], true)?;
        let mut v = View::new(&v, "v", &[r], true)?;
        let mut normal = View::new(&normal, "normal", &[r, Some(3)], true)?;
        py.detach(|| {
            let rays = rv.rays();
            rays.check_bounds()?;
            let out = SceneOut {
                hit: HitOut {
                    t: t.slice_mut(),
                    prim: prim.slice_mut(),
                    u: u.slice_mut(),
                    v: v.slice_mut(),
                    normal: normal.slice_mut(),
                },
                geom: geom.slice_mut(),
            };
            let finite = AtomicBool::new(true);
            on_pool(threads, |par| {
                for_chunks(par, out, |first, o| {
                    let n = o.geom.len();
                    let mut batch = Vec::with_capacity(n);
                    if !rays.each(first, n, |_, ray| batch.push(*ray)) {
                        finite.store(false, Ordering::Relaxed);
                        return;
                    }
                    let mut hits: Vec<Option<Hit>> = vec![None; n];
                    self.tree.closest_hits(&batch, &mut hits);
                    for (k, h) in hits.into_iter().enumerate() {
                        self.fill(&mut o.hit.t[..], &mut o.hit.prim[..], &mut o.geom[..], k, h);
                        let (uu, vv, nn) = match h {
                            Some(h) => (h.u, h.v, h.normal.to_array()),
                            None => (0.0, 0.0, [0.0; 3]),
                        };
                        o.hit.u[k] = uu;
                        o.hit.v[k] = vv;
                        o.hit.normal[3 * k..3 * k + 3].copy_from_slice(&nn);
                    }
                });
            });
            finite_or_error(finite.into_inner(), &rays)
        })
        .map_err(value_error)
    }

    /// Whether each ray hits anything in its interval, into `out` (uint8, viewed as bool).
    #[pyo3(signature = (origins, directions, t_min, t_max, threads, out))]
    #[allow(clippy::too_many_arguments)]
    fn occluded(
        &self,
        py: Python<'_>,
        origins: pyo3::buffer::PyBuffer<f32>,
        directions: pyo3::buffer::PyBuffer<f32>,
        t_min: pyo3::buffer::PyBuffer<f32>,
        t_max: pyo3::buffer::PyBuffer<f32>,
        threads: Option<usize>,
        out: pyo3::buffer::PyBuffer<u8>,
    ) -> PyResult<()> {
        check_threads(threads)?;
        let rv = RayViews::new(&origins, &directions, &t_min, &t_max)?;
        let mut out = crate::batch::View::new(&out, "out", &[Some(rv.len)], true)?;
        py.detach(|| {
            let rays = rv.rays();
            rays.check_bounds()?;
            let out = out.slice_mut();
            let finite = AtomicBool::new(true);
            on_pool(threads, |par| {
                for_chunks(par, out, |first, o: &mut [u8]| {
                    let mut batch = Vec::with_capacity(o.len());
                    if !rays.each(first, o.len(), |_, ray| batch.push(*ray)) {
                        finite.store(false, Ordering::Relaxed);
                        return;
                    }
                    let mut hit = vec![false; o.len()];
                    self.tree.any_hits(&batch, &mut hit);
                    for (slot, h) in o.iter_mut().zip(hit) {
                        *slot = h as u8;
                    }
                });
            });
            finite_or_error(finite.into_inner(), &rays)
        })
        .map_err(value_error)
    }

    /// Triangles over all placements (each placement counts its mesh's).
    fn __len__(&self) -> usize {
        self.tree.flat_len()
    }
}

impl SceneCore {
    /// Writes hit `k`'s distance, local triangle and geometry id (misses: ∞, `NO_HIT`).
    fn fill(&self, t: &mut [f32], prim: &mut [u32], geom: &mut [u32], k: usize, h: Option<Hit>) {
        match h.and_then(|h| Some((h, self.tree.locate(h.prim)?))) {
            Some((h, (instance, local))) => {
                t[k] = h.t;
                prim[k] = local;
                geom[k] = instance as u32;
            }
            None => {
                t[k] = f32::INFINITY;
                prim[k] = NO_HIT;
                geom[k] = NO_HIT;
            }
        }
    }
}
