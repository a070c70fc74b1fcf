//! The lecture's "How much do we gain?" table: render time of brute force against BVHs on
//! the sphereflakes `balls1.nff` … `balls5.nff` (10 … 66 430 spheres), 512 × 512 pixels,
//! primary and shadow rays, one thread.
//!
//! Run: `cargo run --release --example gain_table > docs/gain-table.md`
//!
//! Brute force at 512 × 512 would take hours on balls5, so it renders a smaller square image
//! (at most 3·10⁸ primitive tests per light pass) and its time is scaled up by the pixel
//! ratio; the table says which rows were scaled. BVH times include the build.

mod support;

use std::path::PathBuf;

use bvhrender::bvh::build::BuilderKind;
use bvhrender::render::{render, BuilderChoice, Layout, RenderSettings};
use bvhrender::scene::load;

/// The lecture's figures (Athlon XP 1900+, seconds).
const LECTURE_BRUTE: [f64; 5] = [2.5, 11.4, 115.0, 2677.0, 24891.0];
const LECTURE_GS: [f64; 5] = [2.3, 2.8, 4.1, 5.5, 7.4];
const FULL: u32 = 512;
const BRUTE_BUDGET: f64 = 3e8;

/// Seconds to build and trace `scene` at `size`², single-threaded, in `layout` (`auto`: the
/// renderer's default, the wide layout for every builder).
fn seconds_in(
    scene: &bvhrender::scene::Scene,
    builder: BuilderChoice,
    size: u32,
    layout: Layout,
) -> f64 {
    let settings = RenderSettings {
        builder,
        threads: Some(1),
        size: Some((size, size)),
        layout,
        ..RenderSettings::default()
    };
    let frame = render(scene, &settings).expect("the sphereflakes render");
    frame.stats.build_seconds + frame.stats.trace_seconds
}

/// [`seconds_in`] the renderer's default layout.
fn seconds(scene: &bvhrender::scene::Scene, builder: BuilderChoice, size: u32) -> f64 {
    seconds_in(scene, builder, size, Layout::Auto)
}

fn main() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/spd");
    let scenes: Vec<_> = (1..=5)
        .map(|i| load(&dir.join(format!("balls{i}.nff"))).expect("SPD sphereflake"))
        .collect();
    let counts: Vec<usize> = scenes
        .iter()
        .map(|s| {
            s.shapes
                .iter()
                .filter(|p| matches!(p, bvhrender::geometry::Shape::Sphere(_)))
                .count()
        })
        .collect();
    let cpu = support::cpu_model();
    println!("# How much do we gain? — brute force vs BVH on the sphereflakes\n");
    println!("Seconds to render 512 × 512 pixels with shadow rays, one thread, on {cpu}; BVH rows include the build. `cargo run --release --example gain_table`.\n");
    let header: Vec<String> = counts.iter().map(|c| c.to_string()).collect();
    println!("| | {} |", header.join(" | "));
    println!("| --- |{}", " ---: |".repeat(counts.len()));
    println!(
        "| lecture: brute force (Athlon XP 1900+) | {} |",
        join(&LECTURE_BRUTE)
    );
    println!("| lecture: Goldsmith/Salmon BVH | {} |", join(&LECTURE_GS));
    let mut brute_seconds = Vec::new();
    let brute: Vec<String> = scenes
        .iter()
        .map(|s| {
            let tests_per_pixel = s.shapes.len() as f64 * (1 + s.lights.len().max(1)) as f64;
            let side = ((BRUTE_BUDGET / tests_per_pixel).sqrt() as u32).clamp(16, FULL);
            let t =
                seconds(s, BuilderChoice::BruteForce, side) * (FULL as f64 / side as f64).powi(2);
            brute_seconds.push(t);
            if side < FULL {
                format!("{t:.1} (at {side}², scaled)")
            } else {
                format!("{t:.2}")
            }
        })
        .collect();
    println!("| brute force | {} |", brute.join(" | "));
    let mut best = vec![f64::INFINITY; scenes.len()];
    for builder in BuilderKind::ALL {
        let times: Vec<f64> = scenes
            .iter()
            .map(|s| seconds(s, BuilderChoice::Bvh(builder), FULL))
            .collect();
        for (b, t) in best.iter_mut().zip(&times) {
            *b = b.min(*t);
        }
        println!("| BVH, {builder} (wide layout) | {} |", join(&times));
    }
    let generic: Vec<f64> = scenes
        .iter()
        .map(|s| {
            let binned = BuilderChoice::Bvh(BuilderKind::BinnedSah);
            seconds_in(s, binned, FULL, Layout::Generic)
        })
        .collect();
    println!(
        "| BVH, binned (generic tree, AABB, ordered) | {} |",
        join(&generic)
    );
    let gain: Vec<String> = brute_seconds
        .iter()
        .zip(&best)
        .map(|(b, t)| format!("{:.0}×", b / t))
        .collect();
    let lecture: Vec<String> = LECTURE_BRUTE
        .iter()
        .zip(&LECTURE_GS)
        .map(|(b, t)| format!("{:.0}×", b / t))
        .collect();
    println!("| gain: brute force ÷ fastest BVH | {} |", gain.join(" | "));
    println!("| lecture's gain | {} |", lecture.join(" | "));
    println!("\nColumns are sphere counts; every scene also has a ground polygon (two triangles). The BVH rows trace the renderer's default layout, the wide one (spheres in SIMD blocks of four beside the polygon's triangles, `WideBvh::new` over the shapes); the generic row is the tree every builder traced before the wide layout took spheres.");
}

fn join(xs: &[f64]) -> String {
    xs.iter()
        .map(|x| {
            if *x < 10.0 {
                format!("{x:.2}")
            } else {
                format!("{x:.1}")
            }
        })
        .collect::<Vec<_>>()
        .join(" | ")
}
