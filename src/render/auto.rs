//! `--bv auto` and `--builder auto`: pick a configuration for a scene from the lecture's cost
//! model `T = n·B + m·l`, measured on a sample of the camera's rays.
//!
//! # The picker
//!
//! [`choose`] estimates, for each candidate `(BV kind, builder)`, what a render would pay:
//!
//! ```text
//! total = build + (render pixels / sampled pixels) · Σ_sample rays (n·(B + c) + p·l)
//! ```
//!
//! - `n`, `p`: ray–BV and ray–primitive tests of the sample rays through the candidate's tree
//!   (counted with [`Counts`]): primary rays by closest hit and, when shadows are on, the
//!   shadow rays their hits cast, by any hit — the renderer's two queries;
//! - `B`, `l`: ns per BV test and per primitive test, timed on the sample in tight loops
//!   over the tests an unpruned walk makes (the method of `examples/bv_costs.rs`), once per
//!   BV kind;
//! - `c`: the traversal's own bookkeeping per BV test (stack, child ordering, queue), which
//!   the tight loops leave out — without it the model reads 30–60 % low and overrates cheap
//!   builds. It is measured once, on a *reference* tree (box, binned SAH: the renderer's
//!   default), as its measured sample time minus its `n·B + p·l`, over its `n`;
//! - `build`: the candidate's build time, measured.
//!
//! Everything is single-threaded CPU time; the renderer traces on every core, so on `k` cores
//! its trace share is about `1/k` of this (the ranking changes only where build and trace are
//! of the same size).
//!
//! Auto has to cost a fraction of a render, so:
//!
//! 1. **A sparse ray sample**: about [`AutoAxes::sample_rays`] primary rays (default 512)
//!    on an even sub-grid of the camera's pixels, and their shadow rays;
//! 2. **Primitive subsets, screened in levels**: every candidate is first built and traced
//!    on at most [`PROBE_PRIMS`] primitives (level 0), evenly picked from the scene's order;
//!    those predicted within 25 % of the level's best (at most 4) go on to level 1, four
//!    times the primitives, and so on (at most 2 finalists from then on) up to
//!    [`AutoAxes::max_prims`] primitives (default 16384) or the whole scene, which decides.
//!    The reference (box, binned SAH) goes on at every level: its estimate is the whole
//!    scene's own measurement. At each level the reference is built too, and the ratios
//!    of the whole scene's reference build and trace times to the level's carry the level's
//!    figures to the scene (the exact bottom-up clustering's build scales with its quadratic
//!    work instead); the reference over the whole scene costs one default build;
//! 3. **Two stages**: with both axes free, all BV kinds are tried with the binned SAH, then
//!    all builders with the best kind (25 candidates rather than 154).
//!
//! `docs/trade-report.md` compares the pick with the best of a measured sweep, scene by
//! scene, and says what auto cost.
//!
//! # Measuring
//!
//! The same machinery measures configurations for the trade report
//! (`examples/trade_report.rs`): [`RaySample`] makes the rays, [`measure`] (or
//! [`measure_typed`] for any primitive type, e.g. [`Fast`](crate::geometry::Fast)) builds a
//! tree, counts and times; [`measure_tree`] and [`trace_time`] do the same for a tree already
//! built.

use std::hint::black_box;
use std::time::Instant;

use rayon::ThreadPoolBuilder;

use super::camera::Camera;
use super::shade::{Lighting, SHADOW_T_MIN};
use super::{RenderError, RenderSettings};
use crate::bvh::build::{
    BuildError, BuildParams, BuilderKind, BOTTOM_UP_GROUP, BOTTOM_UP_MAX_PRIMS,
};
use crate::bvh::traverse::{Counts, Dfs, NoCount, Ordered, PriorityQueue, Traversal};
use crate::bvh::volume::{Aabb, BoundingVolume, BvKind};
use crate::bvh::{Bvh, TraversalKind, TreeStats};
use crate::geometry::{offset_ray_origin, Primitive, Ray, Shape};
use crate::scene::{LightKind, Scene};

/// The primitives of auto's first screening level (and of the trade report's build-time
/// probe), at most.
pub const PROBE_PRIMS: usize = 1024;

/// What [`choose`] may pick from, and how hard it looks.
#[derive(Clone, Debug, PartialEq)]
pub struct AutoAxes {
    /// Candidate BV kinds; one kind fixes the axis (`--bv aabb --builder auto`).
    pub bvs: Vec<BvKind>,
    /// Candidate builders; one builder fixes the axis (`--bv auto --builder sah`).
    pub builders: Vec<BuilderKind>,
    /// The traversal the render will use (not chosen).
    pub traversal: TraversalKind,
    /// Whether the render casts shadow rays (they are part of the cost).
    pub shadows: bool,
    /// About how many primary rays to sample (at least 1).
    pub sample_rays: u32,
    /// Scenes with more primitives are evaluated on this many of them, evenly picked (at
    /// least [`PROBE_PRIMS`]).
    pub max_prims: usize,
}

impl AutoAxes {
    /// Both axes free: every BV kind and every builder.
    pub fn both(traversal: TraversalKind) -> Self {
        Self {
            bvs: BvKind::ALL.to_vec(),
            builders: BuilderKind::ALL.to_vec(),
            traversal,
            shadows: true,
            sample_rays: 512,
            max_prims: 16384,
        }
    }

    /// `--bv auto` with a fixed builder.
    pub fn bv_only(builder: BuilderKind, traversal: TraversalKind) -> Self {
        Self {
            builders: vec![builder],
            ..Self::both(traversal)
        }
    }

    /// `--builder auto` with a fixed BV kind.
    pub fn builder_only(bv: BvKind, traversal: TraversalKind) -> Self {
        Self {
            bvs: vec![bv],
            ..Self::both(traversal)
        }
    }

    /// The axes a render's settings leave open: `bv_auto` and `builder_auto` say which of
    /// `settings.bv` and `settings.builder` the user wrote as `auto` (brute force counts as the
    /// default builder). Traversal and shadows follow the settings.
    pub fn for_settings(settings: &RenderSettings, bv_auto: bool, builder_auto: bool) -> Self {
        let builder = match settings.builder {
            super::BuilderChoice::Bvh(b) => b,
            super::BuilderChoice::BruteForce => RenderSettings::DEFAULT_BUILDER,
        };
        Self {
            bvs: if bv_auto {
                BvKind::ALL.to_vec()
            } else {
                vec![settings.bv]
            },
            builders: if builder_auto {
                BuilderKind::ALL.to_vec()
            } else {
                vec![builder]
            },
            shadows: settings.shadows,
            ..Self::both(settings.traverse)
        }
    }
}

/// The predicted cost of one candidate for the whole render (single-threaded seconds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The build, for the whole scene.
    pub build_seconds: f64,
    /// Tracing the render's rays: `(render rays / sample rays) · Σ (n·B + p·l)`.
    pub trace_seconds: f64,
    /// BV tests per sample ray (primary and shadow rays together).
    pub n: f64,
    /// BV hits per sample ray.
    pub m: f64,
    /// Primitive tests per sample ray.
    pub p: f64,
    /// ns per BV test.
    pub b_ns: f64,
    /// ns per primitive test.
    pub l_ns: f64,
}

impl Estimate {
    /// Build plus trace: the objective.
    pub fn total_seconds(&self) -> f64 {
        self.build_seconds + self.trace_seconds
    }
}

/// One candidate and what became of it.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Its BV kind.
    pub bv: BvKind,
    /// Its builder.
    pub builder: BuilderKind,
    /// The prediction; `Err` with the reason when it was not evaluated (pruned by the bound).
    pub estimate: Result<Estimate, String>,
}

/// What [`choose`] picked, with the evidence.
#[derive(Clone, Debug, PartialEq)]
pub struct AutoChoice {
    /// The chosen BV kind.
    pub bv: BvKind,
    /// The chosen builder.
    pub builder: BuilderKind,
    /// Every candidate considered, in the order tried (the chosen one among them).
    pub candidates: Vec<Candidate>,
    /// Primary rays sampled.
    pub sample_primary: usize,
    /// Shadow rays their hits cast.
    pub sample_shadow: usize,
    /// Primitives the candidates were built on (the scene's count, or the subset's).
    pub evaluated_prims: usize,
    /// Seconds [`choose`] took, on its one thread ([`Stopwatch`]: CPU time where Linux tells).
    pub seconds: f64,
}

impl AutoChoice {
    /// The chosen candidate's estimate.
    pub fn estimate(&self) -> Option<Estimate> {
        self.candidates
            .iter()
            .find(|c| c.bv == self.bv && c.builder == self.builder)
            .and_then(|c| c.estimate.clone().ok())
    }

    /// A table of the candidates for `--stats`, best first, one line each.
    pub fn table(&self) -> String {
        let mut rows: Vec<&Candidate> = self.candidates.iter().collect();
        let key = |c: &Candidate| {
            c.estimate
                .as_ref()
                .map_or(f64::INFINITY, |e| e.total_seconds())
        };
        rows.sort_by(|a, b| key(a).total_cmp(&key(b)));
        let mut out = format!(
            "auto: {} rays sampled ({} primary, {} shadow) on {} primitives in {:.3} s; \
             predicted single-thread seconds:\n",
            self.sample_primary + self.sample_shadow,
            self.sample_primary,
            self.sample_shadow,
            self.evaluated_prims,
            self.seconds
        );
        out.push_str(&format!(
            "  {:<16} {:<18} {:>8} {:>8} {:>8} {:>7} {:>7} {:>6} {:>6}\n",
            "bv", "builder", "total", "build", "trace", "n", "p", "B ns", "l ns"
        ));
        for c in rows {
            let chosen = if c.bv == self.bv && c.builder == self.builder {
                "*"
            } else {
                " "
            };
            match &c.estimate {
                Ok(e) => out.push_str(&format!(
                    "{chosen} {:<16} {:<18} {:>8.4} {:>8.4} {:>8.4} {:>7.1} {:>7.1} {:>6.1} {:>6.1}\n",
                    c.bv.name(),
                    c.builder.name(),
                    e.total_seconds(),
                    e.build_seconds,
                    e.trace_seconds,
                    e.n,
                    e.p,
                    e.b_ns,
                    e.l_ns
                )),
                Err(why) => out.push_str(&format!(
                    "{chosen} {:<16} {:<18} skipped: {why}\n",
                    c.bv.name(),
                    c.builder.name()
                )),
            }
        }
        out
    }
}

/// Picks the BV kind and builder for rendering `scene` through `camera` with `params`
/// (leaf size, bins, arity…), among `which`, by the cost model of the module documentation.
///
/// An empty candidate list stands for the renderer's default ([`RenderSettings::DEFAULT_BV`],
/// [`RenderSettings::DEFAULT_BUILDER`]). Fails on an empty scene
/// ([`RenderError::EmptyScene`]) and on a primitive the builders reject.
///
/// ```
/// use bvhrender::bvh::{build::BuildParams, TraversalKind};
/// use bvhrender::geometry::{Shape, SpherePrim};
/// use bvhrender::render::auto::{choose, AutoAxes};
/// use bvhrender::render::camera::Camera;
/// use bvhrender::scene::Scene;
/// use glam::Vec3;
///
/// let scene = Scene {
///     shapes: (0..64).map(|i| Shape::Sphere(SpherePrim::new(Vec3::new(i as f32, 0.0, 0.0), 0.4))).collect(),
///     ..Scene::default()
/// };
/// let camera = Camera::new(Vec3::new(32.0, 0.0, 60.0), Vec3::new(32.0, 0.0, 0.0), Vec3::Y, 60.0, (64, 48)).unwrap();
/// let mut axes = AutoAxes::both(TraversalKind::Ordered);
/// axes.sample_rays = 64;
/// let choice = choose(&scene, &camera, &BuildParams::new(), &axes).unwrap();
/// assert!(choice.estimate().is_some());
/// ```
pub fn choose(
    scene: &Scene,
    camera: &Camera,
    params: &BuildParams,
    which: &AutoAxes,
) -> Result<AutoChoice, RenderError> {
    on_one_thread(|| choose_here(scene, camera, params, which))
}

/// Runs `f` on a pool of one thread of its own, so that every build and trace in it is
/// single-threaded and its [`Stopwatch`] reads that thread's CPU time (falls back to the
/// calling thread if no thread can be started).
pub fn on_one_thread<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    match ThreadPoolBuilder::new().num_threads(1).build() {
        Ok(pool) => pool.install(f),
        Err(_) => f(),
    }
}

/// A timer of the current thread's CPU time where the platform reports it (64-bit Linux),
/// else of wall-clock time: on a shared machine the CPU time leaves out the time other
/// processes had the core.
#[derive(Clone, Copy, Debug)]
pub struct Stopwatch {
    wall: Instant,
    cpu: Option<u64>,
}

impl Stopwatch {
    /// Starts timing.
    pub fn start() -> Self {
        Self {
            cpu: thread_cpu_ns(),
            wall: Instant::now(),
        }
    }

    /// Seconds since [`Stopwatch::start`]: CPU seconds of this thread, or wall-clock seconds.
    /// Read it on the thread that started it.
    pub fn seconds(&self) -> f64 {
        match (self.cpu, thread_cpu_ns()) {
            (Some(a), Some(b)) if b >= a => (b - a) as f64 * 1e-9,
            _ => self.wall.elapsed().as_secs_f64(),
        }
    }
}

/// ns this thread has run on a CPU: `clock_gettime(CLOCK_THREAD_CPUTIME_ID)` on 64-bit Linux
/// (the C library is linked there anyway), `None` elsewhere.
#[cfg(all(target_os = "linux", target_pointer_width = "64"))]
fn thread_cpu_ns() -> Option<u64> {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, tp: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut t = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid, writable timespec of the platform's layout (two 64-bit fields
    // on 64-bit Linux), and clock_gettime writes nothing else.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut t) };
    (rc == 0).then(|| t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64)
}

#[cfg(not(all(target_os = "linux", target_pointer_width = "64")))]
fn thread_cpu_ns() -> Option<u64> {
    None
}

fn choose_here(
    scene: &Scene,
    camera: &Camera,
    params: &BuildParams,
    which: &AutoAxes,
) -> Result<AutoChoice, RenderError> {
    let start = Stopwatch::start();
    if scene.shapes.is_empty() {
        return Err(RenderError::EmptyScene);
    }
    let bvs = non_empty(&which.bvs, RenderSettings::DEFAULT_BV);
    let builders = non_empty(&which.builders, RenderSettings::DEFAULT_BUILDER);
    let full = scene.shapes.len();
    let pixels = camera.width() as f64 * camera.height() as f64;
    let stride = ((pixels / which.sample_rays.max(1) as f64).sqrt().floor() as u32).max(1);

    // The reference over the whole scene: its build and trace times are what the levels'
    // figures are carried to.
    // Its build is timed twice when short (a busy machine can stretch one run several times).
    let start_full = Stopwatch::start();
    let mut full_tree = Bvh::<Aabb>::build(&scene.shapes, BuilderKind::BinnedSah, params)?;
    let mut full_build = start_full.seconds();
    if full_build < 0.25 {
        let again = Stopwatch::start();
        full_tree = Bvh::<Aabb>::build(&scene.shapes, BuilderKind::BinnedSah, params)?;
        full_build = full_build.min(again.seconds());
    }
    let full_sample = RaySample::from_tree(
        scene,
        &scene.shapes,
        &full_tree,
        camera,
        stride,
        which.shadows,
    );
    let full_trace = time_trace(which.traversal, &full_tree, &scene.shapes, &full_sample, 3);
    drop(full_tree);

    // Level 0 (at most PROBE_PRIMS primitives) screens every candidate; each level after it
    // has four times the primitives (the last one at most max_prims, or the whole scene) and
    // screens the finalists of the one before. A small scene is a single level: itself.
    let cap = which.max_prims.max(PROBE_PRIMS);
    let mut sizes = Vec::new();
    let mut size = PROBE_PRIMS;
    while size < full.min(cap) {
        sizes.push(size);
        size *= 4;
    }
    sizes.push(full.min(cap));
    let mut levels = Vec::new();
    for &size in &sizes {
        levels.push(Level::new(
            scene,
            camera,
            params,
            which,
            stride,
            size,
            (full_build, full_trace),
            pixels,
        )?);
    }

    let mut costs: Vec<(BvKind, (f64, f64))> = Vec::new();
    let mut candidates: Vec<Candidate> = Vec::new();
    let mut evaluate = |pairs: &[(BvKind, BuilderKind)],
                        candidates: &mut Vec<Candidate>|
     -> Result<(BvKind, BuilderKind), BuildError> {
        let mut pool: Vec<(BvKind, BuilderKind)> = pairs.to_vec();
        for (depth, level) in levels.iter().enumerate() {
            let last = depth + 1 == levels.len();
            let mut scored = Vec::new();
            for &(bv, builder) in &pool {
                let e = level.estimate(bv, builder, which.traversal, params, &mut costs)?;
                scored.push((e.total_seconds(), bv, builder, e));
            }
            scored.sort_by(|a, b| a.0.total_cmp(&b.0));
            let best = scored[0].0;
            let limit = if depth == 0 { FINALISTS } else { FINALISTS / 2 };
            let keep = scored
                .iter()
                .take_while(|c| c.0 <= FINALIST_MARGIN * best)
                .count()
                .clamp(1, limit);
            // The reference's estimate is the whole scene's own measurement at every level,
            // the one exact figure: it stays a finalist.
            let is_reference =
                |bv, builder| (bv, builder) == (BvKind::Aabb, BuilderKind::BinnedSah);
            let finalist = |k: usize, bv, builder| k < keep || is_reference(bv, builder);
            for (k, &(_, bv, builder, e)) in scored.iter().enumerate() {
                let estimate = if last {
                    Ok(e)
                } else if finalist(k, bv, builder) {
                    continue;
                } else {
                    Err(format!(
                        "screened out on {} primitives: predicted {:.3} s against the best {:.3} s",
                        level.prims.len(),
                        e.total_seconds(),
                        best
                    ))
                };
                candidates.retain(|c| (c.bv, c.builder) != (bv, builder));
                candidates.push(Candidate {
                    bv,
                    builder,
                    estimate,
                });
            }
            pool = scored
                .iter()
                .enumerate()
                .filter(|&(k, c)| finalist(k, c.1, c.2))
                .map(|(_, c)| (c.1, c.2))
                .collect();
        }
        // The last level's scores, best first: the pool's first is its best.
        Ok(pool[0])
    };
    let (bv, builder) = if bvs.len() > 1 && builders.len() > 1 {
        let first = if builders.contains(&BuilderKind::BinnedSah) {
            BuilderKind::BinnedSah
        } else {
            builders[0]
        };
        let stage_a: Vec<_> = bvs.iter().map(|&bv| (bv, first)).collect();
        let (bv, _) = evaluate(&stage_a, &mut candidates)?;
        let stage_b: Vec<_> = builders.iter().map(|&b| (bv, b)).collect();
        evaluate(&stage_b, &mut candidates)?
    } else {
        let all: Vec<_> = bvs
            .iter()
            .flat_map(|&bv| builders.iter().map(move |&b| (bv, b)))
            .collect();
        evaluate(&all, &mut candidates)?
    };
    let last = levels.last().expect("at least one level");
    Ok(AutoChoice {
        bv,
        builder,
        candidates,
        sample_primary: last.sample.primary.len(),
        sample_shadow: last.sample.shadow.len(),
        evaluated_prims: last.prims.len(),
        seconds: start.seconds(),
    })
}

/// A screening level keeps the candidates predicted within this factor of its best…
const FINALIST_MARGIN: f64 = 1.25;
/// …and at most this many after the first level, half as many after the others (besides the
/// reference).
const FINALISTS: usize = 4;

/// One level of the screening: a subset of the primitives (or all), the sample traced over
/// it, and the reference that carries its figures to the whole scene.
struct Level {
    prims: Vec<Shape>,
    sample: RaySample,
    /// Whole-scene reference trace time over this level's.
    trace_ratio: f64,
    /// Whole-scene reference build time over this level's.
    build_ratio: f64,
    /// `c`: ns of bookkeeping per BV test.
    overhead_ns: f64,
    reference: Measured,
    full: usize,
    pixels: f64,
}

impl Level {
    #[allow(clippy::too_many_arguments)]
    fn new(
        scene: &Scene,
        camera: &Camera,
        params: &BuildParams,
        which: &AutoAxes,
        stride: u32,
        size: usize,
        (full_build, full_trace): (f64, f64),
        pixels: f64,
    ) -> Result<Self, BuildError> {
        let prims = evenly_spread(&scene.shapes, size);
        let timing = Timing {
            trace_repeats: 3,
            ..Timing::QUICK
        };
        let mut build = f64::INFINITY;
        let mut tree = None;
        for _ in 0..2 {
            let start = Stopwatch::start();
            tree = Some(Bvh::<Aabb>::build(&prims, BuilderKind::BinnedSah, params)?);
            build = build.min(start.seconds());
        }
        let tree = tree.expect("built");
        let sample = RaySample::from_tree(scene, &prims, &tree, camera, stride, which.shadows);
        let reference = measure_aabb(
            which.traversal,
            tree,
            build,
            &prims,
            &sample,
            params,
            &timing,
        );
        let c = reference.counts();
        let overhead_ns = ((reference.trace_seconds * 1e9
            - c.bv_tests as f64 * reference.b_ns
            - c.prim_tests as f64 * reference.l_ns)
            / c.bv_tests.max(1) as f64)
            .max(0.0);
        Ok(Self {
            trace_ratio: full_trace / reference.trace_seconds.max(1e-12),
            build_ratio: full_build / reference.build_seconds.max(1e-12),
            overhead_ns,
            reference,
            full: scene.shapes.len(),
            pixels,
            prims,
            sample,
        })
    }

    /// How a build time on this level grows to the whole scene: the reference's ratio, with
    /// the exact bottom-up clustering's quadratic work in place of `n log n` for it.
    fn build_scale(&self, builder: BuilderKind) -> f64 {
        let n = self.prims.len();
        if builder == BuilderKind::BottomUp {
            self.build_ratio * (bottom_up_work(self.full) / bottom_up_work(n))
                / (nlogn(self.full) / nlogn(n))
        } else {
            self.build_ratio
        }
    }

    /// The candidate's estimate on this level; `costs` holds `(B, l)` per kind, measured on
    /// the first level that builds the kind.
    fn estimate(
        &self,
        bv: BvKind,
        builder: BuilderKind,
        traversal: TraversalKind,
        params: &BuildParams,
        costs: &mut Vec<(BvKind, (f64, f64))>,
    ) -> Result<Estimate, BuildError> {
        let known = costs.iter().find(|(k, _)| *k == bv).map(|&(_, c)| c);
        let m = if (bv, builder) == (BvKind::Aabb, BuilderKind::BinnedSah) {
            self.reference
        } else {
            let timing = Timing {
                test_costs: known.is_none(),
                ..Timing::QUICK
            };
            measure(
                &self.prims,
                &self.sample,
                bv,
                builder,
                traversal,
                params,
                &timing,
            )?
        };
        let (b_ns, l_ns) = known.unwrap_or((m.b_ns, m.l_ns));
        if known.is_none() {
            costs.push((bv, (b_ns, l_ns)));
        }
        let c = m.counts();
        let rays = m.rays().max(1) as f64;
        let ray_scale = self.pixels / self.sample.primary.len().max(1) as f64;
        Ok(Estimate {
            build_seconds: m.build_seconds * self.build_scale(builder),
            trace_seconds: self.trace_ratio
                * ray_scale
                * (c.bv_tests as f64 * (b_ns + self.overhead_ns) + c.prim_tests as f64 * l_ns)
                * 1e-9,
            n: c.bv_tests as f64 / rays,
            m: c.bv_hits as f64 / rays,
            p: c.prim_tests as f64 / rays,
            b_ns,
            l_ns,
        })
    }
}

fn non_empty<T: Copy>(list: &[T], default: T) -> Vec<T> {
    if list.is_empty() {
        vec![default]
    } else {
        list.to_vec()
    }
}

fn nlogn(n: usize) -> f64 {
    let n = n.max(2) as f64;
    n * n.ln()
}

/// The exact clustering's work: quadratic up to [`BOTTOM_UP_MAX_PRIMS`], then that many per
/// group of [`BOTTOM_UP_GROUP`].
fn bottom_up_work(n: usize) -> f64 {
    let n = n.max(2) as f64;
    if n <= BOTTOM_UP_MAX_PRIMS as f64 {
        n * n
    } else {
        n * BOTTOM_UP_GROUP as f64
    }
}

/// Seconds to trace `sample` through a box tree with `traversal`, the fastest of `repeats`.
fn time_trace(
    traversal: TraversalKind,
    bvh: &Bvh<Aabb>,
    prims: &[Shape],
    sample: &RaySample,
    repeats: usize,
) -> f64 {
    match traversal {
        TraversalKind::Dfs => trace_time::<Aabb, Dfs, Shape>(bvh, prims, sample, repeats),
        TraversalKind::Ordered => trace_time::<Aabb, Ordered, Shape>(bvh, prims, sample, repeats),
        TraversalKind::PriorityQueue => {
            trace_time::<Aabb, PriorityQueue, Shape>(bvh, prims, sample, repeats)
        }
    }
}

/// [`measure_tree`] for a box tree already built, with a run-time traversal.
fn measure_aabb(
    traversal: TraversalKind,
    bvh: Bvh<Aabb>,
    build_seconds: f64,
    prims: &[Shape],
    sample: &RaySample,
    params: &BuildParams,
    timing: &Timing,
) -> Measured {
    match traversal {
        TraversalKind::Dfs => {
            measure_tree::<Aabb, Dfs, Shape>(&bvh, build_seconds, prims, sample, params, timing)
        }
        TraversalKind::Ordered => {
            measure_tree::<Aabb, Ordered, Shape>(&bvh, build_seconds, prims, sample, params, timing)
        }
        TraversalKind::PriorityQueue => measure_tree::<Aabb, PriorityQueue, Shape>(
            &bvh,
            build_seconds,
            prims,
            sample,
            params,
            timing,
        ),
    }
}

/// At most `cap` of `prims`, evenly spread over the slice (all of them when they fit).
pub fn evenly_spread<P: Clone>(prims: &[P], cap: usize) -> Vec<P> {
    let (n, cap) = (prims.len(), cap.max(1));
    if n <= cap {
        return prims.to_vec();
    }
    (0..cap).map(|i| prims[i * n / cap].clone()).collect()
}

/// Seconds to build `(bv, builder)` over `prims`, once (a probe: scale it yourself).
pub fn probe_build_seconds(
    prims: &[Shape],
    bv: BvKind,
    builder: BuilderKind,
    params: &BuildParams,
) -> Result<f64, BuildError> {
    fn build<V: BoundingVolume>(
        prims: &[Shape],
        builder: BuilderKind,
        params: &BuildParams,
    ) -> Result<f64, BuildError> {
        let start = Stopwatch::start();
        black_box(Bvh::<V>::build(prims, builder, params)?);
        Ok(start.seconds())
    }
    macro_rules! probe {
        ($v:ty) => {
            build::<$v>(prims, builder, params)
        };
    }
    for_kind!(bv, probe)
}

/// The rays of a sample: primary rays through an even sub-grid of the camera's pixels, and
/// the shadow rays their hits cast towards the scene's lights (or the default light).
///
/// Shadow rays are made as shading makes them — from the hit point offset along the
/// geometric normal, towards each light in front of the surface — except that the shading
/// normal's own test is left out (it only drops a few rays near silhouettes).
#[derive(Clone, Debug, PartialEq)]
pub struct RaySample {
    /// Primary rays.
    pub primary: Vec<Ray>,
    /// Shadow rays (empty with shadows off).
    pub shadow: Vec<Ray>,
    /// Every `stride`-th pixel in x and y was sampled.
    pub stride: u32,
}

impl RaySample {
    /// The sample of `camera` over `scene`, every `stride`-th pixel (at least 1); the hits
    /// come from a binned-SAH box tree built here.
    pub fn new(
        scene: &Scene,
        camera: &Camera,
        stride: u32,
        shadows: bool,
    ) -> Result<Self, RenderError> {
        let bvh = Bvh::<Aabb>::build(&scene.shapes, BuilderKind::BinnedSah, &BuildParams::new())?;
        Ok(Self::from_tree(
            scene,
            &scene.shapes,
            &bvh,
            camera,
            stride,
            shadows,
        ))
    }

    /// As [`RaySample::new`], with `prims` (the scene's shapes, or a subset) and a tree over
    /// them to find the hits with.
    fn from_tree(
        scene: &Scene,
        prims: &[Shape],
        bvh: &Bvh<Aabb>,
        camera: &Camera,
        stride: u32,
        shadows: bool,
    ) -> Self {
        let stride = stride.max(1);
        let (w, h) = (camera.width(), camera.height());
        let offset = |side: u32| (stride / 2).min(side - 1);
        let primary: Vec<Ray> = (offset(h)..h)
            .step_by(stride as usize)
            .flat_map(|y| {
                (offset(w)..w)
                    .step_by(stride as usize)
                    .map(move |x| camera.ray(x, y))
            })
            .collect();
        let mut shadow = Vec::new();
        if shadows && !prims.is_empty() {
            let lights = Lighting::for_scene(scene, camera, true).lights;
            for ray in &primary {
                let Some(hit) = bvh.closest_hit(prims, ray) else {
                    continue;
                };
                let (p, error) = prims[hit.prim as usize].hit_point(ray, &hit.prim_hit());
                let normal = hit.facing(ray.dir);
                for light in &lights {
                    let (l, reach) = match light.kind {
                        LightKind::Point(at) => {
                            let d = at - p;
                            (
                                d.try_normalize(),
                                d.length() * super::shade::POINT_LIGHT_REACH,
                            )
                        }
                        LightKind::Directional(dir) => ((-dir).try_normalize(), f32::INFINITY),
                    };
                    let Some(l) = l else { continue };
                    if normal.dot(l) <= 0.0 {
                        continue;
                    }
                    let origin = offset_ray_origin(p, error, normal);
                    shadow.push(Ray::with_interval(origin, l, SHADOW_T_MIN, reach));
                }
            }
        }
        Self {
            primary,
            shadow,
            stride,
        }
    }
}

/// How hard [`measure`] times.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timing {
    /// Builds taking less than [`Timing::repeat_below`] seconds are repeated this many times
    /// in all, and the fastest kept.
    pub build_repeats: usize,
    /// See [`Timing::build_repeats`].
    pub repeat_below: f64,
    /// Timed passes over the sample (uncounted), the fastest kept; 0 skips timing the trace.
    pub trace_repeats: usize,
    /// Whether to time `B` and `l` (else they are reported as 0).
    pub test_costs: bool,
    /// Seconds each of the three timed runs of a `B` or `l` loop lasts, about.
    pub cost_seconds: f64,
    /// Rays of the sample whose unpruned walks `B` and `l` are timed on, at most.
    pub cost_rays: usize,
}

impl Timing {
    /// What [`choose`] uses: the better of two builds under 50 ms, no trace timing, 1 ms
    /// `B`/`l` loops on 64 rays.
    pub const QUICK: Timing = Timing {
        build_repeats: 2,
        repeat_below: 0.05,
        trace_repeats: 0,
        test_costs: true,
        cost_seconds: 0.001,
        cost_rays: 64,
    };
    /// What the trade report uses: best of 3 builds under 0.5 s, best of 3 traces, 10 ms
    /// `B`/`l` loops on 512 rays.
    pub const REPORT: Timing = Timing {
        build_repeats: 3,
        repeat_below: 0.5,
        trace_repeats: 3,
        test_costs: true,
        cost_seconds: 0.01,
        cost_rays: 512,
    };
}

/// One configuration, measured on a [`RaySample`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    /// Seconds to build the tree (the fastest of the repeats).
    pub build_seconds: f64,
    /// The tree's shape, SAH cost and bytes.
    pub tree: TreeStats,
    /// Counts of the primary rays (closest hit).
    pub primary: Counts,
    /// Counts of the shadow rays (any hit).
    pub shadow: Counts,
    /// Primary rays traced.
    pub primary_rays: usize,
    /// Shadow rays traced.
    pub shadow_rays: usize,
    /// ns per ray–BV test (0 when not timed).
    pub b_ns: f64,
    /// ns per ray–primitive test (0 when not timed).
    pub l_ns: f64,
    /// Seconds to trace every ray of the sample once, uncounted (0 when not timed).
    pub trace_seconds: f64,
}

impl Measured {
    /// Primary and shadow counts together.
    pub fn counts(&self) -> Counts {
        let mut c = self.primary;
        c += self.shadow;
        c
    }

    /// Rays traced, primary and shadow.
    pub fn rays(&self) -> usize {
        self.primary_rays + self.shadow_rays
    }
}

/// Builds `(bv, builder)` over `prims`, traces `sample` through it with `traversal`, counting,
/// and times what `timing` asks.
pub fn measure(
    prims: &[Shape],
    sample: &RaySample,
    bv: BvKind,
    builder: BuilderKind,
    traversal: TraversalKind,
    params: &BuildParams,
    timing: &Timing,
) -> Result<Measured, BuildError> {
    macro_rules! go {
        ($v:ty) => {
            match traversal {
                TraversalKind::Dfs => {
                    measure_typed::<$v, Dfs, Shape>(prims, sample, builder, params, timing)
                }
                TraversalKind::Ordered => {
                    measure_typed::<$v, Ordered, Shape>(prims, sample, builder, params, timing)
                }
                TraversalKind::PriorityQueue => measure_typed::<$v, PriorityQueue, Shape>(
                    prims, sample, builder, params, timing,
                ),
            }
        };
    }
    for_kind!(bv, go)
}

/// [`measure`] for any volume type, traversal and primitive type.
pub fn measure_typed<V: BoundingVolume, T: Traversal, P: Primitive>(
    prims: &[P],
    sample: &RaySample,
    builder: BuilderKind,
    params: &BuildParams,
    timing: &Timing,
) -> Result<Measured, BuildError> {
    let start = Stopwatch::start();
    let mut bvh = Bvh::<V>::build(prims, builder, params)?;
    let mut build_seconds = start.seconds();
    if build_seconds < timing.repeat_below {
        for _ in 1..timing.build_repeats {
            let start = Stopwatch::start();
            bvh = Bvh::<V>::build(prims, builder, params)?;
            build_seconds = build_seconds.min(start.seconds());
        }
    }
    Ok(measure_tree::<V, T, P>(
        &bvh,
        build_seconds,
        prims,
        sample,
        params,
        timing,
    ))
}

/// [`measure_typed`] of a tree already built (in `build_seconds`).
pub fn measure_tree<V: BoundingVolume, T: Traversal, P: Primitive>(
    bvh: &Bvh<V>,
    build_seconds: f64,
    prims: &[P],
    sample: &RaySample,
    params: &BuildParams,
    timing: &Timing,
) -> Measured {
    let (mut primary, mut shadow) = (Counts::default(), Counts::default());
    for r in &sample.primary {
        T::closest_hit(bvh, prims, r, &mut primary);
    }
    for r in &sample.shadow {
        T::any_hit(bvh, prims, r, &mut shadow);
    }
    let (b_ns, l_ns) = if timing.test_costs {
        let rays = evenly_picked(sample, timing.cost_rays);
        test_costs(bvh, prims, &rays, timing.cost_seconds)
    } else {
        (0.0, 0.0)
    };
    Measured {
        build_seconds,
        tree: bvh.stats(params),
        primary,
        shadow,
        primary_rays: sample.primary.len(),
        shadow_rays: sample.shadow.len(),
        b_ns,
        l_ns,
        trace_seconds: trace_time::<V, T, P>(bvh, prims, sample, timing.trace_repeats),
    }
}

/// Seconds to trace every ray of `sample` once, uncounted: the fastest of `repeats` (0 when
/// `repeats` is 0).
pub fn trace_time<V: BoundingVolume, T: Traversal, P: Primitive>(
    bvh: &Bvh<V>,
    prims: &[P],
    sample: &RaySample,
    repeats: usize,
) -> f64 {
    let trace = || {
        for r in &sample.primary {
            black_box(T::closest_hit(bvh, prims, black_box(r), &mut NoCount));
        }
        for r in &sample.shadow {
            black_box(T::any_hit(bvh, prims, black_box(r), &mut NoCount));
        }
    };
    let best = (0..repeats)
        .map(|_| {
            let start = Stopwatch::start();
            trace();
            start.seconds()
        })
        .fold(f64::INFINITY, f64::min);
    if repeats == 0 {
        0.0
    } else {
        best
    }
}

/// The tests an unpruned walk of the tree makes for one ray: every node whose parent the ray
/// enters (the root too), and every primitive of every leaf it enters — what `B` and `l`
/// are timed over (here and in `examples/bv_costs.rs`).
pub fn walk<V: BoundingVolume>(
    bvh: &Bvh<V>,
    ray: &Ray,
    cache: &V::RayCache,
) -> (Vec<u32>, Vec<u32>) {
    let (mut nodes, mut prims) = (Vec::new(), Vec::new());
    let mut stack = if bvh.nodes().is_empty() {
        vec![]
    } else {
        vec![0u32]
    };
    while let Some(i) = stack.pop() {
        nodes.push(i);
        let node = &bvh.nodes()[i as usize];
        if node.bv.ray_interval(ray, cache, ray.t_max).is_none() {
            continue;
        }
        if node.is_leaf {
            prims.extend_from_slice(bvh.leaf_prims(node));
        } else {
            stack.extend(node.range().map(|c| c as u32));
        }
    }
    (nodes, prims)
}

/// Up to `n` rays of the sample, primary and shadow alike, evenly picked.
fn evenly_picked(sample: &RaySample, n: usize) -> Vec<Ray> {
    let all: Vec<&Ray> = sample.primary.iter().chain(&sample.shadow).collect();
    all.iter()
        .step_by((all.len() / n.max(1)).max(1))
        .map(|r| **r)
        .collect()
}

/// `B` and `l` in ns: the BV and primitive tests of [`walk`] for `rays`, timed in tight
/// loops of about `seconds` each ([`ns_per_item`]) — the mix of hits and near misses a
/// traversal meets, without its bookkeeping. Each ray's cache is made beforehand, once, as a
/// traversal makes it.
pub fn test_costs<V: BoundingVolume, P: Primitive>(
    bvh: &Bvh<V>,
    prims: &[P],
    rays: &[Ray],
    seconds: f64,
) -> (f64, f64) {
    let caches: Vec<V::RayCache> = rays.iter().map(V::prepare_ray).collect();
    let tests: Vec<(Vec<u32>, Vec<u32>)> = rays
        .iter()
        .zip(&caches)
        .map(|(r, c)| walk(bvh, r, c))
        .collect();
    let node_tests: usize = tests.iter().map(|t| t.0.len()).sum();
    let prim_tests: usize = tests.iter().map(|t| t.1.len()).sum();
    let bv = ns_per_item(node_tests, seconds, || {
        for ((r, c), (nodes, _)) in rays.iter().zip(&caches).zip(&tests) {
            for &n in nodes {
                let bv = black_box(&bvh.nodes()[n as usize].bv);
                black_box(bv.ray_interval(r, c, r.t_max));
            }
        }
    });
    let prim = ns_per_item(prim_tests, seconds, || {
        for (r, (_, ps)) in rays.iter().zip(&tests) {
            for &p in ps {
                black_box(black_box(&prims[p as usize]).intersect(r));
            }
        }
    });
    (bv, prim)
}

/// ns per item of `f`, which does `items` of them: the fastest of three runs, each repeating
/// `f` for about `seconds` (0 when there are no items) — the run least disturbed by whatever
/// else the machine does.
pub fn ns_per_item(items: usize, seconds: f64, mut f: impl FnMut()) -> f64 {
    if items == 0 {
        return 0.0;
    }
    let start = Stopwatch::start();
    f();
    let once = start.seconds();
    let repeats = (seconds / once.max(1e-9)).ceil().clamp(1.0, 1e6) as usize;
    let best = (0..3)
        .map(|_| {
            let start = Stopwatch::start();
            for _ in 0..repeats {
                f();
            }
            start.seconds()
        })
        .fold(f64::INFINITY, f64::min);
    best * 1e9 / (items * repeats) as f64
}
