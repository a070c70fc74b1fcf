//! The accuracy knobs priced (bins, fast triangle tests, reinsertion) and the wide layout's figures.

#[allow(unused_imports)]
use super::*;

/// The accuracy knobs: binned-SAH bins against the full sweep, fast against watertight
/// triangle tests, and reinsertion after the build (box tree, ordered traversal, binary).
pub(super) fn knobs(
    text: &mut String,
    scene: &Scene,
    sample: &RaySample,
    scale: f64,
    params: &BuildParams,
) {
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
        let built = WideBvh::new(&tris, &WideParams::fast_build()).ok()?;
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
        tree.closest_hit_counted(r, &mut counts);
    }
    for r in &sample.shadow {
        tree.any_hit_counted(r, &mut counts);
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
