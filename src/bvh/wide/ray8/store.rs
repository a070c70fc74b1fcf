//! Where the 8-wide single rays read a tree from: the [`Arena8`] of a tree of triangles
//! (nodes and 8-lane leaf blocks in one array, each node's leaves after it), or, for a tree
//! with spheres and cones, the tree's own nodes and 4-triangle blocks. The queries in
//! `mod.rs` are written once over [`Store`]; each store is their node fetch and their
//! primitive intersector.

use super::super::kernel::LaneHits;
use super::super::node::{Node8, TriBlock};
use super::super::shapes::{self, At, ClosestLaneSoFar as Best};
use super::super::traverse::{any_lane_hit, hit_of, take_closest, LaneTriangles, Tree};
use super::arena::{Arena8, Tri8};
use super::leaf::{block_pairs, lanes_tested, leaf_parts, leaf_test, Edges, Frame};
use super::SlabRay;
use crate::bvh::traverse::Counter;
use crate::geometry::{Hit, Ray, Triangle};

/// What a leaf test is given: the leaf, the ray in its three forms, the closest hit so far (for an
/// any-hit query it stays at the ray's `t_max`) and the counters.
pub(super) struct LeafQuery<'a, C> {
    /// The leaf's code.
    pub code: u32,
    pub ray: &'a Ray,
    pub slab: &'a SlabRay,
    pub frame: &'a Frame,
    pub best: &'a mut Best,
    pub counter: &'a mut C,
}

/// A tree as the 8-wide queries read it.
pub(super) trait Store {
    /// The node an inner-node code names.
    fn node(&self, code: u32) -> &Node8;

    /// Tests the leaf `q.code` names: with `ANY`, whether anything in it is hit within the
    /// ray's range; without, keeps the closest hit in `q.best` (and returns `false`).
    ///
    /// # Safety
    /// AVX2, as for every function here.
    unsafe fn leaf<const FAST: bool, const ANY: bool, C>(&self, q: LeafQuery<'_, C>) -> bool
    where
        C: Counter;

    /// The hit `best` describes, if any.
    fn finish(&self, ray: &Ray, best: &Best) -> Option<Hit>;
}

impl Store for Arena8 {
    #[inline(always)]
    fn node(&self, code: u32) -> &Node8 {
        Arena8::node(self, code)
    }

    #[inline(always)]
    unsafe fn leaf<const FAST: bool, const ANY: bool, C>(&self, q: LeafQuery<'_, C>) -> bool
    where
        C: Counter,
    {
        let (first, blocks) = self.leaf(q.code);
        for (j, block) in blocks.iter().enumerate() {
            if C::ENABLED {
                q.counter.add_prim_tests(block.len() as u64);
            }
            let t = (q.ray.t_max, q.best.t);
            // SAFETY: AVX2 forwarded.
            let Some(h) = (unsafe { arena_leaf_test::<FAST>(block, q.slab, q.frame, t) }) else {
                continue;
            };
            let lanes = (block, Tri8::line(first, j));
            if !ANY {
                take_closest(&h, lanes, q.ray, q.best);
            } else if any_lane_hit(&h, lanes, q.ray) {
                return true;
            }
        }
        false
    }

    #[inline(always)]
    fn finish(&self, _: &Ray, best: &Best) -> Option<Hit> {
        if best.prim == u32::MAX {
            return None;
        }
        let At::Tri(block, lane) = best.at else {
            unreachable!("an arena holds triangles only")
        };
        let normal = self.block(block).scaled_normal(lane as usize, self.edges);
        Some(Hit {
            t: best.t,
            prim: best.prim,
            u: best.u,
            v: best.v,
            normal: normal.normalize_or_zero(),
        })
    }
}

/// The leaf test of an arena's block: Möller–Trumbore on its edges in a fast tree's arena
/// (which holds edges exactly when the tree's leaves run it), else the watertight test.
///
/// # Safety
/// AVX2.
#[inline(always)]
unsafe fn arena_leaf_test<const FAST: bool>(
    block: &Tri8,
    r: &SlabRay,
    f: &Frame,
    t: (f32, f32),
) -> Option<LaneHits<8>> {
    // SAFETY: AVX2 forwarded.
    unsafe {
        if FAST {
            leaf_test::<true, _>((&Edges(block), 0xff), r, f, t)
        } else {
            leaf_test::<false, _>((&block, 0xff), r, f, t)
        }
    }
}

/// An arena block's lanes, with the block's line (the `At` of its hits).
impl LaneTriangles for (&Tri8, u32) {
    #[inline(always)]
    fn prim_at(&self, lane: usize) -> (u32, At) {
        (self.0.prim[lane], At::Tri(self.1, lane as u32))
    }

    #[inline(always)]
    fn triangle(&self, lane: usize) -> Triangle {
        self.0.triangle(lane)
    }
}

impl Store for Tree<'_, 8> {
    #[inline(always)]
    fn node(&self, code: u32) -> &Node8 {
        Tree::node(self, code)
    }

    #[inline(always)]
    unsafe fn leaf<const FAST: bool, const ANY: bool, C>(&self, q: LeafQuery<'_, C>) -> bool
    where
        C: Counter,
    {
        let (tri_blocks, mixed) = leaf_parts(self, q.code);
        if let Some(leaf) = mixed {
            if !ANY {
                shapes::closest_in_leaf(self.shapes, leaf, q.ray, q.best, q.counter);
            } else if shapes::any_in_leaf(self.shapes, leaf, q.ray, q.counter) {
                return true;
            }
        }
        for (b0, b1, lanes, bi) in block_pairs(self, tri_blocks) {
            if C::ENABLED {
                q.counter.add_prim_tests(lanes_tested(b0, b1, lanes));
            }
            let pair: (&TriBlock, &TriBlock) = (b0, b1);
            let t = (q.ray.t_max, q.best.t);
            // SAFETY: AVX2 forwarded.
            let Some(h) = (unsafe { leaf_test::<FAST, _>((&pair, lanes), q.slab, q.frame, t) })
            else {
                continue;
            };
            if !ANY {
                take_closest(&h, (b0, b1, bi), q.ray, q.best);
            } else if any_lane_hit(&h, (b0, b1, bi), q.ray) {
                return true;
            }
        }
        false
    }

    #[inline(always)]
    fn finish(&self, ray: &Ray, best: &Best) -> Option<Hit> {
        hit_of(self, ray, best)
    }
}
