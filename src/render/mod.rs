//! Rendering: camera rays → BVH traversal → shading → shadow rays → a [`Frame`].
//!
//! [`render`] is the whole pipeline below file loading and above image writing, so tests,
//! benchmarks and the `bvhrender` binary share it:
//!
//! ```
//! use bvhrender::geometry::{Shape, SpherePrim};
//! use bvhrender::render::{render, RenderSettings, NO_HIT};
//! use bvhrender::scene::{Material, Scene};
//! use glam::Vec3;
//!
//! let scene = Scene {
//!     shapes: vec![Shape::Sphere(SpherePrim::new(Vec3::ZERO, 1.0))],
//!     material_of: vec![0],
//!     materials: vec![Material::default()],
//!     ..Scene::default()
//! };
//! let settings = RenderSettings { size: Some((9, 9)), ..RenderSettings::default() };
//! let frame = render(&scene, &settings).unwrap();
//! assert_eq!(frame.pixel(4, 4).prim, 0);
//! assert_eq!(frame.pixel(0, 0).prim, NO_HIT);
//! ```
//!
//! Modules: [`camera`] (the ray convention), [`shade`] (Lambert + shadows), [`output`] (PNG,
//! EXR, cost heatmap) and [`auto`] (the `--bv auto` picker); `dispatch` is the one place where
//! run-time choices become generic instantiations. The statistics of a render are
//! [`RenderStats`] (text and JSON, keys in [`RenderStats::to_json`]).

pub mod auto;
pub mod camera;
// The `bvhrender` binary's flags, steps and error reporting: reached by `src/bin` only, not
// part of the library's API.
#[doc(hidden)]
pub mod cli;
mod dispatch;
mod instanced;
// The measuring harness (ray sample, timing loops, CPU-time clock) that `auto`, the examples
// and the benchmarks share: a tool of the repository, not part of the library's API.
#[doc(hidden)]
pub mod measure;
pub mod output;
pub mod shade;
// The old paths of the statistics (`render::stats::RenderStats`, …) still compile; the names'
// one documented path is the re-export below.
#[doc(hidden)]
pub mod stats;
mod trace;
// Likewise `render::tree_file::TreeFile`.
#[doc(hidden)]
pub mod tree_file;

use std::fmt;
use std::str::FromStr;

use glam::Vec3;

use crate::bvh::build::{BuildError, BuildParams, BuilderKind, Hierarchy, HierarchyNode};
use crate::bvh::names::named_choice;
use crate::bvh::volume::BvKind;
use crate::bvh::{TraversalKind, UnknownName};
use crate::scene::{Scene, SceneHierarchy};
use camera::{CameraError, CameraOrigin, CameraOverride};
pub use instanced::instancing_obstacle;
use shade::Lighting;
pub use stats::{InstancingStats, RayCounts, RenderStats, WideTreeStats};
pub use tree_file::TreeFile;

/// The primitive index of a pixel whose primary ray hit nothing (EXR `id` channel).
pub const NO_HIT: u32 = u32::MAX;

/// How the primitives are searched: a BVH from one of the builders, or no tree at all.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BuilderChoice {
    /// A tree built by this builder.
    Bvh(BuilderKind),
    /// No tree: every ray tests every primitive (the oracle; ignores traversal and BV kind).
    BruteForce,
}

impl BuilderChoice {
    /// The name `--builder` uses for brute force.
    pub const BRUTE_NAME: &'static str = "brute";

    /// Every choice, in the order `--help` lists them: [`BuilderKind::ALL`], then brute force.
    pub fn all() -> impl Iterator<Item = BuilderChoice> {
        BuilderKind::ALL
            .into_iter()
            .map(BuilderChoice::Bvh)
            .chain([BuilderChoice::BruteForce])
    }

    /// The name `--builder` uses.
    pub const fn name(self) -> &'static str {
        match self {
            BuilderChoice::Bvh(kind) => kind.name(),
            BuilderChoice::BruteForce => Self::BRUTE_NAME,
        }
    }
}

impl fmt::Display for BuilderChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for BuilderChoice {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Self::all()
            .find(|c| c.name() == s)
            .ok_or_else(|| UnknownName::new("builder", s, Self::all().map(BuilderChoice::name)))
    }
}

named_choice! {
    /// The ray–primitive test: the speed/accuracy knob of `--intersect`.
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
    pub enum IntersectKind: "intersection test" {
        /// The watertight test of each primitive ([`Primitive::intersect`]): for triangles,
        /// Woop–Benthin–Wald with its double-precision fallback, so a ray through a shared edge
        /// or vertex never slips between the triangles.
        ///
        /// [`Primitive::intersect`]: crate::geometry::Primitive::intersect
        #[default]
        Watertight = "watertight";
        /// Möller–Trumbore for triangles ([`Fast`](crate::geometry::Fast)); other shapes keep
        /// their test. Not watertight: rays aimed at shared edges can miss both triangles.
        Fast = "fast";
    }
}

named_choice! {
    /// How the tree is laid out for tracing: `--layout`.
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
    pub enum Layout: "layout" {
        /// [`Layout::Wide`] where it applies ([`Layout::wide_obstacle`] is `None`), else
        /// [`Layout::Generic`]. Counting never changes the choice.
        #[default]
        Auto = "auto";
        /// The generic tree ([`Bvh`](crate::bvh::Bvh)) of any volume kind and arity, traversed
        /// by the chosen strategy.
        Generic = "generic";
        /// The fast path ([`WideBvh`](crate::bvh::wide::WideBvh)): the chosen builder's box tree
        /// compiled into 8-wide AVX2 nodes (4-wide SSE2 on CPUs without AVX2) with triangles,
        /// spheres and cones pre-arranged in blocks of four per kind, traced nearest child first. Same hits as the generic
        /// path; its counters count child boxes and triangle lanes ([`crate::bvh::wide`]).
        Wide = "wide";
    }
}

impl Layout {
    /// Why the wide layout cannot trace `scene` with `settings`, or `None` if it can.
    pub fn wide_obstacle(scene: &Scene, settings: &RenderSettings) -> Option<&'static str> {
        let _ = scene;
        if settings.builder == BuilderChoice::BruteForce {
            Some("--builder brute uses no tree")
        } else if settings.bv != BvKind::Aabb {
            Some("it holds boxes only (--bv aabb)")
        } else if settings.traverse != TraversalKind::Ordered {
            Some("its traversal is ordered (--traverse ordered)")
        } else {
            None
        }
    }
}

/// Everything about a render that is not the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// The tree builder, or brute force.
    pub builder: BuilderChoice,
    /// The traversal strategy.
    pub traverse: TraversalKind,
    /// The bounding-volume kind of the tree's nodes.
    pub bv: BvKind,
    /// Leaf size, bins, arity and SAH constants of the generic layout.
    pub params: BuildParams,
    /// The same for the wide layout, whose leaf blocks and SIMD node test want other SAH
    /// constants and larger leaves (those of
    /// [`WideParams::fast_build`](crate::bvh::wide::WideParams::fast_build) by default; `--leaf-size`, `--bins`, `--seed`, `--ploc-radius`,
    /// `--sah-leaf-termination` and `--reinsertion` set both).
    pub wide_params: BuildParams,
    /// The ray–primitive test.
    pub intersect: IntersectKind,
    /// The tree's layout for tracing.
    pub layout: Layout,
    /// Worker threads; `None` for one per core.
    pub threads: Option<usize>,
    /// Whether shadow rays are cast.
    pub shadows: bool,
    /// Image size; `None` for the scene's (else [`camera::DEFAULT_SIZE`]).
    pub size: Option<(u32, u32)>,
    /// Camera fields replacing the scene's or the automatic framing's.
    pub camera: CameraOverride,
    /// Whether to count BV and primitive tests (per pixel for the primary ray, in total for
    /// the statistics). The frame and its times always come from a trace compiled without
    /// counting code; on, a second, counted pass over the same rays and the same tree adds
    /// the counters (its time is [`RenderStats::count_seconds`]). It never changes the layout
    /// or tree that is traced.
    pub count: bool,
    /// Whether the wide layout traces in batches — primary rays in 4×4 tiles, shadow rays
    /// per light — as packets where the rays are coherent (on by default; the same image
    /// either way). Other layouts always trace ray by ray.
    pub packets: bool,
    /// Whether the tree is built, built and saved (`--save-bvh`), or loaded (`--load-bvh`)
    /// instead of built; see [`TreeFile`].
    pub tree_file: TreeFile,
}

impl RenderSettings {
    /// The default builder: binned SAH. It builds in about half the full sweep's time and
    /// traces about as fast, so a whole render is fastest with it; the sweep's better trees
    /// pay off only on small scenes, where building costs nothing either way. Figures:
    /// `docs/benchmarks.md`, "Where the defaults come from"; `measure_default_configuration`
    /// in `tests/render.rs` measures it.
    pub const DEFAULT_BUILDER: BuilderKind = BuilderKind::BinnedSah;
    /// The default traversal: ordered (nearer child first). Visiting the nearer child first
    /// shortens the ray before the farther one is tested, so it traces faster than
    /// depth-first order; the priority queue prunes no better on these trees and needs a
    /// heap (figures: `docs/benchmarks.md`, "Where the defaults come from").
    pub const DEFAULT_TRAVERSAL: TraversalKind = TraversalKind::Ordered;
    /// The default bounding volume.
    pub const DEFAULT_BV: BvKind = BvKind::Aabb;
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            builder: BuilderChoice::Bvh(Self::DEFAULT_BUILDER),
            traverse: Self::DEFAULT_TRAVERSAL,
            bv: Self::DEFAULT_BV,
            params: BuildParams::new(),
            wide_params: crate::bvh::wide::WideParams::fast_build().build_params,
            intersect: IntersectKind::Watertight,
            layout: Layout::Auto,
            threads: None,
            shadows: true,
            size: None,
            camera: CameraOverride::default(),
            count: false,
            packets: true,
            tree_file: TreeFile::Build,
        }
    }
}

/// What the primary ray of one pixel found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pixel {
    /// Linear RGB colour.
    pub color: Vec3,
    /// Hit distance along the unit primary ray; `+∞` on a miss.
    pub depth: f32,
    /// Index of the primitive hit, or [`NO_HIT`].
    pub prim: u32,
    /// Unit geometric normal as the primitive reports it (not flipped); zero on a miss.
    pub normal: Vec3,
    /// BV tests of the primary ray (0 when not counting).
    pub bv_tests: u32,
    /// Primitive tests of the primary ray (0 when not counting).
    pub prim_tests: u32,
}

impl Pixel {
    /// A pixel whose ray hit nothing, showing `background`.
    pub fn miss(background: Vec3) -> Self {
        Self {
            color: background,
            depth: f32::INFINITY,
            prim: NO_HIT,
            normal: Vec3::ZERO,
            bv_tests: 0,
            prim_tests: 0,
        }
    }

    /// The traversal cost of the primary ray: BV tests plus primitive tests.
    pub fn cost(&self) -> u64 {
        u64::from(self.bv_tests) + u64::from(self.prim_tests)
    }
}

/// A rendered image with its per-pixel channels and statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major pixels, top row first.
    pub pixels: Vec<Pixel>,
    /// What the render measured.
    pub stats: RenderStats,
}

impl Frame {
    /// The pixel at `(x, y)`, x right and y down from 0.
    pub fn pixel(&self, x: u32, y: u32) -> &Pixel {
        &self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// True when the per-pixel counters were recorded.
    pub fn has_counts(&self) -> bool {
        self.stats.counts.is_some()
    }
}

/// Why a render failed.
#[derive(Clone, Debug, PartialEq)]
pub enum RenderError {
    /// The scene has no primitives.
    EmptyScene,
    /// The camera cannot make rays.
    Camera {
        /// Which camera it was.
        origin: CameraOrigin,
        /// What is wrong with it.
        error: CameraError,
    },
    /// The tree could not be built.
    Build(BuildError),
    /// The worker threads could not be started.
    Threads(String),
    /// `--layout wide` was asked for where it does not apply.
    WideLayout(&'static str),
    /// The scene is instanced ([`Scene::instances`]) and the settings ask for what the
    /// two-level tree cannot serve ([`instancing_obstacle`]), or the two-level tree could not
    /// be built: what is wrong.
    Instancing(String),
    /// A tree file could not be loaded or saved ([`TreeFile`]).
    TreeFile {
        /// The flag that named it.
        flag: &'static str,
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong (for a load, the [`LoadError`](crate::bvh::io::LoadError)'s message).
        message: String,
    },
}

impl fmt::Display for RenderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RenderError::EmptyScene => f.write_str("the scene has no primitives to render"),
            RenderError::Camera { origin, error } => write!(f, "{origin}: {error}"),
            RenderError::Build(e) => write!(f, "cannot build the BVH: {e}"),
            RenderError::Threads(e) => write!(f, "cannot start the worker threads: {e}"),
            RenderError::WideLayout(why) => {
                write!(
                    f,
                    "--layout wide cannot trace this: {why}; use --layout auto or generic"
                )
            }
            RenderError::Instancing(why) => write!(f, "instancing: {why}"),
            RenderError::TreeFile {
                flag,
                path,
                message,
            } => write!(f, "{flag} {}: {message}", path.display()),
        }
    }
}

impl std::error::Error for RenderError {}

impl From<BuildError> for RenderError {
    fn from(e: BuildError) -> Self {
        RenderError::Build(e)
    }
}

/// Told how far a render has got, from any thread (a progress bar, say): the stage it is in
/// (loading, building), then each traced row.
pub trait Progress: Sync {
    /// A stage of unknown length starts, named for a person to read (`"building"`); it lasts
    /// until the next stage or [`Progress::start`].
    fn stage(&self, name: &str) {
        let _ = name;
    }
    /// Tracing starts: `rows` rows will be reported.
    fn start(&self, rows: u32) {
        let _ = rows;
    }
    /// One more row is done.
    fn row_done(&self) {}
}

/// Reports nothing.
impl Progress for () {}

/// Renders `scene` with `settings`.
pub fn render(scene: &Scene, settings: &RenderSettings) -> Result<Frame, RenderError> {
    render_with_progress(scene, settings, &())
}

/// Renders `scene` with `settings`, telling `progress` about each finished row.
///
/// Rows are traced in parallel on a pool of `settings.threads` threads (the BVH is built on
/// the same pool); every pixel is computed on its own, so the frame is bit-identical for any
/// thread count.
pub fn render_with_progress(
    scene: &Scene,
    settings: &RenderSettings,
    progress: &dyn Progress,
) -> Result<Frame, RenderError> {
    if scene.primitive_count() == 0 {
        return Err(RenderError::EmptyScene);
    }
    let camera = camera::resolve(scene, &settings.camera, settings.size)
        .map_err(|(origin, error)| RenderError::Camera { origin, error })?;
    let lighting = Lighting::for_scene(scene, &camera, settings.shadows);
    let layout = resolve_layout(scene, settings)?;
    let count = settings.count;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads.unwrap_or(0))
        .build()
        .map_err(|e| RenderError::Threads(e.to_string()))?;
    let job = trace::Job {
        scene,
        camera: &camera,
        lighting: &lighting,
        count,
        packets: settings.packets,
        progress,
    };
    progress.stage("building the tree");
    let run = pool.install(|| dispatch::run(&job, settings, layout))?;
    let stats = RenderStats {
        builder: settings.builder,
        traverse: settings.traverse,
        bv: settings.bv,
        params: match layout {
            Layout::Wide => settings.wide_params,
            _ => settings.params,
        },
        layout,
        intersect: settings.intersect,
        hierarchy_groups: run.hierarchy_groups,
        threads: pool.current_num_threads(),
        width: camera.width(),
        height: camera.height(),
        primitives: scene.primitive_count(),
        shadows: settings.shadows,
        build_seconds: run.build_seconds,
        trace_seconds: run.traced.seconds,
        count_seconds: run.traced.count_seconds,
        primary_rays: run.traced.totals.primary_rays,
        shadow_rays: run.traced.totals.shadow_rays,
        counts: count.then_some(run.traced.totals.counts),
        packets: (count && run.traced.totals.packets.iter().any(|p| p.packets > 0))
            .then_some(run.traced.totals.packets),
        tree: run.tree,
        wide_tree: run.wide_tree,
        instancing: run.instancing,
        auto_seconds: None,
    };
    Ok(Frame {
        width: camera.width(),
        height: camera.height(),
        pixels: run.traced.pixels,
        stats,
    })
}

/// The layout `settings` ask for, with [`Layout::Auto`] made concrete. An instanced scene
/// traces wide bottom-level trees (and fails here, naming the conflict, on settings the
/// two-level tree cannot serve).
fn resolve_layout(scene: &Scene, settings: &RenderSettings) -> Result<Layout, RenderError> {
    if scene.instances.is_some() {
        return match instancing_obstacle(settings) {
            Some(why) => Err(RenderError::Instancing(format!(
                "the scene is instanced, and {why}; load it flattened (--instancing off)"
            ))),
            None => Ok(Layout::Wide),
        };
    }
    let obstacle = Layout::wide_obstacle(scene, settings);
    match (settings.layout, obstacle) {
        (Layout::Wide, Some(why)) => Err(RenderError::WideLayout(why)),
        (Layout::Wide, None) => Ok(Layout::Wide),
        (Layout::Auto, None) => Ok(Layout::Wide),
        _ => Ok(Layout::Generic),
    }
}

/// The scene's own grouping as the scene-graph builder's input: where the renderer calls the
/// builder, the file's groups become [`Hierarchy`] nodes one for one.
impl From<&SceneHierarchy> for Hierarchy {
    fn from(scene: &SceneHierarchy) -> Self {
        Hierarchy {
            nodes: scene
                .nodes
                .iter()
                .map(|n| HierarchyNode {
                    children: n.children.clone(),
                    prims: n.prims.clone(),
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builder_names_round_trip_and_include_brute() {
        let names: Vec<_> = BuilderChoice::all().map(|c| c.to_string()).collect();
        assert_eq!(names.last().map(String::as_str), Some("brute"));
        assert_eq!(names.len(), BuilderKind::ALL.len() + 1);
        for c in BuilderChoice::all() {
            assert_eq!(c.name().parse::<BuilderChoice>(), Ok(c));
        }
        assert!("octree"
            .parse::<BuilderChoice>()
            .unwrap_err()
            .to_string()
            .contains("brute"));
    }
}
