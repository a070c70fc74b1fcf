//! Synthetic glTF scenes for the instancing tests: a writer of `.gltf` + `.bin` files, a
//! sphere and a quad mesh, the synthetic scene of placed spheres (rotated, scaled, mirrored)
//! and a lattice of many placed sheets.

use std::path::{Path, PathBuf};

use glam::{Mat4, Quat, Vec3};

use super::gltf_camera::camera_at;

/// One glTF mesh primitive.
pub struct Prim {
    pub positions: Vec<Vec3>,
    pub normals: Option<Vec<Vec3>>,
    pub indices: Vec<u32>,
    pub material: usize,
}

/// One glTF node.
pub struct Node {
    pub mesh: Option<usize>,
    pub matrix: Mat4,
    pub children: Vec<usize>,
}

/// Writes `name.gltf` and `name.bin` into `dir`: meshes of primitives, materials (base
/// colours), nodes with matrices, the given roots, and optionally a camera node.
pub fn write_gltf(
    dir: &Path,
    name: &str,
    meshes: &[Vec<Prim>],
    materials: &[[f32; 3]],
    nodes: &[Node],
    roots: &[usize],
    camera: Option<Mat4>,
) -> PathBuf {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut push_view = |bin: &mut Vec<u8>, bytes: &[u8]| {
        let offset = bin.len();
        bin.extend_from_slice(bytes);
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        views.push(format!(
            r#"{{"buffer": 0, "byteOffset": {offset}, "byteLength": {}}}"#,
            bytes.len()
        ));
        views.len() - 1
    };
    let vec3_bytes = |v: &[Vec3]| -> Vec<u8> {
        v.iter()
            .flat_map(|p| p.to_array())
            .flat_map(f32::to_le_bytes)
            .collect()
    };
    let mut mesh_json = Vec::new();
    for mesh in meshes {
        let mut prims = Vec::new();
        for p in mesh {
            let (lo, hi) = p
                .positions
                .iter()
                .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                });
            let view = push_view(&mut bin, &vec3_bytes(&p.positions));
            accessors.push(format!(
                r#"{{"bufferView": {view}, "componentType": 5126, "count": {}, "type": "VEC3", "min": [{}, {}, {}], "max": [{}, {}, {}]}}"#,
                p.positions.len(), lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
            ));
            let pos = accessors.len() - 1;
            let mut attributes = format!(r#""POSITION": {pos}"#);
            if let Some(n) = &p.normals {
                let view = push_view(&mut bin, &vec3_bytes(n));
                accessors.push(format!(
                    r#"{{"bufferView": {view}, "componentType": 5126, "count": {}, "type": "VEC3"}}"#,
                    n.len()
                ));
                attributes += &format!(r#", "NORMAL": {}"#, accessors.len() - 1);
            }
            let idx: Vec<u8> = p.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
            let view = push_view(&mut bin, &idx);
            accessors.push(format!(
                r#"{{"bufferView": {view}, "componentType": 5125, "count": {}, "type": "SCALAR"}}"#,
                p.indices.len()
            ));
            prims.push(format!(
                r#"{{"attributes": {{{attributes}}}, "indices": {}, "material": {}}}"#,
                accessors.len() - 1,
                p.material
            ));
        }
        mesh_json.push(format!(r#"{{"primitives": [{}]}}"#, prims.join(", ")));
    }
    let mut node_json: Vec<String> = nodes
        .iter()
        .map(|n| {
            let m = n.matrix.to_cols_array().map(|x| x.to_string()).join(", ");
            let mesh = n
                .mesh
                .map(|m| format!(r#", "mesh": {m}"#))
                .unwrap_or_default();
            let children = if n.children.is_empty() {
                String::new()
            } else {
                let c: Vec<String> = n.children.iter().map(usize::to_string).collect();
                format!(r#", "children": [{}]"#, c.join(", "))
            };
            format!(r#"{{"matrix": [{m}]{mesh}{children}}}"#)
        })
        .collect();
    let mut roots: Vec<String> = roots.iter().map(usize::to_string).collect();
    let mut cameras = String::new();
    if let Some(c) = camera {
        let m = c.to_cols_array().map(|x| x.to_string()).join(", ");
        node_json.push(format!(r#"{{"matrix": [{m}], "camera": 0}}"#));
        roots.push((node_json.len() - 1).to_string());
        cameras = r#", "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1, "aspectRatio": 1.3333334}}]"#.into();
    }
    let mats: Vec<String> = materials
        .iter()
        .map(|c| {
            format!(
                r#"{{"pbrMetallicRoughness": {{"baseColorFactor": [{}, {}, {}, 1.0]}}}}"#,
                c[0], c[1], c[2]
            )
        })
        .collect();
    let json = format!(
        r#"{{"asset": {{"version": "2.0"}},
"buffers": [{{"uri": "{name}.bin", "byteLength": {}}}],
"bufferViews": [{}],
"accessors": [{}],
"materials": [{}],
"meshes": [{}],
"nodes": [{}],
"scenes": [{{"nodes": [{}]}}],
"scene": 0{cameras}}}"#,
        bin.len(),
        views.join(",\n"),
        accessors.join(",\n"),
        mats.join(", "),
        mesh_json.join(",\n"),
        node_json.join(",\n"),
        roots.join(", ")
    );
    std::fs::write(dir.join(format!("{name}.bin")), &bin).expect("write bin");
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, json).expect("write gltf");
    path
}

/// A UV sphere of radius 1 with per-vertex normals, as two primitives (upper half material
/// 0, lower half material 1).
pub fn sphere(segments: u32, rings: u32) -> Vec<Prim> {
    let mut out = Vec::new();
    for half in 0..2 {
        let mut positions = Vec::new();
        let r0 = half * rings / 2;
        for r in r0..=r0 + rings / 2 {
            let phi = std::f32::consts::PI * r as f32 / rings as f32;
            for s in 0..=segments {
                let th = std::f32::consts::TAU * s as f32 / segments as f32;
                positions.push(Vec3::new(
                    phi.sin() * th.cos(),
                    phi.cos(),
                    phi.sin() * th.sin(),
                ));
            }
        }
        let row = segments + 1;
        let mut indices = Vec::new();
        for r in 0..rings / 2 {
            for s in 0..segments {
                let (a, b) = (r * row + s, r * row + s + 1);
                let (c, d) = (a + row, b + row);
                indices.extend_from_slice(&[a, b, d, a, d, c]);
            }
        }
        out.push(Prim {
            normals: Some(positions.clone()),
            positions,
            indices,
            material: half as usize,
        });
    }
    out
}

/// A square of side 2 in the xz plane, facing +y.
pub fn quad(material: usize) -> Vec<Prim> {
    vec![Prim {
        positions: vec![
            Vec3::new(-1.0, 0.0, -1.0),
            Vec3::new(1.0, 0.0, -1.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(-1.0, 0.0, 1.0),
        ],
        normals: None,
        indices: vec![0, 2, 1, 0, 3, 2],
        material,
    }]
}

pub fn node(mesh: Option<usize>, matrix: Mat4) -> Node {
    Node {
        mesh,
        matrix,
        children: Vec::new(),
    }
}

/// The synthetic scene: one sphere mesh placed six times — plain, rotated, non-uniformly
/// scaled, mirrored, mirrored and non-uniformly scaled, and under a rotated parent — and a
/// ground quad placed twice. No camera: the test views it from above and in front, and checks
/// that the automatic framing's bounds are the flattened scene's.
pub fn synthetic(dir: &Path) -> PathBuf {
    let srt = |s: Vec3, r: Quat, t: Vec3| Mat4::from_scale_rotation_translation(s, r, t);
    let mut nodes = vec![
        node(Some(0), Mat4::from_translation(Vec3::new(-3.0, 0.0, 0.0))),
        node(
            Some(0),
            srt(
                Vec3::ONE,
                Quat::from_axis_angle(Vec3::new(1.0, 1.0, 0.0).normalize(), 0.7),
                Vec3::ZERO,
            ),
        ),
        node(
            Some(0),
            srt(
                Vec3::new(2.0, 0.5, 1.0),
                Quat::from_rotation_z(0.3),
                Vec3::new(3.5, 0.0, 0.0),
            ),
        ),
        node(
            Some(0),
            srt(
                Vec3::new(-1.0, 1.0, 1.0),
                Quat::from_rotation_y(0.5),
                Vec3::new(0.0, 2.5, 0.0),
            ),
        ),
        node(
            Some(0),
            srt(
                Vec3::new(1.5, -0.7, 1.2),
                Quat::from_rotation_x(0.4),
                Vec3::new(3.5, 2.5, 0.0),
            ),
        ),
        // A parent without a mesh, rotated, and its child: transforms compose.
        Node {
            mesh: None,
            matrix: srt(
                Vec3::ONE,
                Quat::from_rotation_z(0.35),
                Vec3::new(-3.0, 2.5, 0.0),
            ),
            children: vec![6],
        },
        node(Some(0), Mat4::from_scale(Vec3::new(0.8, 0.9, 0.8))),
        node(
            Some(1),
            srt(
                Vec3::new(6.0, 1.0, 2.0),
                Quat::IDENTITY,
                Vec3::new(0.5, -1.3, 0.0),
            ),
        ),
    ];
    // A second ground tile: the ground mesh is placed twice too.
    nodes.push(node(
        Some(1),
        srt(
            Vec3::new(6.0, 1.0, 2.0),
            Quat::IDENTITY,
            Vec3::new(0.5, -1.3, -4.0),
        ),
    ));
    let meshes = vec![sphere(16, 10), quad(2)];
    let materials = [[0.9, 0.2, 0.2], [0.2, 0.3, 0.9], [0.7, 0.7, 0.6]];
    write_gltf(
        dir,
        "synthetic",
        &meshes,
        &materials,
        &nodes,
        &[0, 1, 2, 3, 4, 5, 7, 8],
        None,
    )
}

/// A 32 × 32 bumpy sheet (2 048 triangles) placed `count` times on a lattice, and a ground
/// quad, with a camera over them.
pub fn many(dir: &Path, count: usize) -> PathBuf {
    let n = 32u32;
    let mut positions = Vec::new();
    for i in 0..=n {
        for j in 0..=n {
            let (x, z) = (i as f32 / n as f32 - 0.5, j as f32 / n as f32 - 0.5);
            positions.push(Vec3::new(x, 0.1 * (x * 17.0).sin() * (z * 13.0).cos(), z));
        }
    }
    let mut indices = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let a = i * (n + 1) + j;
            let (b, c, d) = (a + 1, a + n + 1, a + n + 2);
            indices.extend_from_slice(&[a, b, d, a, d, c]);
        }
    }
    let sheet = vec![Prim {
        positions,
        normals: None,
        indices,
        material: 0,
    }];
    let side = (count as f32).sqrt().ceil() as usize;
    let extent = side as f32 * 1.5;
    let mut nodes: Vec<Node> = (0..count)
        .map(|k| {
            let (i, j) = (k % side, k / side);
            let at = Vec3::new(
                i as f32 * 1.5 - extent / 2.0,
                0.3,
                j as f32 * 1.5 - extent / 2.0,
            );
            let r = Quat::from_rotation_y(k as f32 * 0.7);
            node(
                Some(0),
                Mat4::from_scale_rotation_translation(Vec3::splat(0.9), r, at),
            )
        })
        .collect();
    nodes.push(node(
        Some(1),
        Mat4::from_scale(Vec3::new(extent, 1.0, extent)),
    ));
    let roots: Vec<usize> = (0..nodes.len()).collect();
    let eye = Vec3::new(0.7, 0.5, 0.7) * extent;
    let camera = camera_at(eye);
    write_gltf(
        dir,
        &format!("many{count}"),
        &[sheet, quad(1)],
        &[[0.8, 0.6, 0.3], [0.5, 0.5, 0.5]],
        &nodes,
        &roots,
        Some(camera),
    )
}
