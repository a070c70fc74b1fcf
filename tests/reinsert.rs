//! Reinsertion (`BuildParams::reinsertion_rounds`, `build::reinsert`, `WideBuilder::Quality`)
//! against oracles: valid trees, an SAH no higher than the tree it started from, the same
//! hits as brute force, and degenerate input that finishes.

mod common;

use bvhrender::bvh::build::{reinsert, BuildParams, BuilderKind, DEFAULT_REINSERTION_ROUNDS};
use bvhrender::bvh::traverse::{BruteForce, Dfs, NoCount, Ordered, PriorityQueue, Traversal};
use bvhrender::bvh::volume::{Aabb, BoundingVolume, Kdop14, Obb, Sphere};
use bvhrender::bvh::wide::{WideBuilder, WideBvh, WideParams};
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{Primitive, Ray, Triangle};
use common::{key, rays_at, shared_dir, triangle_soup, Rng};
use glam::Vec3;
use proptest::prelude::*;

/// Enough rounds to move something in small trees (each round tries 5 % of the nodes).
const ROUNDS: u32 = 12;

fn sah(bvh: &Bvh<Aabb>, params: &BuildParams) -> f64 {
    bvh.stats(params).sah_cost
}

/// Every builder reinsertion applies to: its tree with reinsertion validates, has no higher
/// SAH than without, and keeps within the leaf size and arity.
fn assert_no_worse(tris: &[Triangle], params: &BuildParams, what: &str) {
    for builder in BuilderKind::ALL
        .into_iter()
        .filter(|b| b.takes_reinsertion())
    {
        let plain = Bvh::<Aabb>::build(tris, builder, params).unwrap();
        let better =
            Bvh::<Aabb>::build(tris, builder, &params.with_reinsertion_rounds(ROUNDS)).unwrap();
        better.validate(tris.len()).unwrap();
        let stats = better.stats(params);
        assert!(
            stats.max_leaf_size <= params.max_leaf_size,
            "{what}: {builder}"
        );
        assert!(stats.max_arity <= params.arity, "{what}: {builder}");
        assert!(
            sah(&better, params) <= sah(&plain, params),
            "{what}: {builder}: {} > {}",
            sah(&better, params),
            sah(&plain, params)
        );
        // The plain pass on a given tree: leaves kept, SAH no higher.
        let moved: Bvh<Aabb> = reinsert(&plain, tris, params, ROUNDS);
        moved.validate(tris.len()).unwrap();
        assert!(
            sah(&moved, params) <= sah(&plain, params),
            "{what}: reinsert({builder})"
        );
        assert_eq!(
            leaf_sets(&moved),
            leaf_sets(&plain),
            "{what}: {builder}: leaves changed"
        );
    }
}

/// The leaves' primitive sets, sorted: what a pass that moves whole leaves keeps.
fn leaf_sets<V: BoundingVolume>(bvh: &Bvh<V>) -> Vec<Vec<u32>> {
    let mut sets: Vec<Vec<u32>> = bvh
        .nodes()
        .iter()
        .filter(|n| n.is_leaf)
        .map(|n| {
            let mut p = bvh.leaf_prims(n).to_vec();
            p.sort_unstable();
            p
        })
        .collect();
    sets.sort_unstable();
    sets
}

/// Closest and any hits of every traversal over the reinserted trees equal brute force.
fn assert_hits<V: BoundingVolume, P: Primitive>(prims: &[P], rays: &[Ray], params: &BuildParams) {
    let params = params.with_reinsertion_rounds(ROUNDS);
    for builder in [BuilderKind::Sah, BuilderKind::BinnedSah, BuilderKind::Ploc] {
        let bvh = Bvh::<V>::build(prims, builder, &params).unwrap();
        bvh.validate(prims.len()).unwrap();
        for ray in rays {
            let want = key(BruteForce::closest(prims, ray, &mut NoCount));
            let occluded = BruteForce::occluded(prims, ray, &mut NoCount);
            let tag = || format!("{builder} × {}: {ray:?}", V::NAME);
            assert_eq!(
                key(Dfs::closest_hit(&bvh, prims, ray, &mut NoCount)),
                want,
                "{}",
                tag()
            );
            assert_eq!(
                key(Ordered::closest_hit(&bvh, prims, ray, &mut NoCount)),
                want,
                "{}",
                tag()
            );
            let pq = PriorityQueue::closest_hit(&bvh, prims, ray, &mut NoCount);
            assert_eq!(key(pq), want, "{}", tag());
            assert_eq!(
                Ordered::any_hit(&bvh, prims, ray, &mut NoCount),
                occluded,
                "{}",
                tag()
            );
            assert_eq!(
                Dfs::any_hit(&bvh, prims, ray, &mut NoCount),
                occluded,
                "{}",
                tag()
            );
        }
    }
}

#[test]
fn soups_get_no_worse_for_every_builder_leaf_size_and_arity() {
    let mut rng = Rng(7);
    for (n, leaf, arity) in [(300, 4, 2), (500, 1, 4), (200, 8, 8)] {
        let tris = triangle_soup(n, &mut rng);
        let params = BuildParams::new()
            .with_max_leaf_size(leaf)
            .with_arity(arity);
        assert_no_worse(
            &tris,
            &params,
            &format!("{n} tris, leaves {leaf}, arity {arity}"),
        );
        let off = params.with_sah_leaf_termination(false);
        assert_no_worse(&tris, &off, "leaf size alone");
    }
}

#[test]
fn soups_trace_as_brute_force_for_box_sphere_obb_and_kdop() {
    let mut rng = Rng(11);
    let tris = triangle_soup(400, &mut rng);
    let rays = rays_at(&tris, 150, &mut rng);
    let params = BuildParams::new();
    assert_hits::<Aabb, _>(&tris, &rays, &params);
    assert_hits::<Sphere, _>(&tris, &rays, &params);
    assert_hits::<Obb, _>(&tris, &rays, &params);
    assert_hits::<Kdop14, _>(&tris, &rays, &params.with_arity(4));
}

/// A mesh whose leaves a top-down split serves badly: long thin triangles, crossing.
fn slivers(n: usize, rng: &mut Rng) -> Vec<Triangle> {
    (0..n)
        .map(|i| {
            let c = rng.vec3(-10.0, 10.0);
            let axis = [Vec3::X, Vec3::Y, Vec3::Z][i % 3] * rng.range(5.0, 15.0);
            Triangle::new(c - axis, c + axis, c + rng.unit() * 0.05)
        })
        .collect()
}

#[test]
fn slivers_get_strictly_better_and_the_wide_quality_build_agrees() {
    let mut rng = Rng(3);
    let tris = slivers(600, &mut rng);
    let params = BuildParams::new();
    assert_no_worse(&tris, &params, "slivers");
    let plain = Bvh::<Aabb>::build(&tris, BuilderKind::Sah, &params).unwrap();
    let quality = params.with_reinsertion_rounds(DEFAULT_REINSERTION_ROUNDS);
    let better = Bvh::<Aabb>::build(&tris, BuilderKind::Sah, &quality).unwrap();
    assert!(sah(&better, &params) < 0.98 * sah(&plain, &params));
    let wide = WideBvh::new(
        &tris,
        &WideParams::fast_build()
            .with_build_params(params)
            .with_builder(WideBuilder::Quality),
    )
    .unwrap();
    for ray in rays_at(&tris, 200, &mut rng) {
        assert_eq!(
            wide.closest_hit(&ray),
            better.closest_hit(&tris, &ray),
            "{ray:?}"
        );
        assert_eq!(wide.any_hit(&ray), better.any_hit(&tris, &ray), "{ray:?}");
    }
}

#[test]
fn builders_without_a_binary_tree_ignore_it() {
    let mut rng = Rng(5);
    let tris = triangle_soup(150, &mut rng);
    let params = BuildParams::new();
    for builder in BuilderKind::ALL
        .into_iter()
        .filter(|b| !b.takes_reinsertion())
    {
        let plain = Bvh::<Aabb>::build(&tris, builder, &params).unwrap();
        let with = Bvh::<Aabb>::build(&tris, builder, &params.with_reinsertion_rounds(8)).unwrap();
        assert_eq!(plain, with, "{builder}");
    }
    // The plain pass leaves an n-ary tree as it is.
    let nary = Bvh::<Aabb>::build(&tris, BuilderKind::Insertion, &params).unwrap();
    let same: Bvh<Aabb> = reinsert(&nary, &tris, &params, 8);
    assert_eq!(leaf_sets(&same), leaf_sets(&nary));
    assert_eq!(same.stats(&params).sah_cost, nary.stats(&params).sah_cost);
}

/// The tree (t0, (t1, (t2, …))): inner node `2k` holds leaf `2k + 1` (triangle `k`) and
/// the next inner node.
fn chain(tris: &[Triangle]) -> Bvh<Aabb> {
    let n = tris.len() as u32;
    let mut nodes = Vec::new();
    let node = |first, count, is_leaf| bvhrender::bvh::Node {
        bv: Aabb::EMPTY,
        first,
        count,
        is_leaf,
    };
    for k in 0..n - 1 {
        nodes.push(node(2 * k + 1, 2, false));
        nodes.push(node(k, 1, true));
    }
    nodes.push(node(n - 1, 1, true));
    Bvh::from_parts(nodes, (0..n).collect(), tris.len()).unwrap()
}

#[test]
fn degenerate_input_finishes_and_validates() {
    let params = BuildParams::new().with_max_leaf_size(1);
    // Every triangle at one point.
    let p = Vec3::splat(1.5);
    let point: Vec<Triangle> = (0..500).map(|_| Triangle::new(p, p, p)).collect();
    // Collinear, ordered so that the cyclic median builds a deep, skewed tree.
    let line: Vec<Triangle> = (0..3000)
        .map(|i| {
            let x = (i as f32).powi(3);
            Triangle::new(
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x, 0.0, 0.0),
            )
        })
        .collect();
    for (tris, what) in [(&point, "one point"), (&line, "collinear")] {
        for builder in [
            BuilderKind::MedianCyclic,
            BuilderKind::Sah,
            BuilderKind::Ploc,
        ] {
            let plain = Bvh::<Aabb>::build(tris, builder, &params).unwrap();
            let better =
                Bvh::<Aabb>::build(tris, builder, &params.with_reinsertion_rounds(24)).unwrap();
            better.validate(tris.len()).unwrap();
            assert!(
                sah(&better, &params) <= sah(&plain, &params),
                "{what}: {builder}"
            );
            let moved: Bvh<Sphere> = reinsert(&plain, tris, &params, 24);
            moved.validate(tris.len()).unwrap();
        }
    }
    // A chain as deep as the input is long, the worst a skewed builder can do, over small
    // triangles in a row (collinear points would have no area to gain).
    let row: Vec<Triangle> = (0..3000)
        .map(|i| {
            let x = i as f32 * 2.0;
            Triangle::new(
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x + 1.0, 0.0, 0.0),
                Vec3::new(x, 1.0, 0.0),
            )
        })
        .collect();
    let chain = chain(&row);
    let straightened: Bvh<Aabb> = reinsert(&chain, &row, &params, 24);
    straightened.validate(row.len()).unwrap();
    assert!(sah(&straightened, &params) < sah(&chain, &params));
    assert!(straightened.stats(&params).max_depth < chain.stats(&params).max_depth);
    // Empty input and a single triangle.
    let none: Vec<Triangle> = Vec::new();
    let empty: Bvh<Aabb> = reinsert(&Bvh::<Aabb>::empty(), &none, &params, 4);
    assert!(empty.nodes().is_empty());
    let one = &line[..1];
    let tree =
        Bvh::<Aabb>::build(one, BuilderKind::Sah, &params.with_reinsertion_rounds(4)).unwrap();
    tree.validate(1).unwrap();
}

#[test]
fn a_real_mesh_gets_better_and_traces_as_brute_force() {
    let Some(shared) = shared_dir("a_real_mesh_gets_better_and_traces_as_brute_force") else {
        return;
    };
    let scene = bvhrender::scene::load(&shared.join("meshes/npm-bunny.obj")).unwrap();
    let tris = scene.triangles();
    let params = BuildParams::new();
    assert_no_worse(&tris, &params, "npm bunny");
    let mut rng = Rng(9);
    let rays = rays_at(&tris, 100, &mut rng);
    assert_hits::<Aabb, _>(&tris, &rays, &params);
    assert_hits::<Sphere, _>(&tris, &rays, &params);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Random soups, leaf sizes and costs: valid, no worse, hits as brute force.
    #[test]
    fn random_soups(
        seed in any::<u64>(),
        n in 1usize..120,
        leaf in 1usize..6,
        traversal in 0.1f32..3.0,
        rounds in 1u32..40,
    ) {
        let mut rng = Rng(seed);
        let tris = triangle_soup(n, &mut rng);
        let params = BuildParams { traversal_cost: traversal, ..BuildParams::new().with_max_leaf_size(leaf) };
        for builder in [BuilderKind::Sah, BuilderKind::BinnedSah, BuilderKind::MedianLongest, BuilderKind::Ploc] {
            let plain = Bvh::<Aabb>::build(&tris, builder, &params).unwrap();
            let better = Bvh::<Aabb>::build(&tris, builder, &params.with_reinsertion_rounds(rounds)).unwrap();
            better.validate(n).unwrap();
            prop_assert!(sah(&better, &params) <= sah(&plain, &params));
            for ray in rays_at(&tris, 10, &mut rng) {
                prop_assert_eq!(
                    key(better.closest_hit(&tris, &ray)),
                    key(BruteForce::closest(&tris, &ray, &mut NoCount))
                );
            }
        }
    }
}
