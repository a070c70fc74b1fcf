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

mod support;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

use bvhrender::bvh::build::{BuildParams, BuilderKind, DEFAULT_REINSERTION_ROUNDS};
use bvhrender::bvh::traverse::Ordered;
use bvhrender::bvh::volume::{Aabb, BvKind};
use bvhrender::bvh::wide::{self, WideBvh};
use bvhrender::bvh::TraversalKind;
use bvhrender::geometry::{Fast, Shape};
use bvhrender::render::auto::{choose, AutoAxes, AutoChoice, PROBE_PRIMS};
use bvhrender::render::camera::{resolve, CameraOverride};
use bvhrender::render::measure::{
    evenly_spread, measure, measure_typed, nlogn, on_one_thread, probe_build_seconds, Measured,
    RaySample, Stopwatch, Timing,
};
use bvhrender::scene::{load, Scene};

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
        "Generated by `cargo run --release --example trade_report{}{}` (examples/trade_report.rs) \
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

/// The report of one scene and its summary row.
fn scene_report(path: &Path, o: &Options) -> Result<(String, String), String> {
    let name = path
        .file_stem()
        .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
    eprintln!("{name}: loading");
    let scene = load(path).map_err(|e| e.to_string())?;
    let camera = resolve(
        &scene,
        &CameraOverride::default(),
        Some((o.render, o.render)),
    )
    .map_err(|(_, e)| e.to_string())?;
    let stride = o.render / o.side;
    let sample = RaySample::new(&scene, &camera, stride, true).map_err(|e| e.to_string())?;
    let scale = (o.render as f64 * o.render as f64) / sample.primary.len().max(1) as f64;
    let params = BuildParams::new();
    let probe = evenly_spread(&scene.shapes, PROBE_PRIMS);
    let probe_scale = nlogn(scene.shapes.len()) / nlogn(probe.len());
    let configs = if o.auto_only {
        Vec::new()
    } else if o.full {
        full_sweep()
    } else {
        default_sweep()
    };
    let mut rows: Vec<Row> = Vec::new();
    let mut skipped: Vec<(String, String)> = Vec::new();
    let mut estimates: BTreeMap<(usize, usize), f64> = BTreeMap::new();
    let cones = scene.shapes.iter().any(|s| matches!(s, Shape::Cone(_)));
    let t0 = Instant::now();
    for (i, &c) in configs.iter().enumerate() {
        let key = (c.bv, c.builder);
        let guess = match estimates.get(&key) {
            Some(&g) => g,
            None => {
                let g = probe_build_seconds(&probe, c.bv(), c.builder(), &params)
                    .map_err(|e| e.to_string())?
                    * probe_scale;
                estimates.insert(key, g);
                g
            }
        };
        if guess > o.build_cap {
            let why = format!(
                "build estimated at {guess:.0} s from {} primitives (cap {:.0} s){}",
                probe.len(),
                o.build_cap,
                if cones && c.bv() == BvKind::Kdop26 {
                    "; k-DOP26 fits of cones are slow"
                } else {
                    ""
                }
            );
            skipped.push((c.label(), why));
            continue;
        }
        let p = params.with_arity(c.arity);
        let m = measure(
            &scene.shapes,
            &sample,
            c.bv(),
            c.builder(),
            c.traversal(),
            &p,
            &Timing::REPORT,
        )
        .map_err(|e| e.to_string())?;
        rows.push(Row {
            config: c,
            m,
            trace: m.trace_seconds * scale,
        });
        eprintln!(
            "{name}: [{}/{}] {} build {:.3} s, trace {:.3} s ({:.0} s so far)",
            i + 1,
            configs.len(),
            c.label(),
            m.build_seconds,
            m.trace_seconds * scale,
            t0.elapsed().as_secs_f64()
        );
    }

    // Auto, priced for the same render, and its pick measured like the rest.
    eprintln!("{name}: auto");
    let axes = AutoAxes::both(TraversalKind::Ordered);
    let auto = choose(&scene, &camera, &params, &axes).map_err(|e| e.to_string())?;
    let auto_config = Config::new(auto.bv, auto.builder, TraversalKind::Ordered, 2);
    // The contenders — the five best totals and auto's pick — measured once more: a
    // disturbed run only ever reads slow, so each keeps its faster figures.
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&a, &b| rows[a].total().total_cmp(&rows[b].total()));
    let mut again: Vec<usize> = order.into_iter().take(5).collect();
    if let Some(i) = rows.iter().position(|r| r.config == auto_config) {
        if !again.contains(&i) {
            again.push(i);
        }
    }
    for i in again {
        let c = rows[i].config;
        let m = measure(
            &scene.shapes,
            &sample,
            c.bv(),
            c.builder(),
            c.traversal(),
            &params.with_arity(c.arity),
            &Timing::REPORT,
        )
        .map_err(|e| e.to_string())?;
        let r = &mut rows[i];
        r.m.build_seconds = r.m.build_seconds.min(m.build_seconds);
        if m.trace_seconds < r.m.trace_seconds {
            r.m.trace_seconds = m.trace_seconds;
            r.trace = m.trace_seconds * scale;
        }
    }
    let auto_row = match rows.iter().find(|r| r.config == auto_config) {
        Some(r) => *r,
        None => {
            let m = measure(
                &scene.shapes,
                &sample,
                auto.bv,
                auto.builder,
                TraversalKind::Ordered,
                &params,
                &Timing::REPORT,
            )
            .map_err(|e| e.to_string())?;
            Row {
                config: auto_config,
                m,
                trace: m.trace_seconds * scale,
            }
        }
    };

    // The lecture's model, fitted per BV kind over builders, traversals and arities.
    let mut fits: BTreeMap<usize, (f64, f64)> = BTreeMap::new();
    for k in 0..BvKind::ALL.len() {
        let pts: Vec<(f64, f64, f64)> = rows
            .iter()
            .filter(|r| r.config.bv == k)
            .map(|r| {
                let (n, m, _) = r.per_ray();
                (n, m, r.ns_per_ray())
            })
            .collect();
        if let Some(f) = fit(&pts) {
            fits.insert(k, f);
        }
    }
    let all: Vec<(f64, f64, f64)> = rows
        .iter()
        .map(|r| {
            let (n, m, _) = r.per_ray();
            (n, m, r.ns_per_ray())
        })
        .collect();
    let global = fit(&all);
    let fit_err = |r: &Row| {
        fits.get(&r.config.bv).map(|&(b, l)| {
            let (n, m, _) = r.per_ray();
            100.0 * (n * b + m * l - r.ns_per_ray()) / r.ns_per_ray()
        })
    };
    let model_err = |r: &Row| {
        let (n, _, p) = r.per_ray();
        100.0 * (n * r.m.b_ns + p * r.m.l_ns - r.ns_per_ray()) / r.ns_per_ray()
    };

    // Without a scene graph the scene-graph builder builds the binned SAH's very tree, so the
    // two rows of a kind measure one tree twice: their difference is this run's noise.
    let noise: Vec<f64> = [BvKind::Aabb, BvKind::Sphere, BvKind::Obb]
        .iter()
        .filter_map(|&bv| {
            let find = |b| {
                rows.iter()
                    .find(|r| r.config == Config::new(bv, b, TraversalKind::Ordered, 2))
            };
            let (a, b) = (
                find(BuilderKind::BinnedSah)?,
                find(BuilderKind::SceneGraph)?,
            );
            Some(100.0 * (a.trace - b.trace).abs() / a.trace.min(b.trace))
        })
        .collect();
    let noise_text = if noise.is_empty() {
        "–".to_string()
    } else {
        noise
            .iter()
            .map(|n| format!("{n:.0} %"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut text = String::new();
    let prims = scene.shapes.len();
    writeln!(
        text,
        "## {name} ({prims} primitives; {} primary + {} shadow rays sampled)\n",
        sample.primary.len(),
        sample.shadow.len()
    )
    .unwrap();
    let svg_name = format!("trade-report-{name}.svg");
    let best = rows
        .iter()
        .min_by(|a, b| a.total().total_cmp(&b.total()))
        .copied();
    let best_axes = rows
        .iter()
        .filter(|r| r.config.traversal == 1 && r.config.arity == 2)
        .min_by(|a, b| a.total().total_cmp(&b.total()))
        .copied();
    let front = pareto(&rows);
    if let Some(b) = best {
        writeln!(
            text,
            "![build time against trace time, {name}]({svg_name})\n\n\
             **Pick:** {} — {:.3} s in all ({:.3} s build + {:.3} s trace). Pareto front \
             (no other configuration both builds and traces faster), fastest build first: {}.\n",
            b.config.label(),
            b.total(),
            b.m.build_seconds,
            b.trace,
            front
                .iter()
                .map(|&i| format!(
                    "{} ({:.3} + {:.3} s)",
                    rows[i].config.label(),
                    rows[i].m.build_seconds,
                    rows[i].trace
                ))
                .collect::<Vec<_>>()
                .join("; ")
        )
        .unwrap();
    }
    writeln!(
        text,
        "| BV | builder | traversal | arity | build (ms) | nodes | SAH | KiB | n | m | p | \
         B (ns) | l (ns) | MRays/s | trace (s) | total (s) | model | fit |"
    )
    .unwrap();
    writeln!(
        text,
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: \
         | ---: | ---: | ---: | ---: | ---: |"
    )
    .unwrap();
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&a, &b| rows[a].total().total_cmp(&rows[b].total()));
    for &i in &order {
        let r = &rows[i];
        let (n, m, p) = r.per_ray();
        let mark = if front.contains(&i) { " ◆" } else { "" };
        writeln!(
            text,
            "| {}{mark} | {} | {} | {} | {:.1} | {} | {:.1} | {:.0} | {n:.1} | {m:.1} | {p:.1} | \
             {:.2} | {:.1} | {:.2} | {:.3} | {:.3} | {:+.0} % | {} |",
            r.config.bv(),
            r.config.builder(),
            r.config.traversal(),
            r.config.arity,
            r.m.build_seconds * 1e3,
            r.m.tree.nodes,
            r.m.tree.sah_cost,
            r.m.tree.bytes as f64 / 1024.0,
            r.m.b_ns,
            r.m.l_ns,
            r.m.rays() as f64 / r.m.trace_seconds / 1e6,
            r.trace,
            r.total(),
            model_err(r),
            fit_err(r).map_or("–".into(), |e| format!("{e:+.0} %"))
        )
        .unwrap();
    }
    writeln!(
        text,
        "\n◆: on the Pareto front. Noise: binned and scene-graph build the same tree here \
         (no scene graph), and their trace times differ by {noise_text} (aabb, sphere, obb; \
         ordered, binary) — differences below that are not measured ones.\n"
    )
    .unwrap();
    if !skipped.is_empty() {
        writeln!(text, "Skipped ({}):\n", skipped.len()).unwrap();
        for (l, why) in &skipped {
            writeln!(text, "- {l}: {why}").unwrap();
        }
        writeln!(text).unwrap();
    }

    // The fit.
    writeln!(text, "### T = n·B + m·l, fitted\n").unwrap();
    writeln!(
        text,
        "| BV | configurations | fitted B (ns) | fitted l (ns) | measured B (ns) | measured l \
         (ns) | median \\|err\\| | max \\|err\\| |"
    )
    .unwrap();
    writeln!(
        text,
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
    )
    .unwrap();
    let mut all_errs = Vec::new();
    for (&k, &(b, l)) in &fits {
        let group: Vec<&Row> = rows.iter().filter(|r| r.config.bv == k).collect();
        let errs: Vec<f64> = group
            .iter()
            .filter_map(|r| fit_err(r))
            .map(f64::abs)
            .collect();
        all_errs.extend(&errs);
        let mb = group.iter().map(|r| r.m.b_ns).sum::<f64>() / group.len() as f64;
        let ml = group.iter().map(|r| r.m.l_ns).sum::<f64>() / group.len() as f64;
        writeln!(
            text,
            "| {} | {} | {b:.2} | {l:.2} | {mb:.2} | {ml:.2} | {:.0} % | {:.0} % |",
            BvKind::ALL[k],
            group.len(),
            median(&errs),
            errs.iter().copied().fold(0.0, f64::max)
        )
        .unwrap();
    }
    if let Some((b, l)) = global {
        let errs: Vec<f64> = all
            .iter()
            .map(|&(n, m, t)| (100.0 * (n * b + m * l - t) / t).abs())
            .collect();
        writeln!(
            text,
            "| *all kinds, one B and l* | {} | {b:.2} | {l:.2} | | | {:.0} % | {:.0} % |",
            all.len(),
            median(&errs),
            errs.iter().copied().fold(0.0, f64::max)
        )
        .unwrap();
    }
    let model_errs: Vec<f64> = rows.iter().map(|r| model_err(r).abs()).collect();
    writeln!(
        text,
        "\nPer kind (needs 3 configurations), the fitted model's median error is {:.0} %; the \
         unfitted `n·B + p·l` with the micro-benchmarked B and l has median error {:.0} % (it \
         leaves out the traversal's own bookkeeping — stack, ordering, the queue — so it reads \
         low).\n",
        median(&all_errs),
        median(&model_errs)
    )
    .unwrap();

    if !o.auto_only {
        knobs(&mut text, &scene, &sample, scale, &params);
    }

    // Auto.
    writeln!(text, "### Auto (`render::auto::choose`)\n").unwrap();
    let best_total = best.map_or(f64::NAN, |b| b.total());
    let best_axes_total = best_axes.map_or(f64::NAN, |b| b.total());
    writeln!(
        text,
        "Both axes free (ordered traversal, binary trees, shadows on, priced for {r} × {r}): \
         auto sampled {} primary + {} shadow rays on {} of the {prims} primitives and took \
         {:.3} s — {:.0} % of the best configuration's measured total. It picked **{} {}**, \
         predicted {:.3} s; measured {:.3} s ({:.3} s build + {:.3} s trace), {:.2}× the best \
         measured total over the sweep ({:.3} s, {}) and {:.2}× the best with auto's axes \
         (ordered, binary: {:.3} s, {}).\n",
        auto.sample_primary,
        auto.sample_shadow,
        auto.evaluated_prims,
        auto.seconds,
        100.0 * auto.seconds / best_total,
        auto.bv,
        auto.builder,
        auto.estimate().map_or(f64::NAN, |e| e.total_seconds()),
        auto_row.total(),
        auto_row.m.build_seconds,
        auto_row.trace,
        auto_row.total() / best_total,
        best_total,
        best.map_or("–".into(), |b| b.config.label()),
        auto_row.total() / best_axes_total,
        best_axes_total,
        best_axes.map_or("–".into(), |b| b.config.label()),
        r = o.render,
    )
    .unwrap();
    writeln!(
        text,
        "<details><summary>auto's candidates</summary>\n\n```text"
    )
    .unwrap();
    text.push_str(&auto.table());
    writeln!(text, "```\n</details>\n").unwrap();

    let svg = plot(&name, &rows, &front, best, Some(&auto_row), &auto);
    let svg_path = o.svg_dir.join(&svg_name);
    if let Err(e) = std::fs::write(&svg_path, svg) {
        eprintln!("cannot write {}: {e}", svg_path.display());
    }
    let summary = format!(
        "| {name} | {prims} | {} ({:.3} s) | {} {} | {:.3} s | {:.2} | {} ({:.3} s) | {:.2} | \
         {:.2} s | {:.0} % | {noise_text} |\n",
        best.map_or("–".into(), |b| b.config.label()),
        best_total,
        auto.bv,
        auto.builder,
        auto_row.total(),
        auto_row.total() / best_total,
        best_axes.map_or("–".into(), |b| b.config.label()),
        best_axes_total,
        auto_row.total() / best_axes_total,
        auto.seconds,
        median(&all_errs)
    );
    Ok((text, summary))
}

/// The accuracy knobs: binned-SAH bins against the full sweep, fast against watertight
/// triangle tests, and reinsertion after the build (box tree, ordered traversal, binary).
fn knobs(text: &mut String, scene: &Scene, sample: &RaySample, scale: f64, params: &BuildParams) {
    writeln!(text, "### Accuracy knobs (aabb, ordered, binary)\n").unwrap();
    writeln!(
        text,
        "| knob | build (ms) | SAH | n | p | trace (s) | total (s) |\n| --- | ---: | ---: | ---: \
         | ---: | ---: | ---: |"
    )
    .unwrap();
    let line = |text: &mut String, label: &str, m: &Measured| {
        let c = m.counts();
        let r = m.rays().max(1) as f64;
        writeln!(
            text,
            "| {label} | {:.1} | {:.1} | {:.1} | {:.1} | {:.3} | {:.3} |",
            m.build_seconds * 1e3,
            m.tree.sah_cost,
            c.bv_tests as f64 / r,
            c.prim_tests as f64 / r,
            m.trace_seconds * scale,
            m.build_seconds + m.trace_seconds * scale
        )
        .unwrap();
    };
    // Every knob in three interleaved rounds, each keeping its fastest build, trace and
    // B, l: a disturbance of the machine then hits one round of a knob, not all of them.
    let mut knobs: Vec<(String, Option<Measured>)> = [4, 8, 16, 32, 64]
        .iter()
        .map(|b| (format!("binned SAH, {b} bins"), None))
        .chain(
            [
                "full-sweep SAH",
                "watertight triangle test (default)",
                "fast triangle test (Möller–Trumbore, `Fast<P>`)",
                "full-sweep SAH + reinsertion (`--reinsertion 32`)",
                "binned SAH + reinsertion (`--reinsertion 32`)",
            ]
            .map(|l| (l.to_string(), None)),
        )
        .collect();
    let boxes = |builder, params: &BuildParams| {
        let ordered = TraversalKind::Ordered;
        measure(
            &scene.shapes,
            sample,
            BvKind::Aabb,
            builder,
            ordered,
            params,
            &Timing::REPORT,
        )
    };
    let reinserting = params.with_reinsertion_rounds(DEFAULT_REINSERTION_ROUNDS);
    for _ in 0..3 {
        for (k, (_, best)) in knobs.iter_mut().enumerate() {
            let m = match k {
                0..=4 => boxes(
                    BuilderKind::BinnedSah,
                    &params.with_bins([4, 8, 16, 32, 64][k]),
                ),
                5 => boxes(BuilderKind::Sah, params),
                6 => boxes(BuilderKind::BinnedSah, params),
                7 => measure_typed::<Aabb, Ordered, Fast<Shape>>(
                    Fast::slice(&scene.shapes),
                    sample,
                    BuilderKind::BinnedSah,
                    params,
                    &Timing::REPORT,
                ),
                8 => boxes(BuilderKind::Sah, &reinserting),
                _ => boxes(BuilderKind::BinnedSah, &reinserting),
            };
            let Ok(m) = m else { continue };
            *best = Some(match *best {
                None => m,
                Some(b) => Measured {
                    build_seconds: b.build_seconds.min(m.build_seconds),
                    trace_seconds: b.trace_seconds.min(m.trace_seconds),
                    b_ns: b.b_ns.min(m.b_ns),
                    l_ns: b.l_ns.min(m.l_ns),
                    ..b
                },
            });
        }
    }
    for (label, m) in &knobs {
        if let Some(m) = m {
            line(text, label, m);
        }
    }
    let wide = wide_layout(scene, sample);
    if let Some(w) = &wide {
        writeln!(
            text,
            "| the renderer's default here: wide layout ({}-wide SIMD, its binned build) | {:.1} | \
             {:.1} | {:.1} | {:.1} | {:.3} | {:.3} |",
            w.arity,
            w.build_seconds * 1e3,
            w.sah,
            w.n,
            w.p,
            w.trace_seconds * scale,
            w.build_seconds + w.trace_seconds * scale
        )
        .unwrap();
    }
    if let (Some(sweep), Some(moved)) = (knobs[5].1, knobs[8].1) {
        let per_ray = |m: &Measured| m.counts().bv_tests as f64 / m.rays().max(1) as f64;
        writeln!(
            text,
            "\nReinsertion after the full sweep takes the SAH from {:.1} to {:.1} and the node \
             tests per ray from {:.1} to {:.1}, so the trace takes {:.0} % of the sweep tree's \
             time, for {:.1}× its build time.",
            sweep.tree.sah_cost,
            moved.tree.sah_cost,
            per_ray(&sweep),
            per_ray(&moved),
            100.0 * moved.trace_seconds / sweep.trace_seconds,
            moved.build_seconds / sweep.build_seconds
        )
        .unwrap();
    }
    let (watertight, fast) = (knobs[6].1, knobs[7].1);
    let tris = scene
        .shapes
        .iter()
        .filter(|s| matches!(s, Shape::Triangle(_)))
        .count();
    if let (Some(w), Some(f)) = (watertight, fast) {
        writeln!(
            text,
            "\nBins buy build time for SAH quality (the full sweep is the limit). With the fast \
             triangle test the trace takes {:.0} % of the watertight test's time here ({} of \
             the {} primitives are triangles; l = {:.1} ns fast against {:.1} ns watertight), \
             and it buys that with leaks: on the \
             rays of `tests/watertight.rs` (from inside closed meshes at shared vertices and \
             edges) the watertight test leaks 0 of ~1.2 million rays, Möller–Trumbore 8 990 – \
             114 011 depending on the mesh (README, Robustness).\n",
            100.0 * f.trace_seconds / w.trace_seconds,
            tris,
            scene.shapes.len(),
            f.l_ns,
            w.l_ns
        )
        .unwrap();
    }
}

/// The wide layout's figures on a scene of triangles only.
struct WideFigures {
    arity: usize,
    build_seconds: f64,
    /// SAH cost with unit costs, as the other rows.
    sah: f64,
    /// Child boxes tested and triangle lanes tested per sample ray (the wide layout's `n` and
    /// `p`, from a counted pass).
    n: f64,
    p: f64,
    trace_seconds: f64,
}

/// Builds the renderer's default layout for triangle scenes (`WideBvh` with its tuned
/// parameters; best of 3 builds) and times the sample through it (best of 3 passes, closest
/// hit for primary and any hit for shadow rays, as `measure::trace_time` times the generic trees),
/// then counts `n` and `p` in a separate counted pass; `None` when the scene has other shapes.
fn wide_layout(scene: &Scene, sample: &RaySample) -> Option<WideFigures> {
    let tris = scene.all_triangles()?;
    let mut best_build = f64::INFINITY;
    let mut tree = None;
    for _ in 0..3 {
        let clock = Stopwatch::start();
        let built = WideBvh::build(&tris, &wide::DEFAULT_PARAMS).ok()?;
        best_build = best_build.min(clock.seconds());
        tree = Some(built);
    }
    let tree = tree?;
    let mut best_trace = f64::INFINITY;
    for _ in 0..3 {
        let clock = Stopwatch::start();
        for r in &sample.primary {
            black_box(tree.closest_hit(black_box(r)));
        }
        for r in &sample.shadow {
            black_box(tree.any_hit(black_box(r)));
        }
        best_trace = best_trace.min(clock.seconds());
    }
    let mut counts = bvhrender::bvh::traverse::Counts::default();
    for r in &sample.primary {
        tree.closest_hit_with(r, &mut counts);
    }
    for r in &sample.shadow {
        tree.any_hit_with(r, &mut counts);
    }
    let rays = (sample.primary.len() + sample.shadow.len()).max(1) as f64;
    Some(WideFigures {
        arity: tree.arity(),
        build_seconds: best_build,
        sah: tree.sah_cost(&BuildParams::new()),
        n: counts.bv_tests as f64 / rays,
        p: counts.prim_tests as f64 / rays,
        trace_seconds: best_trace,
    })
}

fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

/// Least squares `t ≈ n·B + m·l` over `(n, m, t)` points; `None` below 3 points or when
/// singular.
fn fit(pts: &[(f64, f64, f64)]) -> Option<(f64, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let (mut nn, mut nm, mut mm, mut nt, mut mt) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(n, m, t) in pts {
        nn += n * n;
        nm += n * m;
        mm += m * m;
        nt += n * t;
        mt += m * t;
    }
    let det = nn * mm - nm * nm;
    if det.abs() < 1e-12 * nn * mm {
        return None;
    }
    Some(((nt * mm - mt * nm) / det, (mt * nn - nt * nm) / det))
}

/// Indices of the rows no other row beats in both build and trace time, fastest build first.
fn pareto(rows: &[Row]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..rows.len()).collect();
    idx.sort_by(|&a, &b| {
        rows[a]
            .m
            .build_seconds
            .total_cmp(&rows[b].m.build_seconds)
            .then(rows[a].trace.total_cmp(&rows[b].trace))
    });
    let mut front = Vec::new();
    let mut best_trace = f64::INFINITY;
    for i in idx {
        if rows[i].trace < best_trace {
            best_trace = rows[i].trace;
            front.push(i);
        }
    }
    front
}

/// A hand-written SVG: build time (x) against trace time (y), both logarithmic; one colour per
/// BV kind; the Pareto front joined; the best total and auto's pick ringed; the curve of equal
/// total through the best.
fn plot(
    name: &str,
    rows: &[Row],
    front: &[usize],
    best: Option<Row>,
    auto: Option<&Row>,
    choice: &AutoChoice,
) -> String {
    const W: f64 = 900.0;
    const H: f64 = 620.0;
    const L: f64 = 80.0;
    const R: f64 = 230.0;
    const T: f64 = 50.0;
    const B: f64 = 60.0;
    const COLOURS: [&str; 14] = [
        "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
        "#bcbd22", "#17becf", "#393b79", "#637939", "#8c6d31", "#843c39",
    ];
    let xs: Vec<f64> = rows.iter().map(|r| r.m.build_seconds.max(1e-5)).collect();
    let ys: Vec<f64> = rows.iter().map(|r| r.trace.max(1e-5)).collect();
    let range = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(0.0, f64::max);
        let (lo, hi) = if lo.is_finite() {
            (lo, hi)
        } else {
            (1e-3, 1.0)
        };
        (
            10f64.powf(lo.log10().floor()),
            10f64.powf((hi * 1.01).log10().ceil()),
        )
    };
    let (x0, x1) = range(&xs);
    let (y0, y1) = range(&ys);
    let px =
        |x: f64| L + (x.max(x0).log10() - x0.log10()) / (x1.log10() - x0.log10()) * (W - L - R);
    let py =
        |y: f64| H - B - (y.max(y0).log10() - y0.log10()) / (y1.log10() - y0.log10()) * (H - T - B);
    let mut s = String::new();
    writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12">"#
    )
    .unwrap();
    writeln!(s, r#"<rect width="{W}" height="{H}" fill="white"/>"#).unwrap();
    writeln!(
        s,
        r#"<text x="{}" y="24" font-size="16" text-anchor="middle">{name}: build time against trace time (one thread; lower left is better)</text>"#,
        (W - R + L) / 2.0
    )
    .unwrap();
    // Axes and decade grid lines.
    let mut d = x0;
    while d <= x1 * 1.0001 {
        let x = px(d);
        writeln!(s, r##"<line x1="{x:.1}" y1="{T}" x2="{x:.1}" y2="{}" stroke="#ddd"/><text x="{x:.1}" y="{}" text-anchor="middle">{}</text>"##, H - B, H - B + 16.0, seconds(d)).unwrap();
        for m in [2.0, 5.0] {
            if d * m < x1 {
                let x = px(d * m);
                writeln!(s, r##"<line x1="{x:.1}" y1="{T}" x2="{x:.1}" y2="{}" stroke="#f0f0f0"/><text x="{x:.1}" y="{}" text-anchor="middle" font-size="9" fill="#888">{}</text>"##, H - B, H - B + 16.0, seconds(d * m)).unwrap();
            }
        }
        d *= 10.0;
    }
    let mut d = y0;
    while d <= y1 * 1.0001 {
        let y = py(d);
        writeln!(s, r##"<line x1="{L}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">{}</text>"##, W - R, L - 6.0, y + 4.0, seconds(d)).unwrap();
        for m in [2.0, 5.0] {
            if d * m < y1 {
                let y = py(d * m);
                writeln!(s, r##"<line x1="{L}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#f0f0f0"/><text x="{}" y="{:.1}" text-anchor="end" font-size="9" fill="#888">{}</text>"##, W - R, L - 6.0, y + 3.0, seconds(d * m)).unwrap();
            }
        }
        d *= 10.0;
    }
    writeln!(
        s,
        r##"<rect x="{L}" y="{T}" width="{}" height="{}" fill="none" stroke="#333"/>"##,
        W - L - R,
        H - T - B
    )
    .unwrap();
    writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">build time (s, log)</text>"#,
        (W - R + L) / 2.0,
        H - 18.0
    )
    .unwrap();
    writeln!(s, r#"<text x="20" y="{}" text-anchor="middle" transform="rotate(-90 20 {})">trace time of the render (s, log)</text>"#, (H - B + T) / 2.0, (H - B + T) / 2.0).unwrap();
    // The curve of equal total through the best configuration.
    if let Some(b) = best {
        let total = b.total();
        let pts: Vec<String> = (0..=200)
            .map(|i| x0 * (x1 / x0).powf(i as f64 / 200.0))
            .filter(|&x| x < total && total - x >= y0)
            .map(|x| format!("{:.1},{:.1}", px(x), py(total - x)))
            .collect();
        writeln!(
            s,
            r##"<polyline points="{}" fill="none" stroke="#999" stroke-dasharray="4 3"/>"##,
            pts.join(" ")
        )
        .unwrap();
    }
    // The front, as the staircase of what is reachable: from each front point, right to
    // the next one's build time, then down to its trace time.
    let mut pts: Vec<String> = Vec::new();
    for (k, &i) in front.iter().enumerate() {
        if k > 0 {
            pts.push(format!("{:.1},{:.1}", px(xs[i]), py(ys[front[k - 1]])));
        }
        pts.push(format!("{:.1},{:.1}", px(xs[i]), py(ys[i])));
    }
    writeln!(
        s,
        r##"<polyline points="{}" fill="none" stroke="#000" stroke-width="1.5"/>"##,
        pts.join(" ")
    )
    .unwrap();
    for (i, r) in rows.iter().enumerate() {
        let colour = COLOURS[r.config.bv % COLOURS.len()];
        let shape = match r.config.traversal {
            0 => format!(
                r#"<rect x="{:.1}" y="{:.1}" width="7" height="7""#,
                px(xs[i]) - 3.5,
                py(ys[i]) - 3.5
            ),
            2 => format!(
                r#"<polygon points="{:.1},{:.1} {:.1},{:.1} {:.1},{:.1}""#,
                px(xs[i]),
                py(ys[i]) - 4.5,
                px(xs[i]) - 4.0,
                py(ys[i]) + 3.5,
                px(xs[i]) + 4.0,
                py(ys[i]) + 3.5
            ),
            _ => format!(
                r#"<circle cx="{:.1}" cy="{:.1}" r="3.5""#,
                px(xs[i]),
                py(ys[i])
            ),
        };
        writeln!(s, r#"{shape} fill="{colour}" fill-opacity="0.8"><title>{} — build {:.4} s, trace {:.4} s</title></{}>"#, r.config.label(), xs[i], ys[i], if shape.starts_with("<rect") { "rect" } else if shape.starts_with("<polygon") { "polygon" } else { "circle" }).unwrap();
    }
    // Labels of the front, nudged apart vertically (12 px) so that none overlap.
    let mut labels: Vec<(f64, f64, String)> = front
        .iter()
        .map(|&i| (px(xs[i]) + 7.0, py(ys[i]) + 3.5, rows[i].config.label()))
        .collect();
    labels.sort_by(|a, b| a.1.total_cmp(&b.1));
    for k in 1..labels.len() {
        if labels[k].1 < labels[k - 1].1 + 12.0 {
            labels[k].1 = labels[k - 1].1 + 12.0;
        }
    }
    for (x, y, label) in labels {
        writeln!(
            s,
            r##"<text x="{x:.1}" y="{y:.1}" font-size="10" fill="#222">{label}</text>"##
        )
        .unwrap();
    }
    if let Some(b) = best {
        writeln!(
            s,
            r##"<circle cx="{:.1}" cy="{:.1}" r="9" fill="none" stroke="#d00" stroke-width="2"/>"##,
            px(b.m.build_seconds.max(1e-5)),
            py(b.trace.max(1e-5))
        )
        .unwrap();
    }
    if let Some(a) = auto {
        writeln!(s, r##"<circle cx="{:.1}" cy="{:.1}" r="13" fill="none" stroke="#06c" stroke-width="2" stroke-dasharray="3 2"/>"##, px(a.m.build_seconds.max(1e-5)), py(a.trace.max(1e-5))).unwrap();
    }
    // Legend.
    let lx = W - R + 15.0;
    let mut ly = T + 10.0;
    for (k, kind) in BvKind::ALL.iter().enumerate() {
        if rows.iter().any(|r| r.config.bv == k) {
            writeln!(
                s,
                r#"<circle cx="{lx}" cy="{ly}" r="4" fill="{}"/><text x="{}" y="{}">{kind}</text>"#,
                COLOURS[k],
                lx + 10.0,
                ly + 4.0
            )
            .unwrap();
            ly += 17.0;
        }
    }
    ly += 8.0;
    for (what, mark) in [
        (
            "dfs",
            r##"<rect x="-3.5" y="-3.5" width="7" height="7" fill="#555"/>"##,
        ),
        ("ordered", r##"<circle r="3.5" fill="#555"/>"##),
        (
            "pqueue",
            r##"<polygon points="0,-4.5 -4,3.5 4,3.5" fill="#555"/>"##,
        ),
    ] {
        writeln!(
            s,
            r#"<g transform="translate({lx} {ly})">{mark}</g><text x="{}" y="{}">{what}</text>"#,
            lx + 10.0,
            ly + 4.0
        )
        .unwrap();
        ly += 17.0;
    }
    ly += 8.0;
    writeln!(s, r##"<line x1="{}" y1="{ly}" x2="{}" y2="{ly}" stroke="#000" stroke-width="1.5"/><text x="{}" y="{}">Pareto front</text>"##, lx - 6.0, lx + 6.0, lx + 10.0, ly + 4.0).unwrap();
    ly += 17.0;
    writeln!(s, r##"<line x1="{}" y1="{ly}" x2="{}" y2="{ly}" stroke="#999" stroke-dasharray="4 3"/><text x="{}" y="{}">equal total to the best</text>"##, lx - 6.0, lx + 6.0, lx + 10.0, ly + 4.0).unwrap();
    ly += 17.0;
    writeln!(s, r##"<circle cx="{lx}" cy="{ly}" r="6" fill="none" stroke="#d00" stroke-width="2"/><text x="{}" y="{}">best total</text>"##, lx + 10.0, ly + 4.0).unwrap();
    ly += 19.0;
    writeln!(s, r##"<circle cx="{lx}" cy="{ly}" r="7" fill="none" stroke="#06c" stroke-width="2" stroke-dasharray="3 2"/><text x="{}" y="{}">auto: {} {}</text>"##, lx + 10.0, ly + 4.0, choice.bv, choice.builder).unwrap();
    writeln!(s, "</svg>").unwrap();
    s
}

fn seconds(x: f64) -> String {
    if x >= 1.0 {
        format!("{x:.0} s")
    } else if x >= 1e-3 {
        format!("{:.0} ms", x * 1e3)
    } else {
        format!("{:.0} µs", x * 1e6)
    }
}
