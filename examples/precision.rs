//! The precision report: f32 hit distances against an f64 reference, on the SPD scenes and
//! their versions scaled by 1e-3 and 1e6 (scene and camera alike), primary rays at each
//! scene's own view.
//!
//! Run: `cargo run --release --example precision [SCENE.nff ...]` (default: every scene in
//! `../shared/spd`). Prints markdown. `tests/precision.rs` asserts the bound it documents.

use std::path::PathBuf;

use bvhrender::bvh::precision::measure_rays;
use bvhrender::geometry::reference::PrecisionStats;
use bvhrender::geometry::Shape;
use bvhrender::scene::{load, CameraSpec};

// The scaled scene and rays that `tests/precision.rs` checks.
#[path = "../tests/common/scaled_view.rs"]
mod scaled_view;
use scaled_view::scaled_view;

/// The scales the report covers.
const SCALES: [f32; 3] = [1e-3, 1.0, 1e6];
/// Image size of the primary rays.
const SIZE: (u32, u32) = (160, 120);

/// Traces primary rays through the scene scaled by `scale` and compares every hit.
fn measure(shapes: &[Shape], spec: &CameraSpec, scale: f32) -> PrecisionStats {
    let (scaled, rays) = scaled_view(shapes, spec, scale, SIZE);
    measure_rays(&scaled, &rays).expect("finite scene")
}

fn main() {
    let args: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    let paths = if args.is_empty() {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/spd");
        let mut p: Vec<_> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "nff"))
            .collect();
        p.sort();
        p
    } else {
        args
    };
    println!("| scene | scale | hits | max relative t error | mean relative t error |");
    println!("| --- | ---: | ---: | ---: | ---: |");
    for path in paths {
        let scene = match load(&path) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                continue;
            }
        };
        let Some(spec) = scene.camera else {
            eprintln!("{}: no camera, skipped", path.display());
            continue;
        };
        for scale in SCALES {
            let s = measure(&scene.shapes, &spec, scale);
            let name = path.file_name().unwrap_or_default().to_string_lossy();
            println!(
                "| {name} | {scale:e} | {} | {:.2e} | {:.2e} |",
                s.hits, s.max_relative, s.mean_relative
            );
        }
    }
}
