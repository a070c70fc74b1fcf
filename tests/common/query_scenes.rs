//! Scenes, boxes, points and rays for the query tests (tests/queries.rs, tests/query_oracles.rs).

use bvhrender::bvh::volume::Aabb;
use bvhrender::geometry::{Cone, Primitive, Ray, Shape, SpherePrim, Triangle};
use glam::Vec3;

use super::Rng;

pub fn triangles(rng: &mut Rng, n: usize) -> Vec<Triangle> {
    (0..n)
        .map(|i| {
            let c = rng.vec3(-10.0, 10.0);
            let s = rng.range(0.1, 2.0);
            match i % 17 {
                // Degenerate: a segment and a point.
                0 => Triangle::new(c, c + Vec3::X * s, c + Vec3::X * (0.5 * s)),
                1 => Triangle::new(c, c, c),
                // Axis-aligned, so boxes can touch its face exactly.
                2 => Triangle::new(c, c + Vec3::X * s, c + Vec3::Y * s),
                _ => Triangle::new(c + rng.unit() * s, c + rng.unit() * s, c + rng.unit() * s),
            }
        })
        .collect()
}

pub fn spheres(rng: &mut Rng, n: usize) -> Vec<SpherePrim> {
    (0..n)
        .map(|i| {
            let r = if i % 13 == 0 {
                0.0
            } else {
                rng.range(0.05, 1.5)
            };
            SpherePrim::new(rng.vec3(-10.0, 10.0), r)
        })
        .collect()
}

pub fn cones(rng: &mut Rng, n: usize) -> Vec<Cone> {
    (0..n)
        .map(|i| {
            let c = rng.vec3(-10.0, 10.0);
            let axis = if i % 5 == 0 { Vec3::Z } else { rng.unit() };
            let len = rng.range(0.2, 3.0);
            let r1 = if i % 4 == 0 {
                0.0
            } else {
                rng.range(0.05, 1.0)
            };
            let r0 = if i % 7 == 0 { r1 } else { rng.range(0.05, 1.0) };
            // One in 11 has zero height: no surface at all.
            let apex = if i % 11 == 0 { c } else { c + axis * len };
            Cone::new(c, r0, apex, r1)
        })
        .collect()
}

pub fn shapes(rng: &mut Rng, n: usize) -> Vec<Shape> {
    let (t, s, c) = (
        triangles(rng, n / 3),
        spheres(rng, n / 3),
        cones(rng, n / 3),
    );
    let mut out: Vec<Shape> = Vec::new();
    for i in 0..n / 3 {
        out.push(t[i].into());
        out.push(s[i].into());
        out.push(c[i].into());
    }
    out
}

/// Points of the primitive's own surface: vertices, edge points, face points, rims.
pub fn surface_points<P: Primitive>(p: &P, rng: &mut Rng, out: &mut Vec<Vec3>) {
    let mut samples = Vec::new();
    p.sample_points(&mut samples);
    out.extend_from_slice(&samples);
    if samples.len() >= 2 {
        let (a, b) = (samples[0], samples[1]);
        out.push((a + b) * 0.5);
        let t = rng.f32();
        out.push(a + (b - a) * t);
    }
    if samples.len() >= 3 {
        let (u, v) = (rng.f32() * 0.5, rng.f32() * 0.5);
        out.push(samples[0] + (samples[1] - samples[0]) * u + (samples[2] - samples[0]) * v);
    }
}

/// Query boxes: random of every size, degenerate (points, segments, flat), boxes touching
/// primitives' vertices and bounds from outside, and boxes around surface points.
pub fn regions<P: Primitive>(prims: &[P], rng: &mut Rng, n: usize) -> Vec<Aabb> {
    let mut out = Vec::new();
    for i in 0..n {
        let c = rng.vec3(-12.0, 12.0);
        let e = rng.vec3(0.0, 1.0) * [0.05, 0.5, 3.0, 12.0][i % 4];
        out.push(Aabb::new(c - e, c + e));
    }
    let mut pts = Vec::new();
    for p in prims.iter().take(n) {
        surface_points(p, rng, &mut pts);
        let b = p.bounds();
        // Touching the bounds from outside, at a face, an edge and a corner.
        out.push(Aabb::new(
            Vec3::new(b.max.x, b.min.y, b.min.z),
            b.max + Vec3::ONE,
        ));
        out.push(Aabb::new(b.max, b.max + Vec3::ONE));
        out.push(Aabb::new(b.min - Vec3::ONE, b.min));
    }
    for (k, &p) in pts.iter().enumerate() {
        match k % 4 {
            0 => out.push(Aabb::new(p, p)),
            1 => out.push(Aabb::new(p, p + Vec3::new(0.3, 0.0, 0.0))),
            2 => out.push(Aabb::new(
                p - Vec3::new(0.2, 0.2, 0.0),
                p + Vec3::new(0.2, 0.2, 0.0),
            )),
            _ => out.push(Aabb::new(p, p + Vec3::splat(0.1))),
        }
    }
    // Invalid regions find nothing.
    out.push(Aabb::EMPTY);
    out.push(Aabb::new(Vec3::splat(f32::NAN), Vec3::ONE));
    out
}

pub fn points<P: Primitive>(prims: &[P], rng: &mut Rng, n: usize) -> Vec<Vec3> {
    let mut out: Vec<Vec3> = (0..n).map(|_| rng.vec3(-15.0, 15.0)).collect();
    out.push(Vec3::splat(1e6));
    for p in prims.iter().take(n) {
        surface_points(p, rng, &mut out);
        out.push(p.centroid());
    }
    out
}

pub fn rays<P: Primitive>(prims: &[P], rng: &mut Rng, n: usize) -> Vec<Ray> {
    let mut out = Vec::new();
    for i in 0..n {
        let o = rng.unit() * 25.0;
        let target = if i % 2 == 0 {
            prims[i % prims.len()].centroid()
        } else {
            rng.vec3(-10.0, 10.0)
        };
        out.push(Ray::new(o, target - o));
        // A bounded interval starting inside the scene.
        out.push(Ray::with_interval(target, rng.unit(), 0.5, 6.0));
    }
    out
}
