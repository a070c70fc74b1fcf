//! The scene loaders on small hand-written broken and valid NFF and OBJ files in
//! `tests/data/scenes`: every entity read, every error naming its file and line.

mod common;

use bvhrender::geometry::Shape;
use bvhrender::scene::LightKind;
use common::loaders::*;
use glam::Vec3;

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
