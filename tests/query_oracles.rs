//! The primitives' exact query tests against independent oracles: polygon clipping for
//! triangle–box, dense surface sampling for the curved primitives and for triangle distances,
//! and hand-made touching configurations (closed boxes: touching counts).

mod common;

use bvhrender::bvh::volume::Aabb;
use bvhrender::geometry::distance::{point_cone, point_triangle};
use bvhrender::geometry::overlap::{cone_box, sphere_box, triangle_box};
use bvhrender::geometry::{Cone, Primitive, SpherePrim, Triangle};
use common::query_scenes::{cones, regions, triangles};
use common::Rng;
use glam::{DVec3, Vec3};

/// Triangle–box by clipping the triangle against the six (slightly grown) box planes in f64
/// (Sutherland–Hodgman): it meets the box iff something is left.
fn clip_oracle(v: &[Vec3; 3], b: &Aabb, grow: f64) -> bool {
    let mut poly: Vec<DVec3> = v.iter().map(|p| p.as_dvec3()).collect();
    for axis in 0..3 {
        for (sign, bound) in [
            (1.0, b.max[axis] as f64 + grow),
            (-1.0, -(b.min[axis] as f64 - grow)),
        ] {
            let inside = |p: &DVec3| sign * p[axis] <= bound;
            let mut out = Vec::new();
            for i in 0..poly.len() {
                let (a, c) = (poly[i], poly[(i + 1) % poly.len()]);
                if inside(&a) {
                    out.push(a);
                }
                if inside(&a) != inside(&c) {
                    let (fa, fc) = (sign * a[axis] - bound, sign * c[axis] - bound);
                    out.push(a + (c - a) * (fa / (fa - fc)));
                }
            }
            poly = out;
            if poly.is_empty() {
                return false;
            }
        }
    }
    true
}

/// How often an exact overlap test said yes and no, checked against two conservative oracles.
#[derive(Default)]
struct Bracket {
    met: usize,
    missed: usize,
}

impl Bracket {
    /// `surely` (the oracle that meets only what surely overlaps) implies `exact`, which
    /// implies `maybe` (the oracle that meets all that may); `what` names the case.
    fn check(&mut self, exact: bool, surely: bool, maybe: bool, what: impl Fn() -> String) {
        if surely {
            assert!(exact, "{}", what());
        }
        if !maybe {
            assert!(!exact, "{}", what());
        }
        if exact {
            self.met += 1
        } else {
            self.missed += 1
        }
    }

    /// Both answers must be common, or the oracles checked little.
    fn assert_both_common(&self) {
        let (met, missed) = (self.met, self.missed);
        assert!(met > 100 && missed > 100, "{met} {missed}");
    }
}

#[test]
fn triangle_box_matches_clipping() {
    let mut rng = Rng(20);
    let tris = triangles(&mut rng, 400);
    let boxes = regions(&tris, &mut rng, 400);
    let mut bracket = Bracket::default();
    for t in &tris {
        for b in boxes.iter().step_by(7) {
            if !bvhrender::geometry::overlap::valid_region(b) {
                assert!(!triangle_box(&t.v, b));
                continue;
            }
            let exact = triangle_box(&t.v, b);
            // Clipping against a box grown or shrunk by a hair brackets the exact answer.
            let (surely, maybe) = (clip_oracle(&t.v, b, -1e-6), clip_oracle(&t.v, b, 1e-6));
            bracket.check(exact, surely, maybe, || format!("{t:?} {b:?}"));
        }
    }
    bracket.assert_both_common();
}

#[test]
fn touching_boxes_overlap() {
    let t = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y);
    // At a vertex, along an edge, on the face, from each side.
    for b in [
        Aabb::new(Vec3::X, Vec3::new(2.0, 1.0, 1.0)),
        Aabb::new(Vec3::new(-1.0, -1.0, -1.0), Vec3::ZERO),
        Aabb::new(Vec3::new(0.5, 0.5, -1.0), Vec3::new(1.0, 1.0, 1.0)),
        Aabb::new(Vec3::new(0.1, 0.1, 0.0), Vec3::new(0.2, 0.2, 1.0)),
        Aabb::new(Vec3::new(0.1, 0.1, -1.0), Vec3::new(0.2, 0.2, 0.0)),
        Aabb::new(Vec3::new(0.25, 0.25, 0.0), Vec3::new(0.25, 0.25, 0.0)),
    ] {
        assert!(t.overlaps_box(&b), "{b:?}");
    }
    assert!(!t.overlaps_box(&Aabb::new(
        Vec3::new(0.6, 0.6, -1.0),
        Vec3::new(1.0, 1.0, 1.0)
    )));
    // A sphere touching a box's edge and corner.
    let s = SpherePrim::new(Vec3::ZERO, 5.0);
    assert!(s.overlaps_box(&Aabb::new(
        Vec3::new(3.0, 4.0, -1.0),
        Vec3::new(5.0, 6.0, 1.0)
    )));
    assert!(s.overlaps_box(&Aabb::new(
        Vec3::new(3.0, 4.0, 0.0),
        Vec3::new(5.0, 6.0, 1.0)
    )));
    assert!(!s.overlaps_box(&Aabb::new(
        Vec3::new(3.0, 4.001, 0.0),
        Vec3::new(5.0, 6.0, 1.0)
    )));
    let s = SpherePrim::new(Vec3::ZERO, 1.0);
    assert!(s.overlaps_box(&Aabb::new(Vec3::X, Vec3::X)));
    assert!(sphere_box(
        Vec3::ZERO,
        0.0,
        &Aabb::new(Vec3::ZERO, Vec3::ZERO)
    ));
    // A cylinder touching a box along a line of its surface, and at its rim.
    let c = Cone::new(Vec3::ZERO, 1.0, Vec3::new(0.0, 0.0, 2.0), 1.0);
    assert!(c.overlaps_box(&Aabb::new(
        Vec3::new(1.0, -1.0, 0.5),
        Vec3::new(2.0, 1.0, 1.5)
    )));
    assert!(c.overlaps_box(&Aabb::new(
        Vec3::new(1.0, -1.0, 2.0),
        Vec3::new(2.0, 1.0, 3.0)
    )));
    assert!(!c.overlaps_box(&Aabb::new(
        Vec3::new(1.0, -1.0, 2.01),
        Vec3::new(2.0, 1.0, 3.0)
    )));
    // No caps: a box in the disc at the end, inside the rim, misses.
    assert!(!c.overlaps_box(&Aabb::new(
        Vec3::new(-0.5, -0.5, 1.9),
        Vec3::new(0.5, 0.5, 2.5)
    )));
}

/// Points densely sampled on a cone's lateral surface, rims included.
fn cone_samples(c: &Cone, n: usize) -> Vec<DVec3> {
    let (b, a) = (c.base.as_dvec3(), c.apex.as_dvec3());
    let w = (a - b).normalize();
    let (u, v) = w.any_orthonormal_pair();
    let mut out = Vec::new();
    for i in 0..=n {
        let s = i as f64 / n as f64;
        let r = c.base_radius as f64 + (c.apex_radius as f64 - c.base_radius as f64) * s;
        for k in 0..4 * n {
            let phi = k as f64 / (4 * n) as f64 * std::f64::consts::TAU;
            out.push(b + (a - b) * s + (u * phi.cos() + v * phi.sin()) * r);
        }
    }
    out
}

#[test]
fn cone_tests_match_sampling() {
    let mut rng = Rng(21);
    let cones: Vec<Cone> = cones(&mut rng, 60)
        .into_iter()
        .filter(|c| c.base != c.apex)
        .collect();
    let n = 48;
    let mut bracket = Bracket::default();
    for c in &cones {
        let samples = cone_samples(c, n);
        let size = (c.apex - c.base).length() + c.base_radius.max(c.apex_radius);
        // The largest gap between neighbouring samples bounds the sampling error.
        let h = size as f64 * 4.0 * std::f64::consts::PI / n as f64;
        for _ in 0..40 {
            let p = c.base + rng.vec3(-2.0, 2.0) * size;
            let exact = point_cone(c.base, c.base_radius, c.apex, c.apex_radius, p) as f64;
            let sampled = samples
                .iter()
                .map(|s| s.distance(p.as_dvec3()))
                .fold(f64::INFINITY, f64::min);
            assert!(
                exact <= sampled * (1.0 + 1e-6) + 1e-9,
                "{c:?} {p}: {exact} > {sampled}"
            );
            assert!(
                exact >= sampled - h,
                "{c:?} {p}: {exact} far below {sampled}"
            );
            // Half the boxes around a point of the surface, so both answers are common.
            let centre = if rng.f32() < 0.5 {
                let s = samples[(rng.next_u64() % samples.len() as u64) as usize];
                s.as_vec3() + rng.vec3(-0.2, 0.2) * size
            } else {
                p
            };
            let e = rng.vec3(0.0, 0.3) * size;
            let b = Aabb::new(centre - e, centre + e);
            let exact = cone_box(c.base, c.base_radius, c.apex, c.apex_radius, &b);
            let inside = |grow: f64| {
                samples.iter().any(|s| {
                    (0..3).all(|k| b.min[k] as f64 - grow <= s[k] && s[k] <= b.max[k] as f64 + grow)
                })
            };
            let (surely, maybe) = (inside(-1e-6), inside(h));
            let what = || format!("{c:?} {b:?}: a sample inside: {surely}, within {h}: {maybe}");
            bracket.check(exact, surely, maybe, what);
        }
    }
    bracket.assert_both_common();
}

#[test]
fn triangle_distance_matches_sampling() {
    let mut rng = Rng(22);
    for t in triangles(&mut rng, 200) {
        let [a, b, c] = t.v.map(|x| x.as_dvec3());
        let n = 60;
        let mut samples = Vec::new();
        for i in 0..=n {
            for j in 0..=n - i {
                let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                samples.push(a + (b - a) * u + (c - a) * v);
            }
        }
        let size = [a.distance(b), b.distance(c), c.distance(a)]
            .into_iter()
            .fold(0.0, f64::max);
        for _ in 0..10 {
            let p = t.centroid() + rng.vec3(-3.0, 3.0);
            let exact = point_triangle(&t.v, p) as f64;
            let sampled = samples
                .iter()
                .map(|s| s.distance(p.as_dvec3()))
                .fold(f64::INFINITY, f64::min);
            assert!(exact <= sampled * (1.0 + 1e-6) + 1e-9, "{t:?} {p}");
            assert!(exact >= sampled - 2.0 * size / n as f64 - 1e-6, "{t:?} {p}");
        }
        // On the surface: vertices exactly, edges and face to within rounding.
        for v in t.v {
            assert_eq!(point_triangle(&t.v, v), 0.0);
        }
        let on_face = (t.v[0] + t.v[1] + t.v[2]) / 3.0;
        assert!(point_triangle(&t.v, on_face) <= 1e-5 * size as f32 + 1e-6);
        let on_edge = (t.v[0] + t.v[1]) * 0.5;
        assert!(point_triangle(&t.v, on_edge) <= 1e-6 * size as f32 + 1e-6);
    }
}

#[test]
fn sphere_and_cone_surface_points_are_at_zero() {
    let s = SpherePrim::new(Vec3::new(1.0, 2.0, 3.0), 2.0);
    assert_eq!(s.distance_to(Vec3::new(3.0, 2.0, 3.0)), 0.0);
    assert_eq!(s.distance_to(Vec3::new(1.0, 2.0, 3.0)), 2.0);
    let c = Cone::new(Vec3::ZERO, 1.0, Vec3::new(0.0, 0.0, 2.0), 0.5);
    assert_eq!(c.distance_to(Vec3::new(1.0, 0.0, 0.0)), 0.0); // base rim
    assert_eq!(c.distance_to(Vec3::new(0.0, 0.5, 2.0)), 0.0); // apex rim
    assert!(c.distance_to(Vec3::new(0.75, 0.0, 1.0)) < 1e-7); // halfway up the side
                                                              // Inside the open end, on the axis: the rim's distance.
    assert_eq!(c.distance_to(Vec3::new(0.0, 0.0, 2.0)), 0.5);
    let flat = Cone::new(Vec3::ONE, 1.0, Vec3::ONE, 1.0);
    assert_eq!(flat.distance_to(Vec3::ZERO), f32::INFINITY);
    assert!(!flat.overlaps_box(&Aabb::new(Vec3::ZERO, Vec3::splat(2.0))));
}
