//! bvhrender against obvhs 0.4 on the same triangles and the same rays (issue #7 item 1, #8).
//!
//! Three kinds of group, one per scene, so the report puts the configurations side by side:
//!
//! - `build/<scene>`: tree construction from a triangle slice (the conversion of the
//!   triangles into each library's own type is done once, outside the timing);
//! - `closest/<scene>`: closest hit of the 640×480 primary rays of the renderer's camera
//!   (the scene's camera, else `auto_frame` of the mesh bounds; 320×240 for the
//!   million-triangle mesh);
//! - `shadow/<scene>`: any hit of the shadow rays from those primary hits towards the
//!   scene's first light (else the renderer's default light), built as the renderer builds
//!   them (origin offset along the geometric normal, `t` in `[SHADOW_T_MIN, reach]`).
//!
//! Configurations: `wide` is the fast path ([`bvhrender::bvh::wide::WideBvh`], binned SAH,
//! `wide-sweep` from the full-sweep SAH, `wide-quality` from the full-sweep SAH and reinsertion)
//! in the layout it picks itself (8-wide AVX2 where
//! the CPU has it), `wide4` the same tree forced to the 4-wide SSE2 layout, `generic` the generic ordered traversal of a
//! binary binned-SAH `Bvh<Aabb>`; `obvhs-bvh2-*` and `obvhs-cwbvh-*` are obvhs's BVH2 and
//! CWBVH traversals over its PLOC presets. obvhs is given this crate's watertight triangle
//! test as its intersection callback (the `-wt` suffix) so that every configuration answers
//! the same question; `obvhs-cwbvh-medium-mt` uses obvhs's own Möller–Trumbore test as it
//! ships. Before anything is timed, every configuration's answers are compared ray by ray
//! with `generic`: same hit or miss, `t` within 1e-4 relative, a different primitive only at
//! a tie (the other primitive's watertight `t` equal to ours within the same tolerance).
//! The `-mt` configuration may also disagree where a ray crosses a shared edge (MT is not
//! watertight: it misses the nearer surface and finds one behind it, or none); those rays
//! are counted and printed, and may be at most 1 in 10⁴.
//!
//! With `--features bench-embree` (needs the system's Embree 3: Debian's `libembree-dev`),
//! `embree-medium` joins the build, closest and shadow groups: Embree 3's scene of
//! `RTC_BUILD_QUALITY_MEDIUM`, built on a device of one thread, traced with `rtcIntersect1`
//! and `rtcOccluded1` with the same `tnear`/`tfar` as ours (no culling, as ours). Its
//! triangle test is neither watertight nor our rounding, so like `-mt` it may disagree on
//! rays through shared edges (counted, at most 1 in 10⁴ + 1). The binding is
//! `benches/embree/mod.rs`.
//!
//! Scenes: `bunny`, `armadillo`, `samurai` (from `../shared/meshes`), `gears` (SPD), and
//! the bunny subdivided (each triangle split into four) once and twice: `bunny-x4` (302k)
//! and `bunny-x16` (1.2M). Without `../shared` the scenes are skipped with a message.
//!
//! Run one group quickly (the scene is then the only one loaded and built):
//!
//! ```text
//! cargo bench --bench compare -- 'closest/bunny/' --warm-up-time 1 --measurement-time 3
//! ```
//!
//! (the trailing `/` keeps `closest/bunny-x4` and `-x16` out, as it does for criterion's own
//! filter).
//!
//! `COMPARE_SCENES=bunny,samurai` limits the scenes too. `COMPARE_QUICK=1` replaces the
//! criterion query groups by a table of best-of-N interleaved rounds (see `quick_table`),
//! the steadier figure on a loaded machine. Each scene first prints its tree
//! statistics (build times, SAH costs with unit costs, bytes per triangle) to stderr.

mod check;
mod obvhs_peer;
mod ours;
mod scenes;
#[path = "../support/mod.rs"]
mod support;

#[cfg(feature = "bench-embree")]
#[path = "../embree/mod.rs"]
mod embree;
#[cfg(feature = "bench-embree")]
mod embree_peer;

use std::hint::black_box;
use std::time::{Duration, Instant};

use bvhrender::geometry::Ray;
use criterion::{BenchmarkId, Criterion, Throughput};

use check::{check, Answer};
use scenes::{load_scenes, Bench};

/// What a query group asks of every ray.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Query {
    /// The closest hit: `(t, primitive)`.
    Closest,
    /// Whether anything is hit: `Some((0, 0))` for a hit.
    Occluded,
}

impl Query {
    /// An occlusion answer in the form every answer takes.
    pub fn occluded(hit: bool) -> Answer {
        hit.then_some((0.0, 0))
    }
}

/// A peer's tree as the query groups trace it, one ray at a time. `ob` is the same ray in
/// obvhs's type, converted once outside the timing.
pub trait Tracer: Sync {
    fn trace(&self, query: Query, ray: &Ray, ob: &obvhs::ray::Ray) -> Answer;
}

/// A peer's tree as the batch groups trace it: a whole slice of rays at once (`ob`: the same
/// rays in obvhs's type, converted once outside the timing).
pub trait BatchTracer {
    fn trace_batch(&self, query: Query, rays: &[Ray], ob: &[obvhs::ray::Ray], out: &mut [Answer]);
}

/// How many answers of a view may disagree with the reference's, of `rays`.
#[derive(Clone, Copy, Debug)]
pub enum Tolerance {
    /// None: the same hits, ties aside.
    Exact,
    /// A triangle test that is not watertight: at most 1 in 10⁴ rays (through shared edges),
    /// plus `extra`.
    SharedEdges { extra: usize },
}

impl Tolerance {
    fn allowed(self, rays: usize) -> usize {
        match self {
            Tolerance::Exact => 0,
            Tolerance::SharedEdges { extra } => rays / 10_000 + extra,
        }
    }
}

/// One row of the closest and shadow groups.
pub struct View<'a> {
    pub name: String,
    pub tracer: Box<dyn Tracer + 'a>,
    pub tolerance: Tolerance,
}

/// One row of the batch groups.
pub struct BatchView<'a> {
    pub name: String,
    pub tracer: Box<dyn BatchTracer + 'a>,
}

/// One row of the build groups: builds over the scene and returns something to keep.
pub struct BuildView<'a> {
    pub name: String,
    pub build: Box<dyn Fn() -> usize + 'a>,
}

/// A tracer's single rays as a batch: what the batch groups compare the batch queries with.
pub struct Singles<'a>(pub &'a dyn Tracer);

impl BatchTracer for Singles<'_> {
    fn trace_batch(&self, query: Query, rays: &[Ray], ob: &[obvhs::ray::Ray], out: &mut [Answer]) {
        for ((r, ob), o) in rays.iter().zip(ob).zip(out) {
            *o = self.0.trace(query, r, ob);
        }
    }
}

/// Whether `COMPARE_QUICK` asks for interleaved rounds instead of criterion groups.
fn quick() -> bool {
    std::env::var_os("COMPARE_QUICK").is_some()
}

/// `COMPARE_ROUNDS`, else `default`.
fn rounds(default: usize) -> usize {
    std::env::var("COMPARE_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(default)
}

/// The best of `rounds` interleaved rounds of each of `runs`, in seconds: every run once per
/// round, so all are exposed to the same background load, and the minimum drops the rounds a
/// busy machine slowed down.
fn best_of_rounds(rounds: usize, runs: usize, mut run: impl FnMut(usize)) -> Vec<f64> {
    let mut best = vec![f64::INFINITY; runs];
    for _ in 0..rounds {
        for (k, b) in best.iter_mut().enumerate() {
            let start = Instant::now();
            run(k);
            *b = b.min(start.elapsed().as_secs_f64());
        }
    }
    best
}

/// The positional filters given to criterion, without option values, for deciding which
/// scenes to load at all.
fn filters() -> Vec<String> {
    const WITH_VALUE: [&str; 16] = [
        "--warm-up-time",
        "--measurement-time",
        "--sample-size",
        "--save-baseline",
        "--baseline",
        "--baseline-lenient",
        "--load-baseline",
        "--output-format",
        "--plotting-backend",
        "--noise-threshold",
        "--confidence-level",
        "--significance-level",
        "--nresamples",
        "--profile-time",
        "--color",
        "--format",
    ];
    let mut out = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if WITH_VALUE.contains(&a.as_str()) {
            args.next();
        } else if !a.starts_with('-') {
            out.push(a);
        }
    }
    out
}

/// Whether group `id` (such as `closest/bunny`) may be selected by the filters.
fn wanted(id: &str, filters: &[String]) -> bool {
    filters.is_empty()
        || filters.iter().any(|f| {
            // A regex: judge by its literal prefix.
            let f = f
                .split(|c: char| "()|[]*+?^$\\.".contains(c))
                .next()
                .unwrap_or("");
            id.contains(f) || f.starts_with(&format!("{id}/"))
        })
}

/// The query groups, the batch groups and the build group, by name.
const QUERY_GROUPS: [(&str, Query); 2] = [("closest", Query::Closest), ("shadow", Query::Occluded)];
const BATCH_GROUPS: [&str; 3] = ["batch-closest", "batch-occluded", "batch-shadow"];

/// One line of a scene's tree statistics: build time, SAH cost and tree bytes per triangle.
fn stat_line(what: &str, t: Duration, sah: f64, bytes: usize, tris: usize) {
    eprintln!(
        "  {what:<28} build {:>9.2} ms  SAH {sah:>8.3}  {:>6.2} B/tri",
        t.as_secs_f64() * 1e3,
        bytes as f64 / tris as f64
    )
}

fn time<T>(f: impl FnOnce() -> T) -> (T, Duration) {
    let start = Instant::now();
    let out = f();
    (out, start.elapsed())
}

/// `build/<scene>`: every peer's build views.
fn bench_build(c: &mut Criterion, b: &Bench) {
    let ob = obvhs_peer::triangles(&b.tris);
    let one = ours::single_thread();
    let mut views = ours::build_views(&b.tris, &one);
    views.extend(obvhs_peer::build_views(&ob));
    #[cfg(feature = "bench-embree")]
    views.extend(embree_peer::build_views(&b.tris));
    if quick() {
        let rounds = rounds(5);
        let best = best_of_rounds(rounds, views.len(), |k| {
            black_box((views[k].build)());
        });
        eprintln!(
            "compare: build/{}: best of {rounds} interleaved rounds",
            b.name
        );
        for (v, t) in views.iter().zip(&best) {
            eprintln!(
                "  {:<26} {:>9.2} ms  {:>6.2} Mtris/s  {:.2}x wide's time",
                v.name,
                t * 1e3,
                b.tris.len() as f64 / t / 1e6,
                t / best[0]
            );
        }
        return;
    }
    let mut g = c.benchmark_group(format!("build/{}", b.name));
    g.sample_size(10);
    g.throughput(Throughput::Elements(b.tris.len() as u64));
    for v in &views {
        g.bench_function(v.name.as_str(), |bch| bch.iter(|| black_box((v.build)())));
    }
    g.finish();
}

/// Everything built over one scene for the query and batch groups, by peer.
struct Built {
    ours: ours::Trees,
    obvhs: obvhs_peer::Trees,
    #[cfg(feature = "bench-embree")]
    embree: embree::Scene,
}

impl Built {
    /// Builds everything once, printing build times, SAH costs and memory.
    fn new(b: &Bench) -> Self {
        eprintln!(
            "compare: {}: tree statistics (SAH with unit costs; bytes/tri = tree only)",
            b.name
        );
        Built {
            ours: ours::Trees::new(&b.tris),
            obvhs: obvhs_peer::Trees::new(&b.tris),
            #[cfg(feature = "bench-embree")]
            embree: embree_peer::scene(&b.tris),
        }
    }

    /// The table of views of the closest and shadow groups: the reference (`generic`) first.
    fn views<'a>(&'a self, tris: &'a [bvhrender::geometry::Triangle]) -> Vec<View<'a>> {
        let mut views = self.ours.views(tris);
        views.extend(self.obvhs.views(tris));
        #[cfg(feature = "bench-embree")]
        views.push(embree_peer::view(&self.embree));
        views
    }

    /// The table of views of the batch groups: the single-ray loop of the fast path first.
    fn batch_views(&self) -> Vec<BatchView<'_>> {
        #[allow(unused_mut)]
        let mut views = self.ours.batch_views();
        #[cfg(feature = "bench-embree")]
        views.extend(embree_peer::batch_views(&self.embree));
        views
    }
}

fn bench_queries(c: &mut Criterion, b: &Bench, built: &Built, filters: &[String]) {
    let views = built.views(&b.tris);
    for (group, query) in QUERY_GROUPS {
        if !wanted(&format!("{group}/{}", b.name), filters) {
            continue;
        }
        let rays = match query {
            Query::Closest => &b.primary,
            Query::Occluded => &b.shadow,
        };
        let ob_rays: Vec<obvhs::ray::Ray> = rays.iter().map(obvhs_peer::ray).collect();
        let answers = |v: &View<'_>| -> Vec<Answer> {
            rays.iter()
                .zip(&ob_rays)
                .map(|(r, o)| v.tracer.trace(query, r, o))
                .collect()
        };
        // Every view answers every ray, and must agree with the reference before it is timed.
        let want = answers(&views[0]);
        for v in &views[1..] {
            let what = format!("{group}/{}/{}", b.name, v.name);
            let allowed = v.tolerance.allowed(rays.len());
            check(&what, &b.tris, rays, &want, &answers(v), allowed);
        }
        let hits = want.iter().filter(|a| a.is_some()).count();
        eprintln!(
            "compare: {group}/{}: {} rays, {hits} hit; all configurations agree",
            b.name,
            rays.len()
        );
        let trace_all = |v: &View<'_>| {
            rays.iter()
                .zip(&ob_rays)
                .filter(|(r, o)| v.tracer.trace(query, black_box(r), black_box(o)).is_some())
                .count()
        };
        let id = format!("{group}/{}", b.name);
        if quick() {
            quick_table(&id, rays.len(), &views, trace_all, |_view| {
                #[cfg(feature = "parallel")]
                return Some(ours::threads_against_one(
                    rounds(7),
                    _view,
                    query,
                    rays,
                    &ob_rays,
                ));
                #[cfg(not(feature = "parallel"))]
                None
            });
            continue;
        }
        let names = views.iter().map(|v| v.name.as_str());
        criterion_group(c, id, rays.len(), names, |k| trace_all(&views[k]));
    }
}

/// A criterion group of `items` per iteration, one function per name, `run(k)` the `k`-th.
fn criterion_group<'n>(
    c: &mut Criterion,
    id: String,
    items: usize,
    names: impl Iterator<Item = &'n str>,
    mut run: impl FnMut(usize) -> usize,
) {
    let mut g = c.benchmark_group(id);
    g.throughput(Throughput::Elements(items as u64));
    g.sample_size(10);
    for (k, name) in names.enumerate() {
        g.bench_function(BenchmarkId::from_parameter(name), |bch| bch.iter(|| run(k)));
    }
    g.finish();
}

/// The `COMPARE_QUICK` table of a query group: MRays/s of every view and its ratio to the fast
/// path, and (from `threads`: rayon's thread count, the best seconds on its pool and on one
/// thread) the fast path on every thread against itself on one.
fn quick_table(
    id: &str,
    rays: usize,
    views: &[View<'_>],
    trace_all: impl Fn(&View<'_>) -> usize,
    threads: impl Fn(&View<'_>) -> Option<(usize, f64, f64)>,
) {
    let rounds = rounds(7);
    let best = best_of_rounds(rounds, views.len(), |k| {
        black_box(trace_all(&views[k]));
    });
    let fast = views.iter().position(|v| v.name == "wide");
    let wide = fast.map_or(f64::NAN, |k| best[k]);
    if let Some((n, par, one)) = fast.and_then(|k| threads(&views[k])) {
        eprintln!(
            "compare: {id}: wide on {n} threads {:.2} MRays/s, on 1 {:.2}: {:.2}x",
            rays as f64 / par / 1e6,
            rays as f64 / one / 1e6,
            one / par
        );
    }
    eprintln!("compare: {id}: best of {rounds} interleaved rounds");
    for (v, t) in views.iter().zip(&best) {
        eprintln!(
            "  {:<26} {:>7.2} MRays/s  wide is {:.2}x",
            v.name,
            rays as f64 / t / 1e6,
            t / wide
        );
    }
}

/// Batch groups (issue #14): `batch-closest/<scene>` (primary rays in 4×4 tiles, closest
/// hit), `batch-occluded/<scene>` (the same rays as occlusion queries: primary-like rays) and
/// `batch-shadow/<scene>` (the shadow rays, in the order of their pixels). Views: our
/// single-ray loop (`wide`, `wide4`) against the batch query (`wide-batch`, `wide4-batch`),
/// whose answers must equal the single-ray ones exactly; with `bench-embree`, Embree 3's
/// `rtcIntersect1`/`rtcOccluded1` on the same order and `rtcIntersect16`/`rtcOccluded16` on
/// the same 4×4 tiles (context flagged coherent). obvhs 0.4 has no batch or packet query.
/// `COMPARE_QUICK=1` prints best-of-N interleaved rounds instead of criterion groups.
fn bench_batches(c: &mut Criterion, b: &Bench, built: &Built, filters: &[String]) {
    let tiles = scenes::batch_tiles(&b.primary);
    let views = built.batch_views();
    for group in BATCH_GROUPS {
        if !wanted(&format!("{group}/{}", b.name), filters) {
            continue;
        }
        let query = if group == "batch-closest" {
            Query::Closest
        } else {
            Query::Occluded
        };
        let rays: &[Ray] = if group == "batch-shadow" {
            &b.shadow
        } else {
            &tiles
        };
        let ob_rays: Vec<obvhs::ray::Ray> = rays.iter().map(obvhs_peer::ray).collect();
        let answers: Vec<Vec<Answer>> = views
            .iter()
            .map(|v| {
                let mut o = vec![None; rays.len()];
                v.tracer.trace_batch(query, rays, &ob_rays, &mut o);
                o
            })
            .collect();
        let id = format!("{group}/{}", b.name);
        check::batches(&id, &views, &answers);
        eprintln!(
            "compare: {id}: {} rays, {} hit; wide batches equal wide single rays",
            rays.len(),
            answers[0].iter().filter(|a| a.is_some()).count()
        );
        let mut out = vec![None; rays.len()];
        if quick() {
            let rounds = rounds(7);
            let best = best_of_rounds(rounds, views.len(), |k| {
                views[k]
                    .tracer
                    .trace_batch(query, black_box(rays), &ob_rays, &mut out);
                black_box(&out);
            });
            eprintln!("compare: {id}: best of {rounds} interleaved rounds");
            for (v, t) in views.iter().zip(&best) {
                eprintln!(
                    "  {:<18} {:>7.2} MRays/s  wide-batch is {:.2}x",
                    v.name,
                    rays.len() as f64 / t / 1e6,
                    t / best[1]
                );
            }
            continue;
        }
        let names = views.iter().map(|v| v.name.as_str());
        criterion_group(c, id, rays.len(), names, |k| {
            views[k]
                .tracer
                .trace_batch(query, black_box(rays), &ob_rays, &mut out);
            out.iter().filter(|a| a.is_some()).count()
        });
    }
}

fn main() {
    if let Ok(kind) = std::env::var("COMPARE_PROFILE") {
        return ours::profile(&kind);
    }
    let mut c = Criterion::default().configure_from_args();
    let filters = filters();
    for b in load_scenes(&filters) {
        if wanted(&format!("build/{}", b.name), &filters) {
            bench_build(&mut c, &b);
        }
        let wants = |groups: &[&str]| {
            groups
                .iter()
                .any(|g| wanted(&format!("{g}/{}", b.name), &filters))
        };
        let queries = wants(&QUERY_GROUPS.map(|(g, _)| g));
        if queries || wants(&BATCH_GROUPS) {
            let built = Built::new(&b);
            if queries {
                bench_queries(&mut c, &b, &built, &filters);
            }
            bench_batches(&mut c, &b, &built, &filters);
        }
    }
    c.final_summary();
}
