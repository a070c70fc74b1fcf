//! [`WideBvh::refit`]: new vertices and boxes for a compiled tree whose triangles moved.

use super::node::{leaf_blocks, TriBlock, WideNode, EMPTY_CHILD, LEAF_BIT, WIDTH};
use super::{Nodes, WideBvh, WideParams};
use crate::bvh::build::{BuildError, BuildParams};
use crate::bvh::refit::{check_finite, RefitError, SahGrowth};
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
    /// For trees of triangles only: a tree holding spheres or cones ([`WideBvh::new`] over
    /// shapes other than triangles) is refused with [`RefitError::UnsupportedPrimitive`].
    /// Fails, leaving the tree untouched, on a count mismatch or a non-finite vertex.
    ///
    /// ```
    /// use bvhrender::bvh::build::BuildParams;
    /// use bvhrender::bvh::wide::{WideBvh, WideParams};
    /// use bvhrender::geometry::{Ray, Triangle};
    /// use glam::Vec3;
    /// let tri = |z: f32| Triangle::new(Vec3::new(-1.0, -1.0, z), Vec3::new(1.0, -1.0, z), Vec3::new(0.0, 1.0, z));
    /// let mut tris: Vec<Triangle> = (0..50).map(|i| tri(i as f32)).collect();
    /// let params = WideParams::fast_build().with_build_params(BuildParams::new());
    /// let mut wide = WideBvh::new(&tris, &params).unwrap();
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
        match &mut self.nodes {
            Nodes::Four(nodes) => refit_nodes(nodes, &mut self.blocks, tris),
            Nodes::Eight(nodes) => refit_nodes(nodes, &mut self.blocks, tris),
        }
        // The arena copies the boxes and vertices just refitted.
        self.make_arena();
        Ok(())
    }

    /// The SAH growth of this (refitted) tree: its [`WideBvh::sah_cost`] against that of a
    /// tree built afresh over `tris` by [`WideBvh::new`] with `params` (the default builder, this
    /// tree's width).
    pub fn sah_growth(
        &self,
        tris: &[Triangle],
        params: &BuildParams,
    ) -> Result<SahGrowth, BuildError> {
        let fresh = WideParams::fast_build()
            .with_build_params(*params)
            .with_width(self.width());
        let fresh = WideBvh::new(tris, &fresh)?;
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

/// Every block's triangles anew from `tris`, in array order (the blocks stream through the
/// cache once, and the triangles `AHEAD` blocks on are prefetched, the gather being the refit's
/// cache misses), each block's box taken as it is written; then every slot's box, children
/// first: the compile places every node after its parent (`compile.rs`), so the reverse of the
/// array order has each child before its parent. A leaf slot's box is the union of its
/// blocks' boxes, a node slot's the union of the child's slots. Then the node's visiting
/// orders ([`set_order`]).
fn refit_nodes<const W: usize>(
    nodes: &mut [WideNode<W>],
    blocks: &mut [TriBlock],
    tris: &[Triangle],
) {
    const AHEAD: usize = 8;
    let mut boxes = Vec::with_capacity(blocks.len());
    for b in 0..blocks.len() {
        if let Some(ahead) = blocks.get(b + AHEAD) {
            ahead
                .prim
                .iter()
                .for_each(|&p| prefetch(tris.get(p as usize)));
        }
        boxes.push(refit_block(&mut blocks[b], tris));
    }
    for i in (0..nodes.len()).rev() {
        let child = nodes[i].child;
        let mut bounds = WideNode::<W>::EMPTY.bounds;
        for (k, &code) in child.iter().enumerate() {
            if code == EMPTY_CHILD {
                continue;
            }
            let (lo, hi) = if code & LEAF_BIT != 0 {
                boxes[leaf_blocks(code)].iter().fold(
                    ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]),
                    |(lo, hi), (l, h)| {
                        (
                            std::array::from_fn(|a| lesser(lo[a], l[a])),
                            std::array::from_fn(|a| greater(hi[a], h[a])),
                        )
                    },
                )
            } else {
                debug_assert!(code as usize > i, "a child follows its parent");
                node_box(&nodes[code as usize])
            };
            for axis in 0..3 {
                bounds[2 * axis][k] = lo[axis];
                bounds[2 * axis + 1][k] = hi[axis];
            }
        }
        nodes[i].bounds = bounds;
        set_order(&mut nodes[i]);
    }
}

/// Asks for the cache line holding the start of `t` (nothing where the platform has no hint).
#[inline(always)]
fn prefetch(t: Option<&Triangle>) {
    #[cfg(target_arch = "x86_64")]
    if let Some(t) = t {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: a prefetch is a hint: it reads nothing architecturally and cannot fault,
        // and the pointer is that of a live triangle anyway.
        unsafe { _mm_prefetch::<_MM_HINT_T0>((t as *const Triangle).cast::<i8>()) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = t;
}

/// The smaller of two finite values, as one `minps` (`f32::min` also handles NaN, which
/// `check_finite` has ruled out).
#[inline(always)]
fn lesser(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// The greater of two finite values (see [`lesser`]).
#[inline(always)]
fn greater(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// Copies a block's triangles anew from `tris` (padding lanes repeat lane 0, as built) and
/// returns the box of them all: per lane while the block is written, across the lanes at
/// the end.
fn refit_block(block: &mut TriBlock, tris: &[Triangle]) -> ([f32; 3], [f32; 3]) {
    for lane in 0..WIDTH {
        let t = &tris[block.prim[lane] as usize];
        for (vertex, p) in t.v.iter().enumerate() {
            for axis in 0..3 {
                block.v[vertex][axis][lane] = p[axis];
            }
        }
    }
    let mut lo = [[f32::INFINITY; WIDTH]; 3];
    let mut hi = [[f32::NEG_INFINITY; WIDTH]; 3];
    for vertex in &block.v {
        for axis in 0..3 {
            for lane in 0..WIDTH {
                lo[axis][lane] = lesser(lo[axis][lane], vertex[axis][lane]);
                hi[axis][lane] = greater(hi[axis][lane], vertex[axis][lane]);
            }
        }
    }
    let lo = std::array::from_fn(|a| lo[a].iter().copied().fold(f32::INFINITY, lesser));
    let hi = std::array::from_fn(|a| hi[a].iter().copied().fold(f32::NEG_INFINITY, greater));
    (lo, hi)
}

/// The union of a node's slots (an empty slot holds the empty box, so all count).
fn node_box<const W: usize>(n: &WideNode<W>) -> ([f32; 3], [f32; 3]) {
    let b = &n.bounds;
    let lo = std::array::from_fn(|a| b[2 * a].iter().copied().fold(f32::INFINITY, lesser));
    let hi = std::array::from_fn(|a| {
        b[2 * a + 1]
            .iter()
            .copied()
            .fold(f32::NEG_INFINITY, greater)
    });
    (lo, hi)
}

/// [`WideNode::order`] from the boxes, bit for bit what `WideNode::set_order` (the build's)
/// computes, without sorting: per octant, each slot's key `Σ_axis ±near corner` (the empty
/// box's `−∞`), and the slot's place is the number of slots whose key is greater (by
/// `total_cmp`) or equal with a lower index — the position a stable descending sort gives it.
/// Branch-free over the slots, so a refit no longer spends most of its time sorting.
fn set_order<const W: usize>(n: &mut WideNode<W>) {
    let bits = WideNode::<W>::ORDER_BITS;
    let b = &n.bounds;
    let empty: [bool; W] =
        std::array::from_fn(|k| !(b[0][k] <= b[1][k] && b[2][k] <= b[3][k] && b[4][k] <= b[5][k]));
    // `f32::total_cmp`'s order as that of `i32`s.
    let ordered = |x: f32| {
        let v = x.to_bits() as i32;
        v ^ (((v >> 31) as u32) >> 1) as i32
    };
    let mut order = [0u32; W];
    for q in 0..8u32 {
        let near = |a: usize, k: usize| {
            if q >> a & 1 == 0 {
                b[2 * a][k]
            } else {
                -b[2 * a + 1][k]
            }
        };
        let keys: [i32; W] = std::array::from_fn(|k| {
            let key = if empty[k] {
                f32::NEG_INFINITY
            } else {
                near(0, k) + near(1, k) + near(2, k)
            };
            ordered(key)
        });
        // Lanes over `k`, so that the comparisons vectorise.
        let mut place = [0u32; W];
        for (j, &kj) in keys.iter().enumerate() {
            for (k, p) in place.iter_mut().enumerate() {
                *p += u32::from((kj > keys[k]) | ((kj == keys[k]) & (j < k)));
            }
        }
        for (k, &p) in place.iter().enumerate() {
            order[p as usize] |= (k as u32) << (q * bits);
        }
    }
    n.order = order;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::volume::Aabb;

    /// Slot boxes drawn from a few values, so that keys tie, with some slots empty.
    fn node<const W: usize>(seed: u64) -> WideNode<W> {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 33) as u32
        };
        let mut n = WideNode::<W>::EMPTY;
        for k in 0..W {
            if next() % 4 == 0 {
                continue;
            }
            let v = |x: u32| [-1.5f32, -0.0, 0.0, 0.25, 1.0, 3.0][x as usize % 6];
            let lo = glam::Vec3::new(v(next()), v(next()), v(next()));
            let hi = lo + glam::Vec3::new(v(next()).abs(), v(next()).abs(), v(next()).abs());
            n.set(k, &Aabb::new(lo, hi), 1);
        }
        n
    }

    #[test]
    fn the_ranked_order_is_the_sorted_one() {
        for seed in 0..2000 {
            let mut a = node::<4>(seed);
            let mut b = a;
            a.set_order();
            set_order(&mut b);
            assert_eq!(a.order, b.order, "4-wide, seed {seed}");
            let mut a = node::<8>(seed);
            let mut b = a;
            a.set_order();
            set_order(&mut b);
            assert_eq!(a.order, b.order, "8-wide, seed {seed}");
        }
    }
}
