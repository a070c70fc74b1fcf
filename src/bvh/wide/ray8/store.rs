//! Where the 8-wide single rays read a tree from: the [`Arena8`] of a tree of triangles
//! (nodes and 8-lane leaf blocks in one array, each node's leaves after it), or, for a tree
//! with spheres and cones, the tree's own nodes and 4-triangle blocks. The queries in
//! `mod.rs` are written once over [`Store`]; each store is their node fetch and their
//! primitive intersector.

use super::super::kernel::LaneHits;
use super::super::node::{Node8, TriBlock};
use super::super::shapes::{self, At, ClosestLaneSoFar as Best};
use super::super::traverse::{fallback_hits, hit_of, take_closest, Tree};
use super::arena::{Arena8, Tri8};
use super::leaf::{block_pairs, lanes_tested, leaf_parts, leaf_test, Edges, Frame};
use super::SlabRay;
use crate::bvh::traverse::Counter;
use crate::geometry::{closer, Hit, Ray};

/// A tree as the 8-wide queries read it.
pub(super) trait Store {
    /// The node an inner-node code names.
    fn node(&self, code: u32) -> &Node8;

    /// Tests the leaf `code` names against `ray`, keeping the closest hit in `best`.
    ///
    /// # Safety
    /// AVX2, as for every function here.
    unsafe fn closest_in_leaf<const FAST: bool, C: Counter>(
        &self,
        code: u32,
        query: (&Ray, &SlabRay, &Frame),
        best: &mut Best,
        counter: &mut C,
    );

    /// Whether anything in the leaf `code` names is hit within the ray's range.
    ///
    /// # Safety
    /// AVX2.
    unsafe fn any_in_leaf<const FAST: bool, C: Counter>(
        &self,
        code: u32,
        query: (&Ray, &SlabRay, &Frame),
        counter: &mut C,
    ) -> bool;

    /// The hit `best` describes, if any.
    fn finish(&self, ray: &Ray, best: &Best) -> Option<Hit>;
}

impl Store for Arena8 {
    #[inline(always)]
    fn node(&self, code: u32) -> &Node8 {
        Arena8::node(self, code)
    }

    #[inline(always)]
    unsafe fn closest_in_leaf<const FAST: bool, C: Counter>(
        &self,
        code: u32,
        (ray, r, f): (&Ray, &SlabRay, &Frame),
        best: &mut Best,
        counter: &mut C,
    ) {
        let (first, blocks) = self.leaf(code);
        for (j, block) in blocks.iter().enumerate() {
            if C::ENABLED {
                counter.add_prim_tests(block.len() as u64);
            }
            // SAFETY: AVX2 forwarded.
            let Some(h) = (unsafe { arena_leaf_test::<FAST>(block, r, f, (ray.t_max, best.t)) })
            else {
                continue;
            };
            take_closest8(&h, block, Tri8::line(first, j), ray, best);
        }
    }

    #[inline(always)]
    unsafe fn any_in_leaf<const FAST: bool, C: Counter>(
        &self,
        code: u32,
        (ray, r, f): (&Ray, &SlabRay, &Frame),
        counter: &mut C,
    ) -> bool {
        for block in self.leaf(code).1 {
            if C::ENABLED {
                counter.add_prim_tests(block.len() as u64);
            }
            // SAFETY: AVX2 forwarded.
            let Some(h) = (unsafe { arena_leaf_test::<FAST>(block, r, f, (ray.t_max, ray.t_max)) })
            else {
                continue;
            };
            if h.hit != 0 {
                return true;
            }
            let mut fallback = h.fallback;
            while fallback != 0 {
                let lane = fallback.trailing_zeros() as usize;
                fallback &= fallback - 1;
                if block.triangle(lane).intersect_watertight(ray).is_some() {
                    return true;
                }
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

/// Takes the lanes a leaf test of the arena's block `index` found into `best`, as
/// `traverse::take_closest` does for a pair of 4-triangle blocks: hit lanes as they are,
/// fallback lanes through the scalar watertight test (clipped to the best hit so far).
#[inline(always)]
fn take_closest8(h: &LaneHits<8>, block: &Tri8, index: u32, ray: &Ray, best: &mut Best) {
    let mut hits = h.hit | h.fallback;
    while hits != 0 {
        let lane = hits.trailing_zeros() as usize;
        hits &= hits - 1;
        let prim = block.prim[lane];
        let (t, u, v) = if h.fallback & (1 << lane) != 0 {
            let clipped = Ray {
                t_max: best.t,
                ..*ray
            };
            match block.triangle(lane).intersect_watertight(&clipped) {
                Some(p) => (p.t, p.u, p.v),
                None => continue,
            }
        } else {
            (h.t[lane], h.u[lane], h.v[lane])
        };
        if closer(t, prim, best.t, best.prim) {
            let at = At::Tri(index, lane as u32);
            *best = Best { t, prim, u, v, at };
        }
    }
}

impl Store for Tree<'_, 8> {
    #[inline(always)]
    fn node(&self, code: u32) -> &Node8 {
        Tree::node(self, code)
    }

    #[inline(always)]
    unsafe fn closest_in_leaf<const FAST: bool, C: Counter>(
        &self,
        code: u32,
        (ray, r, f): (&Ray, &SlabRay, &Frame),
        best: &mut Best,
        counter: &mut C,
    ) {
        let (tri_blocks, mixed) = leaf_parts(self, code);
        if let Some(leaf) = mixed {
            shapes::closest_in_leaf(self.shapes, leaf, ray, best, counter);
        }
        for (b0, b1, lanes, bi) in block_pairs(self, tri_blocks) {
            if C::ENABLED {
                counter.add_prim_tests(lanes_tested(b0, b1, lanes));
            }
            let pair: (&TriBlock, &TriBlock) = (b0, b1);
            // SAFETY: AVX2 forwarded.
            let Some(h) =
                (unsafe { leaf_test::<FAST, _>((&pair, lanes), r, f, (ray.t_max, best.t)) })
            else {
                continue;
            };
            take_closest(&h, (b0, b1, bi), ray, best);
        }
    }

    #[inline(always)]
    unsafe fn any_in_leaf<const FAST: bool, C: Counter>(
        &self,
        code: u32,
        (ray, r, f): (&Ray, &SlabRay, &Frame),
        counter: &mut C,
    ) -> bool {
        let (tri_blocks, mixed) = leaf_parts(self, code);
        if let Some(leaf) = mixed {
            if shapes::any_in_leaf(self.shapes, leaf, ray, counter) {
                return true;
            }
        }
        for (b0, b1, lanes, _) in block_pairs(self, tri_blocks) {
            if C::ENABLED {
                counter.add_prim_tests(lanes_tested(b0, b1, lanes));
            }
            let pair: (&TriBlock, &TriBlock) = (b0, b1);
            // SAFETY: AVX2 forwarded.
            let Some(h) =
                (unsafe { leaf_test::<FAST, _>((&pair, lanes), r, f, (ray.t_max, ray.t_max)) })
            else {
                continue;
            };
            if h.hit != 0 || fallback_hits(h.fallback, (b0, b1), ray) {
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
