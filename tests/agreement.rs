//! Every builder × traversal × bounding volume returns exactly the closest hit brute force
//! returns (same `t` bits, same primitive), and any-hit agrees with brute-force occlusion.

mod common;

use bvhrender::bvh::build::BuildParams;
use bvhrender::geometry::{SpherePrim, Triangle};
use common::{assert_agreement, bounds_of, mixed_shapes, rays_at, rays_into, triangle_soup, Rng};
use glam::Vec3;
use proptest::prelude::*;

#[test]
fn triangle_soups_agree_with_brute_force() {
    let mut rng = Rng(1);
    for (n, leaf) in [(1, 1), (2, 1), (7, 2), (100, 1), (500, 4), (2000, 8)] {
        let tris = triangle_soup(n, &mut rng);
        let rays = rays_at(&tris, 300, &mut rng);
        let params = BuildParams::new().with_max_leaf_size(leaf);
        assert_agreement(&tris, &rays, &params, &format!("soup of {n}"));
    }
}

#[test]
fn mixed_shapes_agree_with_brute_force() {
    let mut rng = Rng(2);
    let shapes = mixed_shapes(300, &mut rng);
    let rays = rays_into(bounds_of(&shapes), 500, &mut rng);
    assert_agreement(&shapes, &rays, &BuildParams::new(), "mixed shapes");
}

#[test]
fn rays_starting_inside_and_with_limited_range_agree() {
    let mut rng = Rng(3);
    let tris = triangle_soup(400, &mut rng);
    let rays: Vec<_> = rays_into(bounds_of(&tris), 300, &mut rng)
        .into_iter()
        .map(|r| {
            bvhrender::geometry::Ray::with_interval(
                r.origin,
                r.dir,
                rng.range(0.0, 5.0),
                rng.range(2.0, 30.0),
            )
        })
        .collect();
    assert_agreement(&tris, &rays, &BuildParams::new(), "limited range");
}

/// Ties: many primitives hit at exactly the same `t` — the lowest index must win everywhere.
#[test]
fn ties_go_to_the_lowest_index() {
    let tri = Triangle::new(
        Vec3::new(-1.0, -1.0, 0.0),
        Vec3::new(1.0, -1.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    );
    let mut tris = vec![tri; 50];
    tris.push(Triangle::new(
        Vec3::new(-1.0, -1.0, 1.0),
        Vec3::new(1.0, -1.0, 1.0),
        Vec3::new(0.0, 1.0, 1.0),
    ));
    tris.rotate_left(7);
    let mut rng = Rng(4);
    let rays = rays_into(bounds_of(&tris), 100, &mut rng);
    assert_agreement(
        &tris,
        &rays,
        &BuildParams::new().with_max_leaf_size(1),
        "ties",
    );
}

fn arb_triangle() -> impl Strategy<Value = Triangle> {
    let v = || {
        (-100.0f32..100.0, -100.0f32..100.0, -100.0f32..100.0)
            .prop_map(|(x, y, z)| Vec3::new(x, y, z))
    };
    (v(), v(), v()).prop_map(|(a, b, c)| Triangle::new(a, b, c))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn random_soups_agree(tris in prop::collection::vec(arb_triangle(), 1..120), seed in any::<u64>(), leaf in 1usize..6) {
        let mut rng = Rng(seed);
        let rays = rays_at(&tris, 40, &mut rng);
        assert_agreement(&tris, &rays, &BuildParams::new().with_max_leaf_size(leaf), "proptest soup");
    }

    #[test]
    fn random_sphere_sets_agree(spheres in prop::collection::vec(((-50.0f32..50.0, -50.0f32..50.0, -50.0f32..50.0), 0.01f32..10.0), 1..120), seed in any::<u64>()) {
        let prims: Vec<SpherePrim> = spheres.into_iter().map(|((x, y, z), r)| SpherePrim::new(Vec3::new(x, y, z), r)).collect();
        let mut rng = Rng(seed);
        let rays = rays_at(&prims, 40, &mut rng);
        assert_agreement(&prims, &rays, &BuildParams::new(), "proptest spheres");
    }
}
