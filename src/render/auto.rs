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
//!   (counted with [`Counts`](crate::bvh::traverse::Counts)): primary rays by closest hit and, when
//!   shadows are on, the shadow rays their hits cast, by any hit — the renderer's two queries;
//! - `B`, `l`: ns per BV test and per primitive test, timed on the sample in tight loops
//!   over the tests an unpruned walk makes (the method of `examples/bv_costs.rs`), once per
//!   BV kind;
//! - `c`: the traversal's own bookkeeping per BV test (stack, child ordering, queue), which
//!   the tight loops leave out — without it the model reads low and overrates cheap builds
//!   (by how much: `docs/benchmarks.md`, "Where the defaults come from"). It is measured
//!   once, on a *reference* tree (box, binned SAH: the renderer's default), as its measured
//!   sample time minus its `n·B + p·l`, over its `n`;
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
//! Where the render would trace boxes through the wide layout ([`AutoAxes::wide`]), the box
//! candidates above describe a tree it would not trace: the wide tree is then a candidate of
//! its own (`wide.rs`), built over the whole scene and timed and counted over the whole
//! scene's sample, and it is weighed against the generic pick. A box tree is traced in the
//! wide layout if that row wins, else (rarely) in the generic one.
//!
//! `docs/trade-report.md` compares the pick with the best of a measured sweep, scene by
//! scene, and says what auto cost.
//!
//! The measuring (the ray sample, the timing loops, the CPU-time clock) is the crate's
//! internal harness (`render::measure`, shared with the examples).

mod wide;

use super::camera::Camera;
use super::measure::{
    evenly_spread, measure, measure_aabb, nlogn, on_one_thread, time_trace, Measured, RaySample,
    Stopwatch, Timing,
};
use super::{RenderError, RenderSettings};
use crate::bvh::build::{
    BuildError, BuildParams, BuilderKind, BOTTOM_UP_GROUP, BOTTOM_UP_MAX_PRIMS,
};
use crate::bvh::volume::{Aabb, BvKind};
use crate::bvh::{Bvh, TraversalKind};
use crate::geometry::Shape;
use crate::scene::Scene;

/// The primitives of auto's first screening level (and of the trade report's build-time
/// probe), at most.
pub const PROBE_PRIMS: usize = 1024;

/// A screening level keeps the candidates predicted within this factor of its best…
const FINALIST_MARGIN: f64 = 1.25;
/// …and at most this many after the first level, half as many after the others (besides the
/// reference).
const FINALISTS: usize = 4;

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
    /// `Some(the wide layout's build parameters)` where the render would trace a box tree
    /// through the wide layout ([`crate::bvh::wide::WideBvh`]): the wide tree is then a
    /// candidate of its own, built and timed over the whole scene, and a box tree is picked
    /// only in that form or (if the wide tree lost) in the generic layout.
    pub wide: Option<BuildParams>,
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
            wide: None,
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
    /// default builder). Traversal and shadows follow the settings; [`AutoAxes::wide`] is
    /// `None` (the caller, who knows the scene, sets it where the wide layout applies).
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
    /// Whether it is the wide layout's tree (boxes in [`crate::bvh::wide::WideBvh`],
    /// measured rather than modelled: its `b_ns` and `l_ns` are NaN) rather than a generic one.
    pub wide: bool,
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
    /// Whether the chosen tree is the wide layout's (see [`AutoAxes::wide`]); `false` with
    /// [`BvKind::Aabb`] where the wide layout applied means the generic box tree won.
    pub wide: bool,
    /// Every candidate considered, in the order tried (the chosen one among them).
    pub candidates: Vec<Candidate>,
    /// Primary rays sampled.
    pub sample_primary: usize,
    /// Shadow rays their hits cast.
    pub sample_shadow: usize,
    /// Primitives the candidates were built on (the scene's count, or the subset's).
    pub evaluated_prims: usize,
    /// Seconds [`choose`] took, on its one thread (CPU time where Linux tells).
    pub seconds: f64,
}

impl AutoChoice {
    /// The chosen candidate's estimate.
    pub fn estimate(&self) -> Option<Estimate> {
        self.candidates
            .iter()
            .find(|c| self.is(c))
            .and_then(|c| c.estimate.clone().ok())
    }

    /// Whether `c` is the chosen candidate.
    fn is(&self, c: &Candidate) -> bool {
        (c.bv, c.builder, c.wide) == (self.bv, self.builder, self.wide)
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
            let chosen = if self.is(c) { "*" } else { " " };
            let bv = if c.wide {
                format!("{} (wide)", c.bv.name())
            } else {
                c.bv.name().to_owned()
            };
            // The wide row is measured, not modelled: no B and l of its own.
            let ns = |x: f64| {
                if x.is_finite() {
                    format!("{x:>6.1}")
                } else {
                    format!("{:>6}", "-")
                }
            };
            match &c.estimate {
                Ok(e) => out.push_str(&format!(
                    "{chosen} {:<16} {:<18} {:>8.4} {:>8.4} {:>8.4} {:>7.1} {:>7.1} {} {}\n",
                    bv,
                    c.builder.name(),
                    e.total_seconds(),
                    e.build_seconds,
                    e.trace_seconds,
                    e.n,
                    e.p,
                    ns(e.b_ns),
                    ns(e.l_ns)
                )),
                Err(why) => out.push_str(&format!(
                    "{chosen} {:<16} {:<18} skipped: {why}\n",
                    bv,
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
                candidates.retain(|c| (c.bv, c.builder, c.wide) != (bv, builder, false));
                candidates.push(Candidate {
                    bv,
                    builder,
                    wide: false,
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
    // Where boxes would be traced in the wide layout, its tree is measured over the whole
    // scene and weighed against the generic pick.
    let mut wide_won = false;
    let (bv, builder) = match &which.wide {
        Some(wide_params) if bvs.contains(&BvKind::Aabb) => {
            let wide_builder = if builders.len() == 1 || bv == BvKind::Aabb {
                builder
            } else if builders.contains(&BuilderKind::BinnedSah) {
                BuilderKind::BinnedSah
            } else {
                builders[0]
            };
            let c = wide::candidate(scene, &full_sample, wide_params, wide_builder, pixels)?;
            let total = |c: &Candidate| {
                c.estimate
                    .as_ref()
                    .map_or(f64::INFINITY, |e| e.total_seconds())
            };
            let generic = candidates
                .iter()
                .find(|g| (g.bv, g.builder, g.wide) == (bv, builder, false))
                .map_or(f64::INFINITY, total);
            wide_won = total(&c) <= generic;
            candidates.push(c);
            if wide_won {
                (BvKind::Aabb, wide_builder)
            } else {
                (bv, builder)
            }
        }
        _ => (bv, builder),
    };
    let last = levels.last().expect("at least one level");
    Ok(AutoChoice {
        bv,
        builder,
        wide: wide_won,
        candidates,
        sample_primary: last.sample.primary.len(),
        sample_shadow: last.sample.shadow.len(),
        evaluated_prims: last.prims.len(),
        seconds: start.seconds(),
    })
}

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
