//! A generated closed mesh for where `../shared`'s meshes are absent; shared by
//! `tests/volumes.rs` and `examples/bv_costs.rs` (which includes this file by path).

use bvhrender::geometry::Triangle;
use glam::Vec3;

/// A torus of `n × m` quads (two triangles each), radii 1 and 0.3.
pub fn torus(n: usize, m: usize) -> Vec<Triangle> {
    let at = |i: usize, j: usize| {
        let (a, b) = (
            std::f32::consts::TAU * i as f32 / n as f32,
            std::f32::consts::TAU * j as f32 / m as f32,
        );
        let r = 1.0 + 0.3 * b.cos();
        Vec3::new(r * a.cos(), r * a.sin(), 0.3 * b.sin())
    };
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..m {
            let (p, q, r, s) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            tris.push(Triangle::new(p, q, r));
            tris.push(Triangle::new(p, r, s));
        }
    }
    tris
}
