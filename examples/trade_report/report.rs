//! One scene's report: the sweep measured, auto priced and measured, the tables.

#[allow(unused_imports)]
use super::*;

/// The report of one scene and its summary row.
pub(super) fn scene_report(path: &Path, o: &Options) -> Result<(String, String), String> {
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
    // One configuration measured on the sample, as the report times them.
    let measure_config = |c: Config| {
        let p = params.with_arity(c.arity);
        let (bv, builder, traversal) = (c.bv(), c.builder(), c.traversal());
        measure(
            &scene.shapes,
            &sample,
            bv,
            builder,
            traversal,
            &p,
            &Timing::REPORT,
        )
        .map_err(|e| e.to_string())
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
        let m = measure_config(c)?;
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
        let m = measure_config(c)?;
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
        super::packets::packets(&mut text, &scene, &sample, scale);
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
