//! The wide build is the same tree on any number of threads: its large nodes are binned, and
//! their halves built, in parallel, and nothing of that may show in the result.
//!
//! Uses `../shared/meshes/cgal-bunny00.obj` subdivided once (300k triangles, so the top
//! levels take the parallel paths), and skips, saying so, when the shared data is absent.
#![cfg(feature = "parallel")]

use std::path::Path;

use bvhrender::bvh::wide::{WideBvh, WideParams};
use bvhrender::geometry::Triangle;

/// Each triangle cut into four at its edge midpoints.
fn subdivide(tris: &[Triangle]) -> Vec<Triangle> {
    let mut out = Vec::with_capacity(4 * tris.len());
    for t in tris {
        let [a, b, c] = t.v;
        let (ab, bc, ca) = ((a + b) * 0.5, (b + c) * 0.5, (c + a) * 0.5);
        out.extend([
            Triangle::new(a, ab, ca),
            Triangle::new(ab, b, bc),
            Triangle::new(ca, bc, c),
            Triangle::new(ab, bc, ca),
        ]);
    }
    out
}

#[test]
fn wide_build_is_identical_on_one_and_two_threads() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes/cgal-bunny00.obj");
    if !path.is_file() {
        eprintln!("skipping: {} not found", path.display());
        return;
    }
    let scene = bvhrender::scene::load(&path).expect("the bunny loads");
    let tris = subdivide(&scene.triangles());
    let build = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool")
            .install(|| WideBvh::new(&tris, &WideParams::fast_build()).expect("builds"))
    };
    let one = build(1);
    for threads in [2, 3] {
        let many = build(threads);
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
    }
}
