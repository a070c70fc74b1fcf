//! [`WideBvh::refit`]: new vertices and boxes for a compiled tree whose triangles moved.

use super::node::{leaf_blocks, TriBlock, WideNode, EMPTY_CHILD, LEAF_BIT, WIDTH};
use super::{Nodes, WideBvh};
use crate::bvh::build::{BuildError, BuildParams};
use crate::bvh::refit::{check_finite, RefitError, SahGrowth};
use crate::bvh::volume::Aabb;
use crate::geometry::Triangle;

impl WideBvh {
    /// Recomputes the tree after its triangles moved: `tris` must be the triangles it was
    /// built over, same count and same order, at their new places. The leaf blocks' copies of
    /// the vertices are replaced and every child box is recomputed bottom-up (a leaf's as the
    /// union of its triangles' bounds, as the compile makes it, a node's as the union of its
    /// children's), then each node's visiting order; O(n), the topology kept. Answers after a
    /// refit are those of a fresh build over the moved triangles, bit for bit (the traversal's
    /// answers do not depend on the topology, only on every box enclosing what is below it).
    ///
    /// For trees of triangles only: a tree holding spheres or cones ([`WideBvh::from_shapes`]
    /// with other shapes than triangles) is refused with [`RefitError::UnsupportedPrimitive`].
    /// Fails, leaving the tree untouched, on a count mismatch or a non-finite vertex.
    ///
    /// ```
    /// use bvhrender::bvh::{build::BuildParams, wide::WideBvh};
    /// use bvhrender::geometry::{Ray, Triangle};
    /// use glam::Vec3;
    /// let tri = |z: f32| Triangle::new(Vec3::new(-1.0, -1.0, z), Vec3::new(1.0, -1.0, z), Vec3::new(0.0, 1.0, z));
    /// let mut tris: Vec<Triangle> = (0..50).map(|i| tri(i as f32)).collect();
    /// let mut wide = WideBvh::build(&tris, &BuildParams::new()).unwrap();
    /// tris[0] = tri(100.0);
    /// wide.refit(&tris).unwrap();
    /// assert_eq!(wide.closest_hit(&Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z)).unwrap().prim, 1);
    /// assert!(wide.refit(&tris[..3]).is_err());
    /// ```
    pub fn refit(&mut self, tris: &[Triangle]) -> Result<(), RefitError> {
        if !self.triangles_only() {
            return Err(RefitError::UnsupportedPrimitive {
                what: "spheres or cones",
            });
        }
        if tris.len() != self.prims {
            return Err(RefitError::CountMismatch {
                expected: self.prims,
                got: tris.len(),
            });
        }
        check_finite(tris)?;
        for block in &mut self.blocks {
            refit_block(block, tris);
        }
        match &mut self.nodes {
            Nodes::Four(nodes) => refit_nodes(nodes, &self.blocks),
            Nodes::Eight(nodes) => refit_nodes(nodes, &self.blocks),
        }
        Ok(())
    }

    /// The SAH growth of this (refitted) tree: its [`WideBvh::sah_cost`] against that of a
    /// tree built afresh over `tris` by [`WideBvh::build`] with `params`.
    pub fn sah_growth(
        &self,
        tris: &[Triangle],
        params: &BuildParams,
    ) -> Result<SahGrowth, BuildError> {
        let fresh = WideBvh::build_as(tris, params, Default::default(), self.width())?;
        Ok(SahGrowth {
            refitted: self.sah_cost(params),
            fresh: fresh.sah_cost(params),
        })
    }

    /// True when every leaf holds triangle blocks only (no sphere or cone: no mixed leaf).
    pub fn triangles_only(&self) -> bool {
        self.shapes.leaves.is_empty()
    }

    /// The node width this tree was compiled to, as a request that gives it again.
    fn width(&self) -> super::NodeWidth {
        match self.nodes {
            Nodes::Four(_) => super::NodeWidth::Four,
            Nodes::Eight(_) => super::NodeWidth::Eight,
        }
    }
}

/// Copies the block's triangles anew from `tris` (padding lanes repeat lane 0, as built).
fn refit_block(block: &mut TriBlock, tris: &[Triangle]) {
    for lane in 0..WIDTH {
        let t = &tris[block.prim[lane] as usize];
        for (vertex, p) in t.v.iter().enumerate() {
            for axis in 0..3 {
                block.v[vertex][axis][lane] = p[axis];
            }
        }
    }
}

/// The box of a block's triangles (padding lanes repeat a real one, so all lanes count).
fn block_box(block: &TriBlock) -> Aabb {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for vertex in &block.v {
        for axis in 0..3 {
            for &x in &vertex[axis] {
                lo[axis] = lo[axis].min(x);
                hi[axis] = hi[axis].max(x);
            }
        }
    }
    Aabb::new(lo.into(), hi.into())
}

/// Every child box anew, children first: the compile places every node after its parent
/// (`build.rs`), so the reverse of the array order has each child before its parent.
fn refit_nodes<const W: usize>(nodes: &mut [WideNode<W>], blocks: &[TriBlock]) {
    for i in (0..nodes.len()).rev() {
        for k in 0..W {
            let code = nodes[i].child[k];
            if code == EMPTY_CHILD {
                continue;
            }
            let bv = if code & LEAF_BIT != 0 {
                leaf_blocks(code).fold(Aabb::EMPTY, |b, j| b.union(block_box(&blocks[j])))
            } else {
                debug_assert!(code as usize > i, "a child follows its parent");
                let child = &nodes[code as usize];
                (0..W).fold(Aabb::EMPTY, |b, s| b.union(child.child_box(s)))
            };
            nodes[i].set(k, &bv, code);
        }
        nodes[i].set_order();
    }
}
