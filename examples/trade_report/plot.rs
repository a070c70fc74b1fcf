//! The fit of `T = n·B + m·l`, the Pareto front and its SVG plot, and number formatting.

#[allow(unused_imports)]
use super::*;

pub(super) fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

/// Least squares `t ≈ n·B + m·l` over `(n, m, t)` points; `None` below 3 points or when
/// singular.
pub(super) fn fit(pts: &[(f64, f64, f64)]) -> Option<(f64, f64)> {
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
pub(super) fn pareto(rows: &[Row]) -> Vec<usize> {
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
pub(super) fn plot(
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

pub(super) fn seconds(x: f64) -> String {
    if x >= 1.0 {
        format!("{x:.0} s")
    } else if x >= 1e-3 {
        format!("{:.0} ms", x * 1e3)
    } else {
        format!("{:.0} µs", x * 1e6)
    }
}
