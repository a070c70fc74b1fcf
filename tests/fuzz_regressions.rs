//! Replays the inputs the fuzzers (`fuzz/`) found or were seeded with, through the same
//! harnesses: each must run to completion without a panic. A new crash found by
//! `cargo fuzz run <target>` goes into `tests/data/fuzz/<target>/` once fixed.

use std::path::PathBuf;

fn inputs(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/fuzz")
        .join(target);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| (p.clone(), std::fs::read(&p).unwrap()))
        .collect()
}

fn replay(target: &str, run: impl Fn(&[u8])) {
    let cases = inputs(target);
    for (path, data) in &cases {
        eprintln!("{target}: {}", path.display());
        run(data);
    }
    eprintln!("{target}: {} inputs replayed", cases.len());
}

#[test]
fn build_trace_inputs() {
    replay("build_trace", bvhrender::fuzzing::build_and_trace);
}

#[test]
fn load_bvh_inputs() {
    replay("load_bvh", bvhrender::fuzzing::load_bvh_bytes);
}

#[test]
fn load_wide_inputs() {
    replay("load_wide", bvhrender::fuzzing::load_wide_bytes);
}

#[test]
fn load_two_level_inputs() {
    replay("load_two_level", bvhrender::fuzzing::load_two_level_bytes);
}

#[cfg(feature = "render")]
#[test]
fn loader_inputs() {
    for ext in ["nff", "obj", "gltf", "glb"] {
        replay(&format!("load_{ext}"), |d| {
            bvhrender::fuzzing::load_scene_bytes(d, ext)
        });
    }
}
