//! The `bvhrender` binary: its outputs, its refusal to overwrite files nobody named, and every
//! error path's message and exit status.

mod common;

use std::fs;
use std::path::Path;
use std::process::Output;

use common::cli::{assert_error, assert_ok, bvhrender, spd, stdout, TempDir, SMALL_NFF};

/// Runs the binary with `args` split at white space (none of these arguments holds any).
fn run(dir: &TempDir, args: &str) -> Output {
    bvhrender(dir, &args.split_whitespace().collect::<Vec<_>>())
}

fn png_size(path: &Path) -> (u32, u32) {
    image::image_dimensions(path).unwrap()
}

// ---- happy paths -------------------------------------------------------------------------------

#[test]
fn renders_an_nff_scene_at_the_files_resolution() {
    let dir = TempDir::new("nff");
    dir.write("s.nff", SMALL_NFF);
    let o = run(&dir, "s.nff --out s.png");
    assert_ok(&o);
    assert_eq!(png_size(&dir.path("s.png")), (40, 30));
    assert_eq!(
        dir.files(),
        ["s.nff", "s.png"],
        "no temporary file left behind"
    );
}

#[test]
fn renders_spd_scenes_with_the_documented_flag_spellings() {
    let Some(scene) = spd("teapot.nff") else {
        return;
    };
    let dir = TempDir::new("spd");
    let scene = scene.to_str().unwrap();
    for flags in [
        &["--builder", "sah", "--traverse", "pqueue"][..],
        &[
            "--builder",
            "median-cyclic",
            "--traverse",
            "dfs",
            "--bv",
            "sphere",
        ],
        &[
            "--builder",
            "binned",
            "--bv",
            "kdop6",
            "--leaf-size",
            "1",
            "--bins",
            "8",
        ],
        &["--builder", "brute", "--shadows", "off", "--threads", "1"],
    ] {
        let o = bvhrender(
            &dir,
            &[&[scene, "--size", "32x24", "--out", "t.png"][..], flags].concat(),
        );
        assert_ok(&o);
        assert_eq!(png_size(&dir.path("t.png")), (32, 24), "{flags:?}");
    }
}

#[test]
fn stats_print_the_lectures_quantities() {
    let dir = TempDir::new("stats");
    dir.write("s.nff", SMALL_NFF);
    let o = run(&dir, "s.nff --out s.png --stats");
    assert_ok(&o);
    let out = stdout(&o);
    for word in [
        "build",
        "trace",
        "Mrays/s",
        "n (bv tests)",
        "m (bv hits)",
        "primitive tests",
        "nodes visited",
        "SAH cost",
        "bytes",
        "depth",
    ] {
        assert!(out.contains(word), "'{word}' missing from:\n{out}");
    }
}

#[test]
fn stats_json_has_every_documented_key() {
    let dir = TempDir::new("json");
    dir.write("s.nff", SMALL_NFF);
    let o = run(&dir, "s.nff --out s.png --stats-json s.json --size 20x10");
    assert_ok(&o);
    let json = fs::read_to_string(dir.path("s.json")).unwrap();
    assert!(json.trim_start().starts_with('{') && json.trim_end().ends_with('}'));
    for key in
        "scene builder traverse bv leaf_size bins arity threads width height primitives shadows \
        layout intersect hierarchy_groups build_seconds trace_seconds primary_rays shadow_rays \
        rays_per_second bv_tests_per_ray bv_hits_per_ray prim_tests_per_ray \
        nodes_visited_per_ray primary_bv_tests_per_ray shadow_prim_tests_per_ray nodes leaves \
        max_depth sah_cost bvh_bytes triangle_bytes arena_bytes"
            .split_whitespace()
    {
        assert!(
            json.contains(&format!("\"{key}\": ")),
            "key {key} missing:\n{json}"
        );
    }
    assert!(json.contains("\"primary_rays\": 200,"), "{json}");
    assert!(json.contains("\"builder\": \"binned\""), "{json}");
    let brute = run(
        &dir,
        "s.nff --out b.png --builder brute --stats-json b.json",
    );
    assert_ok(&brute);
    let json = fs::read_to_string(dir.path("b.json")).unwrap();
    assert!(
        json.contains("\"sah_cost\": null") && json.contains("\"traverse\": null"),
        "{json}"
    );
}

#[test]
fn the_cost_heatmap_is_written_beside_the_image_or_where_named() {
    let dir = TempDir::new("aov");
    dir.write("s.nff", SMALL_NFF);
    assert_ok(&run(&dir, "s.nff --out s.exr --aov cost"));
    assert_eq!(png_size(&dir.path("s.cost.png")), (40, 30));
    assert_ok(&run(
        &dir,
        "s.nff --out s.png --aov cost --aov-out heat.png --cost-max 50",
    ));
    assert_eq!(png_size(&dir.path("heat.png")), (40, 30));
    assert_eq!(
        dir.files(),
        ["heat.png", "s.cost.png", "s.exr", "s.nff", "s.png"]
    );
}

#[test]
fn help_documents_every_flag_and_the_camera_convention() {
    let dir = TempDir::new("help");
    let o = run(&dir, "--help");
    assert_ok(&o);
    let help = stdout(&o);
    for flag in
        "--builder --traverse --bv --leaf-size --bins --threads --shadows --size --camera --out \
        --aov --aov-out --cost-max --stats --stats-json --intersect --layout --ploc-radius \
        --sah-leaf-termination --reinsertion --arity --seed"
            .split_whitespace()
    {
        assert!(help.contains(flag), "{flag} missing from --help");
    }
    for text in [
        "median-cyclic",
        "brute",
        "pqueue",
        "sphere",
        "normalize(at − from)",
        "top and bottom pixel rows",
        "[default: binned]",
        "[default: ordered]",
        "[default: aabb]",
        "bv_tests_per_ray",
        "bvhrender.png",
    ] {
        assert!(help.contains(text), "'{text}' missing from --help");
    }
}

// ---- never overwrite a file nobody named ------------------------------------------------------

#[test]
fn the_default_output_never_replaces_an_existing_file() {
    let dir = TempDir::new("default-out");
    dir.write("s.nff", SMALL_NFF);
    assert_ok(&run(&dir, "s.nff"));
    assert_eq!(png_size(&dir.path("bvhrender.png")), (40, 30));
    // A second run without --out must not touch the first image.
    dir.write("bvhrender.png", "precious");
    let o = run(&dir, "s.nff");
    assert_error(&o, 1, &["bvhrender.png already exists", "--out"]);
    assert_eq!(
        fs::read_to_string(dir.path("bvhrender.png")).unwrap(),
        "precious"
    );
    // Named, it is replaced.
    assert_ok(&run(&dir, "s.nff --out bvhrender.png"));
    assert_eq!(png_size(&dir.path("bvhrender.png")), (40, 30));
    assert_eq!(dir.files(), ["bvhrender.png", "s.nff"]);
}

#[test]
fn a_derived_cost_path_never_replaces_an_existing_file() {
    let dir = TempDir::new("derived");
    dir.write("s.nff", SMALL_NFF);
    dir.write("s.cost.png", "precious");
    let o = run(&dir, "s.nff --out s.png --aov cost");
    assert_error(&o, 1, &["s.cost.png already exists"]);
    assert_eq!(
        fs::read_to_string(dir.path("s.cost.png")).unwrap(),
        "precious"
    );
    assert!(
        !dir.path("s.png").exists(),
        "nothing is written when an output is refused"
    );
    assert_ok(&run(
        &dir,
        "s.nff --out s.png --aov cost --aov-out s.cost.png",
    ));
    assert_eq!(png_size(&dir.path("s.cost.png")), (40, 30));
}

#[test]
fn a_failed_render_leaves_a_named_output_untouched() {
    let dir = TempDir::new("untouched");
    dir.write("bad.nff", "s 0 0 0 banana\n");
    dir.write("out.png", "precious");
    let o = run(&dir, "bad.nff --out out.png");
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(fs::read_to_string(dir.path("out.png")).unwrap(), "precious");
    assert_eq!(dir.files(), ["bad.nff", "out.png"]);
}

// ---- error paths -------------------------------------------------------------------------------

#[test]
fn a_missing_scene_is_named() {
    let dir = TempDir::new("missing");
    assert_error(
        &run(&dir, "nope.nff --out o.png"),
        1,
        &["nope.nff", "no such file"],
    );
    assert!(dir.files().is_empty());
}

#[test]
fn an_unknown_scene_extension_is_named() {
    let dir = TempDir::new("ext");
    dir.write("s.xyz", SMALL_NFF);
    assert_error(
        &run(&dir, "s.xyz --out o.png"),
        1,
        &["s.xyz", "unknown scene format"],
    );
}

#[test]
fn a_malformed_scene_is_named_with_its_line() {
    let dir = TempDir::new("malformed");
    dir.write("bad.nff", "b 0 0 0\ns 0 0 0 banana\n");
    assert_error(&run(&dir, "bad.nff --out o.png"), 1, &["bad.nff:2"]);
}

#[test]
fn an_empty_scene_is_an_error() {
    let dir = TempDir::new("empty");
    dir.write("e.nff", "b 0.1 0.2 0.3\nl 1 2 3\n");
    assert_error(
        &run(&dir, "e.nff --out o.png"),
        1,
        &["e.nff", "no primitives"],
    );
}

#[test]
fn an_unwritable_output_is_named_before_any_work() {
    let dir = TempDir::new("unwritable");
    dir.write("s.nff", SMALL_NFF);
    let o = run(&dir, "s.nff --out no/such/dir/o.png");
    assert_error(&o, 1, &["cannot write no/such/dir/o.png"]);
    fs::create_dir(dir.path("sub")).unwrap();
    assert_error(
        &run(&dir, "s.nff --out sub.png --stats-json sub"),
        1,
        &["cannot write sub", "directory"],
    );
}

#[test]
fn an_output_extension_must_be_png_or_exr() {
    let dir = TempDir::new("out-ext");
    dir.write("s.nff", SMALL_NFF);
    for out in ["o.jpg", "o", "o.png.bak"] {
        assert_error(
            &bvhrender(&dir, &["s.nff", "--out", out]),
            2,
            &[out, "expected .png or .exr"],
        );
    }
    assert_error(
        &run(&dir, "s.nff --out o.png --aov cost --aov-out c.exr"),
        2,
        &["c.exr", ".png"],
    );
    assert_error(
        &run(&dir, "s.nff --out o.png --stats-json o.png"),
        2,
        &["o.png", "twice"],
    );
    assert_eq!(dir.files(), ["s.nff"]);
}

#[test]
fn bad_flag_values_are_usage_errors() {
    let dir = TempDir::new("flags");
    dir.write("s.nff", SMALL_NFF);
    let cases: &[(&[&str], &[&str])] = &[
        (&["--bv", "cube"], &["'cube'", "--bv", "aabb"]),
        (
            &["--builder", "octree"],
            &["'octree'", "brute", "median-cyclic"],
        ),
        (&["--traverse", "bfs"], &["'bfs'", "pqueue"]),
        (&["--size", "640"], &["'640'", "WIDTHxHEIGHT"]),
        (&["--size", "1x10"], &["at least 2"]),
        (&["--size", "20000x10"], &["at most 16384"]),
        (&["--camera", "fov=180"], &["between 0 and 180"]),
        (
            &["--camera", "from=1,2 at=0,0,0"],
            &["three finite numbers"],
        ),
        (&["--camera", "eye=1,2,3"], &["unknown key 'eye'"]),
        (&["--camera", "from=1,1,1 at=1,1,1"], &["same point"]),
        (&["--threads", "0"], &["--threads"]),
        (&["--leaf-size", "0"], &["--leaf-size"]),
        (&["--bins", "1"], &["--bins"]),
        (&["--shadows", "maybe"], &["'maybe'", "on", "off"]),
        (&["--aov", "depth"], &["'depth'", "cost"]),
        (&["--aov-out", "c.png"], &["--aov"]),
        (
            &["--intersect", "exact"],
            &["'exact'", "watertight", "fast"],
        ),
        (&["--layout", "soa"], &["'soa'", "auto", "generic", "wide"]),
        (&["--ploc-radius", "0"], &["--ploc-radius"]),
        (&["--sah-leaf-termination", "yes"], &["'yes'", "on", "off"]),
        (&["--reinsertion=-1"], &["--reinsertion", "'-1'"]),
        (&["--reinsertion", "many"], &["--reinsertion", "'many'"]),
        (&["--reinsertion", "10001"], &["--reinsertion", "10001"]),
        // Builders without a binary tree of their own choosing cannot take it.
        (
            &["--builder", "insertion", "--reinsertion", "4"],
            &["--reinsertion 4", "--builder insertion", "--reinsertion 0"],
        ),
        (
            &["--builder", "scene-graph", "--reinsertion", "1"],
            &["--builder scene-graph"],
        ),
        (
            &["--builder", "brute", "--reinsertion", "1"],
            &["--builder brute"],
        ),
        (&["--frobnicate"], &["--frobnicate"]),
    ];
    for (flags, expect) in cases {
        let o = bvhrender(&dir, &[&["s.nff", "--out", "o.png"][..], flags].concat());
        assert_error(&o, 2, expect);
    }
    assert_error(&bvhrender(&dir, &[]), 2, &["SCENE"]);
    assert_eq!(dir.files(), ["s.nff"]);
}

#[test]
fn the_wide_layout_names_what_it_cannot_trace() {
    let dir = TempDir::new("wide");
    dir.write("s.nff", SMALL_NFF);
    // Spheres and cones go in the wide layout's mixed leaves: nothing to refuse.
    let o = run(&dir, "s.nff --out o.png --layout wide");
    assert_ok(&o);
    std::fs::remove_file(dir.0.join("o.png")).unwrap();
    let o = run(&dir, "s.nff --out o.png --layout wide --bv obb");
    assert_error(&o, 1, &["--bv aabb"]);
    assert_eq!(dir.files(), ["s.nff"]);
}

#[test]
fn the_build_and_layout_flags_reach_the_render() {
    let dir = TempDir::new("knobs");
    // Two triangles: a scene the wide layout can trace.
    dir.write(
        "t.obj",
        "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\ng a\nf 1 2 3\ng b\nf 1 3 4\n",
    );
    let json = |flags: &str| {
        let o = run(
            &dir,
            &format!("t.obj --out t.png --stats-json t.json {flags}"),
        );
        assert_ok(&o);
        fs::read_to_string(dir.path("t.json")).unwrap()
    };
    let has = |j: &str, kv: &str| assert!(j.contains(kv), "{kv} missing:\n{j}");
    // --stats-json wants counters, and still auto traces the wide layout (measuring never
    // changes what is measured), with its own leaf size, counting its child boxes...
    let j = json("");
    has(&j, "\"layout\": \"wide\"");
    has(&j, "\"intersect\": \"watertight\"");
    has(&j, "\"leaf_size\": 16,");
    has(&j, "\"triangle_bytes\": ");
    // The 8-wide single rays' arena is a second copy of the tree: counted, so that the bytes
    // reported are the bytes held.
    has(&j, "\"arena_bytes\": ");
    assert!(!j.contains("\"bv_tests_per_ray\": null"), "{j}");
    assert!(!j.contains("\"count_seconds\": null"), "{j}");
    // ... and the generic tree when asked, with its leaf size.
    let j = json("--layout generic");
    has(&j, "\"layout\": \"generic\"");
    has(&j, "\"leaf_size\": 4,");
    assert!(!j.contains("\"bv_tests_per_ray\": null"), "{j}");
    let j = json("--layout wide --leaf-size 3");
    has(&j, "\"leaf_size\": 3,");
    let j = json("--intersect fast");
    has(&j, "\"intersect\": \"fast\"");
    // Reinsertion through the generic trees and through the wide layout (its quality build).
    let j = json("--builder sah --reinsertion 4");
    has(&j, "\"builder\": \"sah\"");
    for builder in ["sah", "binned", "ploc"] {
        let j = json(&format!(
            "--layout wide --builder {builder} --reinsertion 4"
        ));
        has(&j, "\"layout\": \"wide\"");
    }
    // OBJ groups are the scene graph's groups.
    let j = json("--builder scene-graph");
    has(&j, "\"hierarchy_groups\": 2,");
    let j = json("--builder ploc --ploc-radius 3 --sah-leaf-termination off");
    has(&j, "\"builder\": \"ploc\"");
}

#[test]
fn auto_picks_a_volume_and_builder_and_says_what_it_cost() {
    let dir = TempDir::new("auto");
    dir.write("s.nff", SMALL_NFF);
    let o = run(
        &dir,
        "s.nff --out s.png --bv auto --builder auto --stats --stats-json s.json",
    );
    assert_ok(&o);
    let out = stdout(&o);
    assert!(
        out.contains("predicted single-thread seconds") && out.contains("* "),
        "{out}"
    );
    assert!(out.contains("s choosing"), "{out}");
    let json = fs::read_to_string(dir.path("s.json")).unwrap();
    assert!(!json.contains("\"auto_seconds\": null"), "{json}");
    let o = run(&dir, "s.nff --out b.png --builder brute --bv auto");
    assert_error(&o, 2, &["--bv auto", "brute"]);
    let o = run(&dir, "s.nff --out b.png --bv tight");
    assert_error(&o, 2, &["'tight'", "auto"]);
    // Where the wide layout would trace boxes, its tree is a measured candidate of its own,
    // and the layout traced is the pick's: wide if the wide row won, else the generic tree.
    let o = run(
        &dir,
        "s.nff --out w.png --bv auto --stats --stats-json w.json",
    );
    assert_ok(&o);
    let out = stdout(&o);
    let wide_row = out
        .lines()
        .find(|l| l.contains("aabb (wide)"))
        .unwrap_or_else(|| panic!("no wide row: {out}"));
    let json = fs::read_to_string(dir.path("w.json")).unwrap();
    if wide_row.starts_with('*') {
        assert!(json.contains("\"layout\": \"wide\""), "{json}");
    } else {
        assert!(json.contains("\"layout\": \"generic\""), "{json}");
    }
}

#[test]
fn a_camera_made_degenerate_by_an_override_is_named() {
    let dir = TempDir::new("camera");
    dir.write("s.nff", SMALL_NFF);
    // The file looks at the origin; moving the eye there leaves no view direction.
    let o = run(&dir, "s.nff --out o.png --camera from=0,0,0");
    assert_error(&o, 1, &["s.nff", "--camera", "same point"]);
    let o = run(&dir, "s.nff --out o.png --camera up=0,3,-1");
    assert_error(&o, 1, &["--camera", "parallel"]);
    let o = bvhrender(
        &dir,
        &[
            "s.nff",
            "--out",
            "o.png",
            "--camera",
            "from=0,0,10 at=0,0,0 up=0,1,0 fov=10",
        ],
    );
    assert_ok(&o);
}
