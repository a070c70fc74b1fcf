//! Watertightness: rays from inside closed meshes, aimed exactly at shared vertices and at
//! points on shared edges, must never escape. Over a million rays through the BVH, zero
//! leaks for the watertight test; the Möller–Trumbore variant is measured on the same rays.

mod common;

use std::collections::BTreeSet;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::traverse::{NoCount, Ordered, Traversal};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::wide::{LeafTest, WideBvh, WideParams};
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{Fast, Primitive, Ray, Triangle};
use common::Rng;
use glam::Vec3;

/// An indexed closed mesh: shared vertices are bit-identical in every triangle using them.
struct Mesh {
    name: &'static str,
    vertices: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
    /// Points strictly inside.
    interior: Vec<Vec3>,
}

impl Mesh {
    fn triangles(&self) -> Vec<Triangle> {
        self.faces
            .iter()
            .map(|f| {
                Triangle::new(
                    self.vertices[f[0] as usize],
                    self.vertices[f[1] as usize],
                    self.vertices[f[2] as usize],
                )
            })
            .collect()
    }

    fn edges(&self) -> BTreeSet<(u32, u32)> {
        self.faces
            .iter()
            .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect()
    }

    /// Every vertex, and nine points along every edge (its midpoint among them).
    fn targets(&self) -> Vec<Vec3> {
        let mut out = self.vertices.clone();
        for (a, b) in self.edges() {
            let (a, b) = (self.vertices[a as usize], self.vertices[b as usize]);
            out.extend((1..10).map(|k| a.lerp(b, k as f32 / 10.0)));
        }
        out
    }
}

/// An icosahedron subdivided `levels` times, projected onto a sphere of radius `r` at `c`.
fn icosphere(levels: u32, c: Vec3, r: f32) -> Mesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut vertices: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut midpoint = std::collections::HashMap::new();
        let mut mid = |a: u32, b: u32, vertices: &mut Vec<Vec3>| {
            *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                vertices.push(((vertices[a as usize] + vertices[b as usize]) * 0.5).normalize());
                vertices.len() as u32 - 1
            })
        };
        faces = faces
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (
                    mid(a, b, &mut vertices),
                    mid(b, c, &mut vertices),
                    mid(c, a, &mut vertices),
                );
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    let vertices = vertices.into_iter().map(|v| c + v * r).collect();
    let mut rng = Rng(5);
    let interior = (0..16)
        .map(|i| {
            if i == 0 {
                c
            } else {
                c + rng.unit() * r * rng.range(0.0, 0.8)
            }
        })
        .collect();
    Mesh {
        name: "icosphere",
        vertices,
        faces,
        interior,
    }
}

/// A cube of side `s` at `c`, each face an `n × n` grid of quads split into two triangles,
/// alternating the diagonal so both edge orientations occur.
fn grid_cube(n: u32, c: Vec3, s: f32) -> Mesh {
    let mut index = std::collections::HashMap::new();
    let mut vertices = Vec::new();
    let mut vid = |p: [i32; 3], vertices: &mut Vec<Vec3>| {
        *index.entry(p).or_insert_with(|| {
            let q = Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) / n as f32 - 0.5;
            vertices.push(c + q * s);
            vertices.len() as u32 - 1
        })
    };
    let n = n as i32;
    let mut faces = Vec::new();
    for axis in 0..3 {
        for side in [0, n] {
            for i in 0..n {
                for j in 0..n {
                    let p = |di: i32, dj: i32| {
                        let mut q = [0; 3];
                        q[axis] = side;
                        q[(axis + 1) % 3] = i + di;
                        q[(axis + 2) % 3] = j + dj;
                        q
                    };
                    let [a, b, cc, d] =
                        [p(0, 0), p(1, 0), p(1, 1), p(0, 1)].map(|q| vid(q, &mut vertices));
                    if (i + j) % 2 == 0 {
                        faces.extend([[a, b, cc], [a, cc, d]]);
                    } else {
                        faces.extend([[a, b, d], [b, cc, d]]);
                    }
                }
            }
        }
    }
    let mut rng = Rng(6);
    let interior = (0..16)
        .map(|i| {
            if i == 0 {
                c
            } else {
                c + rng.vec3(-0.4, 0.4) * s
            }
        })
        .collect();
    Mesh {
        name: "grid cube",
        vertices,
        faces,
        interior,
    }
}

/// Rays from every interior point to every target; returns (rays, leaks).
fn leaks<P: Primitive>(prims: &[P], bvh: &Bvh<Aabb>, mesh: &Mesh) -> (usize, usize) {
    let targets = mesh.targets();
    let mut rays = 0;
    let mut leaked = 0;
    for &o in &mesh.interior {
        for &t in &targets {
            let ray = Ray::new(o, t - o);
            rays += 1;
            if Ordered::closest_hit(bvh, prims, &ray, &mut NoCount).is_none() {
                leaked += 1;
            }
        }
    }
    (rays, leaked)
}

/// Embree 3's leaks on the same rays, default and robust mode (for `docs/intersect.md`;
/// `cargo test --release --features bench-embree --test watertight -- --nocapture`, which
/// links the system's Embree 3).
#[cfg(feature = "bench-embree")]
fn embree_leaks(tris: &[Triangle], mesh: &Mesh) {
    #[allow(dead_code)]
    #[path = "../benches/embree/mod.rs"]
    mod embree;
    let device = embree::Device::new(1);
    let targets = mesh.targets();
    for robust in [false, true] {
        let scene = device.scene_with(tris, robust);
        let rays = mesh
            .interior
            .iter()
            .flat_map(|&o| targets.iter().map(move |&t| Ray::new(o, t - o)));
        let leaked = rays.filter(|ray| scene.closest_hit(ray).is_none()).count();
        let mode = if robust { "robust" } else { "default" };
        eprintln!("{}: Embree 3 {mode}: {leaked} leaks", mesh.name);
    }
}

/// [`leaks`] through the wide layout.
fn wide_leaks(wide: &WideBvh, mesh: &Mesh) -> usize {
    let targets = mesh.targets();
    let rays = mesh
        .interior
        .iter()
        .flat_map(|&o| targets.iter().map(move |&t| Ray::new(o, t - o)));
    rays.filter(|ray| wide.closest_hit(ray).is_none()).count()
}

#[test]
fn no_ray_escapes_closed_meshes() {
    let meshes = [
        icosphere(4, Vec3::new(0.3, -0.2, 0.1), 1.0),
        icosphere(4, Vec3::new(1.0e4, -3.0e3, 7.0e2), 37.0),
        grid_cube(24, Vec3::new(-0.7, 0.25, 3.0), 2.0),
    ];
    let (mut total, mut fast_total) = (0, 0);
    for mesh in &meshes {
        let tris = mesh.triangles();
        let bvh = Bvh::<Aabb>::build(&tris, BuilderKind::Sah, &BuildParams::new()).unwrap();
        let (rays, watertight_leaks) = leaks(&tris, &bvh, mesh);
        let (_, fast_leaks) = leaks(Fast::slice(&tris), &bvh, mesh);
        // The wide layout with each leaf test, on the same rays.
        let wide = WideBvh::new(&tris, &WideParams::fast_build()).unwrap();
        let wide_watertight = wide_leaks(&wide, mesh);
        let wide_fast = wide_leaks(&wide.clone().with_leaf_test(LeafTest::Fast), mesh);
        eprintln!(
            "{}: {rays} rays, {watertight_leaks} leaks watertight, {fast_leaks} leaks Möller–Trumbore; \
             wide: {wide_watertight} watertight, {wide_fast} fast",
            mesh.name
        );
        #[cfg(feature = "bench-embree")]
        embree_leaks(&tris, mesh);
        assert_eq!(watertight_leaks, 0, "{}: watertight test leaked", mesh.name);
        assert_eq!(
            wide_watertight, 0,
            "{}: the wide watertight leaf leaked",
            mesh.name
        );
        // The fast leaf runs the scalar Möller–Trumbore's arithmetic: the same leaks.
        assert_eq!(wide_fast, fast_leaks, "{}: wide fast leaf", mesh.name);
        total += rays;
        fast_total += fast_leaks;
    }
    assert!(total >= 1_000_000, "only {total} rays");
    // The same rays do find the gaps of a non-watertight test: this test can fail.
    assert!(
        fast_total > 0,
        "Möller–Trumbore leaked nowhere: the rays do not probe edges"
    );
}
