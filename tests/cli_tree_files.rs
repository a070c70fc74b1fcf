//! `--save-bvh` and `--load-bvh` (issue #16): a loaded tree traces the built tree's image bit
//! for bit in every layout, the two-level tree of an instanced scene included, its
//! `build_seconds` is the load's, and a file for another scene, volume kind or layout (a flat
//! tree for an instanced render, or the reverse) is refused with one line naming the file and
//! what differs.

mod common;

use std::fs;
use std::path::Path;

use common::cli::{assert_error, assert_ok, bvhrender, grid_obj, TempDir, SMALL_NFF};

fn json_number(json: &str, key: &str) -> Option<f64> {
    let at = json.find(&format!("\"{key}\":"))? + key.len() + 3;
    let rest = json[at..].trim_start();
    let end = rest.find([',', '}', '\n']).unwrap_or(rest.len());
    rest[..end].trim().parse().ok()
}

fn json_string<'a>(json: &'a str, key: &str) -> Option<&'a str> {
    let at = json.find(&format!("\"{key}\":"))? + key.len() + 3;
    let rest = json[at..].trim_start().strip_prefix('"')?;
    Some(&rest[..rest.find('"')?])
}

/// Build and save, then load: the same PNG bytes, the same layout, and no file left over
/// besides the ones named.
fn assert_load_matches_build(dir: &TempDir, scene: &Path, flags: &[&str], tag: &str) {
    let scene = scene.to_str().unwrap();
    let (built, loaded, tree) = (
        format!("{tag}-built.png"),
        format!("{tag}-loaded.png"),
        format!("{tag}.bvh"),
    );
    let (built_json, loaded_json) = (format!("{tag}-built.json"), format!("{tag}-loaded.json"));
    let mut args = vec![scene, "--size", "48x36", "--out", &built];
    args.extend(flags);
    args.extend(["--save-bvh", &tree, "--stats-json", &built_json]);
    assert_ok(&bvhrender(dir, &args));
    let mut args = vec![scene, "--size", "48x36", "--out", &loaded];
    args.extend(flags);
    args.extend(["--load-bvh", &tree, "--stats-json", &loaded_json]);
    assert_ok(&bvhrender(dir, &args));
    let a = fs::read(dir.path(&built)).unwrap();
    let b = fs::read(dir.path(&loaded)).unwrap();
    assert!(
        a == b,
        "{tag}: the loaded tree's image differs from the built tree's"
    );
    let (ja, jb) = (
        fs::read_to_string(dir.path(&built_json)).unwrap(),
        fs::read_to_string(dir.path(&loaded_json)).unwrap(),
    );
    assert_eq!(
        json_string(&ja, "layout"),
        json_string(&jb, "layout"),
        "{tag}"
    );
    assert!(
        json_number(&jb, "build_seconds").is_some_and(|s| s >= 0.0),
        "{jb}"
    );
    for key in ["nodes", "sah_cost", "bvh_bytes"] {
        assert_eq!(json_number(&ja, key), json_number(&jb, key), "{tag}: {key}");
    }
    let strays: Vec<String> = dir
        .files()
        .into_iter()
        .filter(|f| !f.ends_with(".png") && !f.ends_with(".json") && !f.ends_with(".bvh"))
        .filter(|f| !f.ends_with(".obj") && !f.ends_with(".nff"))
        .filter(|f| !f.ends_with(".gltf") && !f.ends_with(".bin"))
        .collect();
    assert!(strays.is_empty(), "{tag}: files left over: {strays:?}");
}

#[test]
fn a_loaded_tree_traces_the_built_trees_image() {
    let dir = TempDir::new("same-image");
    let obj = dir.path("grid.obj");
    fs::write(&obj, grid_obj(30, None)).unwrap();
    let nff = dir.path("small.nff");
    fs::write(&nff, SMALL_NFF).unwrap();
    assert_load_matches_build(&dir, &obj, &[], "wide");
    assert_load_matches_build(&dir, &obj, &["--builder", "sah"], "wide-sah");
    assert_load_matches_build(&dir, &obj, &["--builder", "ploc"], "wide-ploc");
    assert_load_matches_build(&dir, &obj, &["--layout", "generic"], "generic");
    assert_load_matches_build(&dir, &obj, &["--layout", "generic", "--bv", "obb"], "obb");
    assert_load_matches_build(&dir, &nff, &["--bv", "sphere", "--traverse", "dfs"], "nff");
    assert_load_matches_build(&dir, &nff, &[], "nff-wide");
}

#[test]
fn the_shared_bunny_loads_to_the_same_image() {
    let bunny = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes/cgal-bunny00.obj");
    if !bunny.is_file() {
        eprintln!("skipped: {} is absent", bunny.display());
        return;
    }
    let dir = TempDir::new("bunny");
    assert_load_matches_build(&dir, &bunny, &[], "bunny");
}

#[test]
fn a_file_for_another_scene_kind_or_layout_is_refused() {
    let dir = TempDir::new("refused");
    let obj = dir.path("grid.obj");
    fs::write(&obj, grid_obj(12, None)).unwrap();
    let other = dir.path("other.obj");
    fs::write(&other, grid_obj(12, Some(20))).unwrap();
    let (obj, other) = (obj.to_str().unwrap(), other.to_str().unwrap());
    let run = |args: &[&str]| {
        let mut a = vec!["--size", "16x12", "--out", "x.png"];
        a.extend(args);
        bvhrender(&dir, &a)
    };
    assert_ok(&run(&[obj, "--save-bvh", "wide.bvh"]));
    assert_ok(&run(&[
        obj,
        "--layout",
        "generic",
        "--save-bvh",
        "aabb.bvh",
    ]));
    assert_error(
        &run(&[other, "--load-bvh", "wide.bvh"]),
        1,
        &["--load-bvh wide.bvh", "another scene"],
    );
    assert_error(
        &run(&[obj, "--layout", "generic", "--load-bvh", "wide.bvh"]),
        1,
        &["--load-bvh wide.bvh", "wide tree", "generic tree"],
    );
    assert_error(
        &run(&[obj, "--load-bvh", "aabb.bvh"]),
        1,
        &["--load-bvh aabb.bvh", "generic tree", "wide tree"],
    );
    assert_error(
        &run(&[
            obj,
            "--layout",
            "generic",
            "--bv",
            "sphere",
            "--load-bvh",
            "aabb.bvh",
        ]),
        1,
        &["--load-bvh aabb.bvh", "'aabb'", "'sphere'"],
    );
    fs::write(dir.path("junk.bvh"), b"not a tree at all").unwrap();
    assert_error(
        &run(&[obj, "--load-bvh", "junk.bvh"]),
        1,
        &["--load-bvh junk.bvh", "not a bvhrender tree file"],
    );
    let mut cut = fs::read(dir.path("wide.bvh")).unwrap();
    cut.truncate(cut.len() / 2);
    fs::write(dir.path("cut.bvh"), cut).unwrap();
    assert_error(
        &run(&[obj, "--load-bvh", "cut.bvh"]),
        1,
        &["--load-bvh cut.bvh"],
    );
    assert_error(
        &run(&[obj, "--load-bvh", "missing.bvh"]),
        1,
        &["--load-bvh missing.bvh"],
    );
    assert_error(
        &run(&[obj, "--load-bvh", "wide.bvh", "--save-bvh", "again.bvh"]),
        2,
        &["--save-bvh", "--load-bvh"],
    );
    assert_error(
        &run(&[obj, "--builder", "brute", "--save-bvh", "b.bvh"]),
        2,
        &["--save-bvh", "brute"],
    );
    assert_error(&run(&[obj, "--save-bvh", "x.png"]), 2, &["x.png", "twice"]);
    // An unwritable destination is named before any work, and nothing is left behind.
    let before = dir.files();
    assert_error(
        &run(&[obj, "--save-bvh", "no/such/dir/t.bvh"]),
        1,
        &["--save-bvh", "no/such/dir/t.bvh"],
    );
    assert_eq!(dir.files(), before);
}

/// The statistics of the instanced path that must not change when its tree is loaded.
const INSTANCING_KEYS: [&str; 6] = [
    "instances",
    "meshes",
    "unique_triangles",
    "triangles",
    "blas_bytes",
    "tlas_bytes",
];

/// [`assert_load_matches_build`] for an instanced render, which must stay instanced with the
/// same two-level statistics when loaded.
fn assert_instanced_load_matches_build(dir: &TempDir, scene: &Path, flags: &[&str], tag: &str) {
    let mut all = vec!["--instancing", "on"];
    all.extend(flags);
    assert_load_matches_build(dir, scene, &all, tag);
    let json = |s: &str| fs::read_to_string(dir.path(&format!("{tag}-{s}.json"))).unwrap();
    let (built, loaded) = (json("built"), json("loaded"));
    for key in INSTANCING_KEYS {
        let b = json_number(&built, key);
        assert!(b.is_some_and(|n| n > 0.0), "{tag}: {key} in {built}");
        assert_eq!(b, json_number(&loaded, key), "{tag}: {key}");
    }
}

#[test]
fn an_instanced_render_loads_its_two_level_tree_to_the_same_image() {
    let dir = TempDir::new("two-level");
    let synthetic = common::gltf::synthetic(&dir.0);
    assert_instanced_load_matches_build(&dir, &synthetic, &[], "synthetic");
    assert_instanced_load_matches_build(&dir, &synthetic, &["--builder", "sah"], "synthetic-sah");
    let many = common::gltf::many(&dir.0, 300);
    assert_instanced_load_matches_build(&dir, &many, &[], "many");
    // `--instancing auto` keeps the scene instanced with a tree file too.
    assert_load_matches_build(&dir, &synthetic, &[], "auto");
    let j = fs::read_to_string(dir.path("auto-loaded.json")).unwrap();
    assert_eq!(json_number(&j, "instances"), Some(8.0), "{j}");
}

#[test]
fn the_2cylinder_engine_loads_its_two_level_tree_to_the_same_image() {
    let engine =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes/gltf/2CylinderEngine.glb");
    if !engine.is_file() {
        eprintln!("skipped: {} is absent", engine.display());
        return;
    }
    let dir = TempDir::new("engine");
    assert_instanced_load_matches_build(&dir, &engine, &[], "engine");
}

#[test]
fn a_flat_tree_for_an_instanced_render_and_the_reverse_are_refused() {
    let dir = TempDir::new("two-level-refused");
    let synthetic = common::gltf::synthetic(&dir.0);
    // The same scene with its first placement moved a quarter unit.
    let text = fs::read_to_string(&synthetic).unwrap();
    let moved_text = text.replacen("-3, 0, 0, 1]", "-3.25, 0, 0, 1]", 1);
    assert_ne!(moved_text, text);
    fs::write(dir.path("moved.gltf"), moved_text).unwrap();
    let scene = synthetic.to_str().unwrap();
    let run = |args: &[&str]| {
        let mut a = vec!["--size", "16x12", "--out", "x.png"];
        a.extend(args);
        bvhrender(&dir, &a)
    };
    assert_ok(&run(&[
        scene,
        "--instancing",
        "on",
        "--save-bvh",
        "two.bvh",
    ]));
    assert_ok(&run(&[
        scene,
        "--instancing",
        "off",
        "--save-bvh",
        "flat.bvh",
    ]));
    assert_error(
        &run(&[scene, "--instancing", "on", "--load-bvh", "flat.bvh"]),
        1,
        &[
            "--load-bvh flat.bvh",
            "wide tree",
            "two-level tree",
            "--instancing off",
        ],
    );
    assert_error(
        &run(&[scene, "--instancing", "off", "--load-bvh", "two.bvh"]),
        1,
        &[
            "--load-bvh two.bvh",
            "two-level tree",
            "wide tree",
            "--instancing on",
        ],
    );
    assert_error(
        &run(&["moved.gltf", "--instancing", "on", "--load-bvh", "two.bvh"]),
        1,
        &["--load-bvh two.bvh", "another scene"],
    );
    let mut cut = fs::read(dir.path("two.bvh")).unwrap();
    cut.truncate(cut.len() - 100);
    fs::write(dir.path("cut.bvh"), cut).unwrap();
    assert_error(
        &run(&[scene, "--instancing", "on", "--load-bvh", "cut.bvh"]),
        1,
        &["--load-bvh cut.bvh", "truncated"],
    );
}
