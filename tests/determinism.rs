//! The same input and flags give the same bytes (issue #27): PNG, EXR, the cost heatmap and
//! `--stats-json` (times aside) are equal between two runs and between `--threads 1` and
//! `--threads 2`, for spheres, triangles and an instanced glTF scene, in both layouts.

mod common;

use std::fs;

use common::cli::{assert_ok, bvhrender, grid_obj, TempDir, SMALL_NFF};

/// Large enough for several of the EXR encoder's 64×64 tiles, whose order was the bug.
const SIZE: &str = "160x120";

/// `--stats-json` without what is measured by the clock (`*_seconds`, `rays_per_second`) and
/// without `threads`, which records the one flag the runs differ in.
fn stats_without_times(json: &str) -> String {
    json.lines()
        .filter(|line| {
            let key = line.trim_start().split(':').next().unwrap_or("");
            let key = key.trim_matches('"');
            !(key.ends_with("_seconds") || key == "rays_per_second" || key == "threads")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The files one run writes, by name, as bytes (the stats as text without times).
fn run(dir: &TempDir, scene: &str, flags: &[&str], threads: &str, tag: &str) -> Vec<Vec<u8>> {
    let names = ["png", "exr", "cost.png", "json"].map(|ext| format!("{tag}.{ext}"));
    for (image, cost) in [(&names[0], true), (&names[1], false)] {
        let mut args = vec![scene, "--size", SIZE, "--threads", threads, "--out", image];
        if cost {
            args.extend(["--aov", "cost", "--aov-out", &names[2]]);
            args.extend(["--stats-json", &names[3]]);
        }
        args.extend(flags);
        assert_ok(&bvhrender(dir, &args));
    }
    let mut files: Vec<Vec<u8>> = names[..3]
        .iter()
        .map(|name| fs::read(dir.path(name)).unwrap())
        .collect();
    let json = fs::read_to_string(dir.path(&names[3])).unwrap();
    files.push(stats_without_times(&json).into_bytes());
    for name in &names {
        fs::remove_file(dir.path(name)).unwrap();
    }
    files
}

fn assert_same_bytes(dir: &TempDir, scene: &str, flags: &[&str]) {
    let one = run(dir, scene, flags, "1", "one");
    let two = run(dir, scene, flags, "2", "two");
    let again = run(dir, scene, flags, "2", "again");
    for (i, kind) in ["PNG", "EXR", "cost PNG", "stats JSON"].iter().enumerate() {
        assert!(
            one[i] == two[i],
            "{scene} {flags:?}: the {kind} differs between --threads 1 and 2"
        );
        assert!(
            two[i] == again[i],
            "{scene} {flags:?}: the {kind} differs between two runs"
        );
    }
    assert!(
        String::from_utf8_lossy(&one[3]).contains("\"primary_rays\": 19200"),
        "{}",
        String::from_utf8_lossy(&one[3])
    );
}

#[test]
fn outputs_are_the_same_bytes_on_any_thread_count() {
    let dir = TempDir::new("determinism");
    dir.write("small.nff", SMALL_NFF);
    dir.write("grid.obj", &grid_obj(40, None));
    let gltf = common::gltf::synthetic(&dir.0);
    let gltf = gltf.to_str().unwrap();
    for scene in ["small.nff", "grid.obj", gltf] {
        assert_same_bytes(&dir, scene, &[]);
        assert_same_bytes(&dir, scene, &["--layout", "generic"]);
    }
    assert_same_bytes(&dir, "grid.obj", &["--builder", "ploc", "--packets", "off"]);
    assert_same_bytes(&dir, gltf, &["--instancing", "off"]);
}
