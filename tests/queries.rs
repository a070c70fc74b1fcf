//! Issue #16's queries — `all_hits`, `overlapping`, `nearest` — against brute force for every
//! volume kind and primitive kind, on random, degenerate and touching boxes and on points off,
//! on and inside surfaces; and the primitives' exact tests against independent oracles
//! (polygon clipping for triangle–box, dense surface sampling for the curved primitives).

mod common;

use std::ops::ControlFlow;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::query::brute;
use bvhrender::bvh::traverse::Counts;
use bvhrender::bvh::volume::{
    Aabb, BoundingVolume, Cylinder, Hull, Intersection, Kdop14, Kdop18, Kdop26, Obb, Prism, Shell,
    Sphere,
};
use bvhrender::bvh::Bvh;
use bvhrender::geometry::distance::{point_cone, point_triangle};
use bvhrender::geometry::overlap::{cone_box, sphere_box, triangle_box};
use bvhrender::geometry::{Cone, Fast, Primitive, Ray, Shape, SpherePrim, Triangle};
use common::Rng;
use glam::{DVec3, Vec3};

/// Something to do for every volume kind.
trait ForEachKind {
    fn visit<V: BoundingVolume>(&mut self);
}

fn each_kind(f: &mut impl ForEachKind) {
    f.visit::<Aabb>();
    f.visit::<Sphere>();
    f.visit::<Obb>();
    f.visit::<Kdop14>();
    f.visit::<Kdop18>();
    f.visit::<Kdop26>();
    f.visit::<Cylinder>();
    f.visit::<Hull>();
    f.visit::<Prism>();
    f.visit::<Shell>();
    f.visit::<Intersection<Aabb, Sphere>>();
    f.visit::<Intersection<Aabb, Obb>>();
    f.visit::<Intersection<Sphere, Obb>>();
    f.visit::<Intersection<Kdop18, Sphere>>();
}

fn triangles(rng: &mut Rng, n: usize) -> Vec<Triangle> {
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

fn spheres(rng: &mut Rng, n: usize) -> Vec<SpherePrim> {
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

fn cones(rng: &mut Rng, n: usize) -> Vec<Cone> {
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

fn shapes(rng: &mut Rng, n: usize) -> Vec<Shape> {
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
fn surface_points<P: Primitive>(p: &P, rng: &mut Rng, out: &mut Vec<Vec3>) {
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
fn regions<P: Primitive>(prims: &[P], rng: &mut Rng, n: usize) -> Vec<Aabb> {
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

fn points<P: Primitive>(prims: &[P], rng: &mut Rng, n: usize) -> Vec<Vec3> {
    let mut out: Vec<Vec3> = (0..n).map(|_| rng.vec3(-15.0, 15.0)).collect();
    out.push(Vec3::splat(1e6));
    for p in prims.iter().take(n) {
        surface_points(p, rng, &mut out);
        out.push(p.centroid());
    }
    out
}

fn rays<P: Primitive>(prims: &[P], rng: &mut Rng, n: usize) -> Vec<Ray> {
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

struct Agree<'a, P> {
    prims: &'a [P],
    rays: &'a [Ray],
    regions: &'a [Aabb],
    points: &'a [Vec3],
    what: &'a str,
}

impl<P: Primitive> ForEachKind for Agree<'_, P> {
    fn visit<V: BoundingVolume>(&mut self) {
        let want_hits: Vec<_> = self
            .rays
            .iter()
            .map(|r| brute::all_hits(self.prims, r))
            .collect();
        let want_boxes: Vec<_> = self
            .regions
            .iter()
            .map(|b| brute::overlapping(self.prims, b))
            .collect();
        let want_near: Vec<_> = self
            .points
            .iter()
            .map(|&p| brute::nearest(self.prims, p))
            .collect();
        let params = [
            (BuilderKind::Sah, BuildParams::new()),
            (
                BuilderKind::BinnedSah,
                BuildParams::new().with_arity(4).with_max_leaf_size(8),
            ),
            (BuilderKind::Insertion, BuildParams::new()),
        ];
        for (builder, params) in params {
            let bvh = Bvh::<V>::build(self.prims, builder, &params).unwrap();
            let ctx = format!("{} / {} / {builder:?}", self.what, V::NAME);
            for (ray, want) in self.rays.iter().zip(&want_hits) {
                assert_eq!(
                    &bvh.all_hits(self.prims, ray),
                    want,
                    "{ctx}: all_hits {ray:?}"
                );
            }
            for (region, want) in self.regions.iter().zip(&want_boxes) {
                let got = bvh.overlapping(self.prims, region);
                assert_eq!(&got, want, "{ctx}: overlapping {region:?}");
            }
            for (&p, want) in self.points.iter().zip(&want_near) {
                assert_eq!(&bvh.nearest(self.prims, p), want, "{ctx}: nearest {p:?}");
            }
        }
    }
}

fn agree_all<P: Primitive>(prims: &[P], seed: u64, what: &str) {
    let mut rng = Rng(seed);
    let rays = rays(prims, &mut rng, 40);
    let regions = regions(prims, &mut rng, 40);
    let points = points(prims, &mut rng, 40);
    each_kind(&mut Agree {
        prims,
        rays: &rays,
        regions: &regions,
        points: &points,
        what,
    });
}

#[test]
fn triangles_agree_with_brute_force() {
    agree_all(&triangles(&mut Rng(1), 300), 11, "triangles");
}

#[test]
fn spheres_agree_with_brute_force() {
    agree_all(&spheres(&mut Rng(2), 200), 12, "spheres");
}

#[test]
fn cones_agree_with_brute_force() {
    agree_all(&cones(&mut Rng(3), 200), 13, "cones");
}

#[test]
fn shapes_agree_with_brute_force() {
    agree_all(&shapes(&mut Rng(4), 300), 14, "shapes");
}

#[test]
fn fast_triangles_agree_with_brute_force() {
    let tris = triangles(&mut Rng(5), 200);
    agree_all(Fast::slice(&tris), 15, "fast triangles");
}

/// A triangle mesh with shared edges and vertices (a height field): points on the shared
/// edges and vertices are equidistant from several triangles, where ties must go to the
/// lower index exactly as brute force breaks them.
#[test]
fn mesh_ties_agree_with_brute_force() {
    let n = 12;
    let h = |i: usize, j: usize| ((i * 7 + j * 3) % 5) as f32 * 0.25;
    let p = |i: usize, j: usize| Vec3::new(i as f32, j as f32, h(i, j));
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..n {
            tris.push(Triangle::new(p(i, j), p(i + 1, j), p(i + 1, j + 1)));
            tris.push(Triangle::new(p(i, j), p(i + 1, j + 1), p(i, j + 1)));
        }
    }
    agree_all(&tris, 16, "mesh");
    // Vertices of the mesh are at distance exactly 0 from every triangle holding them.
    let bvh = Bvh::<Aabb>::build(&tris, BuilderKind::Sah, &BuildParams::new()).unwrap();
    let (i, d) = bvh.nearest(&tris, p(3, 4)).unwrap();
    assert_eq!(d, 0.0);
    assert_eq!(i, brute::nearest(&tris, p(3, 4)).unwrap().0);
    let lowest = (0..tris.len())
        .find(|&k| tris[k].v.contains(&p(3, 4)))
        .unwrap();
    assert_eq!(i as usize, lowest, "ties go to the lower index");
}

#[test]
fn all_hits_are_each_primitives_own_answer() {
    let prims = shapes(&mut Rng(6), 300);
    let bvh = Bvh::<Aabb>::build(&prims, BuilderKind::Sah, &BuildParams::new()).unwrap();
    let mut rng = Rng(7);
    for ray in rays(&prims, &mut rng, 50) {
        let hits = bvh.all_hits(&prims, &ray);
        for w in hits.windows(2) {
            assert!(
                (w[0].t, w[0].prim) < (w[1].t, w[1].prim),
                "sorted by t, then index"
            );
        }
        for (i, p) in prims.iter().enumerate() {
            let own = p.intersect(&ray);
            let listed = hits.iter().find(|h| h.prim as usize == i);
            match (own, listed) {
                (None, None) => {}
                (Some(h), Some(l)) => {
                    assert_eq!(l.prim_hit(), h);
                    assert!(ray.t_min <= l.t && l.t <= ray.t_max);
                }
                (a, b) => panic!("primitive {i}: own test {a:?}, all_hits {b:?}"),
            }
        }
        let closest = bvh.closest_hit(&prims, &ray);
        assert_eq!(closest.map(|h| h.prim), hits.first().map(|h| h.prim));
    }
}

#[test]
fn visitors_and_counters() {
    let prims = triangles(&mut Rng(8), 500);
    let bvh = Bvh::<Aabb>::build(&prims, BuilderKind::Sah, &BuildParams::new()).unwrap();
    let region = Aabb::new(Vec3::splat(-3.0), Vec3::splat(3.0));
    let want = bvh.overlapping(&prims, &region);
    assert!(!want.is_empty() && want.len() < prims.len());
    let mut counts = Counts::default();
    assert_eq!(bvh.overlapping_with(&prims, &region, &mut counts), want);
    assert!(counts.prim_tests >= want.len() as u64 && counts.prim_tests < prims.len() as u64);
    assert!(counts.bv_hits <= counts.bv_tests && counts.nodes_visited == counts.bv_tests);
    // Early exit: the first overlapping primitive found, after fewer primitive tests.
    let mut early = Counts::default();
    let first = bvh.for_each_overlapping(&prims, &region, &mut early, ControlFlow::Break);
    assert!(matches!(first, ControlFlow::Break(i) if want.contains(&i)));
    assert!(early.prim_tests <= counts.prim_tests);
    // Nearest: fewer primitive tests than brute force, the same answer.
    let p = Vec3::new(0.5, -0.25, 2.0);
    let mut counts = Counts::default();
    let near = bvh.nearest_with(&prims, p, f32::INFINITY, &mut counts);
    assert_eq!(near, brute::nearest(&prims, p));
    assert!(counts.prim_tests < prims.len() as u64 / 4, "{counts:?}");
    // Within a limit: the same answer when it is inside, none when it is not.
    let d = near.unwrap().1;
    assert_eq!(bvh.nearest_with(&prims, p, d, &mut Counts::default()), near);
    assert_eq!(
        bvh.nearest_with(&prims, p, d * 0.5, &mut Counts::default()),
        None
    );
    // Hits by visitor: the same set.
    let ray = Ray::new(Vec3::new(-20.0, 0.1, 0.2), Vec3::X);
    let mut seen = Vec::new();
    let _ = bvh.for_each_hit(&prims, &ray, &mut Counts::default(), |h| {
        seen.push(h);
        ControlFlow::<()>::Continue(())
    });
    bvhrender::bvh::query::sort_hits(&mut seen);
    assert_eq!(seen, bvh.all_hits(&prims, &ray));
    // Empty trees and invalid input answer nothing.
    let empty: Vec<Triangle> = Vec::new();
    let none = Bvh::<Aabb>::build(&empty, BuilderKind::Sah, &BuildParams::new()).unwrap();
    assert!(none.all_hits(&empty, &ray).is_empty());
    assert!(none.overlapping(&empty, &region).is_empty());
    assert_eq!(none.nearest(&empty, p), None);
    assert_eq!(bvh.nearest(&prims, Vec3::NAN), None);
}

/// Every volume of every tree is conservative on its own, not just through the answers: it
/// accepts every box one of its primitives meets, and its distance bound is at most every
/// enclosed primitive's distance.
struct Conservative<'a, P> {
    prims: &'a [P],
    regions: &'a [Aabb],
    points: &'a [Vec3],
}

impl<P: Primitive> ForEachKind for Conservative<'_, P> {
    fn visit<V: BoundingVolume>(&mut self) {
        let bvh = Bvh::<V>::build(self.prims, BuilderKind::Sah, &BuildParams::new()).unwrap();
        let below = common::node_paths(&bvh, self.prims.len());
        for (prim, path) in below.iter().enumerate() {
            let p = &self.prims[prim];
            for region in self.regions.iter().filter(|r| p.overlaps_box(r)) {
                for &n in path {
                    assert!(
                        bvh.nodes()[n].bv.overlaps_box(region),
                        "{} node {n} prim {prim} {region:?}",
                        V::NAME
                    );
                }
            }
            for &q in self.points {
                let d = p.distance_to(q);
                for &n in path {
                    let b = bvh.nodes()[n].bv.distance_lower_bound(q);
                    assert!(
                        b <= d,
                        "{} node {n} prim {prim} point {q:?}: bound {b} > {d}",
                        V::NAME
                    );
                }
            }
        }
    }
}

#[test]
fn volumes_are_conservative_at_every_node() {
    let prims = shapes(&mut Rng(9), 150);
    let mut rng = Rng(10);
    let regions = regions(&prims, &mut rng, 30);
    let points = points(&prims, &mut rng, 30);
    each_kind(&mut Conservative {
        prims: &prims,
        regions: &regions,
        points: &points,
    });
}

/// The same scene at 1e-4 and 1e5 of its size, and 1e6 sizes from the origin: the rounding
/// slack scales with the coordinates, so the tree and brute force still agree.
#[test]
fn queries_agree_at_other_magnitudes() {
    for (scale, offset) in [
        (1e-4f32, Vec3::ZERO),
        (1e5, Vec3::ZERO),
        (1.0, Vec3::splat(1e6)),
    ] {
        let mut rng = Rng(17);
        let prims = common::scaled_scene(&mut rng, scale, offset, 240);
        let regions: Vec<Aabb> = (0..60)
            .map(|_| {
                let c = offset + rng.vec3(-1.0, 1.0) * scale;
                let e = rng.vec3(0.0, 0.3) * scale;
                Aabb::new(c - e, c + e)
            })
            .collect();
        let mut pts: Vec<Vec3> = (0..60)
            .map(|_| offset + rng.vec3(-1.5, 1.5) * scale)
            .collect();
        for p in &prims[..30] {
            p.sample_points(&mut pts);
        }
        for_kinds_scaled(&prims, &regions, &pts);
    }
}

fn for_kinds_scaled(prims: &[Shape], regions: &[Aabb], points: &[Vec3]) {
    struct Run<'a>(&'a [Shape], &'a [Aabb], &'a [Vec3]);
    impl ForEachKind for Run<'_> {
        fn visit<V: BoundingVolume>(&mut self) {
            let bvh = Bvh::<V>::build(self.0, BuilderKind::Sah, &BuildParams::new()).unwrap();
            for r in self.1 {
                assert_eq!(
                    bvh.overlapping(self.0, r),
                    brute::overlapping(self.0, r),
                    "{} {r:?}",
                    V::NAME
                );
            }
            for &p in self.2 {
                assert_eq!(
                    bvh.nearest(self.0, p),
                    brute::nearest(self.0, p),
                    "{} {p:?}",
                    V::NAME
                );
            }
        }
    }
    each_kind(&mut Run(prims, regions, points));
}

// --- The primitives' exact tests against independent oracles. ---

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

#[test]
fn triangle_box_matches_clipping() {
    let mut rng = Rng(20);
    let tris = triangles(&mut rng, 400);
    let boxes = regions(&tris, &mut rng, 400);
    let (mut met, mut missed) = (0, 0);
    for t in &tris {
        for b in boxes.iter().step_by(7) {
            if !bvhrender::geometry::overlap::valid_region(b) {
                assert!(!triangle_box(&t.v, b));
                continue;
            }
            let exact = triangle_box(&t.v, b);
            // Clipping against a box grown or shrunk by a hair brackets the exact answer.
            if clip_oracle(&t.v, b, -1e-6) {
                assert!(exact, "{t:?} {b:?}");
            }
            if !clip_oracle(&t.v, b, 1e-6) {
                assert!(!exact, "{t:?} {b:?}");
            }
            if exact {
                met += 1
            } else {
                missed += 1
            }
        }
    }
    assert!(met > 100 && missed > 100, "{met} {missed}");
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
    let (mut met, mut missed) = (0, 0);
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
            if inside(-1e-6) {
                assert!(exact, "{c:?} {b:?}: a surface sample is inside");
            }
            if !inside(h) {
                assert!(!exact, "{c:?} {b:?}: no sample within {h}");
            }
            if exact {
                met += 1
            } else {
                missed += 1
            }
        }
    }
    assert!(met > 100 && missed > 100, "{met} {missed}");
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
