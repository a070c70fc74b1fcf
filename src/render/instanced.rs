//! The instanced path: a scene of meshes placed by instances ([`Scene::instances`]) traced
//! through the library's two-level tree ([`TwoLevelBvh`]: one [`WideBlas`] per mesh, a
//! top-level tree of the chosen builder over the placements).
//!
//! Hits are reported as the flattened scene's: the primitive id is the flat index
//! (placement order, then the mesh's triangle order), and for a mirrored placement
//! (negative determinant) — whose triangles the flattened loader stores with their winding
//! flipped, `[a, c, b]` — the barycentrics are swapped and the geometric normal negated, so
//! that `u`, `v` and the normal are those of the flattened triangle. Shading then reads the
//! mesh's material and per-vertex normals (transformed by the placement's normal matrix and
//! normalised, as the loader does when it flattens) in that vertex order: the same
//! arithmetic as the flattened render, on hits that agree within the two-level tree's
//! rounding bound (`bvh::instance`).

use std::time::Instant;

use glam::{Mat3, Mat4, Vec3};
use rayon::prelude::*;

use super::shade::Surfaces;
use super::stats::InstancingStats;
use super::trace::{any_one_by_one, closest_one_by_one, trace_shading, Job, Queries, Traced};
use super::tree_file;
use super::{BuilderChoice, IntersectKind, Layout, RenderError, RenderSettings};
use crate::bvh::build::{BuildError, BuilderKind};
use crate::bvh::instance::{Instance, TwoLevelBvh, TwoLevelProvenance, WideBlas};
use crate::bvh::traverse::Counter;
use crate::bvh::volume::BvKind;
use crate::bvh::wide::{PacketCounts, WideBuilder, WideBvh, WideParams};
use crate::bvh::TraversalKind;
use crate::geometry::{Hit, Ray};
use crate::scene::{Material, MeshInstances, Scene};

/// Why the instanced path cannot trace with `settings`, or `None` if it can: it traces one
/// kind of tree, boxes in a wide bottom level, ordered and watertight (built, or saved and
/// loaded as a two-level tree file: `--save-bvh`, `--load-bvh`).
pub fn instancing_obstacle(settings: &RenderSettings) -> Option<&'static str> {
    match settings.builder {
        BuilderChoice::BruteForce => return Some("--builder brute uses no tree"),
        BuilderChoice::Bvh(BuilderKind::SceneGraph) => {
            return Some("--builder scene-graph groups the flattened triangles by the file's nodes")
        }
        BuilderChoice::Bvh(_) => {}
    }
    if settings.layout == Layout::Generic {
        Some("--layout generic traces one flat tree (the instanced meshes are wide trees)")
    } else if settings.bv != BvKind::Aabb {
        Some("its trees hold boxes only (--bv aabb)")
    } else if settings.traverse != TraversalKind::Ordered {
        Some("its traversal is ordered (--traverse ordered)")
    } else if settings.intersect != IntersectKind::Watertight {
        Some("its triangle test is the watertight one (--intersect watertight)")
    } else {
        None
    }
}

/// A placement as shading needs it.
struct Placement {
    /// The loader's normal matrix of the placement's transform.
    normal: Mat3,
    /// Whether the flattened loader flipped the winding (negative determinant).
    mirrored: bool,
}

/// The two-level tree over an instanced scene, with what shading needs per placement.
pub(crate) struct InstancedScene<'a> {
    tree: TwoLevelBvh<WideBlas>,
    scene: &'a Scene,
    instances: &'a MeshInstances,
    placements: Vec<Placement>,
}

/// The BLAS of one mesh with the chosen builder: the wide layout's own builders where they
/// exist (as the flattened wide layout builds), else the builder's box tree compiled.
fn build_blas(
    tris: &[crate::geometry::Triangle],
    builder: BuilderKind,
    settings: &RenderSettings,
) -> Result<WideBlas, BuildError> {
    let params = settings.wide_params.with_arity(2);
    let wide = WideParams::fast_build().with_build_params(params);
    let wide = match WideBuilder::from_kind(builder, params.reinsertion_rounds > 0) {
        Some(wb) => WideBvh::new(tris, &wide.with_builder(wb))?,
        None => WideBvh::compile(builder.build(tris, &params)?, tris, &wide)?,
    };
    Ok(WideBlas::from_wide(wide).expect("a tree built over triangles holds only triangles"))
}

/// The placements as the two-level tree takes them.
fn placements_of(instances: &MeshInstances) -> Vec<Instance> {
    instances
        .instances
        .iter()
        .map(|i| Instance {
            blas: i.mesh,
            transform: i.transform,
        })
        .collect()
}

/// The meshes' triangles, mesh by mesh (what a two-level tree file is checked against).
fn mesh_triangles(instances: &MeshInstances) -> Vec<&[crate::geometry::Triangle]> {
    instances.meshes.iter().map(|m| &m.triangles[..]).collect()
}

/// Builds one BLAS per mesh (in parallel, on the caller's pool) and the TLAS over the
/// placements, both with `builder`.
fn build_tree(
    instances: &MeshInstances,
    builder: BuilderKind,
    settings: &RenderSettings,
) -> Result<TwoLevelBvh<WideBlas>, RenderError> {
    let blases = instances
        .meshes
        .par_iter()
        .map(|m| build_blas(&m.triangles, builder, settings))
        .collect::<Result<Vec<_>, _>>()?;
    TwoLevelBvh::build(blases, &placements_of(instances), builder, &settings.params)
        .map_err(|e| RenderError::Instancing(e.to_string()))
}

impl<'a> InstancedScene<'a> {
    /// The scene traced through `tree` (built or loaded over `instances`).
    fn new(scene: &'a Scene, instances: &'a MeshInstances, tree: TwoLevelBvh<WideBlas>) -> Self {
        let placements = instances
            .instances
            .iter()
            .map(|i| {
                let m = Mat4::from(i.transform);
                Placement {
                    normal: crate::scene::normal_matrix(m),
                    mirrored: m.determinant() < 0.0,
                }
            })
            .collect();
        Self {
            tree,
            scene,
            instances,
            placements,
        }
    }

    /// The two-level hit as the flattened scene's (see the module documentation).
    #[inline]
    fn flat_hit(&self, hit: Hit) -> Hit {
        match self.tree.locate(hit.prim) {
            Some((i, _)) if self.placements[i].mirrored => Hit {
                u: hit.v,
                v: hit.u,
                normal: -hit.normal,
                ..hit
            },
            _ => hit,
        }
    }

    /// What the instanced scene measured.
    fn stats(&self) -> InstancingStats {
        InstancingStats {
            instances: self.tree.instance_count(),
            meshes: self.tree.blases().len(),
            unique_triangles: self.tree.unique_len(),
            triangles: self.tree.flat_len(),
            blas_bytes: self.tree.blas_bytes(),
            tlas_bytes: self.tree.tlas_bytes(),
        }
    }
}

impl Queries for InstancedScene<'_> {
    #[inline]
    fn closest_hit<C: Counter>(&self, ray: &Ray, counter: &mut C) -> Option<Hit> {
        self.tree
            .closest_hit_with(ray, counter)
            .map(|h| self.flat_hit(h))
    }
    #[inline]
    fn any_hit<C: Counter>(&self, ray: &Ray, counter: &mut C) -> bool {
        self.tree.any_hit_with(ray, counter)
    }
    const BATCHED: bool = true;
    /// The two-level tree's batch query where nothing is counted (it takes no counter),
    /// else ray by ray with the counter: the same answers either way.
    fn closest_hits<C: Counter>(
        &self,
        rays: &[Ray],
        out: &mut [Option<Hit>],
        counter: &mut C,
        packets: &mut PacketCounts,
    ) {
        if C::ENABLED {
            closest_one_by_one(self, rays, out, counter, packets);
        } else {
            packets.single_rays += rays.len() as u64;
            self.tree.closest_hits(rays, out);
            for o in out.iter_mut() {
                *o = o.map(|h| self.flat_hit(h));
            }
        }
    }
    fn any_hits<C: Counter>(
        &self,
        rays: &[Ray],
        out: &mut [bool],
        counter: &mut C,
        packets: &mut PacketCounts,
    ) {
        if C::ENABLED {
            any_one_by_one(self, rays, out, counter, packets);
        } else {
            packets.single_rays += rays.len() as u64;
            self.tree.any_hits(rays, out);
        }
    }
}

impl Surfaces for InstancedScene<'_> {
    fn material(&self, prim: u32) -> Material {
        self.tree
            .locate(prim)
            .and_then(|(i, local)| {
                let mesh = self.instances.instances[i].mesh as usize;
                let m = *self.instances.meshes[mesh]
                    .material_of
                    .get(local as usize)?;
                self.scene.materials.get(m as usize).copied()
            })
            .unwrap_or_default()
    }

    fn hit_point(&self, ray: &Ray, hit: &Hit) -> (Vec3, Vec3) {
        // Back to the two-level hit (the swap and the negation are exact).
        let two_level = self.flat_hit(*hit);
        self.tree.hit_point(ray, &two_level).unwrap_or_else(|| {
            // No placement has this id (never for a hit the tree returned): the ray's point.
            let p = ray.origin + ray.dir * hit.t;
            let error =
                (ray.origin.abs() + (ray.dir * hit.t).abs()) * crate::geometry::float::gamma(6);
            (p, error)
        })
    }

    fn vertex_normals(&self, prim: u32) -> Option<[Vec3; 3]> {
        let (i, local) = self.tree.locate(prim)?;
        let mesh = self.instances.instances[i].mesh as usize;
        let [a, b, c] = *self.instances.meshes[mesh]
            .vertex_normals
            .as_ref()?
            .get(local as usize)?;
        let p = &self.placements[i];
        let world = |n: Vec3| (p.normal * n).normalize_or_zero();
        let (a, b, c) = (world(a), world(b), world(c));
        Some(if p.mirrored { [a, c, b] } else { [a, b, c] })
    }
}

/// What the instanced path built and traced.
pub(crate) struct InstancedRun {
    pub traced: Traced,
    pub build_seconds: f64,
    pub stats: InstancingStats,
}

/// Builds the two-level tree over `instances` with `builder` (or loads it, `--load-bvh`,
/// checked against the scene's meshes and placements), saves it if asked (`--save-bvh`),
/// and traces `job` through it. `build_seconds` is the build's or the load's time.
pub(crate) fn run(
    job: &Job<'_>,
    instances: &MeshInstances,
    settings: &RenderSettings,
    builder: BuilderKind,
) -> Result<InstancedRun, RenderError> {
    let start = Instant::now();
    let tree = match settings.tree_file.load_path() {
        Some(path) => {
            tree_file::load_two_level(path, &mesh_triangles(instances), &placements_of(instances))?
        }
        None => build_tree(instances, builder, settings)?,
    };
    let build_seconds = start.elapsed().as_secs_f64();
    if let Some(path) = settings.tree_file.save_path() {
        let provenance =
            TwoLevelProvenance::new(&mesh_triangles(instances), &placements_of(instances))
                .built_by(builder, &settings.params)
                .blases_built_by(builder, &settings.wide_params.with_arity(2));
        tree_file::save_two_level(path, &tree, &provenance)?;
    }
    let scene = InstancedScene::new(job.scene, instances, tree);
    let traced = trace_shading(job, &scene, &scene);
    Ok(InstancedRun {
        traced,
        build_seconds,
        stats: scene.stats(),
    })
}
