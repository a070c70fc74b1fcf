//! The wide layout's batch queries (packets of eight rays, issue #25) against its single
//! rays, on the same sample: one row of the knobs table per scene of triangles, and the
//! ratio.

#[allow(unused_imports)]
use super::*;
use bvhrender::geometry::Ray;

/// The sample's primary rays in 4×4 tiles of its grid (as a renderer hands tiles to
/// `closest_hits`), when the grid is square; else in the sample's own order.
fn tiled(primary: &[Ray]) -> Vec<Ray> {
    let side = (primary.len() as f64).sqrt().round() as usize;
    if side * side != primary.len() {
        return primary.to_vec();
    }
    let mut rays = Vec::with_capacity(primary.len());
    for ty in (0..side).step_by(4) {
        for tx in (0..side).step_by(4) {
            for y in ty..(ty + 4).min(side) {
                for x in tx..(tx + 4).min(side) {
                    rays.push(primary[y * side + x]);
                }
            }
        }
    }
    rays
}

/// The packets section of a scene of triangles: the renderer's wide tree, the sample's
/// primary rays by `closest_hits` in 4×4 tiles and its shadow rays by `any_hits`, against
/// the same rays one by one (`closest_hit`, `any_hit`), interleaved, best of 3 each.
/// Nothing on a scene with other shapes (its batches are single rays,
/// `WideBvh::traces_packets`).
pub(super) fn packets(text: &mut String, scene: &Scene, sample: &RaySample, scale: f64) {
    let Some(tris) = scene.all_triangles() else {
        return;
    };
    let Ok(tree) = WideBvh::new(&tris, &bvhrender::bvh::wide::WideParams::fast_build()) else {
        return;
    };
    let primary = tiled(&sample.primary);
    let shadow = &sample.shadow;
    let (mut hits, mut occluded) = (vec![None; primary.len()], vec![false; shadow.len()]);
    // Best of 3 per query and way, the ways interleaved.
    let mut best = [f64::INFINITY; 4];
    for _ in 0..3 {
        let clock = Stopwatch::start();
        for r in &primary {
            black_box(tree.closest_hit(black_box(r)));
        }
        best[0] = best[0].min(clock.seconds());
        let clock = Stopwatch::start();
        tree.closest_hits(black_box(&primary), &mut hits);
        black_box(&hits);
        best[1] = best[1].min(clock.seconds());
        let clock = Stopwatch::start();
        for r in shadow {
            black_box(tree.any_hit(black_box(r)));
        }
        best[2] = best[2].min(clock.seconds());
        let clock = Stopwatch::start();
        tree.any_hits(black_box(shadow), &mut occluded);
        black_box(&occluded);
        best[3] = best[3].min(clock.seconds());
    }
    writeln!(
        text,
        "### Packets against single rays (wide layout, {}-wide)\n\n\
         The batch queries (`closest_hits` on the primary rays in 4×4 tiles of the sample, \
         `any_hits` on the shadow rays in their order; packets of 8 where the rays agree) \
         against the same rays one by one, trace time priced for the whole render.\n\n\
         | query | rays | single rays (s) | packets (s) | packets ÷ single, speed |\n\
         | --- | ---: | ---: | ---: | ---: |",
        tree.arity()
    )
    .unwrap();
    for (what, n, s, b) in [
        ("closest hit, primary", primary.len(), best[0], best[1]),
        ("any hit, shadow", shadow.len(), best[2], best[3]),
    ] {
        if n > 0 {
            writeln!(
                text,
                "| {what} | {n} | {:.3} | {:.3} | {:.2}× |",
                s * scale,
                b * scale,
                s / b
            )
            .unwrap();
        }
    }
    writeln!(text).unwrap();
}
