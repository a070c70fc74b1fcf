//! The renderer's instancing (issue #15): renders of instanced glTF scenes against the
//! flattened render of the same file (the oracle), and the `--instancing` flag's statistics
//! and conflicts.
//!
//! Agreement is not bit for bit: the two-level tree carries rays into each instance instead of
//! carrying vertices out, and the two round differently (`bvh::instance`'s rounding bound
//! `δ(t)`). So, pixel by pixel: where both renders hit the same triangle, depth agrees within
//! `δ`, the geometric normal is the same (mirrored instances included) and the colour agrees
//! unless a shadow ray decided differently; where the ids differ, the two hits are within `δ`
//! of each other (a tie) or the pixel is one of a bounded few grazing a triangle's edge.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use bvhrender::geometry::float::gamma;
use bvhrender::render::camera::CameraOverride;
use bvhrender::render::{render, Frame, RenderSettings, NO_HIT};
use bvhrender::scene::{load_with, Instancing, Scene};
use common::gltf::{many, synthetic};
use glam::Vec3;

/// A scratch directory of its own per test, emptied first.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "bvhrender-instancing-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// `‖|M|‖∞` of a 3×3 matrix: the largest row sum of absolute values.
fn row_norm(m: glam::Mat3) -> f32 {
    let t = m.transpose();
    [t.x_axis, t.y_axis, t.z_axis]
        .iter()
        .map(|r| r.abs().element_sum())
        .fold(0.0, f32::max)
}

/// `bvh::instance`'s rounding bound `δ(t)` with every term at its largest over the scene's
/// instances, for rays whose origins and reach are within `reach` (in the ∞-norm).
fn rounding_bound(scene: &Scene, reach: f32) -> f32 {
    let inst = scene.instances.as_ref().expect("an instanced scene");
    let mut worst: f32 = 0.0;
    for i in &inst.instances {
        let m = glam::Mat3::from(i.transform.matrix3);
        let inv = i.transform.inverse();
        let (a, a2) = (row_norm(m), row_norm(glam::Mat3::from(inv.matrix3)));
        let v = inst.meshes[i.mesh as usize]
            .triangles
            .iter()
            .flat_map(|t| t.v)
            .fold(0.0f32, |x, p| x.max(p.abs().max_element()));
        let b = i.transform.translation.abs().max_element();
        let c = inv.translation.abs().max_element();
        worst = worst.max(a * v + b + a * c + a * a2 * reach);
    }
    1.732_050_8 * gamma(16) * worst
}

/// What differs between the instanced and the flattened frame of one scene.
#[derive(Debug, Default)]
struct Differences {
    pixels: usize,
    /// Same triangle, depth further apart than the bound (must be none).
    depth_beyond_bound: usize,
    /// Same triangle, geometric normals not the same (must be none).
    normal_flipped: usize,
    /// Same triangle, colours apart: a shadow ray decided the other way.
    colour: usize,
    /// Different ids with both hits within the bound of each other: a tie.
    ties: usize,
    /// Different ids (or a hit against a miss) not at a tie: grazing a triangle's edge.
    grazing: usize,
}

fn differences(on: &Frame, off: &Frame, bound: f32) -> Differences {
    assert_eq!((on.width, on.height), (off.width, off.height));
    let mut d = Differences {
        pixels: on.pixels.len(),
        ..Differences::default()
    };
    for (a, b) in on.pixels.iter().zip(&off.pixels) {
        if a.prim == b.prim {
            if a.prim == NO_HIT {
                continue;
            }
            if (a.depth - b.depth).abs() > bound {
                d.depth_beyond_bound += 1;
            }
            if a.normal.dot(b.normal) < 0.999 {
                d.normal_flipped += 1;
            }
            if (a.color - b.color).abs().max_element() > 1e-3 {
                d.colour += 1;
            }
        } else if a.prim != NO_HIT && b.prim != NO_HIT && (a.depth - b.depth).abs() <= 2.0 * bound {
            d.ties += 1;
        } else {
            d.grazing += 1;
        }
    }
    d
}

/// Renders `path` instanced (`mode`) and flattened at `size` and checks the differences.
fn assert_instanced_matches_flattened(
    path: &Path,
    mode: Instancing,
    size: (u32, u32),
    camera: CameraOverride,
) {
    let instanced = load_with(path, mode).unwrap_or_else(|e| panic!("{e}"));
    let flat = load_with(path, Instancing::Off).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        instanced.instances.is_some(),
        "{}: not instanced",
        path.display()
    );
    assert!(flat.instances.is_none());
    assert_eq!(instanced.primitive_count(), flat.shapes.len());
    let settings = RenderSettings {
        size: Some(size),
        camera,
        ..RenderSettings::default()
    };
    let on = render(&instanced, &settings).unwrap_or_else(|e| panic!("{e}"));
    let off = render(&flat, &settings).unwrap_or_else(|e| panic!("{e}"));
    let stats = on.stats.instancing.expect("instancing statistics");
    assert_eq!(stats.triangles, flat.shapes.len());
    assert_eq!(on.stats.primitives, off.stats.primitives);
    let bounds = bvhrender::render::camera::scene_bounds(&flat);
    assert_eq!(bvhrender::render::camera::scene_bounds(&instanced), bounds);
    let far = on
        .pixels
        .iter()
        .map(|p| p.depth)
        .filter(|d| d.is_finite())
        .fold(0.0f32, f32::max);
    let extent = bounds.min.abs().max(bounds.max.abs()).max_element();
    let bound = rounding_bound(&instanced, 2.0 * (extent + far));
    let d = differences(&on, &off, bound);
    eprintln!("{} ({mode:?}): bound {bound:e}, {d:?}", path.display());
    let hits = off.pixels.iter().filter(|p| p.prim != NO_HIT).count();
    assert!(
        hits * 4 >= d.pixels,
        "{}: only {hits} pixels hit",
        path.display()
    );
    assert_eq!(d.depth_beyond_bound, 0, "{d:?}");
    assert_eq!(d.normal_flipped, 0, "{d:?}");
    // A shadow ray from a point computed in the instance's coordinates can decide a grazing
    // neighbour the other way, and a primary ray grazing an edge can take the neighbour.
    assert!(d.colour * 100 <= d.pixels, "{d:?}");
    assert!(d.grazing * 200 <= d.pixels, "{d:?}");
    assert!(d.ties * 100 <= d.pixels, "{d:?}");
}

#[test]
fn rotated_scaled_and_mirrored_instances_render_as_flattened() {
    let dir = scratch("synthetic");
    let path = synthetic(&dir);
    let view = CameraOverride {
        from: Some(Vec3::new(1.0, 6.0, 10.0)),
        at: Some(Vec3::new(0.5, 0.8, -0.5)),
        fov_degrees: Some(42.0),
        ..CameraOverride::default()
    };
    assert_instanced_matches_flattened(&path, Instancing::On, (160, 120), view);
    assert_instanced_matches_flattened(&path, Instancing::Auto, (96, 72), view);
    // The sphere's six placements and the ground's two: every mesh is placed twice or more.
    let s = load_with(&path, Instancing::Auto).unwrap();
    let inst = s.instances.unwrap();
    assert_eq!((inst.meshes.len(), inst.instances.len()), (2, 8));
}

#[test]
fn the_2cylinder_engine_renders_instanced_as_flattened() {
    let Some(shared) = common::shared_dir("the_2cylinder_engine_renders_instanced_as_flattened")
    else {
        return;
    };
    let path = shared.join("meshes/gltf/2CylinderEngine.glb");
    if !path.is_file() {
        eprintln!(
            "the_2cylinder_engine_renders_instanced_as_flattened: skipped, {} is absent",
            path.display()
        );
        return;
    }
    // The automatic framing: the scene's bounds.
    let framed = CameraOverride::default();
    assert_instanced_matches_flattened(&path, Instancing::On, (128, 96), framed);
    assert_instanced_matches_flattened(&path, Instancing::Auto, (96, 72), framed);
}

fn bvhrender(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_bvhrender"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run bvhrender")
}

/// The number under `key` in the statistics JSON (`None` for `null`).
fn json_number(json: &str, key: &str) -> Option<f64> {
    let at = json
        .find(&format!("\"{key}\": "))
        .unwrap_or_else(|| panic!("no {key} in {json}"));
    let rest = &json[at + key.len() + 4..];
    let value = rest.split([',', '\n']).next().unwrap_or("").trim();
    (value != "null").then(|| value.parse().unwrap_or_else(|_| panic!("{key}: {value}")))
}

#[test]
fn many_instances_render_in_memory_that_follows_the_unique_geometry() {
    let dir = scratch("many");
    let mut blas = Vec::new();
    for count in [100usize, 1_500] {
        let file = many(&dir, count);
        let json = format!("many{count}.json");
        let out = bvhrender(
            &dir,
            &[
                file.to_str().unwrap(),
                "--instancing",
                "on",
                "--size",
                "80x60",
                "--out",
                &format!("many{count}.png"),
                "--stats-json",
                &json,
            ],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j = std::fs::read_to_string(dir.join(&json)).unwrap();
        let n = |k| json_number(&j, k).unwrap_or_else(|| panic!("{k} is null: {j}"));
        assert_eq!(n("instances"), (count + 1) as f64);
        assert_eq!(n("meshes"), 2.0);
        assert_eq!(n("unique_triangles"), 2_050.0);
        assert_eq!(n("triangles"), (count * 2_048 + 2) as f64);
        assert_eq!(n("primitives"), n("triangles"));
        // The bottom level is the meshes', whatever the count; the top level a few hundred
        // bytes per instance.
        assert!(n("blas_bytes") < 128.0 * 2_050.0, "{j}");
        assert!(n("tlas_bytes") < 600.0 * (count + 1) as f64, "{j}");
        assert!(
            n("primary_rays") == 4_800.0 && n("bv_tests_per_ray") > 0.0,
            "{j}"
        );
        // Generous for a loaded 2-core machine; the 1 500 copies' 3 M triangles would take
        // seconds to build flattened.
        assert!(n("build_seconds") + n("trace_seconds") < 5.0, "{j}");
        blas.push(n("blas_bytes"));
    }
    assert_eq!(blas[0], blas[1]);
}

#[test]
fn instancing_flags_name_their_conflicts() {
    let dir = scratch("flags");
    let file = synthetic(&dir);
    let file = file.to_str().unwrap();
    for (flags, named) in [
        (&["--bv", "obb"][..], "--bv"),
        (&["--layout", "generic"], "--layout generic"),
        (&["--builder", "brute"], "--builder brute"),
        (&["--builder", "scene-graph"], "--builder scene-graph"),
        (&["--traverse", "dfs"], "--traverse"),
        (&["--intersect", "fast"], "--intersect"),
        (&["--bv", "auto"], "--bv auto"),
    ] {
        let mut args = vec![
            file,
            "--instancing",
            "on",
            "--size",
            "8x6",
            "--out",
            "x.png",
        ];
        args.extend_from_slice(flags);
        let out = bvhrender(&dir, &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {err}");
        assert!(
            err.contains("--instancing on") && err.contains(named),
            "{flags:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    // `auto` flattens instead, and says so in the statistics.
    let out = bvhrender(
        &dir,
        &[
            file,
            "--bv",
            "obb",
            "--size",
            "8x6",
            "--out",
            "y.png",
            "--stats-json",
            "y.json",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j = std::fs::read_to_string(dir.join("y.json")).unwrap();
    assert_eq!(json_number(&j, "instances"), None);
    let out = bvhrender(
        &dir,
        &[
            file,
            "--size",
            "8x6",
            "--out",
            "z.png",
            "--stats-json",
            "z.json",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j = std::fs::read_to_string(dir.join("z.json")).unwrap();
    assert_eq!(json_number(&j, "instances"), Some(8.0));
}
