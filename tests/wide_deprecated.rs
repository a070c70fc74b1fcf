//! The names `WideBvh` had before `WideBvh::new`, `WideBvh::compile` and `WideParams`
//! (issue #27): each still compiles and gives exactly what the new API gives — the same
//! tree, node for node and block for block, and the same answers.
#![allow(deprecated)]

mod common;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::io::Provenance;
use bvhrender::bvh::traverse::Counts;
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::wide::{
    Layout, LeafTest, NodeWidth, PacketCounts, WideBuilder, WideBvh, WideParams, DEFAULT_PARAMS,
};
use bvhrender::bvh::Bvh;
use common::{mixed_shapes, rays_at, triangle_soup, Rng};

/// The two trees are the same: nodes of either width, blocks, and everything else.
fn same(old: &WideBvh, new: &WideBvh, what: &str) {
    assert_eq!(old.nodes4(), new.nodes4(), "{what}: 4-wide nodes");
    assert_eq!(old.nodes8(), new.nodes8(), "{what}: 8-wide nodes");
    assert_eq!(old.blocks(), new.blocks(), "{what}: blocks");
    assert_eq!(old.leaf_test(), new.leaf_test(), "{what}: leaf test");
    assert_eq!(old, new, "{what}");
}

#[test]
fn default_params_and_layout_are_the_new_names() {
    assert_eq!(DEFAULT_PARAMS, WideParams::fast_build().build_params);
    let width: Layout = NodeWidth::Four;
    assert_eq!(width, NodeWidth::Four);
}

#[test]
fn the_old_constructors_build_the_new_trees() {
    let mut rng = Rng(27);
    let tris = triangle_soup(300, &mut rng);
    let shapes = mixed_shapes(200, &mut rng);
    let base = WideParams::fast_build();
    let unit = BuildParams::new();

    same(
        &WideBvh::build(&tris, &DEFAULT_PARAMS).unwrap(),
        &WideBvh::new(&tris, &base).unwrap(),
        "build",
    );
    same(
        &WideBvh::build(&tris, &unit).unwrap(),
        &WideBvh::new(&tris, &base.with_build_params(unit)).unwrap(),
        "build, unit costs",
    );
    same(
        &WideBvh::build_fast(&tris, &DEFAULT_PARAMS).unwrap(),
        &WideBvh::new(&tris, &base.with_leaf_test(LeafTest::Fast)).unwrap(),
        "build_fast",
    );
    same(
        &WideBvh::from_shapes(&shapes, &DEFAULT_PARAMS).unwrap(),
        &WideBvh::new(&shapes, &base).unwrap(),
        "from_shapes",
    );
    for builder in WideBuilder::ALL {
        same(
            &WideBvh::build_with(&tris, &DEFAULT_PARAMS, builder).unwrap(),
            &WideBvh::new(&tris, &base.with_builder(builder)).unwrap(),
            &format!("build_with {builder}"),
        );
        for width in [NodeWidth::Four, NodeWidth::Eight, NodeWidth::Widest] {
            let params = base.with_builder(builder).with_width(width);
            let what = format!("{builder} {width:?}");
            same(
                &WideBvh::build_as(&tris, &DEFAULT_PARAMS, builder, width).unwrap(),
                &WideBvh::new(&tris, &params).unwrap(),
                &format!("build_as {what}"),
            );
            same(
                &WideBvh::from_shapes_as(&shapes, &DEFAULT_PARAMS, builder, width).unwrap(),
                &WideBvh::new(&shapes, &params).unwrap(),
                &format!("from_shapes_as {what}"),
            );
        }
    }
}

#[test]
fn the_old_compiles_compile_the_new_trees() {
    let mut rng = Rng(2027);
    let tris = triangle_soup(300, &mut rng);
    let shapes = mixed_shapes(200, &mut rng);
    let unit = BuildParams::new().with_arity(4);
    let bvh: Bvh<Aabb> = BuilderKind::Sah.build(&tris, &unit).unwrap();
    let shape_bvh: Bvh<Aabb> = BuilderKind::Sah.build(&shapes, &unit).unwrap();
    same(
        &WideBvh::from_bvh(bvh.clone(), &tris),
        &WideBvh::compile(bvh.clone(), &tris, &WideParams::default()).unwrap(),
        "from_bvh",
    );
    for width in [NodeWidth::Four, NodeWidth::Eight, NodeWidth::Widest] {
        let params = WideParams::default().with_width(width);
        same(
            &WideBvh::from_bvh_as(bvh.clone(), &tris, width),
            &WideBvh::compile(bvh.clone(), &tris, &params).unwrap(),
            &format!("from_bvh_as {width:?}"),
        );
        same(
            &WideBvh::from_shape_bvh_as(shape_bvh.clone(), &shapes, width).unwrap(),
            &WideBvh::compile(shape_bvh.clone(), &shapes, &params).unwrap(),
            &format!("from_shape_bvh_as {width:?}"),
        );
    }
}

#[test]
fn the_old_query_and_accessor_names_answer_as_the_new_ones() {
    let mut rng = Rng(7);
    let tris = triangle_soup(300, &mut rng);
    let rays = rays_at(&tris, 64, &mut rng);
    for width in [NodeWidth::Four, NodeWidth::Eight] {
        let params = WideParams::default().with_width(width);
        let wide = WideBvh::new(&tris, &params).unwrap();
        assert_eq!(wide.len(), wide.prim_count());
        assert_eq!(wide.nodes(), wide.nodes4());

        for ray in &rays {
            let (mut old, mut new) = (Counts::default(), Counts::default());
            assert_eq!(
                wide.closest_hit_with(ray, &mut old),
                wide.closest_hit_counted(ray, &mut new)
            );
            assert_eq!(old, new);
            assert_eq!(
                wide.any_hit_with(ray, &mut old),
                wide.any_hit_counted(ray, &mut new)
            );
            assert_eq!(old, new);
        }

        let n = rays.len();
        let (mut old, mut new) = (Counts::default(), Counts::default());
        let (mut old_p, mut new_p) = (PacketCounts::default(), PacketCounts::default());
        let (mut old_hits, mut new_hits) = (vec![None; n], vec![None; n]);
        wide.closest_hits_with(&rays, &mut old_hits, &mut old, &mut old_p);
        wide.closest_hits_counted(&rays, &mut new_hits, &mut new, &mut new_p);
        assert_eq!((old_hits, old, old_p), (new_hits, new, new_p));
        let (mut old_any, mut new_any) = (vec![false; n], vec![false; n]);
        wide.any_hits_with(&rays, &mut old_any, &mut old, &mut old_p);
        wide.any_hits_counted(&rays, &mut new_any, &mut new, &mut new_p);
        assert_eq!((old_any, old, old_p), (new_any, new, new_p));

        let p = Provenance::new(&tris).built_by(BuilderKind::BinnedSah, &params.build_params);
        let (mut old_file, mut new_file) = (Vec::new(), Vec::new());
        wide.write_with(&mut old_file, &p).unwrap();
        wide.write_with_provenance(&mut new_file, &p).unwrap();
        assert_eq!(old_file, new_file);
    }
}
