//! The scene loaders on real files (SPD scenes, meshes, glTF samples and broken glTF files from
//! `../shared`). Hand-written files: `tests/loaders_fixtures.rs`; glTF files written by the
//! tests themselves and mutated inputs: `tests/loaders_gltf.rs`.
//!
//! Tests that need `../shared` skip, saying so, when it is absent.

mod common;

use std::path::{Path, PathBuf};

use bvhrender::geometry::Primitive;
use bvhrender::scene::FovSpan;
use common::loaders::*;
use glam::Vec3;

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
