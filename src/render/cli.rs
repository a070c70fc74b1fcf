//! The `bvhrender` command line: flags, the steps of one run, and error reporting.
//!
//! Every failure prints one line `bvhrender: error: ...` to stderr and exits with 2 for a
//! usage error (bad flag values, an output extension that is neither `.png` nor `.exr`) or 1
//! for anything else (unreadable or malformed scene, unwritable output, degenerate camera).

mod outputs;
mod tree_flags;
mod values;

use std::ffi::OsString;
use std::fmt;
use std::io;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::builder::TypedValueParser;
use clap::{Parser, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::auto::{self, AutoAxes, AutoChoice};
use super::camera;
use super::camera::{parse_size, CameraOverride};
use super::output::{self, ImageFormat, OutputError};
use super::{
    render_with_progress, BuilderChoice, Frame, IntersectKind, Layout, Progress, RenderError,
    RenderSettings,
};
use crate::bvh::build::BuildParams;
use crate::bvh::volume::BvKind;
use crate::bvh::wide;
use crate::bvh::TraversalKind;
use crate::scene;
use outputs::Outputs;
pub use tree_flags::TreeFileArgs;
pub use values::OrAuto;
use values::{builder_parser, bv_parser, intersect_parser, layout_parser, traversal_parser};

/// The image written when `--out` is not given — only if no file of that name exists.
pub const DEFAULT_OUT: &str = "bvhrender.png";

const ABOUT: &str = "Renders a scene (NFF, OBJ, glTF) with primary and shadow rays through a BVH, \
                     and measures the BVH.";

const LONG_ABOUT: &str = "\
Renders a scene (.nff, .obj, .gltf, .glb) with primary rays, one shadow ray per light and \
Lambert shading, through a bounding-volume hierarchy built and traversed as the flags say, and \
reports what the BVH cost.

Camera convention (all formats): with w = normalize(at − from), u = normalize(w × up), \
v = u × w and s = tan(fov/2) / ((H−1)/2), pixel (x, y) — x right, y down, from 0 — gets the \
ray from `from` along normalize(w + (x − (W−1)/2)·s·u + ((H−1)/2 − y)·s·v). The field of view \
spans the centres of the top and bottom pixel rows, as in NFF; glTF's yfov (image edges) is \
converted. The camera is the scene's (NFF `v`, a glTF camera), else an automatic framing: \
looking at the centre of the scene's bounding box from the +z side, up = +y, fov 45°, at the \
distance where the box's bounding sphere fits the image. --camera replaces single fields.

Lights are the scene's; a scene without lights gets a white directional light from over the \
camera's left shoulder. Ambient light is 0.1 of each material's colour.";

const AFTER_LONG_HELP: &str = "\
Defaults: --builder binned --traverse ordered --bv aabb, the fastest AABB configuration \
measured on the scanned meshes: binned SAH builds in about half the time of the full sweep and \
traces as fast; ordered traversal traces faster than dfs and as fast as pqueue \
(docs/benchmarks.md). --builder brute uses no tree (every ray tests every primitive) and ignores \
--traverse and --bv. On any scene these defaults trace through the wide layout (--layout \
auto), with or without --stats: counters never change the tree that is traced. --builder scene-graph takes the file's own grouping: the \
glTF node tree, or OBJ's o/g groups; NFF has none, and it then builds the binned SAH's tree.

Instancing (--instancing auto, the default, or on): a glTF mesh placed by several nodes is \
stored once; each mesh gets a wide tree (the bottom level, built by --builder) and a tree of \
--builder over the instances' world boxes (the top level) places them, so memory follows the \
unique geometry. Rays are carried into each instance by its inverse transform. Ids (the EXR id \
channel), materials, shading normals and ties are the flattened scene's: id = placement order, \
then the mesh's triangle order. Hits agree with the flattened render except within the \
transform's rounding bound (bvh::instance). Counters count the top level's boxes and each \
mesh tree's tests. The flags the two-level tree cannot serve are listed under --instancing: \
auto then flattens, on refuses them.

--stats-json keys: scene, builder, traverse, bv, leaf_size, bins, arity, threads, width, \
height, primitives, shadows, layout, intersect, hierarchy_groups, auto_seconds, build_seconds, trace_seconds (primary + shadow ray casting and \
shading, without loading, building or writing), primary_rays, shadow_rays, rays_per_second, \
bv_tests_per_ray (n), bv_hits_per_ray (m), prim_tests_per_ray, nodes_visited_per_ray (over all \
rays; the same with primary_ and shadow_ prefixes for each kind), primary_rays_per_packet, \
primary_packet_fraction, primary_leaf_lanes_active (the same with shadow_; wide layout with \
--packets on), nodes, leaves, max_depth, \
mean_leaf_depth, max_leaf_size, mean_leaf_size, sah_cost, bvh_bytes, triangle_bytes, arena_bytes, wide_arity (tree \
keys are null for brute force and for an instanced scene), instances (mesh instances placed), \
meshes, unique_triangles (each mesh once), triangles (placed in the world, = primitives), \
blas_bytes (the bottom level: every mesh tree once), tlas_bytes (the top level and the \
per-instance data) (these null for a flattened scene). Times are always those of an uncounted trace; when counters \
are wanted (--stats, --stats-json, .exr, --aov cost) a second, counted pass over the same \
rays and tree gives them. In the wide layout a node holds 4 or 8 child boxes: n counts the \
child boxes tested (occupied slots of each node tested), m the child boxes hit, prim tests \
the triangle lanes tested.

Exit status: 0 on success, 2 for a usage error, 1 for any other error.";

/// What `--aov` can add next to the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Aov {
    /// A heatmap PNG of each pixel's primary-ray traversal cost (BV tests + primitive tests),
    /// viridis colour map, linear from 0 to --cost-max (default: the image's maximum).
    Cost,
}

/// `--instancing`: how a glTF file's repeated meshes are kept ([`scene::Instancing`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum InstancingFlag {
    /// Instance every mesh that two or more nodes place, where the other flags allow the
    /// two-level tree; else flatten.
    Auto,
    /// Instance every mesh; refuse flags the two-level tree cannot serve.
    On,
    /// Flatten every placement into world-space triangles.
    Off,
}

/// On or off.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    /// Enabled.
    On,
    /// Disabled.
    Off,
}

/// The flags of `bvhrender`.
#[derive(Debug, Parser)]
#[command(name = "bvhrender", version, about = ABOUT, long_about = LONG_ABOUT,
          after_long_help = AFTER_LONG_HELP)]
pub struct Args {
    /// The scene file: .nff, .obj, .gltf or .glb.
    #[arg(value_name = "SCENE")]
    pub scene: PathBuf,

    /// The BVH builder; `brute` builds no tree and tests every primitive; `auto` picks the
    /// builder whose build plus predicted trace time is least (the cost model T = n·B + p·l on
    /// a sample of the camera's rays; --stats prints every candidate).
    #[arg(long, value_name = "NAME", value_parser = builder_parser(),
          default_value = RenderSettings::DEFAULT_BUILDER.name())]
    pub builder: OrAuto<BuilderChoice>,

    /// The traversal strategy: depth-first, ordered (nearer child first) or priority queue.
    #[arg(long, value_name = "NAME", value_parser = traversal_parser(),
          default_value = RenderSettings::DEFAULT_TRAVERSAL.name())]
    pub traverse: TraversalKind,

    /// The bounding-volume kind of the tree's nodes (`kdop6` = `aabb`; an intersection
    /// `a,b` in either order); `auto` picks the kind as --builder auto picks the builder.
    #[arg(long, value_name = "KIND", value_parser = bv_parser(),
          default_value = RenderSettings::DEFAULT_BV.name())]
    pub bv: OrAuto<BvKind>,

    /// The largest number of primitives in a leaf [default: 4; 16 in the wide layout, whose
    /// leaves are blocks of four triangles].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub leaf_size: Option<u32>,

    /// The SAH as a stopping criterion: `on`, a node of at most --leaf-size primitives
    /// becomes a leaf only where the SAH prices a leaf no higher than its best split; `off`,
    /// the leaf size alone decides.
    #[arg(long, value_name = "SWITCH", value_enum, default_value_t = Switch::On)]
    pub sah_leaf_termination: Switch,

    /// The search radius of --builder ploc, in Morton order: larger finds better pairs to
    /// merge and builds slower.
    #[arg(long, value_name = "N", default_value_t = BuildParams::new().ploc_radius as u32,
          value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub ploc_radius: u32,

    /// Rounds of reinsertion after the build (0: off; 32 takes most of the gain): moves
    /// subtrees to where they lower the SAH, for a lower cost per ray (most on architecture,
    /// where top-down splits serve long thin triangles badly) at several times the full-sweep
    /// build's time (figures: docs/benchmarks-history.md). The top-down and clustering
    /// builders take it; in the wide layout `--builder sah` then builds its high-quality tree.
    #[arg(long, value_name = "N", default_value_t = 0,
          value_parser = clap::value_parser!(u32).range(0..=10_000))]
    pub reinsertion: u32,

    /// Bins per axis of the binned SAH builder.
    #[arg(long, value_name = "N", default_value_t = BuildParams::new().bins as u32,
          value_parser = clap::value_parser!(u32).range(2..=4096))]
    pub bins: u32,

    /// Children per inner node: 2, or 4 / 8 by collapsing the binary tree where the SAH
    /// gains most (Goldsmith–Salmon insertion caps its n-ary nodes at N when N > 2).
    #[arg(long, value_name = "N", default_value_t = 2,
          value_parser = clap::builder::PossibleValuesParser::new(["2", "4", "8"])
              .map(|s| s.parse::<u32>().unwrap_or(2)))]
    pub arity: u32,

    /// The ray–triangle test: `watertight` (Woop–Benthin–Wald, no ray slips through a shared
    /// edge) or `fast` (Möller–Trumbore: no per-ray shear, but rays through shared edges and
    /// vertices can miss both triangles).
    #[arg(long, value_name = "TEST", value_parser = intersect_parser(),
          default_value = IntersectKind::Watertight.name())]
    pub intersect: IntersectKind,

    /// The tree's layout for tracing: `wide` compiles the box tree into 8-wide AVX2 (4-wide
    /// SSE2 without AVX2) SIMD nodes over blocks of four triangles, spheres or cones (any scene; --bv aabb, --traverse ordered,
    /// --intersect watertight; its width is the CPU's, whatever --arity says); `generic` is the tree
    /// of any volume kind and traversal; `auto` takes `wide` where it applies. Both count
    /// (--stats, --stats-json, .exr, --aov cost) without changing the tree traced.
    #[arg(long, value_name = "NAME", value_parser = layout_parser(),
          default_value = Layout::Auto.name())]
    pub layout: Layout,

    /// Seed of the shuffle of `--builder insertion-shuffled`.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub seed: u64,

    /// Worker threads for building and tracing [default: one per core].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub threads: Option<u32>,

    /// Whether shadow rays are cast.
    #[arg(long, value_name = "SWITCH", value_enum, default_value_t = Switch::On)]
    pub shadows: Switch,

    /// Whether the wide layout traces primary rays in 4×4 tiles and shadow rays per light as
    /// packets (coherent rays together; the same image either way).
    #[arg(long, value_name = "SWITCH", value_enum, default_value_t = Switch::On)]
    pub packets: Switch,

    /// Image size, e.g. 640x480 [default: the scene's, else 512x512].
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,

    /// Camera fields replacing the scene's or the automatic camera's, in one argument:
    /// "from=X,Y,Z at=X,Y,Z up=X,Y,Z fov=DEG" (any subset, any order).
    #[arg(long, value_name = "FIELDS", allow_hyphen_values = true,
          value_parser = |s: &str| s.parse::<CameraOverride>(),
          long_help = "Camera fields replacing the scene's or the automatic camera's, in one \
                       argument: \"from=X,Y,Z at=X,Y,Z up=X,Y,Z fov=DEG\" (any subset, any \
                       order). `fov` is the vertical angle between the centres of the top and \
                       bottom pixel rows, in degrees, strictly between 0 and 180. See the \
                       camera convention above.")]
    pub camera: Option<CameraOverride>,

    /// The image to write, .png (8-bit sRGB) or .exr (linear colour plus Z, id, N.X/N.Y/N.Z,
    /// bv_tests, prim_tests channels). Replaced if it exists. [default: bvhrender.png, only
    /// if no such file exists]
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,

    /// Also write an extra image: `cost` is a heatmap of each pixel's primary-ray traversal
    /// cost, written to --aov-out or next to the image as STEM.cost.png (never replacing an
    /// existing file there).
    #[arg(long, value_name = "KIND", value_enum)]
    pub aov: Option<Aov>,

    /// Where to write the --aov image (.png); replaced if it exists.
    #[arg(long, value_name = "FILE", requires = "aov")]
    pub aov_out: Option<PathBuf>,

    /// The cost shown at the top of the heatmap's colour map, to compare renders on one
    /// scale [default: the image's largest cost].
    #[arg(long, value_name = "N", requires = "aov",
          value_parser = clap::value_parser!(u64).range(1..))]
    pub cost_max: Option<u64>,

    /// Print build and trace times, rays per second, per-ray counters and tree metrics.
    #[arg(long)]
    pub stats: bool,

    /// Write the statistics as JSON to FILE (keys below, in --help); replaced if it exists.
    #[arg(long, value_name = "FILE")]
    pub stats_json: Option<PathBuf>,

    /// glTF meshes placed by several nodes: `auto` keeps each such mesh once under its own
    /// tree and traces a two-level tree over the placements (the rest flattened) where the
    /// flags allow it, else flattens; `on` does so for every mesh and refuses the flags it
    /// cannot serve (--builder brute, scene-graph or auto, --bv auto or other than aabb,
    /// --traverse other than ordered, --intersect fast, --layout generic, --save-bvh,
    /// --load-bvh); `off` flattens every placement into world-space triangles. OBJ and NFF
    /// are always flattened. Ids, materials and normals are the flattened scene's.
    #[arg(long, value_name = "MODE", value_enum, default_value_t = InstancingFlag::Auto)]
    pub instancing: InstancingFlag,

    /// The tree file flags, --save-bvh and --load-bvh.
    #[command(flatten)]
    pub tree_file: TreeFileArgs,
}

/// A failed run: the one-line message and whether it was a usage error.
#[derive(Debug)]
pub struct CliError {
    /// What went wrong, naming the file or flag.
    pub message: String,
    /// A bad flag value rather than a failure of the run (exit status 2, not 1).
    pub usage: bool,
}

impl CliError {
    fn usage(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
            usage: true,
        }
    }

    fn failure(message: impl fmt::Display) -> Self {
        Self {
            message: message.to_string(),
            usage: false,
        }
    }

    /// 2 for usage errors, 1 otherwise.
    pub fn exit_code(&self) -> ExitCode {
        ExitCode::from(if self.usage { 2 } else { 1 })
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl From<OutputError> for CliError {
    fn from(e: OutputError) -> Self {
        match e {
            OutputError::UnsupportedExtension(_) => CliError::usage(e.to_string()),
            OutputError::Exists(ref p) => CliError::failure(format!(
                "{} already exists and was not named as an output; not overwriting it \
                 (name it with --out or --aov-out to replace it)",
                p.display()
            )),
            OutputError::Io { .. } => CliError::failure(e),
        }
    }
}

/// A progress bar on stderr, hidden when stderr is not a terminal.
struct Bar(ProgressBar);

impl Bar {
    fn new() -> Self {
        Self(ProgressBar::with_draw_target(
            None,
            ProgressDrawTarget::stderr(),
        ))
    }
}

impl Progress for Bar {
    /// A spinner with the stage's name and the time since the run began (loading and
    /// building a large mesh take seconds before the first row).
    fn stage(&self, name: &str) {
        if let Ok(style) = ProgressStyle::with_template("{elapsed_precise} {spinner} {msg}") {
            self.0.set_style(style);
        }
        self.0.set_message(name.to_string());
        self.0
            .enable_steady_tick(std::time::Duration::from_millis(100));
    }
    fn start(&self, rows: u32) {
        self.0.disable_steady_tick();
        if let Ok(style) = ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} rows, {eta} left",
        ) {
            self.0.set_style(style.progress_chars("=> "));
        }
        self.0.set_message("");
        self.0.set_length(rows.into());
        self.0.reset();
    }
    fn row_done(&self) {
        self.0.inc(1);
    }
}

/// `base` with the flags that set both layouts' parameters.
fn with_flags(base: BuildParams, args: &Args) -> BuildParams {
    let leaf_size = args.leaf_size.map_or(base.max_leaf_size, |n| n as usize);
    base.with_max_leaf_size(leaf_size)
        .with_bins(args.bins as usize)
        .with_seed(args.seed)
        .with_sah_leaf_termination(args.sah_leaf_termination == Switch::On)
        .with_ploc_radius(args.ploc_radius as usize)
        .with_reinsertion_rounds(args.reinsertion)
}

/// `--reinsertion` with a builder that ignores it is a mistake worth naming.
fn check_reinsertion(args: &Args) -> Result<(), CliError> {
    let builder = match &args.builder {
        _ if args.reinsertion == 0 => return Ok(()),
        // The cost model's pick takes the rounds or, an insertion builder, ignores them.
        OrAuto::Auto => return Ok(()),
        OrAuto::Given(BuilderChoice::Bvh(b)) if b.takes_reinsertion() => return Ok(()),
        OrAuto::Given(BuilderChoice::Bvh(b)) => b.name(),
        OrAuto::Given(BuilderChoice::BruteForce) => BuilderChoice::BRUTE_NAME,
    };
    Err(CliError::usage(format!(
        "--reinsertion {}: --builder {builder} builds no binary tree to reinsert into; use a \
         top-down or clustering builder (sah, binned, pca, median, median-cyclic, bottom-up, \
         ploc) or --reinsertion 0",
        args.reinsertion
    )))
}

/// The settings of `args`, with the defaults where a flag says `auto` ([`choose_auto`]
/// replaces them).
fn settings_of(args: &Args, count: bool) -> RenderSettings {
    RenderSettings {
        builder: args
            .builder
            .given_or(BuilderChoice::Bvh(RenderSettings::DEFAULT_BUILDER)),
        traverse: args.traverse,
        bv: args.bv.given_or(RenderSettings::DEFAULT_BV),
        params: with_flags(BuildParams::new(), args).with_arity(args.arity as usize),
        wide_params: with_flags(wide::WideParams::fast_build().build_params, args),
        intersect: args.intersect,
        layout: args.layout,
        threads: args.threads.map(|n| n as usize),
        shadows: args.shadows == Switch::On,
        size: args.size,
        camera: args.camera.unwrap_or_default(),
        count,
        packets: args.packets == Switch::On,
        tree_file: args.tree_file.setting(),
    }
}

/// Checks that the scene file can be opened, with a message naming it.
fn check_readable(path: &Path) -> Result<(), CliError> {
    let describe = |e: io::Error| match e.kind() {
        io::ErrorKind::NotFound => "no such file".to_string(),
        _ => e.to_string(),
    };
    let meta = std::fs::metadata(path).map_err(|e| {
        CliError::failure(format!("cannot read {}: {}", path.display(), describe(e)))
    })?;
    if meta.is_dir() {
        return Err(CliError::failure(format!(
            "cannot read {}: it is a directory",
            path.display()
        )));
    }
    Ok(())
}

fn write_outputs(outputs: Outputs, frame: &Frame, args: &Args) -> Result<(), CliError> {
    let scene = args.scene.display().to_string();
    let image_path = outputs.image.path().to_path_buf();
    match outputs.format {
        ImageFormat::Png => outputs.image.write(|w| output::write_png(frame, w))?,
        ImageFormat::Exr => outputs.image.write(|w| output::write_exr(frame, w))?,
    }
    eprintln!("bvhrender: wrote {}", image_path.display());
    if let Some(file) = outputs.cost {
        let scale = output::cost_scale(frame, args.cost_max);
        let path = file.path().to_path_buf();
        file.write(|w| output::write_cost_png(frame, scale, w))?;
        eprintln!(
            "bvhrender: wrote {} (cost 0 to {scale} = dark blue to yellow)",
            path.display()
        );
    }
    if let Some(file) = outputs.stats_json {
        let json = frame.stats.to_json(&scene);
        file.write(|w| io::Write::write_all(w, json.as_bytes()).map_err(|e| e.to_string()))?;
    }
    if args.stats {
        print!("{}", frame.stats.to_text(&scene));
    }
    Ok(())
}

/// Replaces the `auto` choices of `args` in `settings` by the cost model's picks; returns what
/// it found, or `None` if nothing was `auto`.
fn choose_auto(
    args: &Args,
    scene: &scene::Scene,
    settings: &mut RenderSettings,
) -> Result<Option<AutoChoice>, CliError> {
    let (bv_auto, builder_auto) = (args.bv == OrAuto::Auto, args.builder == OrAuto::Auto);
    if bv_auto && settings.builder == BuilderChoice::BruteForce {
        return Err(CliError::usage(
            "--bv auto chooses a tree's volume kind, and --builder brute builds no tree",
        ));
    }
    if !bv_auto && !builder_auto {
        return Ok(None);
    }
    let failed = |e: RenderError| CliError::failure(format!("{}: {e}", args.scene.display()));
    let camera = camera::resolve(scene, &settings.camera, settings.size)
        .map_err(|(origin, error)| failed(RenderError::Camera { origin, error }))?;
    let mut axes = AutoAxes::for_settings(settings, bv_auto, builder_auto);
    // Boxes would be traced in the wide layout: auto measures that tree as a candidate.
    let wide = wide_layout_applies(scene, settings);
    axes.wide = wide.then_some(settings.wide_params);
    let choice = auto::choose(scene, &camera, &settings.params, &axes).map_err(failed)?;
    settings.bv = choice.bv;
    settings.builder = BuilderChoice::Bvh(choice.builder);
    if wide && choice.bv == BvKind::Aabb && !choice.wide {
        // The generic box tree beat the wide one on the sample: trace what was picked.
        settings.layout = Layout::Generic;
    }
    Ok(Some(choice))
}

/// Whether the render would trace through the wide layout if its volumes were boxes.
fn wide_layout_applies(scene: &scene::Scene, settings: &RenderSettings) -> bool {
    let boxes = RenderSettings {
        bv: BvKind::Aabb,
        ..settings.clone()
    };
    let free = match settings.layout {
        Layout::Auto | Layout::Wide => true,
        Layout::Generic => false,
    };
    free && Layout::wide_obstacle(scene, &boxes).is_none()
}

/// What the loader is asked for: `--instancing` where the other flags allow the two-level
/// tree; `auto` flattens where they do not, `on` names the conflict. Only glTF files place
/// meshes, so nothing conflicts for OBJ and NFF.
fn choose_instancing(
    args: &Args,
    settings: &RenderSettings,
) -> Result<scene::Instancing, CliError> {
    let mode = match args.instancing {
        InstancingFlag::Off => return Ok(scene::Instancing::Off),
        InstancingFlag::Auto => scene::Instancing::Auto,
        InstancingFlag::On => scene::Instancing::On,
    };
    let gltf = args
        .scene
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"));
    let obstacle = if args.bv == OrAuto::Auto || args.builder == OrAuto::Auto {
        Some("--bv auto and --builder auto measure the flattened scene's trees")
    } else {
        super::instancing_obstacle(settings)
    };
    match (obstacle, mode) {
        (Some(why), scene::Instancing::On) if gltf => Err(CliError::usage(format!(
            "--instancing on: {why}; use --instancing off (or auto, which then flattens)"
        ))),
        (Some(_), _) => Ok(scene::Instancing::Off),
        (None, mode) => Ok(mode),
    }
}

/// One run of `bvhrender` with parsed flags.
pub fn run(args: &Args) -> Result<(), CliError> {
    let outputs = Outputs::prepare(args)?;
    check_reinsertion(args)?;
    check_readable(&args.scene)?;
    let mut settings = settings_of(args, outputs.need_counts(args));
    let instancing = choose_instancing(args, &settings)?;
    let bar = Bar::new();
    bar.stage(&format!("loading {}", args.scene.display()));
    let scene = scene::load_with(&args.scene, instancing);
    bar.0.finish_and_clear();
    let scene = scene.map_err(CliError::failure)?;
    let auto = choose_auto(args, &scene, &mut settings)?;
    args.tree_file.check(settings.builder)?;
    let bar = Bar::new();
    let mut frame = render_with_progress(&scene, &settings, &bar)
        .map_err(|e| CliError::failure(format!("{}: {e}", args.scene.display())))?;
    bar.0.finish_and_clear();
    if let Some(choice) = &auto {
        frame.stats.auto_seconds = Some(choice.seconds);
        if args.stats {
            print!("{}", choice.table());
        }
    }
    write_outputs(outputs, &frame, args)
}

/// A clap error as one line: its message lines joined, without the usage block.
fn one_line(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty())
        .collect();
    let joined = lines.join(" ");
    joined
        .strip_prefix("error: ")
        .unwrap_or(&joined)
        .to_string()
}

/// Parses `argv` and runs, printing errors as `bvhrender: error: ...`; returns the exit code.
pub fn main_with_args(argv: impl IntoIterator<Item = impl Into<OsString> + Clone>) -> ExitCode {
    let args = match Args::try_parse_from(argv) {
        Ok(args) => args,
        Err(e) if !e.use_stderr() => {
            // --help and --version: clap's own output, on stdout.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("bvhrender: error: {} (see --help)", one_line(&e));
            return ExitCode::from(2);
        }
    };
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bvhrender: error: {e}");
            e.exit_code()
        }
    }
}

/// The binary's entry point: [`main_with_args`] on the process arguments.
pub fn main() -> ExitCode {
    main_with_args(std::env::args_os())
}

#[cfg(test)]
mod tests {
    use super::outputs::cost_path_beside;
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_flag_definitions_are_consistent() {
        Args::command().debug_assert();
    }

    #[test]
    fn flags_parse_as_documented() {
        let a = Args::try_parse_from([
            "bvhrender",
            "s.obj",
            "--builder",
            "sah",
            "--traverse",
            "pqueue",
            "--bv",
            "kdop6",
        ])
        .unwrap();
        assert_eq!(
            a.builder,
            OrAuto::Given(BuilderChoice::Bvh(crate::bvh::BuilderKind::Sah))
        );
        assert_eq!(a.traverse, TraversalKind::PriorityQueue);
        assert_eq!(a.bv, OrAuto::Given(BvKind::Aabb));
        let auto = Args::try_parse_from(["bvhrender", "s.obj", "--bv", "auto"]).unwrap();
        assert_eq!(auto.bv, OrAuto::Auto);
        let d = Args::try_parse_from(["bvhrender", "s.obj"]).unwrap();
        let s = settings_of(&d, false);
        assert_eq!(s, RenderSettings::default());
    }

    #[test]
    fn clap_errors_become_one_line() {
        let e = Args::try_parse_from(["bvhrender", "s.obj", "--bv", "cube"]).unwrap_err();
        let line = one_line(&e);
        assert!(!line.contains('\n'));
        assert!(line.contains("'cube'") && line.contains("aabb"), "{line}");
    }

    #[test]
    fn the_cost_image_sits_beside_the_image() {
        assert_eq!(
            cost_path_beside(Path::new("out/a.b.exr")),
            PathBuf::from("out/a.b.cost.png")
        );
    }
}
