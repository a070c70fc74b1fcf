//! The scene loaders on real files (SPD scenes, meshes, glTF samples and broken glTF files from
//! `../shared`), on small hand-written broken and valid files in `tests/data/scenes`, and on
//! glTF files written by the tests themselves for the cases no sample covers.
//!
//! Tests that need `../shared` skip, saying so, when it is absent.

use std::path::{Path, PathBuf};
use std::time::Instant;

use bvhrender::geometry::{Primitive, Shape};
use bvhrender::scene::{load, FovSpan, LightKind, LoadError, Scene};
use glam::Vec3;

// ---------------------------------------------------------------------------------------------
// Helpers

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/scenes")
        .join(name)
}

/// `../shared/<sub>`, or `None` (with a note on stderr) when the shared data is not there.
fn shared(sub: &str) -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared");
    if !root.is_dir() {
        eprintln!(
            "skipping: {} not found (the shared SPD scenes and meshes live beside the repository)",
            root.display()
        );
        return None;
    }
    Some(root.join(sub))
}

/// A fresh scratch folder for files the tests write.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bvhrender-loaders-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch folder");
    dir
}

fn load_ok(path: &Path) -> Scene {
    load(path).unwrap_or_else(|e| panic!("{} should load: {e}", path.display()))
}

fn load_err(path: &Path) -> LoadError {
    match load(path) {
        Ok(s) => panic!(
            "{} loaded ({} shapes) but should not",
            path.display(),
            s.shapes.len()
        ),
        Err(e) => e,
    }
}

/// Loads `path`, expects an error whose message names the file, the line (if given) and
/// contains every needle; returns the message.
fn expect_error(path: &Path, line: Option<usize>, needles: &[&str]) -> String {
    let e = load_err(path);
    let shown = e.to_string();
    let file = path
        .file_name()
        .and_then(|f| f.to_str())
        .unwrap_or_default();
    assert!(
        shown.contains(file),
        "message does not name {file}: {shown}"
    );
    assert_eq!(e.line, line, "wrong line in: {shown}");
    if let Some(line) = line {
        assert!(
            shown.contains(&format!("{file}:{line}: ")),
            "no {file}:{line} in: {shown}"
        );
    }
    for needle in needles {
        assert!(shown.contains(needle), "'{needle}' missing from: {shown}");
    }
    shown
}

#[derive(Debug, Default, PartialEq, Eq)]
struct Counts {
    triangles: usize,
    spheres: usize,
    cones: usize,
}

fn counts(scene: &Scene) -> Counts {
    let mut c = Counts::default();
    for s in &scene.shapes {
        match s {
            Shape::Triangle(_) => c.triangles += 1,
            Shape::Sphere(_) => c.spheres += 1,
            Shape::Cone(_) => c.cones += 1,
        }
    }
    c
}

fn triangles(scene: &Scene) -> Vec<[Vec3; 3]> {
    scene
        .shapes
        .iter()
        .filter_map(|s| match s {
            Shape::Triangle(t) => Some(t.v),
            _ => None,
        })
        .collect()
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).abs().max_element() < 1e-5
}

/// Polygons (`p`/`pp` records) in NFF text and the triangles they split into (`n - 2` each),
/// counted without the loader, to check both the README and the loader.
fn nff_polygons(text: &str) -> (usize, usize) {
    let mut polygons = 0;
    let mut tris = 0;
    for line in text.lines() {
        let mut t = line.split_whitespace();
        if let (Some("p" | "pp"), Some(n)) = (t.next(), t.next()) {
            polygons += 1;
            tris += n.parse::<usize>().expect("vertex count") - 2;
        }
    }
    (polygons, tris)
}

/// Faces of 3+ vertices in OBJ text and their fan triangle count.
fn obj_faces(text: &str) -> (usize, usize) {
    let mut faces = 0;
    let mut tris = 0;
    for line in text.lines() {
        let mut t = line.split_whitespace();
        if t.next() == Some("f") {
            let n = t.count();
            if n >= 3 {
                faces += 1;
                tris += n - 2;
            }
        }
    }
    (faces, tris)
}

/// The first value line of `key` in an NFF view block.
fn view_value(text: &str, key: &str) -> Vec<f32> {
    text.lines()
        .find_map(|l| l.strip_prefix(key).filter(|r| r.starts_with(' ')))
        .map(|r| {
            r.split_whitespace()
                .map(|x| x.parse().expect("number"))
                .collect()
        })
        .unwrap_or_else(|| panic!("no '{key}' line"))
}

fn timed(path: &Path) -> Scene {
    let start = Instant::now();
    let scene = load_ok(path);
    let dt = start.elapsed();
    eprintln!(
        "loaded {} ({} shapes) in {dt:.2?}",
        path.display(),
        scene.shapes.len()
    );
    // A generous bound that only a pathological (say quadratic) loader would break, even on a
    // busy two-core machine.
    assert!(dt.as_secs_f64() < 10.0, "{} took {dt:?}", path.display());
    scene
}

// ---------------------------------------------------------------------------------------------
// SPD scenes

/// `(file, spheres, cones, polygons)` from `../shared/spd/README.md`.
const SPD: &[(&str, usize, usize, usize)] = &[
    ("balls1.nff", 10, 0, 1),
    ("balls2.nff", 91, 0, 1),
    ("balls3.nff", 820, 0, 1),
    ("balls4.nff", 7381, 0, 1),
    ("balls5.nff", 66430, 0, 1),
    ("gears.nff", 0, 0, 9345),
    ("mount.nff", 4, 0, 8192),
    ("rings.nff", 4200, 4200, 1),
    ("teapot.nff", 0, 0, 2292),
    ("tetra.nff", 0, 0, 4096),
    ("tree.nff", 4095, 4095, 1),
];

fn check_spd(path: &Path, spheres: usize, cones: usize, polygons: usize) {
    let text = std::fs::read_to_string(path).expect("read scene");
    let (file_polygons, tris) = nff_polygons(&text);
    assert_eq!(
        file_polygons,
        polygons,
        "{}: README polygon count",
        path.display()
    );
    let scene = timed(path);
    let expected = Counts {
        triangles: tris,
        spheres,
        cones,
    };
    assert_eq!(counts(&scene), expected, "{}", path.display());

    let cam = scene.camera.expect("the v block gives a camera");
    assert_eq!(cam.from.to_array().to_vec(), view_value(&text, "from"));
    assert_eq!(cam.at.to_array().to_vec(), view_value(&text, "at"));
    assert_eq!(cam.up.to_array().to_vec(), view_value(&text, "up"));
    assert_eq!(vec![cam.fov_degrees], view_value(&text, "angle"));
    let res = view_value(&text, "resolution");
    assert_eq!(cam.size, Some((res[0] as u32, res[1] as u32)));
    assert_eq!(cam.fov_span, FovSpan::PixelCentres);

    let lights = text.lines().filter(|l| l.starts_with("l ")).count();
    assert_eq!(scene.lights.len(), lights);
    let total: Vec3 = scene.lights.iter().map(|l| l.color).sum();
    assert!(total.max_element() <= 1.0 + 1e-5, "lights sum to {total}");
    assert!(scene.background.is_some());
    assert_eq!(scene.material_of.len(), scene.shapes.len());
    let has_patches = text.lines().any(|l| l.starts_with("pp "));
    assert_eq!(scene.vertex_normals.is_some(), has_patches);
}

#[test]
fn every_spd_scene_loads_with_the_readme_counts() {
    let Some(dir) = shared("spd") else { return };
    for &(file, spheres, cones, polygons) in SPD {
        check_spd(&dir.join(file), spheres, cones, polygons);
    }
}

#[test]
fn gear_faces_are_ear_clipped_not_fanned() {
    let Some(dir) = shared("spd") else { return };
    let scene = load_ok(&dir.join("gears.nff"));
    // The first gear face is the 144-gon starting at line 21. Its triangles must stay inside
    // the outline: every triangle's centroid lies within the gear's outer radius and none is
    // flipped against the polygon's winding.
    let text = std::fs::read_to_string(dir.join("gears.nff")).expect("read");
    let outline: Vec<Vec3> = text
        .lines()
        .skip(21)
        .take(144)
        .map(|l| {
            let v: Vec<f32> = l
                .split_whitespace()
                .map(|x| x.parse().expect("number"))
                .collect();
            Vec3::new(v[0], v[1], v[2])
        })
        .collect();
    let tris = triangles(&scene);
    let face = tris
        .iter()
        .position(|t| {
            t[0].z == 1.0 && outline.contains(&t[0]) && t.iter().all(|v| outline.contains(v))
        })
        .expect("the gear face's triangles");
    let face_tris = &tris[face..face + 142];
    let area: f32 = face_tris
        .iter()
        .map(|t| (t[1] - t[0]).cross(t[2] - t[0]).z * 0.5)
        .sum();
    let mut shoelace = 0.0;
    for (i, p) in outline.iter().enumerate() {
        let q = outline[(i + 1) % outline.len()];
        shoelace += (p.x * q.y - q.x * p.y) * 0.5;
    }
    assert!(
        (area - shoelace).abs() < 1e-4 * shoelace.abs(),
        "{area} vs {shoelace}"
    );
    for t in face_tris {
        let signed = (t[1] - t[0]).cross(t[2] - t[0]).z;
        assert!(signed * shoelace >= 0.0, "flipped triangle {t:?}");
    }
}

#[test]
fn large_gzipped_spd_scenes_load() {
    use std::io::Read;
    let Some(dir) = shared("spd/large") else {
        return;
    };
    let tmp = scratch("large");
    // (file, spheres, cones, polygons or OBJ faces), polygons from the README.
    let cases: &[(&str, usize, usize, Option<usize>)] = &[
        ("gears6.nff.gz", 0, 0, Some(31537)),
        ("rings12.nff.gz", 19500, 19500, None),
        ("tree12.nff.gz", 8191, 8191, None),
        ("mount7.obj.gz", 0, 0, Some(33200)),
        ("tetra7.obj.gz", 0, 0, Some(16384)),
    ];
    for &(file, spheres, cones, polygons) in cases {
        let mut text = String::new();
        let gz = std::fs::File::open(dir.join(file)).expect("open gz");
        flate2::read::GzDecoder::new(gz)
            .read_to_string(&mut text)
            .expect("gunzip");
        let out = tmp.join(file.trim_end_matches(".gz"));
        std::fs::write(&out, &text).expect("write");
        let (n, tris) = if file.contains(".obj") {
            obj_faces(&text)
        } else {
            nff_polygons(&text)
        };
        if let Some(p) = polygons {
            assert_eq!(n, p, "{file}: README count");
        }
        let scene = timed(&out);
        let expected = Counts {
            triangles: tris,
            spheres,
            cones,
        };
        assert_eq!(counts(&scene), expected, "{file}");
    }
    let _ = std::fs::remove_dir_all(tmp);
}

// ---------------------------------------------------------------------------------------------
// Meshes

/// `(file, triangles)` from `../shared/meshes/README.md`; samurai_monastry's 201 two-index
/// faces have no area and are skipped.
const MESHES: &[(&str, usize)] = &[
    ("cgal-bunny00.obj", 75_408),
    ("cgal-armadillo.obj", 52_000),
    ("samurai_monastry.obj", 124_990 - 201),
    ("npm-bunny.obj", 3_674),
    ("duck.obj", 4_212),
    ("gltf/2CylinderEngine.glb", 121_496),
    ("gltf/pmndrs-suzi.glb", 14_842),
    ("gltf/BoxTextured-glTF/BoxTextured.gltf", 12),
    ("gltf/Cameras-glTF/Cameras.gltf", 2),
];

#[test]
fn every_mesh_loads_with_the_readme_triangle_count() {
    let Some(dir) = shared("meshes") else { return };
    for &(file, tris) in MESHES {
        let scene = timed(&dir.join(file));
        assert_eq!(counts(&scene).triangles, tris, "{file}");
        assert_eq!(scene.shapes.len(), tris, "{file}: only triangles");
        assert!(scene.shapes.iter().all(|s| s.is_finite()));
    }
}

/// Nodes reachable from a glTF file's default scene (or scene 0), read with the `gltf` crate.
fn reachable_gltf_nodes(path: &Path) -> usize {
    let doc = gltf::Gltf::open(path).unwrap().document;
    let scene = doc.default_scene().or_else(|| doc.scenes().next()).unwrap();
    let mut stack: Vec<gltf::Node<'_>> = scene.nodes().collect();
    let mut n = 0;
    while let Some(node) = stack.pop() {
        n += 1;
        stack.extend(node.children());
    }
    n
}

#[test]
fn every_mesh_keeps_its_files_grouping_as_a_hierarchy() {
    use bvhrender::bvh::build::{build_from_hierarchy, BuildParams, Hierarchy};
    use bvhrender::bvh::{volume::Aabb, Bvh};
    let Some(dir) = shared("meshes") else { return };
    for &(file, _) in MESHES {
        let path = dir.join(file);
        let scene = load_ok(&path);
        let h = scene
            .hierarchy
            .as_ref()
            .expect("OBJ and glTF have a grouping");
        // The builder checks that the groups form a forest holding every shape exactly once.
        let bvh: Result<Bvh<Aabb>, _> =
            build_from_hierarchy(&scene.shapes, &Hierarchy::from(h), &BuildParams::new());
        assert!(bvh.is_ok(), "{file}: {:?}", bvh.err());
        if file.ends_with(".obj") {
            let objects = tobj::load_obj(&path, &tobj::GPU_LOAD_OPTIONS).unwrap().0;
            assert_eq!(h.nodes.len(), objects.len(), "{file}: one group per o/g");
        } else {
            assert_eq!(
                h.nodes.len(),
                reachable_gltf_nodes(&path),
                "{file}: one per node"
            );
        }
    }
    let nff = load_ok(&fixture("../../../assets/balls2.nff"));
    assert!(nff.hierarchy.is_none(), "NFF has no grouping");
}

#[test]
fn obj_materials_come_from_the_mtl_file() {
    let Some(dir) = shared("meshes") else { return };
    let duck = load_ok(&dir.join("duck.obj"));
    assert_eq!(duck.materials.len(), 1);
    assert!(close(duck.materials[0].diffuse, Vec3::splat(0.64)));
    let samurai = load_ok(&dir.join("samurai_monastry.obj"));
    assert_eq!(samurai.materials.len(), 82);
}

#[test]
fn gltf_samples_keep_transforms_normals_and_cameras() {
    let Some(dir) = shared("meshes/gltf") else {
        return;
    };
    let engine = load_ok(&dir.join("2CylinderEngine.glb"));
    let normals = engine
        .vertex_normals
        .as_ref()
        .expect("the engine has normals");
    assert_eq!(normals.len(), engine.shapes.len());
    assert!(normals
        .iter()
        .flatten()
        .all(|n| (n.length() - 1.0).abs() < 1e-3));
    assert_eq!(engine.camera.map(|c| c.fov_span), Some(FovSpan::ImageEdges));

    let cameras = load_ok(&dir.join("Cameras-glTF/Cameras.gltf"));
    let cam = cameras.camera.expect("the perspective camera");
    assert!(close(cam.from, Vec3::new(0.5, 0.5, 3.0)));
    assert!(close(cam.at, Vec3::new(0.5, 0.5, 2.0)));
    assert!(close(cam.up, Vec3::Y));
    assert!((cam.fov_degrees - 0.7f32.to_degrees()).abs() < 1e-4);
    assert_eq!(cam.size, Some((480, 480)));
    // The square's node is rotated about x: its vertices are not all at z = 0.
    assert!(triangles(&cameras)
        .iter()
        .flatten()
        .any(|v| v.z.abs() > 0.1));
}

// ---------------------------------------------------------------------------------------------
// Broken glTF files from the assimp test suite

fn invalid(sub: &str) -> Option<PathBuf> {
    shared(&format!("meshes/gltf-invalid/{sub}"))
}

#[test]
fn gltf_recursive_nodes_is_a_cycle_error_not_a_stack_overflow() {
    let Some(p) = invalid("RecursiveNodes/RecursiveNodes.gltf") else {
        return;
    };
    expect_error(&p, None, &["node graph has a cycle at node 0"]);
}

#[test]
fn gltf_index_out_of_range_is_reported() {
    let Some(p) = invalid("IndexOutOfRange/IndexOutOfRange.gltf") else {
        return;
    };
    expect_error(
        &p,
        None,
        &["mesh 0", "index 255", "out of range", "24 vertices"],
    );
    let Some(p) = invalid("IndexOutOfRange/AllIndicesOutOfRange.gltf") else {
        return;
    };
    expect_error(&p, None, &["index 65535", "out of range", "24 vertices"]);
}

#[test]
fn gltf_infinite_positions_are_reported() {
    let Some(p) = invalid("BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb") else {
        return;
    };
    expect_error(&p, None, &["POSITION element 0 is not finite", "inf"]);
}

#[test]
fn gltf_missing_bin_names_the_bin_file() {
    let Some(p) = invalid("MissingBin/BoxTextured.gltf") else {
        return;
    };
    expect_error(&p, None, &["buffer 0", "cannot read 'BoxTextured0.bin'"]);
}

#[test]
fn gltf_without_a_scene_or_nodes_is_reported() {
    let Some(p) = invalid("TestNoRootNode/NoScene.gltf") else {
        return;
    };
    expect_error(
        &p,
        None,
        &["not a valid glTF 2.0 file", "scene: Index out of bounds"],
    );
    let Some(p) = invalid("TestNoRootNode/SceneWithoutNodes.gltf") else {
        return;
    };
    expect_error(
        &p,
        None,
        &["not a valid glTF 2.0 file", "missing field `nodes`"],
    );
}

#[test]
fn gltf_incorrect_vertex_arrays_are_reported() {
    let Some(p) = invalid("IncorrectVertexArrays/Cube.gltf") else {
        return;
    };
    expect_error(
        &p,
        None,
        &["mesh 1 ('TruncatedCube')", "35", "not a multiple of 3"],
    );
}

#[test]
fn gltf_schema_failures_are_reported() {
    let Some(p) = invalid("SchemaFailures/sceneWrongType.gltf") else {
        return;
    };
    expect_error(
        &p,
        None,
        &["not a valid glTF 2.0 file", "\"hello\"", "line 6"],
    );
}

#[test]
fn every_invalid_gltf_file_fails_cleanly() {
    let Some(dir) = invalid("") else { return };
    let mut files = Vec::new();
    for sub in std::fs::read_dir(&dir).expect("list").flatten() {
        for f in std::fs::read_dir(sub.path()).expect("list").flatten() {
            let p = f.path();
            if matches!(p.extension().and_then(|e| e.to_str()), Some("gltf" | "glb")) {
                files.push(p);
            }
        }
    }
    assert_eq!(files.len(), 9, "the README lists 9 broken glTF files");
    for p in files {
        let e = load_err(&p);
        assert!(e
            .to_string()
            .contains(p.file_name().and_then(|f| f.to_str()).unwrap_or("?")));
    }
}

// ---------------------------------------------------------------------------------------------
// Hand-written NFF files

#[test]
fn nff_every_entity_is_read() {
    let s = load_ok(&fixture("valid.nff"));
    assert_eq!(s.background, Some(Vec3::new(0.1, 0.2, 0.3)));
    let cam = s.camera.expect("camera");
    assert_eq!(cam.from, Vec3::new(0.0, -10.0, 2.0));
    assert_eq!(cam.at, Vec3::new(0.0, 0.0, 0.5));
    assert_eq!(cam.up, Vec3::Z);
    assert_eq!(cam.fov_degrees, 40.0);
    assert_eq!(cam.size, Some((320, 240)));
    // Two lights, each an equal half share of its colour.
    assert_eq!(s.lights.len(), 2);
    assert_eq!(s.lights[0].kind, LightKind::Point(Vec3::splat(5.0)));
    assert_eq!(s.lights[0].color, Vec3::splat(0.5));
    assert_eq!(s.lights[1].color, Vec3::new(0.25, 0.125, 0.5));
    // sphere (default material), two cones, a quad (2 triangles), a patch (1 triangle).
    assert_eq!(
        counts(&s),
        Counts {
            triangles: 3,
            spheres: 1,
            cones: 2
        }
    );
    assert_eq!(s.materials.len(), 2);
    assert_eq!(s.materials[0].diffuse, Vec3::splat(0.8));
    assert!(close(s.materials[1].diffuse, Vec3::new(0.8, 0.4, 0.2)));
    assert_eq!(s.material_of, vec![0, 1, 1, 1, 1, 1]);
    match s.shapes[1] {
        Shape::Cone(c) => {
            assert_eq!((c.base, c.base_radius), (Vec3::ZERO, 0.5));
            assert_eq!((c.apex, c.apex_radius), (Vec3::new(0.0, 0.0, 2.0), 0.25));
        }
        other => panic!("expected a cone, got {other:?}"),
    }
    let normals = s.vertex_normals.expect("the patch has normals");
    assert_eq!(normals.len(), 6);
    assert_eq!(normals[3], [Vec3::ZERO; 3], "the plain polygon has none");
    assert_eq!(normals[5], [Vec3::Z, Vec3::Z, Vec3::new(0.0, 0.6, 0.8)]);
}

#[test]
fn nff_concave_polygon_is_ear_clipped() {
    let s = load_ok(&fixture("concave.nff"));
    let tris = triangles(&s);
    assert_eq!(tris.len(), 4);
    let area: f32 = tris
        .iter()
        .map(|t| (t[1] - t[0]).cross(t[2] - t[0]).z * 0.5)
        .sum();
    assert!((area - 3.0).abs() < 1e-6, "area {area}");
    for t in &tris {
        let c = (t[0] + t[1] + t[2]) / 3.0;
        assert!(!(c.x > 1.0 && c.y > 1.0), "triangle {t:?} covers the notch");
    }
}

#[test]
fn nff_truncated_sphere_names_the_line() {
    expect_error(
        &fixture("truncated_sphere.nff"),
        Some(6),
        &["sphere", "expected 4 numbers, found 3"],
    );
}

#[test]
fn nff_non_numeric_token_names_the_line() {
    expect_error(
        &fixture("non_numeric.nff"),
        Some(2),
        &["expected a number, found 'abc'"],
    );
}

#[test]
fn nff_unknown_keyword_names_the_line() {
    expect_error(
        &fixture("unknown_keyword.nff"),
        Some(4),
        &["unknown entity 'sphere'"],
    );
}

#[test]
fn nff_polygon_cut_short_by_the_end_of_file() {
    expect_error(
        &fixture("polygon_eof.nff"),
        Some(2),
        &["declares 4 vertices", "ends at line 5 after 3"],
    );
}

#[test]
fn nff_polygon_interrupted_by_another_entity() {
    expect_error(
        &fixture("polygon_interrupted.nff"),
        Some(4),
        &[
            "vertex 3 of 4 (polygon at line 1)",
            "expected a number, found 's'",
        ],
    );
}

#[test]
fn nff_huge_vertex_count_does_not_allocate_it() {
    expect_error(
        &fixture("huge_count.nff"),
        Some(1),
        &["declares 4000000000 vertices"],
    );
}

#[test]
fn nff_nan_and_infinity_are_rejected_with_the_line() {
    expect_error(
        &fixture("nan.nff"),
        Some(2),
        &["'nan' is not a finite number"],
    );
    expect_error(
        &fixture("inf.nff"),
        Some(4),
        &["'inf' is not a finite number"],
    );
}

#[test]
fn nff_empty_scene_has_no_primitives() {
    expect_error(&fixture("empty.nff"), None, &["no primitives"]);
}

#[test]
fn nff_view_block_needs_an_angle() {
    expect_error(
        &fixture("view_without_angle.nff"),
        Some(1),
        &["lacks an 'angle' line"],
    );
}

#[test]
fn nff_cone_cut_short() {
    expect_error(
        &fixture("cone_eof.nff"),
        Some(1),
        &["cone apex", "file ends at line 2"],
    );
}

// ---------------------------------------------------------------------------------------------
// Hand-written OBJ files

#[test]
fn obj_quads_normals_materials_and_skips() {
    let s = load_ok(&fixture("valid.obj"));
    // The quad gives two triangles, the face with normals one; the polyline and the
    // two-index face are skipped.
    assert_eq!(counts(&s).triangles, 3);
    assert_eq!(s.materials.len(), 2);
    assert!(close(s.materials[0].diffuse, Vec3::new(0.9, 0.1, 0.1)));
    assert!(close(s.materials[1].diffuse, Vec3::splat(0.5)));
    assert_eq!(s.material_of, vec![0, 0, 1]);
    let tris = triangles(&s);
    assert_eq!(tris[2], [Vec3::ZERO, Vec3::X, Vec3::Y], "relative indices");
    let normals = s.vertex_normals.expect("vn given");
    assert_eq!(normals[2], [Vec3::Z; 3]);
    assert_eq!(normals[0], [Vec3::ZERO; 3]);
}

#[test]
fn obj_missing_mtl_gives_the_default_material() {
    let s = load_ok(&fixture("missing_mtl.obj"));
    assert_eq!(s.materials.len(), 1);
    assert_eq!(s.materials[0].diffuse, Vec3::splat(0.8));
}

#[test]
fn obj_truncated_vertex_names_the_line() {
    expect_error(
        &fixture("truncated_vertex.obj"),
        Some(3),
        &["vertex 'v'", "found 2 numbers"],
    );
}

#[test]
fn obj_non_numeric_face_index_names_the_line() {
    expect_error(
        &fixture("non_numeric.obj"),
        Some(4),
        &["face 'f'", "found 'x'"],
    );
}

#[test]
fn obj_nan_and_infinity_are_rejected_with_the_line() {
    expect_error(
        &fixture("nan.obj"),
        Some(2),
        &["'NaN' is not a finite number"],
    );
    expect_error(
        &fixture("inf.obj"),
        Some(3),
        &["'inf' is not a finite number"],
    );
}

#[test]
fn obj_face_index_out_of_range_names_the_line() {
    expect_error(
        &fixture("index_out_of_range.obj"),
        Some(5),
        &[
            "vertex index 9 is out of range",
            "3 vertices ('v' lines) are defined above this line",
        ],
    );
    expect_error(&fixture("zero_index.obj"), Some(4), &["index 0 is invalid"]);
}

#[test]
fn obj_empty_file_has_no_primitives() {
    expect_error(&fixture("empty.obj"), None, &["no primitives"]);
}

#[test]
fn obj_malformed_mtl_names_the_mtl_file_and_line() {
    let e = load_err(&fixture("bad_mtl.obj"));
    let shown = e.to_string();
    assert!(shown.contains("bad.mtl:3: "), "{shown}");
    assert!(shown.contains("expected r g b"), "{shown}");
}

// ---------------------------------------------------------------------------------------------
// Any format

#[test]
fn unknown_extension_is_rejected() {
    expect_error(&fixture("scene.xyz"), None, &["unknown scene format"]);
}

#[test]
fn missing_files_are_named() {
    for name in ["nope.nff", "nope.obj", "nope.gltf", "nope.glb"] {
        expect_error(&fixture(name), None, &["cannot read file"]);
    }
}

// ---------------------------------------------------------------------------------------------
// glTF files written here, for cases the samples do not cover

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Writes `<name>.gltf` with one buffer `<name>.bin` holding `bin`.
fn write_gltf(dir: &Path, name: &str, json: &str, bin: &[u8]) -> PathBuf {
    std::fs::write(dir.join(format!("{name}.bin")), bin).expect("write bin");
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, json).expect("write gltf");
    path
}

/// A unit quad's four corners (48 bytes) followed by `extra` bytes.
fn quad_bin(extra: &[u8]) -> Vec<u8> {
    let mut bin = f32_bytes(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0]);
    bin.extend_from_slice(extra);
    bin
}

/// A document with the quad's positions as accessor 0 plus `accessors`, `meshes` and `nodes`.
fn gltf_json(
    name: &str,
    bin_len: usize,
    accessors: &str,
    meshes: &str,
    nodes: &str,
    extra: &str,
) -> String {
    format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "buffers": [{{"uri": "{name}.bin", "byteLength": {bin_len}}}],
  "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": {bin_len}}}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
      "min": [0, 0, 0], "max": [1, 1, 0]}}{accessors}
  ],
  "meshes": [{meshes}],
  "nodes": [{nodes}],
  "scenes": [{{"nodes": [0]}}],
  "scene": 0{extra}
}}"#
    )
}

#[test]
fn gltf_strips_and_fans_become_triangles_and_lines_are_skipped() {
    let dir = scratch("modes");
    let json = gltf_json(
        "modes",
        48,
        "",
        r#"{"primitives": [
            {"attributes": {"POSITION": 0}, "mode": 5},
            {"attributes": {"POSITION": 0}, "mode": 6},
            {"attributes": {"POSITION": 0}, "mode": 1}
        ]}"#,
        r#"{"mesh": 0}"#,
        "",
    );
    let s = load_ok(&write_gltf(&dir, "modes", &json, &quad_bin(&[])));
    let tris = triangles(&s);
    let (o, x, y, xy) = (Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0));
    // Strip 0 1 2 3: (0 1 2), (1 3 2). Fan 0 1 2 3: (1 2 0), (2 3 0).
    assert_eq!(tris, vec![[o, x, y], [x, xy, y], [x, y, o], [y, xy, o]]);
}

#[test]
fn gltf_transforms_mirror_winding_and_normals_use_the_inverse_transpose() {
    let dir = scratch("transform");
    let normals = f32_bytes(&[0.0, 0.0, 1.0].repeat(4));
    let json = gltf_json(
        "transform",
        96,
        r#", {"bufferView": 0, "byteOffset": 48, "componentType": 5126, "count": 4, "type": "VEC3"}"#,
        r#"{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "mode": 5}]}"#,
        r#"{"children": [1], "scale": [-1, 1, 1]},
           {"mesh": 0, "translation": [0, 0, 5], "rotation": [0.38268343, 0, 0, 0.9238795],
            "scale": [1, 1, 2]}"#,
        "",
    );
    let mut bin = quad_bin(&[]);
    bin.extend(normals);
    let s = load_ok(&write_gltf(&dir, "transform", &json, &bin));
    let tris = triangles(&s);
    assert_eq!(tris.len(), 2);
    // Mirrored: the first strip triangle (0 1 2) is stored as (0 2 1), so its geometric
    // normal still agrees with the transformed shading normal.
    let n = s.vertex_normals.expect("normals")[0][0];
    let t = tris[0];
    let geometric = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
    assert!(
        geometric.dot(n) > 0.99,
        "geometric {geometric} vs shading {n}"
    );
    // The normal of z = 0 under scale z×2, rotation 45° about x, mirror in x: the inverse
    // transpose keeps it perpendicular to the transformed surface.
    let edge1 = t[1] - t[0];
    let edge2 = t[2] - t[0];
    assert!(edge1.dot(n).abs() < 1e-5 && edge2.dot(n).abs() < 1e-5);
    assert!((n.length() - 1.0).abs() < 1e-5);
    assert!(t.iter().all(|v| v.z >= 5.0 - 1e-5));
}

#[test]
fn gltf_lights_are_normalised_to_the_brightest() {
    let dir = scratch("lights");
    let json = gltf_json(
        "lights",
        48,
        "",
        r#"{"primitives": [{"attributes": {"POSITION": 0}, "mode": 6}]}"#,
        r#"{"mesh": 0, "children": [1, 2]},
           {"translation": [1, 2, 3], "extensions": {"KHR_lights_punctual": {"light": 0}}},
           {"rotation": [-0.70710678, 0, 0, 0.70710678],
            "extensions": {"KHR_lights_punctual": {"light": 1}}}"#,
        r#",
  "extensionsUsed": ["KHR_lights_punctual"],
  "extensions": {"KHR_lights_punctual": {"lights": [
    {"type": "point", "color": [1, 0.5, 0.25], "intensity": 100},
    {"type": "directional", "intensity": 2}
  ]}}"#,
    );
    let s = load_ok(&write_gltf(&dir, "lights", &json, &quad_bin(&[])));
    assert_eq!(s.lights.len(), 2);
    assert_eq!(s.lights[0].kind, LightKind::Point(Vec3::new(1.0, 2.0, 3.0)));
    assert!(close(s.lights[0].color, Vec3::new(1.0, 0.5, 0.25)));
    let LightKind::Directional(d) = s.lights[1].kind else {
        panic!("expected a directional light")
    };
    // -Z rotated -90° about x points down -Y.
    assert!(close(d, Vec3::NEG_Y), "{d}");
    assert!(close(s.lights[1].color, Vec3::splat(0.02)));
}

#[test]
fn gltf_sparse_accessors_are_applied() {
    let dir = scratch("sparse");
    // Sparse: vertex 3 moves to (2, 2, 0). Indices (u16) at 48, values at 52.
    let mut extra = 3u16.to_le_bytes().to_vec();
    extra.extend([0, 0]);
    extra.extend(f32_bytes(&[2.0, 2.0, 0.0]));
    let json = gltf_json(
        "sparse",
        64,
        r#", {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [0, 0, 0], "max": [2, 2, 0],
             "sparse": {"count": 1,
               "indices": {"bufferView": 0, "byteOffset": 48, "componentType": 5123},
               "values": {"bufferView": 0, "byteOffset": 52}}}"#,
        r#"{"primitives": [{"attributes": {"POSITION": 1}, "mode": 6}]}"#,
        r#"{"mesh": 0}"#,
        "",
    );
    let s = load_ok(&write_gltf(&dir, "sparse", &json, &quad_bin(&extra)));
    let tris = triangles(&s);
    assert_eq!(tris[1][1], Vec3::new(2.0, 2.0, 0.0));
}

#[test]
fn gltf_bad_references_and_ranges_are_errors_not_panics() {
    let dir = scratch("bad");
    let mesh = r#"{"primitives": [{"attributes": {"POSITION": 0}, "mode": 6}]}"#;
    let cases: &[(&str, String, &str)] = &[
        (
            // The crate's validation would index this accessor without a check.
            "position_index",
            gltf_json(
                "position_index",
                48,
                "",
                r#"{"primitives": [{"attributes": {"POSITION": 7}}]}"#,
                r#"{"mesh": 0}"#,
                "",
            ),
            "attribute accessor 7 does not exist",
        ),
        (
            "view_outside_buffer",
            gltf_json("view_outside_buffer", 48, "", mesh, r#"{"mesh": 0}"#, "").replace(
                r#""byteOffset": 0, "byteLength": 48"#,
                r#""byteOffset": 8, "byteLength": 48"#,
            ),
            "lies outside buffer 0",
        ),
        (
            "accessor_outside_view",
            gltf_json("accessor_outside_view", 48, "", mesh, r#"{"mesh": 0}"#, "")
                .replace(r#""count": 4"#, r#""count": 5"#),
            "do not fit in buffer view 0",
        ),
        (
            "two_parents",
            gltf_json(
                "two_parents",
                48,
                "",
                mesh,
                r#"{"children": [2]}, {"children": [2]}, {"mesh": 0}"#,
                "",
            )
            .replace(r#""nodes": [0]}"#, r#""nodes": [0, 1]}"#),
            "node 2 is reached twice",
        ),
        (
            // `type` says perspective but only an orthographic object is given: the crate's
            // `projection()` would unwrap `None`.
            "camera_mismatch",
            gltf_json(
                "camera_mismatch",
                48,
                "",
                mesh,
                r#"{"mesh": 0, "camera": 0}"#,
                r#", "cameras": [{"type": "perspective", "orthographic": {"xmag": 1, "ymag": 1, "zfar": 10, "znear": 1}}]"#,
            ),
            "",
        ),
    ];
    for (name, json, needle) in cases {
        let path = write_gltf(&dir, name, json, &quad_bin(&[]));
        if needle.is_empty() {
            // A defined result: the camera is skipped.
            assert!(load_ok(&path).camera.is_none());
        } else {
            expect_error(&path, None, &[needle]);
        }
    }
}

#[test]
fn glb_with_a_lying_length_is_an_error() {
    let dir = scratch("glb");
    let mut glb = b"glTF".to_vec();
    glb.extend(2u32.to_le_bytes());
    glb.extend(4u32.to_le_bytes()); // shorter than the header itself
    glb.extend([0u8; 16]);
    let path = dir.join("short.glb");
    std::fs::write(&path, &glb).expect("write");
    expect_error(&path, None, &["bad GLB header"]);
}

#[test]
fn gltf_deep_node_chain_does_not_overflow_the_stack() {
    let dir = scratch("deep");
    const DEPTH: usize = 100_000;
    let mut nodes: Vec<String> = (0..DEPTH - 1)
        .map(|i| {
            format!(
                r#"{{"children": [{}], "translation": [0, 0, 0.001]}}"#,
                i + 1
            )
        })
        .collect();
    nodes.push(r#"{"mesh": 0}"#.to_string());
    let json = gltf_json(
        "deep",
        48,
        "",
        r#"{"primitives": [{"attributes": {"POSITION": 0}, "mode": 6}]}"#,
        &nodes.join(","),
        "",
    );
    let s = load_ok(&write_gltf(&dir, "deep", &json, &quad_bin(&[])));
    let z = triangles(&s)[0][0].z;
    assert!((z - 0.001 * (DEPTH - 1) as f32).abs() < 0.05, "z = {z}");
}

// ---------------------------------------------------------------------------------------------
// Mutated inputs: the loaders may reject them, never panic. (The fuzz targets explore further;
// these are cheap, deterministic and run with every `cargo test`.)

/// SplitMix64, so the mutations are the same on every run.
struct Rng(u64);

impl Rng {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) % n.max(1) as u64) as usize
    }
}

/// One random edit of a text file: a token replaced, a line dropped or doubled, or the text
/// cut short.
fn mutate(text: &str, rng: &mut Rng) -> String {
    const TOKENS: &[&str] = &[
        "",
        "nan",
        "-inf",
        "-1",
        "0",
        "3",
        "4000000000",
        "1e39",
        "x",
        "p",
        "pp",
        "c",
        "f",
        "v",
        "#",
        "1/2/3",
        "-99",
        "0//0",
        "9/9/9",
        "usemtl",
        "mtllib valid.mtl",
    ];
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    if lines.is_empty() {
        return String::new();
    }
    let i = rng.below(lines.len());
    match rng.below(4) {
        0 => {
            let mut words: Vec<&str> = lines[i].split(' ').collect();
            let w = rng.below(words.len());
            words[w] = TOKENS[rng.below(TOKENS.len())];
            lines[i] = words.join(" ");
        }
        1 => {
            lines.remove(i);
        }
        2 => {
            let copy = lines[i].clone();
            lines.insert(i, copy);
        }
        _ => lines.truncate(i),
    }
    lines.join("\n")
}

#[test]
fn mutated_nff_and_obj_files_never_panic() {
    let dir = scratch("mutated");
    std::fs::copy(fixture("valid.mtl"), dir.join("valid.mtl")).expect("copy mtl");
    let mut rng = Rng(7);
    for source in ["valid.nff", "concave.nff", "valid.obj"] {
        let text = std::fs::read_to_string(fixture(source)).expect("read");
        let ext = source.rsplit('.').next().unwrap_or("nff");
        for round in 0..400 {
            let mut m = text.clone();
            for _ in 0..=rng.below(3) {
                m = mutate(&m, &mut rng);
            }
            let path = dir.join(format!("m{round}.{ext}"));
            std::fs::write(&path, &m).expect("write");
            if let Err(e) = load(&path) {
                assert!(e.to_string().contains(&format!("m{round}.")), "{e}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn gltf_with_any_number_replaced_never_panics() {
    let dir = scratch("numbers");
    let json = gltf_json(
        "numbers",
        64,
        r#", {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [0, 0, 0], "max": [2, 2, 0],
             "sparse": {"count": 1,
               "indices": {"bufferView": 0, "byteOffset": 48, "componentType": 5123},
               "values": {"bufferView": 0, "byteOffset": 52}}},
           {"bufferView": 0, "byteOffset": 48, "componentType": 5123, "count": 3, "type": "SCALAR"}"#,
        r#"{"primitives": [{"attributes": {"POSITION": 1, "NORMAL": 0}, "indices": 2, "mode": 4,
            "material": 0}]}"#,
        r#"{"mesh": 0, "children": [1], "camera": 0},
           {"translation": [1, 2, 3], "extensions": {"KHR_lights_punctual": {"light": 0}}}"#,
        r#",
  "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [1, 0.5, 0.25, 1]}}],
  "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "aspectRatio": 1.5,
    "znear": 0.1}}],
  "extensionsUsed": ["KHR_lights_punctual"],
  "extensions": {"KHR_lights_punctual": {"lights": [{"type": "spot", "intensity": 5,
    "spot": {"innerConeAngle": 0.1, "outerConeAngle": 0.5}}]}}"#,
    );
    let mut bin = quad_bin(&[]);
    bin.extend(3u16.to_le_bytes());
    bin.extend([0, 0]);
    bin.extend(f32_bytes(&[2.0, 2.0, 0.0]));
    let path = write_gltf(&dir, "numbers", &json, &bin);
    let base = load_ok(&path);
    assert_eq!(base.shapes.len(), 1);
    assert_eq!(base.camera.and_then(|c| c.size), Some((720, 480)));
    // Every number in the document, in turn, replaced by awkward values.
    let spans: Vec<(usize, usize)> = {
        let bytes = json.as_bytes();
        let mut spans = Vec::new();
        let mut i = 0;
        while i < bytes.len() {
            let starts =
                bytes[i].is_ascii_digit() && (i == 0 || !bytes[i - 1].is_ascii_alphanumeric());
            if starts {
                let end = (i..bytes.len())
                    .find(|&j| !(bytes[j].is_ascii_digit() || bytes[j] == b'.'))
                    .unwrap_or(bytes.len());
                spans.push((i, end));
                i = end;
            } else {
                i += 1;
            }
        }
        spans
    };
    assert!(spans.len() > 50);
    for &(start, end) in &spans {
        for value in [
            "0",
            "1",
            "2",
            "5",
            "7",
            "255",
            "65535",
            "4294967295",
            "-1",
            "1e30",
            "0.5",
        ] {
            let mutated = format!("{}{value}{}", &json[..start], &json[end..]);
            std::fs::write(&path, mutated).expect("write");
            if let Err(e) = load(&path) {
                assert!(e.to_string().contains("numbers.gltf"), "{e}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(dir);
}
