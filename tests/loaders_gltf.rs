//! The glTF loader on files the tests write themselves, for the cases no sample covers, and
//! every loader on mutated inputs: rejected or loaded, never a panic.

mod common;

use std::path::{Path, PathBuf};

use bvhrender::scene::{load, LightKind};
use common::loaders::*;
use glam::Vec3;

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
