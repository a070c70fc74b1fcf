//! Memory and time of a scene of many placed copies of one mesh (issue #15): flattened into
//! world triangles under one wide tree, against a two-level tree over the instances.
//!
//! ```text
//! cargo run --release --example instances -- MODE COUNT
//! /usr/bin/time -v target/release/examples/instances instanced 10000   # peak RSS
//! cargo run --release --example instances -- gltf COUNT FILE.gltf    # the scene as a file
//! ```
//!
//! `MODE` is `flat` or `instanced`, or `gltf` to write the same scene (and its camera and a
//! point light) as `FILE.gltf` plus `FILE.bin` for `bvhrender --instancing on|off`
//! (`docs/instancing.md`'s renderer table); `COUNT` copies of a 20 000-triangle bumpy sheet (a
//! 100 × 100 grid, two triangles per cell), each rotated about the vertical, scaled and
//! placed on a square lattice, plus a ground quad. A 320 × 240 pinhole view from above and
//! to the side, primary rays and one shadow ray per hit towards a point light, traced on
//! one thread. Prints the triangles, the bytes of the trees, the build and trace times.
//! The scene is generated in memory (no file is written or read): the library's two
//! levels are measured, not a loader.

use std::time::Instant;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::instance::{Instance, TwoLevelBvh, WideBlas};
use bvhrender::bvh::wide::{WideBvh, WideParams};
use bvhrender::geometry::{offset_ray_origin, Hit, Primitive, Ray, Triangle};
use glam::{Affine3A, Quat, Vec3};

// The glTF camera node that the tests' scenes use too.
#[path = "../tests/common/gltf_camera.rs"]
mod gltf_camera;
use gltf_camera::camera_at;

/// The 20 000-triangle sheet, unit size, centred on the origin, bumps up to 0.15.
fn sheet() -> Vec<Triangle> {
    let n = 100;
    let p = |i: usize, j: usize| {
        let (x, z) = (i as f32 / n as f32 - 0.5, j as f32 / n as f32 - 0.5);
        Vec3::new(x, 0.15 * (x * 19.0).sin() * (z * 23.0).cos(), z)
    };
    let mut tris = Vec::with_capacity(2 * n * n);
    for i in 0..n {
        for j in 0..n {
            tris.push(Triangle::new(p(i, j), p(i, j + 1), p(i + 1, j + 1)));
            tris.push(Triangle::new(p(i, j), p(i + 1, j + 1), p(i + 1, j)));
        }
    }
    tris
}

/// Placements on a √n × √n lattice of spacing 1.5, the ground quad's instance last.
fn placements(count: usize) -> (Vec<Instance>, f32) {
    let side = (count as f32).sqrt().ceil() as usize;
    let extent = side as f32 * 1.5;
    let mut out = Vec::with_capacity(count + 1);
    for k in 0..count {
        let (i, j) = (k % side, k / side);
        let h = (k as u32).wrapping_mul(2_654_435_761);
        let angle = (h % 6283) as f32 / 1000.0;
        let scale = 0.6 + (h >> 16 & 255) as f32 / 255.0 * 0.6;
        let at = Vec3::new(
            i as f32 * 1.5 - extent / 2.0,
            0.3,
            j as f32 * 1.5 - extent / 2.0,
        );
        out.push(Instance {
            blas: 0,
            transform: Affine3A::from_scale_rotation_translation(
                Vec3::splat(scale),
                Quat::from_rotation_y(angle),
                at,
            ),
        });
    }
    out.push(Instance {
        blas: 1,
        transform: Affine3A::from_scale(Vec3::new(extent, 1.0, extent)),
    });
    (out, extent)
}

fn ground() -> Vec<Triangle> {
    let (a, b, c, d) = (
        Vec3::new(-0.6, 0.0, -0.6),
        Vec3::new(0.6, 0.0, -0.6),
        Vec3::new(0.6, 0.0, 0.6),
        Vec3::new(-0.6, 0.0, 0.6),
    );
    vec![Triangle::new(a, d, c), Triangle::new(a, c, b)]
}

fn camera_rays(extent: f32) -> Vec<Ray> {
    let (w, h) = (320, 240);
    let eye = eye(extent);
    let at = Vec3::ZERO;
    let fwd = (at - eye).normalize();
    let right = fwd.cross(Vec3::Y).normalize();
    let up = right.cross(fwd);
    let tan = (25f32).to_radians().tan();
    (0..h)
        .flat_map(|y| {
            (0..w).map(move |x| {
                let sx = ((x as f32 + 0.5) / w as f32 * 2.0 - 1.0) * tan * w as f32 / h as f32;
                let sy = (1.0 - (y as f32 + 0.5) / h as f32 * 2.0) * tan;
                Ray::new(eye, (fwd + right * sx + up * sy).normalize())
            })
        })
        .collect()
}

/// The eye of [`camera_rays`], for a scene of side `extent`.
fn eye(extent: f32) -> Vec3 {
    Vec3::new(0.7, 0.45, 0.7) * extent + Vec3::Y * 2.0
}

/// Writes the scene of `count` instances as `path` (glTF 2.0) and its buffer beside it: the
/// sheet and the ground quad as two meshes (positions and indices), one node per placement,
/// the camera of [`camera_rays`] (50° vertical field of view) and a point light.
fn write_gltf(count: usize, path: &std::path::Path) -> std::io::Result<()> {
    let n = 100u32;
    let mut bin: Vec<u8> = Vec::new();
    let mut put = |v: &[f32]| {
        v.iter()
            .for_each(|x| bin.extend_from_slice(&x.to_le_bytes()))
    };
    let p = |i: u32, j: u32| {
        let (x, z) = (i as f32 / n as f32 - 0.5, j as f32 / n as f32 - 0.5);
        [x, 0.15 * (x * 19.0).sin() * (z * 23.0).cos(), z]
    };
    for i in 0..=n {
        for j in 0..=n {
            put(&p(i, j));
        }
    }
    let ground = [
        -0.6f32, 0.0, -0.6, 0.6, 0.0, -0.6, 0.6, 0.0, 0.6, -0.6, 0.0, 0.6,
    ];
    put(&ground);
    let positions_len = bin.len();
    let v = |i: u32, j: u32| i * (n + 1) + j;
    for i in 0..n {
        for j in 0..n {
            // The triangles of `sheet`, in its order and winding.
            for k in [
                v(i, j),
                v(i, j + 1),
                v(i + 1, j + 1),
                v(i, j),
                v(i + 1, j + 1),
                v(i + 1, j),
            ] {
                bin.extend_from_slice(&k.to_le_bytes());
            }
        }
    }
    let sheet_index_len = bin.len() - positions_len;
    for k in [0u32, 3, 2, 0, 2, 1] {
        bin.extend_from_slice(&k.to_le_bytes());
    }
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("instances");
    let bin_name = format!("{stem}.bin");
    std::fs::write(path.with_file_name(&bin_name), &bin)?;
    let (placed, extent) = placements(count);
    let matrix = |m: glam::Mat4| {
        let c: Vec<String> = m.to_cols_array().iter().map(|x| x.to_string()).collect();
        c.join(",")
    };
    let mut nodes: Vec<String> = placed
        .iter()
        .map(|i| {
            format!(
                r#"{{"mesh":{},"matrix":[{}]}}"#,
                i.blas,
                matrix(glam::Mat4::from(i.transform))
            )
        })
        .collect();
    let camera = camera_at(eye(extent));
    nodes.push(format!(r#"{{"camera":0,"matrix":[{}]}}"#, matrix(camera)));
    let light = glam::Mat4::from_translation(Vec3::new(-0.3, 1.0, 0.2) * extent);
    nodes.push(format!(
        r#"{{"extensions":{{"KHR_lights_punctual":{{"light":0}}}},"matrix":[{}]}}"#,
        matrix(light)
    ));
    let roots: Vec<String> = (0..nodes.len()).map(|i| i.to_string()).collect();
    let verts = (n + 1) * (n + 1);
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},
"extensionsUsed":["KHR_lights_punctual"],
"extensions":{{"KHR_lights_punctual":{{"lights":[{{"type":"point","intensity":1.0}}]}}}},
"buffers":[{{"uri":"{bin_name}","byteLength":{}}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":{positions_len}}},
{{"buffer":0,"byteOffset":{positions_len},"byteLength":{sheet_index_len}}},
{{"buffer":0,"byteOffset":{},"byteLength":24}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":{verts},"type":"VEC3"}},
{{"bufferView":0,"byteOffset":{},"componentType":5126,"count":4,"type":"VEC3"}},
{{"bufferView":1,"componentType":5125,"count":{},"type":"SCALAR"}},
{{"bufferView":2,"componentType":5125,"count":6,"type":"SCALAR"}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":2}}]}},
{{"primitives":[{{"attributes":{{"POSITION":1}},"indices":3}}]}}],
"cameras":[{{"type":"perspective","perspective":{{"yfov":{},"znear":0.1,"aspectRatio":1.3333334}}}}],
"nodes":[{}],
"scenes":[{{"nodes":[{}]}}],"scene":0}}"#,
        bin.len(),
        positions_len + sheet_index_len,
        verts * 12,
        sheet_index_len / 4,
        50f32.to_radians(),
        nodes.join(",\n"),
        roots.join(",")
    );
    std::fs::write(path, json)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mode = args.next().unwrap_or_else(|| "instanced".into());
    let count: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(100);
    if mode == "gltf" {
        let Some(path) = args.next() else {
            eprintln!("instances: gltf COUNT FILE.gltf");
            std::process::exit(2);
        };
        if let Err(e) = write_gltf(count, std::path::Path::new(&path)) {
            eprintln!("instances: cannot write {path}: {e}");
            std::process::exit(1);
        }
        println!("wrote {path}: {count} instances of the sheet and the ground quad");
        return;
    }
    let mesh = sheet();
    let (instances, extent) = placements(count);
    let rays = camera_rays(extent);
    let light = Vec3::new(-0.3, 1.0, 0.2) * extent;
    let shadow = |p: Vec3, err: Vec3, hit: &Hit, ray: &Ray| {
        let n = hit.facing(ray.dir);
        let start = offset_ray_origin(p, err, n);
        Ray::with_interval(start, light - start, 0.0, 0.999)
    };
    let start = Instant::now();
    match mode.as_str() {
        "flat" => {
            let g = ground();
            let tris: Vec<Triangle> = instances
                .iter()
                .flat_map(|inst| {
                    let m = if inst.blas == 0 { &mesh } else { &g };
                    m.iter()
                        .map(|t| {
                            let p = |v: Vec3| inst.transform.transform_point3(v);
                            Triangle::new(p(t.v[0]), p(t.v[1]), p(t.v[2]))
                        })
                        .collect::<Vec<_>>()
                })
                .collect();
            let wide = WideBvh::new(&tris, &WideParams::fast_build()).expect("build");
            let build = start.elapsed().as_secs_f64();
            let bytes = wide.memory_bytes() + wide.triangle_bytes();
            let t0 = Instant::now();
            let mut hits = 0;
            let mut lit = 0;
            for r in &rays {
                if let Some(h) = wide.closest_hit(r) {
                    hits += 1;
                    let (p, err) = tris[h.prim as usize].hit_point(r, &h.prim_hit());
                    lit += !wide.any_hit(&shadow(p, err, &h, r)) as usize;
                }
            }
            let trace = t0.elapsed().as_secs_f64();
            drop(tris);
            report(
                "flat",
                count,
                wide.prim_count(),
                wide.prim_count(),
                bytes,
                0,
                build,
                trace,
                hits,
                lit,
            );
        }
        "instanced" => {
            let blases = vec![
                WideBlas::build(&mesh, &WideParams::fast_build().build_params).expect("build"),
                WideBlas::build(&ground(), &WideParams::fast_build().build_params).expect("build"),
            ];
            let tl = TwoLevelBvh::build(
                blases,
                &instances,
                BuilderKind::BinnedSah,
                &BuildParams::new(),
            )
            .expect("build");
            let build = start.elapsed().as_secs_f64();
            let t0 = Instant::now();
            let mut hits = 0;
            let mut lit = 0;
            for r in &rays {
                if let Some(h) = tl.closest_hit(r) {
                    hits += 1;
                    let (p, err) = tl.hit_point(r, &h).expect("a flat id");
                    lit += !tl.any_hit(&shadow(p, err, &h, r)) as usize;
                }
            }
            let trace = t0.elapsed().as_secs_f64();
            report(
                "instanced",
                count,
                tl.flat_len(),
                tl.unique_len(),
                tl.blas_bytes(),
                tl.tlas_bytes(),
                build,
                trace,
                hits,
                lit,
            );
        }
        other => {
            eprintln!("instances: unknown mode '{other}' (flat or instanced)");
            std::process::exit(2);
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn report(
    mode: &str,
    count: usize,
    world: usize,
    unique: usize,
    blas_bytes: usize,
    tlas_bytes: usize,
    build: f64,
    trace: f64,
    hits: usize,
    lit: usize,
) {
    println!(
        "{mode}: {count} instances, {world} world triangles, {unique} unique, \
         tree bytes {:.1} MB (bottom {:.1} MB, top {:.2} MB), build {build:.2} s, \
         trace {trace:.2} s (320x240, {hits} hits, {lit} lit)",
        (blas_bytes + tlas_bytes) as f64 / 1e6,
        blas_bytes as f64 / 1e6,
        tlas_bytes as f64 / 1e6,
    );
}
