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
use bvhrender::geometry::{Fast, Primitive, Ray, Shape, Triangle};
use common::query_scenes::{cones, points, rays, regions, shapes, spheres, triangles};
use common::Rng;
use glam::Vec3;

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
