//! Numerical stability at the extremes: enclosure and conservative ray tests across wide
//! magnitude ranges, extreme coordinates, degenerate primitives, hostile rays, deep trees.

mod common;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::traverse::{BruteForce, Dfs, NoCount, Ordered, PriorityQueue, Traversal};
use bvhrender::bvh::volume::{Aabb, Sphere};
use bvhrender::bvh::{Bvh, Node};
use bvhrender::geometry::{Cone, Primitive, Ray, Shape, SpherePrim, Triangle};
use common::{
    assert_agreement, assert_enclosing_and_conservative_for, axis_rays, key, scaled_case,
    scaled_scene, scene_rays, Rng,
};
use glam::Vec3;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]
    /// Magnitudes from 1e-30 to 1e30, at the origin and far from it.
    #[test]
    fn volumes_enclose_and_never_reject_a_hit(exp in -30i32..=30, far in any::<bool>(), seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let (prims, rays) = scaled_case(exp, far, &mut rng, 60, 60);
        assert_enclosing_and_conservative_for::<Aabb, _>(&prims, &rays, 2, |p, out| p.sample_points(out));
        assert_enclosing_and_conservative_for::<Sphere, _>(&prims, &rays, 2, |p, out| p.sample_points(out));
    }

    #[test]
    fn traversals_agree_at_every_magnitude(exp in -30i32..=30, seed in any::<u64>()) {
        let scale = 10f32.powi(exp);
        let mut rng = Rng(seed);
        let prims = scaled_scene(&mut rng, scale, Vec3::splat(scale * 0.5), 90);
        let rays = scene_rays(&mut rng, scale, Vec3::splat(scale * 0.5), 40);
        let hits = rays.iter().filter(|r| BruteForce::closest(&prims, r, &mut NoCount).is_some()).count();
        prop_assume!(hits > 0);
        assert_agreement(&prims, &rays, &BuildParams::new(), "magnitude");
    }
}

/// Ray origins 1e2 to 1e10 scene sizes away from the scene, with the scene at the world
/// origin and moved as far away itself: every volume kind keeps every hit. (A box's slab
/// distances `(bound − origin) · inv_dir` round relative to themselves, not to the origin's
/// magnitude, so boxes need no origin-magnitude slack — unlike k-DOPs and OBBs, whose
/// projections `n · origin` round relative to `|origin|`.)
#[test]
fn far_ray_origins_lose_no_hit() {
    use bvhrender::bvh::volume::{Kdop14, Obb};
    use common::assert_agreement_for;
    let mut rng = Rng(99);
    for exp in [2, 4, 6, 8, 10] {
        let distance = 10f32.powi(exp);
        for scene_offset in [Vec3::ZERO, Vec3::new(0.6, -0.8, 0.0) * distance] {
            let prims = scaled_scene(&mut rng, 1.0, scene_offset, 60);
            let mut points = Vec::new();
            let rays: Vec<Ray> = (0..120)
                .map(|i| {
                    points.clear();
                    prims[i % prims.len()].sample_points(&mut points);
                    let target = points[rng.next_u64() as usize % points.len()];
                    let origin = target - rng.unit() * distance;
                    Ray::new(origin, target - origin)
                })
                .collect();
            let what = format!("origins 1e{exp} away, scene at {scene_offset}");
            let params = BuildParams::new();
            assert_agreement_for::<Aabb, _>(&prims, &rays, &params, &what);
            assert_agreement_for::<Sphere, _>(&prims, &rays, &params, &what);
            assert_agreement_for::<Obb, _>(&prims, &rays, &params, &what);
            assert_agreement_for::<Kdop14, _>(&prims, &rays, &params, &what);
            assert_wide_agrees(&prims, &rays, &what);
        }
    }
}

/// The wide layouts (8- and 4-wide) over the scene's triangles equal brute force over them.
fn assert_wide_agrees(prims: &[Shape], rays: &[Ray], what: &str) {
    use bvhrender::bvh::wide::{NodeWidth, WideBvh, WideParams};
    let tris: Vec<Triangle> = prims.iter().filter_map(Shape::as_triangle).collect();
    for layout in [NodeWidth::Widest, NodeWidth::Four] {
        let bvh: Bvh<Aabb> = BuilderKind::BinnedSah
            .build(&tris, &BuildParams::new())
            .unwrap();
        let wide =
            WideBvh::compile(bvh, &tris, &WideParams::fast_build().with_width(layout)).unwrap();
        for (i, ray) in rays.iter().enumerate() {
            let expect = key(BruteForce::closest(&tris, ray, &mut NoCount));
            assert_eq!(
                key(wide.closest_hit(ray)),
                expect,
                "{what}: wide {layout:?}, ray {i}"
            );
            let occluded = BruteForce::occluded(&tris, ray, &mut NoCount);
            assert_eq!(wide.any_hit(ray), occluded, "{what}: wide any-hit, ray {i}");
        }
    }
}

/// Coordinates near `f32::MAX`, denormals, and both in one scene: builds and queries return
/// a defined answer equal to brute force, no panic.
#[test]
fn extreme_coordinates_build_and_agree() {
    let big = f32::MAX / 4.0;
    let tiny = f32::MIN_POSITIVE / 64.0; // a denormal
    let tri = |s: f32, z: f32| {
        Triangle::new(
            Vec3::new(-s, -s, z),
            Vec3::new(s, -s, z),
            Vec3::new(0.0, s, z),
        )
    };
    let scenes: Vec<(&str, Vec<Triangle>, Vec<Ray>)> = vec![
        (
            "near f32::MAX",
            vec![
                tri(big, big * 0.5),
                tri(big, -big * 0.5),
                tri(big * 0.5, 0.0),
            ],
            vec![
                Ray::new(Vec3::ZERO, Vec3::Z),
                Ray::new(Vec3::ZERO, -Vec3::Z),
                Ray::new(Vec3::new(0.0, 0.0, -big), Vec3::Z),
            ],
        ),
        (
            "denormal",
            (1..20).map(|i| tri(tiny * 8.0, tiny * i as f32)).collect(),
            vec![
                Ray::new(Vec3::new(0.0, 0.0, -1.0), Vec3::Z),
                Ray::new(Vec3::ZERO, Vec3::Z),
                Ray::new(Vec3::new(tiny, tiny, -tiny), Vec3::new(0.0, 0.0, 1.0)),
            ],
        ),
        (
            "mixed",
            vec![
                tri(1e30, 1e30),
                tri(1e-30, 1e-30),
                tri(1.0, 1.0),
                tri(tiny, tiny),
            ],
            vec![
                Ray::new(Vec3::new(0.0, 0.0, -1.0), Vec3::Z),
                Ray::new(Vec3::new(0.0, 0.0, 1e-30), Vec3::Z),
            ],
        ),
    ];
    for (name, prims, rays) in scenes {
        assert_agreement(
            &prims,
            &rays,
            &BuildParams::new().with_max_leaf_size(1),
            name,
        );
    }
}

#[test]
fn degenerate_primitives_are_defined() {
    let p = Vec3::new(0.0, 0.0, 2.0);
    let prims = vec![
        Shape::Triangle(Triangle::new(p, p, p)), // repeated vertex
        Shape::Triangle(Triangle::new(p, p + Vec3::X, p + 2.0 * Vec3::X)), // collinear
        Shape::Triangle(Triangle::new(p, p + Vec3::X, p + Vec3::X)), // zero area
        Shape::Sphere(SpherePrim::new(p, 0.0)),  // zero radius
        Shape::Cone(Cone::new(p, 1.0, p, 1.0)),  // zero height
        Shape::Cone(Cone::new(p, 0.0, p + Vec3::Z, 0.0)), // zero radii
        Shape::Triangle(Triangle::new(
            Vec3::new(-1.0, -1.0, 3.0),
            Vec3::new(1.0, -1.0, 3.0),
            Vec3::new(0.0, 1.0, 3.0),
        )),
    ];
    let rays = axis_rays(&[Vec3::ZERO, Vec3::new(0.5, 0.0, 0.0)]);
    assert_agreement(
        &prims,
        &rays,
        &BuildParams::new().with_max_leaf_size(1),
        "degenerate primitives",
    );
    // The only non-degenerate triangle is what an axial ray sees.
    let hit = BruteForce::closest(
        &prims,
        &Ray::new(Vec3::new(0.1, 0.1, 0.0), Vec3::Z),
        &mut NoCount,
    )
    .unwrap();
    assert_eq!(hit.prim, 6);
}

/// Axis-parallel rays whose origin lies exactly on a slab plane of a box (0 · ∞ = NaN in the
/// naive slab test): must hit what lies on that plane's boundary.
#[test]
fn rays_along_box_faces_hit() {
    // Unit squares whose boxes have faces at x = 0 and y = 0 exactly.
    let quad = |z: f32| {
        Triangle::new(
            Vec3::new(0.0, 0.0, z),
            Vec3::new(1.0, 0.0, z),
            Vec3::new(0.0, 1.0, z),
        )
    };
    let prims: Vec<Triangle> = (1..40).map(|i| quad(i as f32)).collect();
    for builder in BuilderKind::ALL {
        let bvh =
            Bvh::<Aabb>::build(&prims, builder, &BuildParams::new().with_max_leaf_size(1)).unwrap();
        for origin in [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.0, 0.5, 0.0),
            Vec3::new(0.5, 0.0, 0.0),
        ] {
            for dir in [
                Vec3::Z,
                Vec3::new(-0.0, 0.0, 1.0),
                Vec3::new(0.0, -0.0, 1.0),
            ] {
                let ray = Ray::new(origin, dir);
                let want = key(BruteForce::closest(&prims, &ray, &mut NoCount));
                assert!(want.is_some(), "{origin} {dir}");
                assert_eq!(
                    key(Ordered::closest_hit(&bvh, &prims, &ray, &mut NoCount)),
                    want,
                    "{builder} {origin}"
                );
                assert_eq!(
                    key(PriorityQueue::closest_hit(&bvh, &prims, &ray, &mut NoCount)),
                    want
                );
            }
        }
    }
}

#[test]
fn a_million_identical_primitives() {
    let tri = Triangle::new(
        Vec3::new(-1.0, -1.0, 1.0),
        Vec3::new(1.0, -1.0, 1.0),
        Vec3::new(0.0, 1.0, 1.0),
    );
    let prims = vec![tri; 1_000_000];
    let params = BuildParams::new();
    let ray = Ray::new(Vec3::ZERO, Vec3::Z);
    for builder in [
        BuilderKind::BinnedSah,
        BuilderKind::Sah,
        BuilderKind::MedianLongest,
    ] {
        let bvh = Bvh::<Aabb>::build(&prims, builder, &params).unwrap();
        let stats = bvh.stats(&params);
        assert!(
            stats.max_leaf_size <= 4 && stats.max_depth <= 20,
            "{builder}: {stats:?}"
        );
        assert_eq!(
            bvh.closest_hit(&prims, &ray).map(|h| h.prim),
            Some(0),
            "{builder}"
        );
        assert!(bvh.any_hit(&prims, &ray));
    }
}

/// A chain 200 000 nodes deep, far past any fixed-size stack: every traversal finishes.
#[test]
fn trees_deeper_than_any_fixed_stack() {
    let depth = 200_000u32;
    let prims: Vec<Triangle> = (0..=depth)
        .map(|i| {
            let z = 1.0 + i as f32 * 1e-3;
            Triangle::new(
                Vec3::new(-1.0, -1.0, z),
                Vec3::new(1.0, -1.0, z),
                Vec3::new(0.0, 1.0, z),
            )
        })
        .collect();
    // Node 2k is inner with children 2k+1 (a leaf holding primitive depth−k) and 2k+2; the
    // nearest primitive sits at the bottom of the chain.
    let mut nodes = Vec::new();
    let bv = prims.iter().fold(Aabb::EMPTY, |b, p| b.union(p.bounds()));
    for k in 0..depth {
        nodes.push(Node {
            bv,
            first: 2 * k + 1,
            count: 2,
            is_leaf: false,
        });
        nodes.push(Node {
            bv: prims[(depth - k) as usize].bounds(),
            first: k,
            count: 1,
            is_leaf: true,
        });
    }
    nodes.push(Node {
        bv: prims[0].bounds(),
        first: depth,
        count: 1,
        is_leaf: true,
    });
    let perm: Vec<u32> = (0..=depth)
        .map(|k| depth - k)
        .chain(std::iter::empty())
        .collect();
    let mut indices = perm.clone();
    indices[depth as usize] = 0;
    let bvh = Bvh::from_parts(nodes, indices, prims.len()).expect("a valid chain");
    assert_eq!(bvh.stats(&BuildParams::new()).max_depth, depth as usize);
    let ray = Ray::new(Vec3::ZERO, Vec3::Z);
    for (name, hit) in [
        ("dfs", Dfs::closest_hit(&bvh, &prims, &ray, &mut NoCount)),
        (
            "ordered",
            Ordered::closest_hit(&bvh, &prims, &ray, &mut NoCount),
        ),
        (
            "pqueue",
            PriorityQueue::closest_hit(&bvh, &prims, &ray, &mut NoCount),
        ),
    ] {
        assert_eq!(hit.map(|h| h.prim), Some(0), "{name}");
    }
    assert!(Dfs::any_hit(&bvh, &prims, &ray, &mut NoCount));
}
