//! Larger meshes from the shared ones; shared by `tests/wide_threads.rs` and the comparison
//! bench (`benches/compare/scenes.rs`, which includes this file by path).

use bvhrender::geometry::Triangle;

/// Each triangle split into four at its edge midpoints.
pub fn subdivide(tris: &[Triangle]) -> Vec<Triangle> {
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
