//! The builders of issue #5 — PCA sweep, bottom-up, PLOC, Goldsmith–Salmon insertion, scene
//! graph — and the hierarchy parameters: arity 2/4/8 for every builder, the stopping criteria.

mod common;

use bvhrender::bvh::build::{
    build_from_hierarchy, build_insertion, build_ploc, collapse, BuildError, BuildParams,
    BuilderKind, Hierarchy, InsertionOrder, BOTTOM_UP_GROUP, BOTTOM_UP_MAX_PRIMS,
};
use bvhrender::bvh::traverse::NoCount;
use bvhrender::bvh::volume::{Aabb, BoundingVolume, Kdop18, Obb, Sphere};
use bvhrender::bvh::{Bvh, Node};
use bvhrender::geometry::{Cone, Shape, SpherePrim, Triangle};
use common::{
    assert_agreement_for, assert_agreement_with_params, assert_structure, bounds_of, rays_at,
    rays_into, triangle_soup, Rng,
};
use glam::Vec3;

const ARITIES: [usize; 3] = [2, 4, 8];

fn unit_tri(z: f32) -> Triangle {
    Triangle::new(
        Vec3::new(-1.0, -1.0, z),
        Vec3::new(1.0, -1.0, z),
        Vec3::new(0.0, 1.0, z),
    )
}

/// Primitives below each node, by node index.
fn subtree_prims<V>(bvh: &Bvh<V>) -> Vec<Vec<u32>>
where
    V: BoundingVolume,
{
    let nodes = bvh.nodes();
    let mut out = vec![Vec::new(); nodes.len()];
    // Children always sit after their parent, so a backward pass sees children first.
    for i in (0..nodes.len()).rev() {
        let node: &Node<V> = &nodes[i];
        out[i] = if node.is_leaf {
            bvh.leaf_prims(node).to_vec()
        } else {
            node.range().flat_map(|c| out[c].clone()).collect()
        };
        out[i].sort_unstable();
    }
    out
}

// ---------------------------------------------------------------- agreement, every arity

#[test]
fn every_builder_arity_and_traversal_agrees_with_brute_force() {
    let mut rng = Rng(51);
    for (n, leaf) in [(1, 1), (2, 1), (7, 2), (300, 1), (2000, 8)] {
        let tris = triangle_soup(n, &mut rng);
        let rays = rays_at(&tris, 200, &mut rng);
        let params = BuildParams::new().with_max_leaf_size(leaf);
        assert_agreement_with_params(&tris, &rays, &params, &ARITIES, &format!("soup of {n}"));
    }
}

#[test]
fn mixed_shapes_agree_at_every_arity() {
    let mut rng = Rng(52);
    let mut shapes = Vec::new();
    for _ in 0..150 {
        let c = rng.vec3(-10.0, 10.0);
        shapes.push(Shape::Sphere(SpherePrim::new(c, rng.range(0.0, 1.0))));
        let d = rng.unit() * rng.range(0.1, 3.0);
        let (r0, r1) = (rng.range(0.0, 0.7), rng.range(0.0, 0.7));
        shapes.push(Shape::Cone(Cone::new(c, r0, c + d, r1)));
        shapes.push(Shape::Triangle(Triangle::new(
            c,
            c + rng.unit(),
            c + rng.unit(),
        )));
    }
    let rays = rays_into(bounds_of(&shapes), 300, &mut rng);
    let params = BuildParams::new().with_sah_leaf_termination(false);
    assert_agreement_with_params(&shapes, &rays, &params, &ARITIES, "mixed shapes");
}

/// The builders are generic over the volume kind: oriented boxes and k-DOPs too.
#[test]
fn new_builders_work_with_other_volume_kinds() {
    let mut rng = Rng(53);
    let tris = triangle_soup(300, &mut rng);
    let rays = rays_at(&tris, 150, &mut rng);
    let params = BuildParams::new().with_arity(4);
    assert_agreement_for::<Obb, _>(&tris, &rays, &params, "obb soup");
    assert_agreement_for::<Kdop18, _>(&tris, &rays, &params, "kdop18 soup");
}

// ---------------------------------------------------------------- arity and collapse

#[test]
fn wide_trees_are_wider_and_shallower_with_the_same_leaves() {
    let mut rng = Rng(54);
    let tris = triangle_soup(2000, &mut rng);
    let binary_params = BuildParams::new().with_max_leaf_size(2);
    for builder in BuilderKind::ALL {
        if common::may_exceed_arity(builder, 2) {
            continue; // n-ary already; see `insertion_arity_caps_the_nodes`
        }
        let binary = Bvh::<Aabb>::build(&tris, builder, &binary_params).unwrap();
        let b = binary.stats(&binary_params);
        assert_eq!(b.max_arity, 2, "{builder}");
        for arity in [4, 8] {
            let params = binary_params.with_arity(arity);
            let wide = Bvh::<Aabb>::build(&tris, builder, &params).unwrap();
            let w = wide.stats(&params);
            assert_eq!(w.max_arity, arity, "{builder} × {arity}");
            // The greedy fills nodes from the top; the last levels above the leaves may be
            // left binary, and there are many of them.
            assert!(w.mean_arity > 2.5, "{builder} × {arity}: {w:?}");
            assert!(w.nodes < b.nodes * 3 / 4, "{builder} × {arity}: {w:?}");
            assert!(w.max_depth < b.max_depth, "{builder} × {arity}");
            assert_eq!(w.leaves, b.leaves, "{builder} × {arity}: leaves are kept");
            assert_eq!(wide.prim_indices(), binary.prim_indices(), "{builder}");
        }
    }
}

#[test]
fn collapse_opens_the_largest_child_first() {
    // One big spread-out group and one tight pair: at arity 3 the root opens the big child.
    let mut prims: Vec<SpherePrim> = (0..4)
        .map(|i| SpherePrim::new(Vec3::new(i as f32 * 10.0, 0.0, 0.0), 0.5))
        .collect();
    prims.extend([100.0, 101.0].map(|x| SpherePrim::new(Vec3::new(x, 0.0, 0.0), 0.5)));
    let mut h = Hierarchy::new();
    let big: Vec<u32> = (0..4).map(|p| h.push(vec![], vec![p])).collect();
    let big = h.push(big, vec![]);
    let pair = [4, 5].map(|p| h.push(vec![], vec![p]));
    let pair = h.push(pair.to_vec(), vec![]);
    h.push(vec![big, pair], vec![]);
    let params = BuildParams::new().with_max_leaf_size(1);
    let binary: Bvh<Aabb> = build_from_hierarchy(&prims, &h, &params).unwrap();
    let wide = collapse(binary.clone(), 5);
    let root = wide.root().unwrap();
    assert_eq!(root.count, 5, "big group opened (4), pair kept whole (1)");
    let kept: Vec<bool> = wide.nodes()[root.range()]
        .iter()
        .map(|n| n.is_leaf)
        .collect();
    assert_eq!(kept.iter().filter(|&&l| !l).count(), 1);
    assert_eq!(
        collapse(binary.clone(), 2),
        binary,
        "arity 2 leaves it alone"
    );
}

// ---------------------------------------------------------------- stopping criteria

#[test]
fn sah_leaf_termination_off_stops_at_the_leaf_size() {
    let mut rng = Rng(55);
    let tris = triangle_soup(1500, &mut rng);
    let sah_builders = [
        BuilderKind::Sah,
        BuilderKind::BinnedSah,
        BuilderKind::PcaSweep,
        BuilderKind::BottomUp,
        BuilderKind::Ploc,
        BuilderKind::SceneGraph,
    ];
    for builder in sah_builders {
        let small_inner = |on: bool| {
            let params = BuildParams::new()
                .with_max_leaf_size(8)
                .with_sah_leaf_termination(on);
            let bvh = Bvh::<Aabb>::build(&tris, builder, &params).unwrap();
            assert_structure(&bvh, tris.len(), builder, &params, "termination");
            let sizes = subtree_prims(&bvh);
            (bvh.nodes().iter().zip(&sizes))
                .filter(|(n, s)| !n.is_leaf && s.len() <= 8)
                .count()
        };
        assert_eq!(
            small_inner(false),
            0,
            "{builder}: size alone makes them leaves"
        );
        assert!(
            small_inner(true) > 0,
            "{builder}: the SAH splits some further"
        );
    }
}

// ---------------------------------------------------------------- PCA sweep

/// The SAH cost of the box tree `builder` builds over `tris` with the default parameters.
fn sah_cost(tris: &[Triangle], builder: BuilderKind) -> f64 {
    let params = BuildParams::new();
    let bvh = Bvh::<Aabb>::build(tris, builder, &params).unwrap();
    bvh.stats(&params).sah_cost
}

/// On an isotropic soup the principal axis is arbitrary, so the PCA sweep's planes are
/// often diagonal to the boxes they cut: it loses to the three-axis sweep, but not by much.
#[test]
fn pca_sweep_is_close_to_the_full_sweep() {
    let mut rng = Rng(56);
    let tris = triangle_soup(3000, &mut rng);
    let cost = |b| sah_cost(&tris, b);
    let (pca, sah) = (cost(BuilderKind::PcaSweep), cost(BuilderKind::Sah));
    assert!(pca < 1.3 * sah, "pca {pca}, sah {sah}");
}

#[test]
fn pca_sweep_cuts_a_tilted_slab_along_its_length() {
    // A long thin row of triangles along the diagonal of the xy plane.
    let dir = Vec3::new(1.0, 1.0, 0.0).normalize();
    let tris: Vec<Triangle> = (0..256)
        .map(|i| {
            let c = dir * i as f32 * 0.5;
            Triangle::new(c, c + dir * 0.3, c + Vec3::Z * 0.3)
        })
        .collect();
    let params = BuildParams::new().with_max_leaf_size(1);
    let bvh = Bvh::<Aabb>::build(&tris, BuilderKind::PcaSweep, &params).unwrap();
    let sizes = subtree_prims(&bvh);
    // Every split cuts the row into two contiguous runs of triangles.
    for (node, prims) in bvh.nodes().iter().zip(&sizes) {
        if !node.is_leaf {
            assert_eq!(prims.last().unwrap() - prims[0] + 1, prims.len() as u32);
        }
    }
    assert!(bvh.stats(&params).max_depth <= 9);
}

// ---------------------------------------------------------------- clustering

#[test]
fn clustering_is_close_to_the_sah() {
    let mut rng = Rng(57);
    let tris = triangle_soup(3000, &mut rng);
    let cost = |b| sah_cost(&tris, b);
    let sah = cost(BuilderKind::Sah);
    for b in [BuilderKind::BottomUp, BuilderKind::Ploc] {
        assert!(cost(b) < 1.15 * sah, "{b}: {} vs sah {sah}", cost(b));
    }
}

#[test]
fn ploc_radius_is_a_knob_not_a_correctness_condition() {
    let mut rng = Rng(58);
    let tris = triangle_soup(800, &mut rng);
    let rays = rays_at(&tris, 100, &mut rng);
    let mut costs = Vec::new();
    for r in [1, 4, 16, 64] {
        let params = BuildParams::new().with_ploc_radius(r);
        let bvh: Bvh<Sphere> = build_ploc(&tris, &params).unwrap();
        assert_structure(&bvh, tris.len(), BuilderKind::Ploc, &params, "radius");
        let aabb: Bvh<Aabb> = build_ploc(&tris, &params).unwrap();
        costs.push(aabb.stats(&params).sah_cost);
    }
    assert!(
        costs[3] < costs[0],
        "a wider search finds better pairs: {costs:?}"
    );
    assert_agreement_for::<Aabb, _>(
        &tris,
        &rays,
        &BuildParams::new().with_ploc_radius(1),
        "radius 1",
    );
}

/// Above its exact limit, bottom-up clusters groups below the binned SAH's top: still every
/// primitive, valid, close to the exact clustering in quality.
#[test]
fn bottom_up_groups_large_scenes() {
    let mut rng = Rng(65);
    let tris = triangle_soup(BOTTOM_UP_MAX_PRIMS + 3000, &mut rng);
    let rays = rays_at(&tris, 100, &mut rng);
    let params = BuildParams::new();
    let bvh = Bvh::<Aabb>::build(&tris, BuilderKind::BottomUp, &params).unwrap();
    assert_structure(&bvh, tris.len(), BuilderKind::BottomUp, &params, "grouped");
    let sah = Bvh::<Aabb>::build(&tris, BuilderKind::Sah, &params).unwrap();
    let (grouped, sah) = (bvh.stats(&params).sah_cost, sah.stats(&params).sah_cost);
    assert!(grouped < 1.15 * sah, "grouped {grouped} vs sah {sah}");
    let sizes = subtree_prims(&bvh);
    let group_roots = (bvh.nodes().iter().zip(&sizes))
        .filter(|(n, s)| !n.is_leaf && s.len() <= BOTTOM_UP_GROUP)
        .count();
    assert!(group_roots > 0);
    for ray in &rays {
        let brute = bvhrender::bvh::traverse::BruteForce::closest(&tris, ray, &mut NoCount);
        assert_eq!(common::key(bvh.closest_hit(&tris, ray)), common::key(brute));
    }
}

// ---------------------------------------------------------------- Goldsmith–Salmon

fn insertion_cost(tris: &[Triangle], order: InsertionOrder) -> f64 {
    let params = BuildParams::new();
    let bvh: Bvh<Aabb> = build_insertion(tris, &params, order).unwrap();
    bvh.stats(&params).sah_cost
}

#[test]
fn insertion_order_changes_the_tree() {
    let mut rng = Rng(59);
    let tris = triangle_soup(2000, &mut rng);
    let sorted = insertion_cost(&tris, InsertionOrder::Sorted);
    let given = insertion_cost(&tris, InsertionOrder::AsGiven);
    let shuffled: Vec<f64> = (0..4)
        .map(|s| insertion_cost(&tris, InsertionOrder::Shuffled(s)))
        .collect();
    assert!(
        shuffled.iter().all(|&c| c != sorted),
        "{sorted} vs {shuffled:?}"
    );
    assert!(shuffled.iter().any(|&c| c != given));
    assert!(shuffled.windows(2).any(|w| w[0] != w[1]), "{shuffled:?}");
}

#[test]
fn insertion_is_deterministic_for_a_seed() {
    let mut rng = Rng(60);
    let tris = triangle_soup(500, &mut rng);
    let params = BuildParams::new().with_seed(42);
    let a = Bvh::<Sphere>::build(&tris, BuilderKind::InsertionShuffled, &params).unwrap();
    let b = Bvh::<Sphere>::build(&tris, BuilderKind::InsertionShuffled, &params).unwrap();
    assert_eq!(a, b);
    let c = Bvh::<Sphere>::build(&tris, BuilderKind::InsertionShuffled, &params.with_seed(43));
    assert_ne!(a, c.unwrap());
}

#[test]
fn insertion_trees_are_n_ary_with_single_primitive_leaves() {
    let mut rng = Rng(61);
    let tris = triangle_soup(2000, &mut rng);
    let params = BuildParams::new().with_max_leaf_size(4);
    for builder in [
        BuilderKind::Insertion,
        BuilderKind::InsertionSorted,
        BuilderKind::InsertionShuffled,
    ] {
        let s = Bvh::<Aabb>::build(&tris, builder, &params)
            .unwrap()
            .stats(&params);
        assert_eq!(s.max_leaf_size, 1, "{builder}");
        assert_eq!(s.leaves, tris.len(), "{builder}");
        assert!(s.max_arity > 4 && s.mean_arity > 2.2, "{builder}: {s:?}");
        eprintln!(
            "{builder}: mean arity {:.2}, max arity {}, depth {}, SAH {:.1}",
            s.mean_arity, s.max_arity, s.max_depth, s.sah_cost
        );
    }
}

#[test]
fn insertion_arity_caps_the_nodes() {
    let mut rng = Rng(62);
    let tris = triangle_soup(1000, &mut rng);
    for arity in [3, 4, 8] {
        let params = BuildParams::new().with_arity(arity);
        for order in [InsertionOrder::AsGiven, InsertionOrder::Shuffled(7)] {
            let bvh: Bvh<Aabb> = build_insertion(&tris, &params, order).unwrap();
            let s = bvh.stats(&params);
            assert!(s.max_arity <= arity, "{order:?} × {arity}: {}", s.max_arity);
            assert_structure(&bvh, tris.len(), BuilderKind::Insertion, &params, "cap");
        }
    }
}

// ---------------------------------------------------------------- scene graph

/// Spheres on a line, one per unit of x, so every group's box says which it is.
fn row(n: usize) -> Vec<SpherePrim> {
    (0..n)
        .map(|i| SpherePrim::new(Vec3::X * i as f32, 0.3))
        .collect()
}

#[test]
fn a_hierarchy_is_mirrored_by_the_tree() {
    let prims = row(12);
    let mut h = Hierarchy::new();
    // root ─┬─ a ─┬─ a1 {0, 7}
    //       │     └─ a2 {3}
    //       ├─ b {1, 2, 11}
    //       ├─ c {4} ── c1 {5, 6}        (own primitives and a child)
    //       ├─ d ── e {8, 9, 10}         (d has a single child: spliced out)
    //       └─ f                         (nothing below: left out)
    let a1 = h.push(vec![], vec![0, 7]);
    let a2 = h.push(vec![], vec![3]);
    let a = h.push(vec![a1, a2], vec![]);
    let b = h.push(vec![], vec![1, 2, 11]);
    let c1 = h.push(vec![], vec![5, 6]);
    let c = h.push(vec![c1], vec![4]);
    let e = h.push(vec![], vec![8, 9, 10]);
    let d = h.push(vec![e], vec![]);
    let f = h.push(vec![], vec![]);
    h.push(vec![a, b, c, d, f], vec![]);
    let params = BuildParams::new().with_sah_leaf_termination(false);
    let bvh: Bvh<Aabb> = build_from_hierarchy(&prims, &h, &params).unwrap();
    bvh.validate(prims.len()).unwrap();
    let groups = subtree_prims(&bvh);
    let root = bvh.root().unwrap();
    let top: Vec<&Vec<u32>> = root.range().map(|c| &groups[c]).collect();
    assert_eq!(
        top,
        [
            &vec![0, 3, 7],
            &vec![1, 2, 11],
            &vec![4, 5, 6],
            &vec![8, 9, 10]
        ]
    );
    let a_node = &bvh.nodes()[root.first as usize];
    let a_kids: Vec<&Vec<u32>> = a_node.range().map(|c| &groups[c]).collect();
    assert_eq!(a_kids, [&vec![0, 7], &vec![3]]);
    let c_node = &bvh.nodes()[root.first as usize + 2];
    let c_kids: Vec<&Vec<u32>> = c_node.range().map(|c| &groups[c]).collect();
    assert_eq!(
        c_kids,
        [&vec![5, 6], &vec![4]],
        "child nodes first, then own primitives"
    );
    assert!(
        bvh.nodes()[root.first as usize + 3].is_leaf,
        "d spliced, e a leaf"
    );
    // The user's grouping is not the SAH's: a1 spans 0..7 along x.
    assert!(bvh.nodes()[a_node.first as usize].bv.max.x > 7.0);
}

#[test]
fn big_groups_are_split_by_the_sah_and_forests_get_a_root() {
    let prims = row(300);
    let mut h = Hierarchy::new();
    h.push(vec![], (0..200).collect());
    h.push(vec![], (200..300).collect());
    let params = BuildParams::new().with_max_leaf_size(4);
    let bvh: Bvh<Aabb> = build_from_hierarchy(&prims, &h, &params).unwrap();
    assert_structure(
        &bvh,
        prims.len(),
        BuilderKind::SceneGraph,
        &params,
        "forest",
    );
    let groups = subtree_prims(&bvh);
    let root = bvh.root().unwrap();
    assert_eq!(root.count, 2);
    assert_eq!(groups[root.first as usize], (0..200).collect::<Vec<u32>>());
    assert_eq!(
        groups[root.first as usize + 1],
        (200..300).collect::<Vec<u32>>()
    );
}

#[test]
fn scene_graph_without_a_hierarchy_is_the_binned_sah() {
    let mut rng = Rng(63);
    let tris = triangle_soup(1000, &mut rng);
    for arity in ARITIES {
        let params = BuildParams::new().with_arity(arity);
        let graph = Bvh::<Aabb>::build(&tris, BuilderKind::SceneGraph, &params).unwrap();
        let binned = Bvh::<Aabb>::build(&tris, BuilderKind::BinnedSah, &params).unwrap();
        assert_eq!(graph.prim_indices(), binned.prim_indices());
        assert_eq!(graph.stats(&params), binned.stats(&params));
    }
}

#[test]
fn invalid_hierarchies_are_rejected_with_their_fault() {
    let prims = row(4);
    let build = |h: &Hierarchy| {
        build_from_hierarchy::<Aabb, _>(&prims, h, &BuildParams::new()).unwrap_err()
    };
    let node = |children: Vec<u32>, prims: Vec<u32>| bvhrender::bvh::build::HierarchyNode {
        children,
        prims,
    };
    let cases = [
        (
            vec![node(vec![5], vec![0, 1, 2, 3])],
            BuildError::HierarchyChildOutOfRange {
                node: 0,
                child: 5,
                nodes: 1,
            },
            "hierarchy node 0 names child 5, but the last node is 0",
        ),
        (
            vec![node(vec![], vec![0, 1, 2, 9])],
            BuildError::HierarchyPrimOutOfRange {
                node: 0,
                prim: 9,
                prims: 4,
            },
            "hierarchy node 0 names primitive 9, but the last primitive is 3",
        ),
        (
            vec![node(vec![1, 1], vec![0, 1, 2, 3]), node(vec![], vec![])],
            BuildError::HierarchySharedNode { node: 1 },
            "hierarchy node 1 is named as a child twice: a hierarchy must be a tree",
        ),
        (
            vec![
                node(vec![], vec![0, 1]),
                node(vec![2], vec![2, 3]),
                node(vec![1], vec![]),
            ],
            BuildError::HierarchyCycle { node: 1 },
            "hierarchy node 1 lies on or below a cycle: no root leads to it",
        ),
        (
            vec![node(vec![], vec![0, 1, 2]), node(vec![0], vec![])],
            BuildError::PrimitiveInNoNode { prim: 3 },
            "primitive 3 is held by no hierarchy node",
        ),
        (
            vec![node(vec![1], vec![0, 1, 2]), node(vec![], vec![2, 3])],
            BuildError::PrimitiveInTwoNodes {
                prim: 2,
                first: 0,
                second: 1,
            },
            "primitive 2 is held by hierarchy nodes 0 and 1: each primitive belongs to exactly one",
        ),
        (
            vec![node(vec![0], vec![0, 1, 2, 3])],
            BuildError::HierarchyCycle { node: 0 },
            "hierarchy node 0 lies on or below a cycle: no root leads to it",
        ),
    ];
    for (nodes, err, message) in cases {
        let got = build(&Hierarchy { nodes });
        assert_eq!(got, err);
        assert_eq!(got.to_string(), message);
    }
    assert_eq!(
        build(&Hierarchy::new()),
        BuildError::PrimitiveInNoNode { prim: 0 },
        "an empty hierarchy holds nothing"
    );
    let none: Vec<SpherePrim> = Vec::new();
    let empty: Bvh<Aabb> =
        build_from_hierarchy(&none, &Hierarchy::new(), &BuildParams::new()).unwrap();
    assert!(empty.nodes().is_empty());
}

// ---------------------------------------------------------------- degenerate input

const NEW_BUILDERS: [BuilderKind; 7] = [
    BuilderKind::PcaSweep,
    BuilderKind::BottomUp,
    BuilderKind::Ploc,
    BuilderKind::Insertion,
    BuilderKind::InsertionSorted,
    BuilderKind::InsertionShuffled,
    BuilderKind::SceneGraph,
];

#[test]
fn empty_and_single_primitive_scenes() {
    let none: Vec<Triangle> = Vec::new();
    let one = vec![unit_tri(1.0)];
    for builder in NEW_BUILDERS {
        for arity in ARITIES {
            let params = BuildParams::new().with_arity(arity);
            let empty = Bvh::<Sphere>::build(&none, builder, &params).unwrap();
            assert!(empty.nodes().is_empty(), "{builder}");
            let single = Bvh::<Sphere>::build(&one, builder, &params).unwrap();
            assert_eq!(single.nodes().len(), 1, "{builder}");
            assert_eq!(single.leaf_prims(single.root().unwrap()), [0]);
        }
    }
}

/// 5000 copies of one triangle: no chains. The clustering builders pair them up level by
/// level; insertion puts them all under the root (the cost function's choice for coincident
/// primitives: a ray through one goes through all) unless the arity caps it.
#[test]
fn identical_primitives_make_shallow_trees() {
    let prims = vec![unit_tri(2.0); 5000];
    for arity in ARITIES {
        let params = BuildParams::new().with_arity(arity);
        for builder in NEW_BUILDERS {
            let bvh = Bvh::<Aabb>::build(&prims, builder, &params).unwrap();
            assert_structure(&bvh, prims.len(), builder, &params, "identical");
            let depth = bvh.stats(&params).max_depth;
            let bound = match arity {
                2 => 14,
                4 => 12,
                _ => 10,
            };
            assert!(depth <= bound, "{builder} × {arity}: depth {depth}");
        }
    }
}

#[test]
fn identical_and_coplanar_scenes_agree_at_every_arity() {
    let mut rng = Rng(64);
    let mut prims = vec![unit_tri(2.0); 300];
    prims.extend((0..300).map(|_| {
        let c = Vec3::new(rng.range(-10.0, 10.0), rng.range(-10.0, 10.0), 0.0);
        let d = |rng: &mut Rng| Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), 0.0);
        Triangle::new(c + d(&mut rng), c + d(&mut rng), c + d(&mut rng))
    }));
    let rays = rays_at(&prims, 150, &mut rng);
    assert_agreement_with_params(&prims, &rays, &BuildParams::new(), &ARITIES, "degenerate");
}
