//! The trade report: which configuration to pick for a scene. For each BV kind × builder ×
//! traversal × arity it measures build time, tree size, SAH cost, the lecture's `n`, `m`, `p`,
//! `B`, `l`, and MRays/s; fits `T = n·B + m·l` to the measured trace times; prices the
//! accuracy knobs (binned-SAH bins against the full sweep, fast against watertight triangle
//! tests, reinsertion after the build); and checks `--bv auto --builder auto` (`render::auto::choose`) against the best
//! measured configuration. Markdown on stdout, one SVG plot per scene (build time against
//! trace time, the Pareto front marked).
//!
//! ```text
//! cargo run --release --example trade_report > docs/trade-report.md       # default sweep
//! cargo run --release --example trade_report -- --full SCENE…             # the full product
//! cargo run --release --example trade_report -- --side 64 --svg-dir /tmp a.nff b.obj
//! ```
//!
//! Flags: `--full` (or `TRADE_FULL=1`): 14 kinds × 11 builders × 3 traversals × 3 arities
//! rather than the default sweep; `--side N`: sample N × N of the render's pixels (default
//! 128); `--render N`: the render the totals are priced for, N × N pixels (default 512);
//! `--build-cap S` (or `TRADE_BUILD_CAP`): skip a configuration whose build, estimated from a
//! build over 1024 primitives, exceeds S seconds (default 20); `--svg-dir DIR` (default
//! `docs`); `--auto-only`: no sweep, just auto and its pick measured. Without scene arguments: SPD balls4 and rings and the CGAL bunny from `../shared`.
//!
//! Everything runs on one thread. A configuration's *total* is its build plus its measured
//! trace time of the sample scaled to the whole render (primary rays by closest hit, the
//! shadow rays their hits cast by any hit, as the renderer traces them).

mod knobs;
mod packets;
mod plot;
mod report;
#[path = "../support/mod.rs"]
mod support;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

use bvhrender::bvh::build::{BuildParams, BuilderKind, DEFAULT_REINSERTION_ROUNDS};
use bvhrender::bvh::traverse::Ordered;
use bvhrender::bvh::volume::{Aabb, BvKind};
use bvhrender::bvh::wide::{WideBvh, WideParams};
use bvhrender::bvh::TraversalKind;
use bvhrender::geometry::{Fast, Shape};
use bvhrender::render::auto::{choose, AutoAxes, AutoChoice, PROBE_PRIMS};
use bvhrender::render::camera::{resolve, CameraOverride};
use bvhrender::render::measure::{
    evenly_spread, measure, measure_typed, nlogn, on_one_thread, probe_build_seconds, Measured,
    RaySample, Stopwatch, Timing,
};
use bvhrender::scene::{load, Scene};
use knobs::knobs;
use plot::{fit, median, pareto, plot};
use report::scene_report;

/// One point of the sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Config {
    bv: usize,
    builder: usize,
    traversal: usize,
    arity: usize,
}

impl Config {
    fn new(bv: BvKind, builder: BuilderKind, traversal: TraversalKind, arity: usize) -> Self {
        Self {
            bv: BvKind::ALL.iter().position(|&k| k == bv).unwrap(),
            builder: BuilderKind::ALL.iter().position(|&k| k == builder).unwrap(),
            traversal: TraversalKind::ALL
                .iter()
                .position(|&k| k == traversal)
                .unwrap(),
            arity,
        }
    }
    fn bv(self) -> BvKind {
        BvKind::ALL[self.bv]
    }
    fn builder(self) -> BuilderKind {
        BuilderKind::ALL[self.builder]
    }
    fn traversal(self) -> TraversalKind {
        TraversalKind::ALL[self.traversal]
    }
    fn label(self) -> String {
        format!(
            "{} {} {} ×{}",
            self.bv(),
            self.builder(),
            self.traversal(),
            self.arity
        )
    }
}

/// A measured configuration and what it costs a whole render.
#[derive(Clone, Copy)]
struct Row {
    config: Config,
    m: Measured,
    /// Trace seconds for the whole render (the sample's, scaled).
    trace: f64,
}

impl Row {
    fn total(&self) -> f64 {
        self.m.build_seconds + self.trace
    }
    fn ns_per_ray(&self) -> f64 {
        self.m.trace_seconds * 1e9 / self.m.rays().max(1) as f64
    }
    fn per_ray(&self) -> (f64, f64, f64) {
        let c = self.m.counts();
        let r = self.m.rays().max(1) as f64;
        (
            c.bv_tests as f64 / r,
            c.bv_hits as f64 / r,
            c.prim_tests as f64 / r,
        )
    }
}

struct Options {
    full: bool,
    auto_only: bool,
    side: u32,
    render: u32,
    build_cap: f64,
    svg_dir: PathBuf,
    scenes: Vec<PathBuf>,
}

fn options() -> Options {
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared");
    let mut o = Options {
        full: std::env::var("TRADE_FULL").is_ok_and(|v| v == "1"),
        auto_only: false,
        side: 128,
        render: 512,
        build_cap: std::env::var("TRADE_BUILD_CAP")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(20.0),
        svg_dir: PathBuf::from("docs"),
        scenes: Vec::new(),
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| {
            args.next()
                .unwrap_or_else(|| panic!("{name} needs a value"))
        };
        match a.as_str() {
            "--full" => o.full = true,
            "--auto-only" => o.auto_only = true,
            "--side" => o.side = value("--side").parse().expect("--side N"),
            "--render" => o.render = value("--render").parse().expect("--render N"),
            "--build-cap" => o.build_cap = value("--build-cap").parse().expect("--build-cap S"),
            "--svg-dir" => o.svg_dir = PathBuf::from(value("--svg-dir")),
            _ => o.scenes.push(PathBuf::from(a)),
        }
    }
    if o.scenes.is_empty() {
        o.scenes = vec![
            shared.join("spd/balls4.nff"),
            shared.join("meshes/cgal-bunny00.obj"),
            shared.join("spd/rings.nff"),
        ];
    }
    o.side = o.side.clamp(2, o.render);
    o
}

/// The default sweep: every kind with the binned SAH; the box, sphere and OBB with every
/// builder; the box and sphere with every traversal and arity. Ordered traversal and binary
/// trees unless varied.
fn default_sweep() -> Vec<Config> {
    use TraversalKind::*;
    let mut v = Vec::new();
    for bv in BvKind::ALL {
        v.push(Config::new(bv, BuilderKind::BinnedSah, Ordered, 2));
    }
    for bv in [BvKind::Aabb, BvKind::Sphere, BvKind::Obb] {
        for b in BuilderKind::ALL {
            v.push(Config::new(bv, b, Ordered, 2));
        }
    }
    for bv in [BvKind::Aabb, BvKind::Sphere] {
        for t in TraversalKind::ALL {
            for a in [2, 4, 8] {
                v.push(Config::new(bv, BuilderKind::BinnedSah, t, a));
            }
        }
    }
    v.sort();
    v.dedup();
    v
}

fn full_sweep() -> Vec<Config> {
    let mut v = Vec::new();
    for bv in BvKind::ALL {
        for b in BuilderKind::ALL {
            for t in TraversalKind::ALL {
                for a in [2, 4, 8] {
                    v.push(Config::new(bv, b, t, a));
                }
            }
        }
    }
    v
}

fn main() {
    let o = options();
    let started = Instant::now();
    let load_before = support::load_average();
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let mut out = String::new();
    let command = std::env::args().skip(1).collect::<Vec<_>>().join(" ");
    writeln!(
        out,
        "# The trade report: which configuration for which scene\n"
    )
    .unwrap();
    writeln!(
        out,
        "Generated by `cargo run --release --example trade_report{}{}` (examples/trade_report/) \
         on {} ({cores} cores), one thread, load average {load_before} (1, 5, 15 min) at the \
         start — the machine is shared: times are CPU time of the measuring thread \
         (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)`), each the fastest of 3 runs (builds over \
         0.5 s run once; the five best totals and auto's pick are measured twice and keep \
         the faster figures), and still best read as ratios.\n",
        if command.is_empty() { "" } else { " -- " },
        command,
        support::cpu_model()
    )
    .unwrap();
    writeln!(
        out,
        "**Rays.** The sweep traces a reduced sample: every {}-th pixel of a {r} × {r} render \
         in x and y ({s} × {s} primary rays by closest hit), plus the shadow rays their hits \
         cast (any hit). *Trace* and *total* are priced for the whole {r} × {r} render with \
         shadows (the sample's time × pixels / sampled pixels), one thread; *total* = build + \
         trace. Sweep: {}.\n",
        o.render / o.side,
        if o.full {
            "the full product, 14 BV kinds × 11 builders × 3 traversals × arity 2, 4, 8".to_string()
        } else {
            "the default — every BV kind with the binned SAH; aabb, sphere and obb with every \
             builder; aabb and sphere with every traversal and arity 2, 4, 8; ordered \
             traversal and binary trees unless varied (`--full` or `TRADE_FULL=1` for the \
             full product)"
                .to_string()
        },
        r = o.render,
        s = o.side,
    )
    .unwrap();
    writeln!(
        out,
        "Columns: *n* BV tests, *m* BV hits, *p* primitive tests per ray; *B*, *l*: ns per BV \
         test and per primitive test, timed in tight loops over the tests of unpruned walks \
         (as `examples/bv_costs.rs`); *model*: error of `n·B + p·l` (those measured B, l) \
         against the measured trace time per ray; *fit*: error of `n·B + m·l` with B and l \
         fitted by least squares to all configurations of the same BV kind (the lecture's \
         model).\n"
    )
    .unwrap();
    let mut summary = Vec::new();
    for path in &o.scenes {
        // One thread for everything, so that the top-down builders' parallel fits run on it
        // too and the CPU-time stopwatch sees all the work.
        match on_one_thread(|| scene_report(path, &o)) {
            Ok((text, line)) => {
                out.push_str(&text);
                summary.push(line);
            }
            Err(e) => eprintln!("{}: {e}; skipped", path.display()),
        }
    }
    let mut head = String::new();
    writeln!(head, "## Summary\n").unwrap();
    writeln!(
        head,
        "| scene | prims | best total (measured) | auto's pick | auto's total (measured) | \
         ratio | best with auto's axes | ratio | auto took | T = n·B + m·l fit, median \\|err\\| | \
         noise (same tree twice) |"
    )
    .unwrap();
    writeln!(
        head,
        "| --- | ---: | --- | --- | ---: | ---: | --- | ---: | ---: | ---: | ---: |"
    )
    .unwrap();
    for l in &summary {
        head.push_str(l);
    }
    writeln!(
        head,
        "\nThe sweep is the generic layout, where every configuration is counted. On scenes of \
         triangles only, the renderer traces through the wide SIMD layout by default instead \
         (`--layout auto`): each such scene's knobs table has its row, which beats every \
         generic configuration here.\n\nTotal run time {:.0} s; load average at the end {}.\n",
        started.elapsed().as_secs_f64(),
        support::load_average()
    )
    .unwrap();
    // The summary goes after the preamble, before the scenes.
    let split = out.find("\n## ").map_or(out.len(), |i| i + 1);
    out.insert_str(split, &head);
    print!("{out}");
}
