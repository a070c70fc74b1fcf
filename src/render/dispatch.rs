//! The one place where the run-time choices of `--builder`, `--bv`, `--traverse`,
//! `--intersect` and `--layout` become concrete generic instantiations (and where an
//! instanced scene takes the two-level tree, `instanced`).
//!
//! Each `match` arm names a type; everything below it is monomorphised for that type, so no
//! trait object sits in a traversal. Adding a bounding-volume kind is one line of its table
//! (`bvh::volume`, whose `with_bv_kind!` this uses), a traversal one arm here (the compiler points
//! at the `match` when a variant is added to `BvKind` or [`TraversalKind`]); a new builder needs nothing here, since [`BuilderKind::build`] already
//! dispatches on it.
//!
//! [`BuilderKind::build`]: crate::bvh::build::BuilderKind::build

use std::time::Instant;

use super::instanced;
use super::stats::{InstancingStats, WideTreeStats};
use super::trace::{trace, Job, Traced, TreeQueries};
use super::tree_file;
use super::{BuilderChoice, IntersectKind, Layout, RenderError, RenderSettings};
use crate::bvh::build::{
    build_from_hierarchy, collapse, BuildError, BuildParams, BuilderKind, Hierarchy,
};
use crate::bvh::io::StoredVolume;
use crate::bvh::traverse::{BruteForce, Dfs, Ordered, PriorityQueue, Traversal};
use crate::bvh::volume::{Aabb, BoundingVolume};
use crate::bvh::wide::{LeafTest, WideBuilder, WideBvh, WideParams};
use crate::bvh::{Bvh, TraversalKind, TreeStats};
use crate::geometry::{Fast, Shape};
use crate::scene::Scene;

/// A traced frame and what building its tree cost.
pub(crate) struct Run {
    pub traced: Traced,
    pub build_seconds: f64,
    pub tree: Option<TreeStats>,
    pub wide_tree: Option<WideTreeStats>,
    pub hierarchy_groups: Option<usize>,
    pub instancing: Option<InstancingStats>,
}

impl Run {
    fn new(traced: Traced, build_seconds: f64) -> Self {
        Self {
            traced,
            build_seconds,
            tree: None,
            wide_tree: None,
            hierarchy_groups: None,
            instancing: None,
        }
    }
}

/// Builds what `settings` ask for in `layout` (already resolved: generic or wide) and traces
/// `job` through it.
pub(crate) fn run(
    job: &Job<'_>,
    settings: &RenderSettings,
    layout: Layout,
) -> Result<Run, RenderError> {
    let builder = match settings.builder {
        // Brute force ignores the tree it is handed; an empty one of any kind will do.
        BuilderChoice::BruteForce => {
            let traced = trace_tree::<Aabb, BruteForce>(job, &Bvh::empty(), settings.intersect);
            return Ok(Run::new(traced, 0.0));
        }
        BuilderChoice::Bvh(builder) => builder,
    };
    if let Some(instances) = &job.scene.instances {
        // `render` has checked `instancing_obstacle`: the two-level tree serves the settings.
        let run = instanced::run(job, instances, settings, builder)?;
        return Ok(Run {
            instancing: Some(run.stats),
            ..Run::new(run.traced, run.build_seconds)
        });
    }
    if layout == Layout::Wide {
        return with_wide(job, settings, builder);
    }
    macro_rules! with {
        ($v:ty) => {
            with_volume::<$v>(job, settings, builder)
        };
    }
    crate::with_bv_kind!(settings.bv, with)
}

/// Builds (or loads) a tree of volume kind `V`, then traces with the chosen traversal.
fn with_volume<V: BoundingVolume + StoredVolume>(
    job: &Job<'_>,
    settings: &RenderSettings,
    builder: BuilderKind,
) -> Result<Run, RenderError> {
    let shapes = &job.scene.shapes;
    let start = Instant::now();
    let bvh = match settings.tree_file.load_path() {
        Some(path) => tree_file::load_bvh::<V>(path, shapes)?,
        None => build_tree::<V, _>(job.scene, shapes, builder, &settings.params)?,
    };
    let build_seconds = start.elapsed().as_secs_f64();
    if let Some(path) = settings.tree_file.save_path() {
        tree_file::save_bvh(path, &bvh, shapes, builder, &settings.params)?;
    }
    let traced = match settings.traverse {
        TraversalKind::Dfs => trace_tree::<V, Dfs>(job, &bvh, settings.intersect),
        TraversalKind::Ordered => trace_tree::<V, Ordered>(job, &bvh, settings.intersect),
        TraversalKind::PriorityQueue => {
            trace_tree::<V, PriorityQueue>(job, &bvh, settings.intersect)
        }
    };
    Ok(Run {
        tree: Some(bvh.stats(&settings.params)),
        hierarchy_groups: hierarchy_groups(job.scene, builder),
        ..Run::new(traced, build_seconds)
    })
}

/// Traces through a generic tree with the chosen primitive test.
fn trace_tree<V: BoundingVolume, T: Traversal>(
    job: &Job<'_>,
    bvh: &Bvh<V>,
    intersect: IntersectKind,
) -> Traced {
    let shapes = &job.scene.shapes;
    match intersect {
        IntersectKind::Watertight => trace(job, &TreeQueries::<V, T, Shape>::new(bvh, shapes)),
        IntersectKind::Fast => {
            let fast = Fast::slice(shapes);
            trace(job, &TreeQueries::<V, T, Fast<Shape>>::new(bvh, fast))
        }
    }
}

/// Builds (or loads, `--load-bvh`) the wide layout and traces through it; saves it if asked
/// (`--save-bvh`).
fn with_wide(
    job: &Job<'_>,
    settings: &RenderSettings,
    builder: BuilderKind,
) -> Result<Run, RenderError> {
    let params = settings.wide_params.with_arity(2);
    let shapes = &job.scene.shapes;
    let start = Instant::now();
    let wide = match settings.tree_file.load_path() {
        Some(path) => tree_file::load_wide(path, shapes)?,
        None => build_wide(job, builder, &params)?,
    };
    // The blocks serve either leaf test: a loaded tree runs the one asked for.
    let wide = wide.with_leaf_test(match settings.intersect {
        IntersectKind::Watertight => LeafTest::Watertight,
        IntersectKind::Fast => LeafTest::Fast,
    });
    let build_seconds = start.elapsed().as_secs_f64();
    if let Some(path) = settings.tree_file.save_path() {
        tree_file::save_wide(path, &wide, shapes, builder, &params)?;
    }
    let traced = trace(job, &wide);
    Ok(Run {
        wide_tree: Some(WideTreeStats {
            arity: wide.arity(),
            nodes: wide.node_count(),
            max_depth: wide.depth(),
            sah_cost: wide.sah_cost(&params),
            bytes: wide.memory_bytes(),
            triangle_bytes: wide.triangle_bytes(),
            arena_bytes: wide.arena_bytes(),
        }),
        hierarchy_groups: hierarchy_groups(job.scene, builder),
        ..Run::new(traced, build_seconds)
    })
}

/// Builds the wide layout over the scene's shapes, any mix of kinds
/// ([`WideBvh::new`] over [`Shape`](crate::geometry::Shape)s, mixed leaves). The binned and
/// full-sweep SAH builders are the wide layout's own ([`WideBuilder`]; with reinsertion
/// rounds the full sweep is [`WideBuilder::Quality`], and the binned SAH goes the generic
/// way, whose builder reinserts); any other builder's binary box tree is compiled into it.
fn build_wide(
    job: &Job<'_>,
    builder: BuilderKind,
    params: &BuildParams,
) -> Result<WideBvh, RenderError> {
    let params = *params;
    let reinserting = params.reinsertion_rounds > 0;
    // Built from the scene's shapes themselves, whatever their kinds: a leaf of triangles
    // only is laid out as over a slice of triangles (so a mesh gets the same tree as from its
    // triangles), and no copy of the triangles is made (`docs/benchmarks.md`, "Large
    // meshes"). The binary tree of a compiled builder is consumed by the compile: it is not
    // kept through the trace.
    let shapes = &job.scene.shapes;
    let wide = WideParams::fast_build().with_build_params(params);
    let wide = match WideBuilder::from_kind(builder, reinserting) {
        Some(wb) => WideBvh::new(shapes, &wide.with_builder(wb))?,
        None => {
            let bvh = build_tree(job.scene, shapes, builder, &params)?;
            WideBvh::compile(bvh, shapes, &wide)?
        }
    };
    Ok(wide)
}

/// The number of groups of the scene's own hierarchy that `builder` uses, if it uses one.
fn hierarchy_groups(scene: &Scene, builder: BuilderKind) -> Option<usize> {
    match (&scene.hierarchy, builder) {
        (Some(h), BuilderKind::SceneGraph) => Some(h.nodes.len()),
        _ => None,
    }
}

/// Builds the tree of `prims` (the scene's shapes, or their triangles) with `builder`. The
/// scene-graph builder takes the file's own grouping ([`Scene::hierarchy`]: glTF nodes, OBJ
/// groups) when it has one; without one (NFF) it is [`BuilderKind::build`]'s flat fallback,
/// the binned SAH's tree.
fn build_tree<V: BoundingVolume, P: crate::geometry::Primitive>(
    scene: &Scene,
    prims: &[P],
    builder: BuilderKind,
    params: &BuildParams,
) -> Result<Bvh<V>, BuildError> {
    match (&scene.hierarchy, builder) {
        (Some(hierarchy), BuilderKind::SceneGraph) => {
            let binary = build_from_hierarchy(prims, &Hierarchy::from(hierarchy), params)?;
            Ok(collapse(binary, params.arity))
        }
        _ => builder.build(prims, params),
    }
}
