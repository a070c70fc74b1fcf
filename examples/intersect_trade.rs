//! The primitive-test trade through the renderer: trace time of the watertight triangle test
//! against Möller–Trumbore (`--intersect fast`) in the generic layout, and of the watertight
//! test in the wide SIMD layout, on the meshes of `../shared/meshes`; 640 × 480 primary rays
//! plus shadow rays, one thread, no counters, best of `ROUNDS` interleaved rounds.
//!
//! Run: `cargo run --release --example intersect_trade > docs/intersect.md`
//!
//! What each test leaks is counted by `tests/watertight.rs` (rays from inside closed meshes
//! aimed exactly at shared edges and vertices); its figures are quoted under the table.

mod support;

use std::path::PathBuf;

use bvhrender::render::{render, Frame, IntersectKind, Layout, RenderSettings};
use bvhrender::scene::{load, Scene};

const ROUNDS: usize = 5;
const MESHES: [&str; 3] = [
    "cgal-bunny00.obj",
    "cgal-armadillo.obj",
    "samurai_monastry.obj",
];

/// The three configurations compared, by name.
const CONFIGURATIONS: [(&str, Layout, IntersectKind); 4] = [
    (
        "generic, watertight",
        Layout::Generic,
        IntersectKind::Watertight,
    ),
    (
        "generic, fast (Möller–Trumbore)",
        Layout::Generic,
        IntersectKind::Fast,
    ),
    ("wide, watertight", Layout::Wide, IntersectKind::Watertight),
    ("wide, fast", Layout::Wide, IntersectKind::Fast),
];

/// One render.
fn trace(scene: &Scene, layout: Layout, intersect: IntersectKind) -> Frame {
    let settings = RenderSettings {
        layout,
        intersect,
        threads: Some(1),
        size: Some((640, 480)),
        ..RenderSettings::default()
    };
    render(scene, &settings).expect("the meshes render")
}

/// Pixels whose primary ray hits another primitive (or hits against misses) in two frames.
fn differing_prims(a: &Frame, b: &Frame) -> usize {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .filter(|(p, q)| p.prim != q.prim)
        .count()
}

/// Pixels whose primary hit differs in any bit of primitive or `t`.
fn differing_pixels(a: &Frame, b: &Frame) -> usize {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .filter(|(p, q)| p.prim != q.prim || p.depth.to_bits() != q.depth.to_bits())
        .count()
}

fn main() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes");
    println!("# Watertight or fast: the primitive-test trade\n");
    println!(
        "Mrays/s (primary + shadow rays, 640 × 480, one thread, no counters, best of {ROUNDS} \
         interleaved rounds) on {}; load average before the run: {}. \
         `cargo run --release --example intersect_trade`.\n",
        support::cpu_model(),
        support::load_average()
    );
    let names: Vec<&str> = CONFIGURATIONS.iter().map(|c| c.0).collect();
    println!(
        "| mesh | {} | fast / watertight | wide / generic | wide fast / wide watertight | pixels whose primitive fast changes |",
        names.join(" | ")
    );
    println!("|---|{}---|---|---|---|", "---|".repeat(names.len()));
    for mesh in MESHES {
        let scene = match load(&dir.join(mesh)) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("skipped {mesh}: {e}");
                continue;
            }
        };
        let mut best = [f64::INFINITY; CONFIGURATIONS.len()];
        let mut frames = Vec::new();
        for _ in 0..ROUNDS {
            frames.clear();
            for (i, &(_, layout, intersect)) in CONFIGURATIONS.iter().enumerate() {
                let frame = trace(&scene, layout, intersect);
                best[i] = best[i].min(frame.stats.trace_seconds);
                frames.push(frame);
            }
        }
        let rays = frames[0].stats.rays();
        let differ = differing_prims(&frames[0], &frames[1]);
        assert_eq!(
            differing_pixels(&frames[0], &frames[2]),
            0,
            "{mesh}: wide = generic"
        );
        assert_eq!(
            differing_pixels(&frames[1], &frames[3]),
            0,
            "{mesh}: wide fast = generic fast"
        );
        let mrays: Vec<f64> = best.iter().map(|s| rays as f64 / s / 1e6).collect();
        let cells: Vec<String> = mrays.iter().map(|m| format!("{m:.2}")).collect();
        println!(
            "| {mesh} ({} triangles) | {} | {:.2}× | {:.2}× | {:.2}× | {differ} of {} |",
            scene.shapes.len(),
            cells.join(" | "),
            mrays[1] / mrays[0],
            mrays[2] / mrays[0],
            mrays[3] / mrays[2],
            frames[0].pixels.len()
        );
    }
    println!(
        "\nWhat the speed buys: `tests/watertight.rs` casts 3.8 million rays from inside closed \
         meshes (two icospheres, one of them 10⁴ units from the origin, and a grid cube) \
         exactly at shared vertices and edges. The watertight test leaks none; \
         Möller–Trumbore leaks 113 929 and 9 543 of 1 146 912 on the icospheres and 116 907 \
         of 1 548 320 on the cube (0.8–9.9 % of such rays: each is a hole in a closed \
         surface); the wide layout's fast leaf, which runs the scalar Möller–Trumbore's \
         arithmetic on eight lanes, leaks exactly as many on the same rays (the test checks \
         it). The last column counts the camera's primary rays for which Möller–Trumbore reports \
         another primitive (or a miss) on the meshes themselves; its `t` differs from the \
         watertight one in the last bits in many more pixels, as two different roundings do. \
         Each layout traced the same hits as the generic one with the same test in every pixel \
         (checked)."
    );
    println!(
        "\nWhy `wide, fast` can trail `wide, watertight` through the renderer: the renderer \
         traces coherent primary rays as 8-ray packets (`WideBvh::closest_hits`), and the \
         packet leaf test is the watertight one only, so a tree built for the fast test traces \
         its batches ray by ray (`WideBvh::traces_packets`). On single rays, where both leaf \
         tests run in the same 8-wide kernel, the fast test is 1.04–1.38× the watertight one \
         (`docs/benchmarks.md`, issue #24). A Möller–Trumbore packet leaf is not written yet.\n\n\
         Embree 3.13 on the same rays (`cargo test --release --features bench-embree --test \
         watertight -- --nocapture`, which links the system's Embree and prints them):\n\n\
         | mesh | rays | ours, watertight (generic and wide) | ours, fast (generic and wide) | Embree 3 default | Embree 3 robust |\n\
         |---|---:|---:|---:|---:|---:|\n\
         | icosphere at the origin | 1 146 912 | 0 | 113 929 | 56 383 | 138 |\n\
         | icosphere 10⁴ away | 1 146 912 | 0 | 9 543 | 10 018 | 70 |\n\
         | grid cube | 1 548 320 | 0 | 116 907 | 234 002 | 331 |\n\n\
         Embree's robust mode (`RTC_SCENE_FLAG_ROBUST`), the mode our watertight default is \
         measured against in `docs/benchmarks.md`, still lets 70–331 of these rays through \
         shared edges and vertices; its default mode leaks about as often as our \
         Möller–Trumbore."
    );
}
