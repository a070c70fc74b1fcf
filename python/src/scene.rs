//! `bvhrender.Scene`'s native half: several meshes, each placed by an affine transform, traced
//! through the crate's two-level tree (`TwoLevelBvh<WideBlas>`: one wide BLAS per distinct
//! mesh, a TLAS over the placements' world boxes).

use glam::Affine3A;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::instance::{Instance, TwoLevelBvh, WideBlas};
use bvhrender::bvh::wide;
use bvhrender::geometry::Hit;

use crate::batch::{any_batched, closest_batched, on_pool, Chunked, HitOut, View, NO_HIT};
use crate::call::{value_error, Call, RayViews};
use crate::MeshCore;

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

impl SceneOut<'_> {
    /// The arrays, as the Python layer passes them: (name, columns per ray).
    const ARRAYS: &'static [(&'static str, usize)] = &[
        ("t", 1),
        ("prim", 1),
        ("geom", 1),
        ("u", 1),
        ("v", 1),
        ("normal", 3),
    ];
}

/// The views of [`SceneOut`]'s arrays.
type SceneViews = (
    View<f32>,
    View<u32>,
    View<u32>,
    View<f32>,
    View<f32>,
    View<f32>,
);

impl Chunked for SceneOut<'_> {
    fn len(&self) -> usize {
        self.geom.len()
    }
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
    /// `*args` as `MeshCore.intersect`'s, with `geom` after `prim`: `(origins, directions,
    /// t_min, t_max, threads, t, prim, geom, u, v, normal)`.
    #[pyo3(signature = (*args))]
    fn intersect(&self, py: Python<'_>, args: &Bound<'_, PyTuple>) -> PyResult<()> {
        let call = Call::<RayViews, SceneViews>::new(args, 0, SceneOut::ARRAYS)?;
        call.run(py, |rays, (t, prim, geom, u, v, normal), threads| {
            let out = SceneOut {
                hit: HitOut::from((t, prim, u, v, normal)),
                geom,
            };
            let set = |o: &mut SceneOut<'_>, k: usize, h: Option<Hit>| {
                o.hit.set(k, h);
                self.fill(&mut o.hit.t[..], &mut o.hit.prim[..], &mut o.geom[..], k, h);
            };
            Ok(on_pool(threads, |par| {
                closest_batched(par, rays, out, |b, h| self.tree.closest_hits(b, h), set)
            }))
        })
    }

    /// Whether each ray hits anything in its interval, into `out` (uint8, viewed as bool):
    /// `*args` as `MeshCore.occluded`'s.
    #[pyo3(signature = (*args))]
    fn occluded(&self, py: Python<'_>, args: &Bound<'_, PyTuple>) -> PyResult<()> {
        let call = Call::<RayViews, (View<u8>,)>::new(args, 0, &[("out", 1)])?;
        call.run(py, |rays, (out,), threads| {
            Ok(on_pool(threads, |par| {
                any_batched(par, rays, out, |b, h| self.tree.any_hits(b, h))
            }))
        })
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
