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
use bvhrender::render::{render, BuilderChoice, RenderSettings};
use bvhrender::scene::load;

/// The lecture's figures (Athlon XP 1900+, seconds).
const LECTURE_BRUTE: [f64; 5] = [2.5, 11.4, 115.0, 2677.0, 24891.0];
const LECTURE_GS: [f64; 5] = [2.3, 2.8, 4.1, 5.5, 7.4];
const FULL: u32 = 512;
const BRUTE_BUDGET: f64 = 3e8;

/// Seconds to build and trace `scene` at `size`², single-threaded.
fn seconds(scene: &bvhrender::scene::Scene, builder: BuilderChoice, size: u32) -> f64 {
    let settings = RenderSettings {
        builder,
        threads: Some(1),
        size: Some((size, size)),
        ..RenderSettings::default()
    };
    let frame = render(scene, &settings).expect("the sphereflakes render");
    frame.stats.build_seconds + frame.stats.trace_seconds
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
    let brute: Vec<String> = scenes
        .iter()
        .map(|s| {
            let tests_per_pixel = s.shapes.len() as f64 * (1 + s.lights.len().max(1)) as f64;
            let side = ((BRUTE_BUDGET / tests_per_pixel).sqrt() as u32).clamp(16, FULL);
            let t =
                seconds(s, BuilderChoice::BruteForce, side) * (FULL as f64 / side as f64).powi(2);
            if side < FULL {
                format!("{t:.1} (at {side}², scaled)")
            } else {
                format!("{t:.2}")
            }
        })
        .collect();
    println!("| brute force | {} |", brute.join(" | "));
    for builder in BuilderKind::ALL {
        let times: Vec<f64> = scenes
            .iter()
            .map(|s| seconds(s, BuilderChoice::Bvh(builder), FULL))
            .collect();
        println!("| BVH, {builder} (AABB, ordered) | {} |", join(&times));
    }
    println!("\nColumns are sphere counts; every scene also has a ground polygon (two triangles).");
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
