//! The wide build is the same tree on any number of threads: its large nodes are binned,
//! partitioned and their halves built in parallel, the compile fills the leaf blocks in
//! parallel (with more than one thread), and nothing of that may show in the result.
//!
//! Uses `../shared/meshes/cgal-bunny00.obj` subdivided once (300k triangles, so the top
//! levels take the parallel paths), and skips, saying so, when the shared data is absent.
#![cfg(feature = "parallel")]

mod common;

use std::path::Path;

use bvhrender::bvh::wide::{NodeWidth, WideBuilder, WideBvh, WideParams};
use bvhrender::geometry::{Shape, SpherePrim, Triangle};
use common::subdivide::subdivide;

/// The bunny subdivided once, or `None` (saying so) without the shared data.
fn bunny_x4() -> Option<Vec<Triangle>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes/cgal-bunny00.obj");
    if !path.is_file() {
        eprintln!("skipping: {} not found", path.display());
        return None;
    }
    let scene = bvhrender::scene::load(&path).expect("the bunny loads");
    Some(subdivide(&scene.triangles()))
}

/// `build` run in a pool of `threads` threads.
fn on<T: Send>(threads: usize, build: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a pool")
        .install(build)
}

/// The trees built on 2 and 3 threads against the one built on 1 (whose compile is serial).
fn same_on_any_threads(build: impl Fn() -> WideBvh + Sync) {
    let one = on(1, &build);
    for threads in [2, 3] {
        let many = on(threads, &build);
        assert_eq!(one.arity(), many.arity());
        assert_eq!(
            one.nodes4(),
            many.nodes4(),
            "{threads} threads: 4-wide nodes"
        );
        assert_eq!(
            one.nodes8(),
            many.nodes8(),
            "{threads} threads: 8-wide nodes"
        );
        assert_eq!(one.blocks(), many.blocks(), "{threads} threads: blocks");
        assert_eq!(one.depth(), many.depth());
        assert!(one == many, "{threads} threads: the whole tree");
    }
}

#[test]
fn wide_build_is_identical_on_one_and_two_threads() {
    let Some(tris) = bunny_x4() else { return };
    same_on_any_threads(|| WideBvh::new(&tris, &WideParams::fast_build()).expect("builds"));
}

/// The 4-wide compile, and the build from a scene's shapes (triangles read through `Shape`).
#[test]
fn four_wide_and_shapes_are_identical_on_any_threads() {
    let Some(tris) = bunny_x4() else { return };
    let shapes: Vec<Shape> = tris.iter().map(|&t| Shape::Triangle(t)).collect();
    let params = WideParams::fast_build()
        .with_builder(WideBuilder::Binned)
        .with_width(NodeWidth::Four);
    let four = |prims: &[Shape]| WideBvh::new(prims, &params).expect("builds");
    same_on_any_threads(|| four(&shapes));
    let from_tris = on(2, || WideBvh::new(&tris, &params).expect("builds"));
    assert!(from_tris == on(2, || four(&shapes)), "shapes or triangles");
    // A few spheres among the triangles: their leaves are laid out as they come.
    let mut mixed = shapes;
    for t in tris.iter().step_by(10_007) {
        mixed.push(Shape::Sphere(SpherePrim::new(t.v[0], 1e-3)));
    }
    same_on_any_threads(|| four(&mixed));
}
