//! The one traversal of the compiled layout, written once for both node widths: `W` child
//! boxes per SIMD slab test, children visited nearest entry first, a leaf's 4-triangle blocks
//! tested `W / 4` at a time with the watertight test's own arithmetic, and a [`Counter`]
//! as a compile-time parameter ([`NoCount`](crate::bvh::traverse::NoCount) compiles it away).
//! The slab and triangle tests themselves are `kernel.rs`'s, shared with the packets.
//!
//! No closure touches a lane value here: a closure is a function of its own, without the
//! AVX2 feature, so the `target_feature` lane methods it calls stay out-of-line calls (a
//! profile of a closure-based version showed `F8::sub` and `F8::mul` as functions and ran
//! at a third of Embree's speed). Everything on lanes is an `inline(always)` function.
//!
//! The loops are `inline(always)` functions generic over the lanes ([`Lanes`]): the 4-wide
//! entry points instantiate them with SSE2 ([`F4`], the x86_64 baseline), the 8-wide ones
//! inside a function compiled with AVX2 enabled, with [`F8`] — reached only on a tree laid
//! out 8 wide, which is built only after `is_x86_feature_detected!("avx2")` said yes.
//!
//! # What the counters count
//!
//! The lecture's quantities, for nodes of `W` children: `bv_tests` (`n`) is the child boxes
//! tested — the occupied slots of every node whose slab test runs —, `bv_hits` (`m`) the
//! child boxes hit, `prim_tests` the triangle lanes tested (a leaf's distinct triangles, not
//! its padding lanes), `nodes_visited` the inner nodes tested plus the leaves reached.

use super::kernel::{slab_test, watertight, BlockPair, LaneHits, Shear, SlabRay};
use super::node::{leaf_blocks, TriBlock, WideNode, LEAF_BIT, MIXED_BIT};
use super::order::Order;
use super::shapes::{self, At, ClosestLaneSoFar, MixedLeaf, Shapes};
#[cfg(target_arch = "x86_64")]
use super::simd::F8;
use super::simd::{Lanes, F4};
use super::stack::StackSpace;
use crate::bvh::traverse::Counter;
use crate::geometry::{closer, Hit, Ray};

/// The tree as the traversal reads it: `W`-wide nodes (node 0 the root) and the leaf blocks
/// their leaf codes name. Every code in `nodes` is valid for these arrays: the compiler
/// (`compile.rs`) writes only valid ones, and nothing else makes a `Tree`.
#[derive(Clone, Copy)]
pub(crate) struct Tree<'a, const W: usize> {
    pub nodes: &'a [WideNode<W>],
    pub blocks: &'a [TriBlock],
    /// Sphere and cone blocks and the mixed leaves naming them (empty over triangles).
    pub shapes: &'a Shapes,
    /// Deepest node level (root = 1), for sizing the stack.
    pub depth: usize,
    /// Whether the leaves run Möller–Trumbore ([`LeafTest::Fast`](super::LeafTest::Fast))
    /// rather than the watertight test.
    pub fast: bool,
}

impl<const W: usize> Tree<'_, W> {
    /// The node a code names.
    #[inline(always)]
    pub(crate) fn node(&self, code: u32) -> &WideNode<W> {
        debug_assert!((code as usize) < self.nodes.len());
        // SAFETY: every inner-node code in the tree indexes `nodes` (see `Tree`).
        unsafe { self.nodes.get_unchecked(code as usize) }
    }

    /// The block at `index` of a leaf code's range.
    #[inline(always)]
    pub(crate) fn block(&self, index: usize) -> &TriBlock {
        debug_assert!(index < self.blocks.len());
        // SAFETY: every leaf code's blocks lie in `blocks` (see `Tree`).
        unsafe { self.blocks.get_unchecked(index) }
    }
}

/// What the box and triangle tests reuse of a ray: its slab-test values in every lane, and
/// where its octant's bits start in [`WideNode::order`].
struct RayData<L> {
    slab: SlabRay<L>,
    order_shift: u32,
}

impl<L> RayData<L> {
    /// # Safety
    /// The CPU must run `L` (see [`Lanes`]).
    #[inline(always)]
    unsafe fn new<const W: usize, const NONNEG_T_MIN: bool>(ray: &Ray) -> Self
    where
        L: Lanes<W>,
    {
        // SAFETY: forwarded from the caller.
        let slab = unsafe { SlabRay::splat::<W, NONNEG_T_MIN>(ray) };
        let [x, y, z] = slab.near_plane;
        let octant = x | y << 1 | z << 2;
        Self {
            slab,
            order_shift: octant as u32 * WideNode::<W>::ORDER_BITS,
        }
    }
}

/// The slab test of a node's `W` child boxes against `[t_min, t_max]` (the kernel's
/// [`slab_test`] with the boxes in the lanes), counted: the lanes hit and their widened
/// entries.
#[inline(always)]
fn intersect_node<const W: usize, L: Lanes<W>, C: Counter, const NONNEG_T_MIN: bool>(
    node: &WideNode<W>,
    r: &RayData<L>,
    t_max: L,
    counter: &mut C,
) -> (u32, L) {
    let (mask, near) = slab_test::<W, L, _, NONNEG_T_MIN>(node, &r.slab, t_max);
    if C::ENABLED {
        counter.add_bv_tests(u64::from(node.children()));
        counter.add_bv_hits(u64::from(mask.count_ones()));
    }
    (mask, near)
}

/// The watertight test of `W` triangle lanes (lanes 0–3 from `b0`, 4–7 from `b1` when 8
/// wide), the kernel's [`watertight`], counted; `lanes` masks the lanes that count.
#[inline(always)]
fn intersect_blocks<const W: usize, L: Lanes<W>, C: Counter>(
    (b0, b1, lanes): (&TriBlock, &TriBlock, u32),
    r: &RayData<L>,
    s: &Shear<L>,
    t_max: f32,
    counter: &mut C,
) -> Option<LaneHits<W>> {
    if C::ENABLED {
        counter.add_prim_tests(lanes_tested(b0, b1, lanes));
    }
    // SAFETY: `r` exists, so the CPU runs `L`.
    let t_max = unsafe { L::splat(t_max) };
    watertight(&BlockPair(b0, b1), &r.slab, s, t_max, lanes)
}

/// A leaf's triangle blocks, `L::BLOCKS` per test: the two blocks of each test, the lanes
/// that count and the index of the first block.
#[inline(always)]
fn block_tests<'a, const W: usize, L: Lanes<W>>(
    tree: &'a Tree<'_, W>,
    range: std::ops::Range<usize>,
) -> impl Iterator<Item = (&'a TriBlock, &'a TriBlock, u32, usize)> + 'a {
    let end = range.end;
    range.step_by(L::BLOCKS).map(move |bi| {
        let pair = L::BLOCKS == 2 && bi + 1 < end;
        let lanes = if pair || L::BLOCKS == 1 {
            (1u32 << W) - 1
        } else {
            0x0f
        };
        (tree.block(bi), tree.block(bi + pair as usize), lanes, bi)
    })
}

/// Distinct triangles among a test's lanes, for the counters.
#[inline(always)]
fn lanes_tested(b0: &TriBlock, b1: &TriBlock, lanes: u32) -> u64 {
    // A lone block 8 wide masks lanes 4–7 off (and names itself twice).
    (b0.len() + if lanes > 0x0f { b1.len() } else { 0 }) as u64
}

/// A leaf code's triangle blocks, and its mixed leaf (spheres and cones, and the range of
/// its triangle blocks) when it is one.
#[inline(always)]
fn leaf_parts<'a, const W: usize>(
    tree: &'a Tree<'_, W>,
    code: u32,
) -> (std::ops::Range<usize>, Option<&'a MixedLeaf>) {
    if code & MIXED_BIT == 0 {
        (leaf_blocks(code), None)
    } else {
        let leaf = tree.shapes.leaf(code);
        (leaf.tri_blocks(), Some(leaf))
    }
}

/// The ray's watertight frame, made the first time it reaches a leaf (most rays of a framed
/// view miss the scene's boxes altogether).
///
/// # Safety
/// The CPU must run `L`.
#[inline(always)]
unsafe fn shear_of<'s, const W: usize, L: Lanes<W>>(
    shear: &'s mut Option<Shear<L>>,
    ray: &Ray,
) -> &'s Shear<L> {
    if shear.is_none() {
        // SAFETY: forwarded from the caller.
        *shear = Some(unsafe { Shear::new::<W>(ray) });
    }
    match shear {
        Some(s) => s,
        None => unreachable!("made just above"),
    }
}

/// The closest hit of a valid ray.
///
/// # Safety
/// The CPU must run `L` (see [`Lanes`]).
#[inline(always)]
unsafe fn closest_hit<const W: usize, L: Order<W>, C: Counter, const NONNEG_T_MIN: bool>(
    tree: &Tree<'_, W>,
    ray: &Ray,
    counter: &mut C,
) -> Option<Hit> {
    let mut space = StackSpace::new();
    let mut stack = space.stack(W, tree.depth);
    // SAFETY: forwarded from the caller.
    let r = unsafe { RayData::<L>::new::<W, NONNEG_T_MIN>(ray) };
    let mut shear: Option<Shear<L>> = None;
    let mut best = ClosestLaneSoFar::none(ray.t_max);
    let mut cur = 0u32;
    'outer: loop {
        counter.node_visit();
        if cur & LEAF_BIT == 0 {
            let node = tree.node(cur);
            // SAFETY: forwarded from the caller.
            let t_max = unsafe { L::splat(best.t) };
            let (mask, near) = intersect_node::<W, L, C, NONNEG_T_MIN>(node, &r, t_max, counter);
            if mask != 0 {
                let rest = mask & (mask - 1);
                cur = if rest == 0 {
                    node.child[mask.trailing_zeros() as usize]
                } else if rest & (rest - 1) == 0 {
                    // Two children hit: the nearer entry first, the other pushed, without the
                    // octant-order permute and compress. Measured (session 6, Zen 3, closest
                    // hits, two alternations against the octant push): +8 % on samurai-close,
                    // +3 % on armadillo-back, +0.6 % on the framed bunny, as ratios to Embree
                    // in the same runs. Which child goes first never changes a hit.
                    let (i, j) = (
                        mask.trailing_zeros() as usize,
                        rest.trailing_zeros() as usize,
                    );
                    let n = near.to_array();
                    let (first, second) = if n[j] < n[i] { (j, i) } else { (i, j) };
                    stack.push(node.child[second], n[second]);
                    node.child[first]
                } else {
                    L::descend(node, mask, near, r.order_shift, &mut stack)
                };
                continue;
            }
        } else {
            // A mixed leaf's spheres and cones first, then the triangle blocks.
            let (tri_blocks, mixed) = leaf_parts(tree, cur);
            if let Some(leaf) = mixed {
                shapes::closest_in_leaf(tree.shapes, leaf, ray, &mut best, counter);
            }
            if tree.fast {
                fast_closest(tree, tri_blocks, ray, &mut best, counter);
            } else {
                // SAFETY: forwarded from the caller.
                let s = unsafe { shear_of::<W, L>(&mut shear, ray) };
                for (b0, b1, lanes, bi) in block_tests::<W, L>(tree, tri_blocks) {
                    let Some(h) = intersect_blocks((b0, b1, lanes), &r, s, best.t, counter) else {
                        continue;
                    };
                    take_closest(&h, (b0, b1, bi), ray, &mut best);
                }
            }
        }
        // Pop the nearest pending child that still starts before the best hit.
        loop {
            let Some((code, near)) = stack.pop() else {
                break 'outer;
            };
            if near <= best.t {
                cur = code;
                break;
            }
        }
    }
    hit_of(tree, ray, &best)
}

/// Whether a valid ray hits anything within its range.
///
/// # Safety
/// The CPU must run `L` (see [`Lanes`]).
#[inline(always)]
unsafe fn any_hit<const W: usize, L: Order<W>, C: Counter, const NONNEG_T_MIN: bool>(
    tree: &Tree<'_, W>,
    ray: &Ray,
    counter: &mut C,
) -> bool {
    let mut space = StackSpace::new();
    let mut stack = space.stack(W, tree.depth);
    // SAFETY: forwarded from the caller.
    let r = unsafe { RayData::<L>::new::<W, NONNEG_T_MIN>(ray) };
    // SAFETY: forwarded from the caller.
    let t_max = unsafe { L::splat(ray.t_max) };
    let mut shear: Option<Shear<L>> = None;
    let mut cur = 0u32;
    loop {
        counter.node_visit();
        if cur & LEAF_BIT == 0 {
            let node = tree.node(cur);
            let (mask, _) = intersect_node::<W, L, C, NONNEG_T_MIN>(node, &r, t_max, counter);
            if mask != 0 {
                // Any hit will do: no order, children in slot order (the sort was a fifth of
                // the shadow rays' time).
                cur = if mask & (mask - 1) == 0 {
                    node.child[mask.trailing_zeros() as usize]
                } else {
                    // SAFETY: forwarded from the caller.
                    unsafe { L::push_hits(node, mask, &mut stack) }
                };
                continue;
            }
        } else {
            let (tri_blocks, mixed) = leaf_parts(tree, cur);
            if let Some(leaf) = mixed {
                if shapes::any_in_leaf(tree.shapes, leaf, ray, counter) {
                    return true;
                }
            }
            if tree.fast {
                if fast_any(tree, tri_blocks, ray, counter) {
                    return true;
                }
            } else {
                // SAFETY: forwarded from the caller.
                let s = unsafe { shear_of::<W, L>(&mut shear, ray) };
                for (b0, b1, lanes, bi) in block_tests::<W, L>(tree, tri_blocks) {
                    let Some(h) = intersect_blocks((b0, b1, lanes), &r, s, ray.t_max, counter)
                    else {
                        continue;
                    };
                    if any_lane_hit(&h, (b0, b1, bi), ray) {
                        return true;
                    }
                }
            }
        }
        match stack.pop() {
            Some((code, _)) => cur = code,
            None => return false,
        }
    }
}

/// The hit `best` holds, if any, with its barycentrics and normal.
#[inline(always)]
pub(crate) fn hit_of<const W: usize>(
    tree: &Tree<'_, W>,
    ray: &Ray,
    best: &ClosestLaneSoFar,
) -> Option<Hit> {
    if best.prim == u32::MAX {
        return None;
    }
    let (u, v, normal) = shapes::finish(tree.shapes, tree.blocks, ray, best);
    Some(Hit {
        t: best.t,
        prim: best.prim,
        u,
        v,
        normal,
    })
}

/// The triangles behind the lanes of one leaf test: a pair of 4-triangle blocks (lanes 0–3
/// and 4–7, the first at block index `bi`) or one 8-triangle block of the arena. What the
/// single-ray loops need of a lane once the test has run.
pub(crate) trait LaneTriangles {
    /// The primitive index of `lane` and where its hit's normal comes from.
    fn prim_at(&self, lane: usize) -> (u32, At);
    /// The triangle of `lane`, for the scalar watertight test of a fallback lane.
    fn triangle(&self, lane: usize) -> crate::geometry::Triangle;
}

impl LaneTriangles for (&TriBlock, &TriBlock, usize) {
    #[inline(always)]
    fn prim_at(&self, lane: usize) -> (u32, At) {
        let (block, l) = if lane < 4 {
            (self.0, lane)
        } else {
            (self.1, lane - 4)
        };
        (block.prim[l], At::Tri((self.2 + lane / 4) as u32, l as u32))
    }

    #[inline(always)]
    fn triangle(&self, lane: usize) -> crate::geometry::Triangle {
        let (block, l) = if lane < 4 {
            (self.0, lane)
        } else {
            (self.1, lane - 4)
        };
        block.triangle(l)
    }
}

/// Takes the lanes a leaf test found into `best`: the hit lanes as they are, the fallback
/// lanes through the scalar watertight test itself (clipped to the best hit so far), each
/// kept if [`closer`]. Shared by every single-ray loop (`ray8/` too).
#[inline(always)]
pub(crate) fn take_closest<const N: usize>(
    h: &LaneHits<N>,
    lanes: impl LaneTriangles,
    ray: &Ray,
    best: &mut ClosestLaneSoFar,
) {
    let mut hits = h.hit | h.fallback;
    while hits != 0 {
        let lane = hits.trailing_zeros() as usize;
        hits &= hits - 1;
        let (prim, at) = lanes.prim_at(lane);
        let (t, u, v) = if h.fallback & (1 << lane) != 0 {
            let clipped = Ray {
                t_max: best.t,
                ..*ray
            };
            match lanes.triangle(lane).intersect_watertight(&clipped) {
                Some(p) => (p.t, p.u, p.v),
                None => continue,
            }
        } else {
            (h.t[lane], h.u[lane], h.v[lane])
        };
        if closer(t, prim, best.t, best.prim) {
            *best = ClosestLaneSoFar { t, prim, u, v, at };
        }
    }
}

/// Whether a leaf test hit anything: a hit lane, or one of its `fallback` lanes hit by the
/// scalar watertight test itself.
#[inline(always)]
pub(crate) fn any_lane_hit<const N: usize>(
    h: &LaneHits<N>,
    lanes: impl LaneTriangles,
    ray: &Ray,
) -> bool {
    if h.hit != 0 {
        return true;
    }
    let mut fallback = h.fallback;
    while fallback != 0 {
        let lane = fallback.trailing_zeros() as usize;
        fallback &= fallback - 1;
        if lanes.triangle(lane).intersect_watertight(ray).is_some() {
            return true;
        }
    }
    false
}

/// The closest hit among a fast tree's leaf blocks ([`LeafTest::Fast`](super::LeafTest::Fast))
/// on this general path (4 wide, rays with `t_min < 0`, trees too deep for `ray8.rs`'s
/// stack): [`Triangle::intersect_fast`](crate::geometry::Triangle::intersect_fast) lane by
/// lane, which the 8-wide fast test computes bit for bit.
#[inline(never)]
fn fast_closest<const W: usize, C: Counter>(
    tree: &Tree<'_, W>,
    blocks: std::ops::Range<usize>,
    ray: &Ray,
    best: &mut ClosestLaneSoFar,
    counter: &mut C,
) {
    for bi in blocks {
        let block = tree.block(bi);
        if C::ENABLED {
            counter.add_prim_tests(block.len() as u64);
        }
        for l in 0..block.len() {
            if let Some(p) = block.triangle(l).intersect_fast(ray) {
                if closer(p.t, block.prim[l], best.t, best.prim) {
                    let at = At::Tri(bi as u32, l as u32);
                    *best = ClosestLaneSoFar {
                        t: p.t,
                        prim: block.prim[l],
                        u: p.u,
                        v: p.v,
                        at,
                    };
                }
            }
        }
    }
}

/// Whether any of a fast tree's leaf blocks is hit, on the general path (as
/// [`fast_closest`]).
#[inline(never)]
fn fast_any<const W: usize, C: Counter>(
    tree: &Tree<'_, W>,
    blocks: std::ops::Range<usize>,
    ray: &Ray,
    counter: &mut C,
) -> bool {
    blocks.into_iter().any(|bi| {
        let block = tree.block(bi);
        if C::ENABLED {
            counter.add_prim_tests(block.len() as u64);
        }
        (0..block.len()).any(|l| block.triangle(l).intersect_fast(ray).is_some())
    })
}

/// A query of the traversal, for the entry points' one dispatch on `t_min ≥ 0` (which node
/// test runs is a compile-time choice): [`Closest`] or [`Any`]. The packets (`packet.rs`)
/// answer the same queries.
pub(crate) trait Query {
    /// One ray's answer.
    type Answer;

    /// The answer for a valid ray.
    ///
    /// # Safety
    /// The CPU must run `L` (see [`Lanes`]).
    unsafe fn ray<const W: usize, L: Order<W>, C: Counter, const NONNEG_T_MIN: bool>(
        tree: &Tree<'_, W>,
        ray: &Ray,
        counter: &mut C,
    ) -> Self::Answer;
}

/// The closest hit ([`closest_hit`]).
pub(crate) struct Closest;

/// Whether anything is hit ([`any_hit`]).
pub(crate) struct Any;

impl Query for Closest {
    type Answer = Option<Hit>;

    #[inline(always)]
    unsafe fn ray<const W: usize, L: Order<W>, C: Counter, const NONNEG_T_MIN: bool>(
        tree: &Tree<'_, W>,
        ray: &Ray,
        counter: &mut C,
    ) -> Option<Hit> {
        // SAFETY: forwarded from the caller.
        unsafe { closest_hit::<W, L, C, NONNEG_T_MIN>(tree, ray, counter) }
    }
}

impl Query for Any {
    type Answer = bool;

    #[inline(always)]
    unsafe fn ray<const W: usize, L: Order<W>, C: Counter, const NONNEG_T_MIN: bool>(
        tree: &Tree<'_, W>,
        ray: &Ray,
        counter: &mut C,
    ) -> bool {
        // SAFETY: forwarded from the caller.
        unsafe { any_hit::<W, L, C, NONNEG_T_MIN>(tree, ray, counter) }
    }
}

/// `Q` for a valid ray, with the node test its `t_min` calls for.
///
/// # Safety
/// The CPU must run `L`.
#[inline(always)]
unsafe fn query<const W: usize, L: Order<W>, Q: Query, C: Counter>(
    tree: &Tree<'_, W>,
    ray: &Ray,
    c: &mut C,
) -> Q::Answer {
    // SAFETY: forwarded from the caller.
    unsafe {
        if ray.t_min >= 0.0 {
            Q::ray::<W, L, C, true>(tree, ray, c)
        } else {
            Q::ray::<W, L, C, false>(tree, ray, c)
        }
    }
}

/// `Q` through a 4-wide tree (SSE2, the x86_64 baseline; plain arrays elsewhere).
pub(crate) fn query4<Q: Query, C: Counter>(tree: &Tree<'_, 4>, ray: &Ray, c: &mut C) -> Q::Answer {
    // SAFETY: `F4` runs on every CPU this compiles for.
    unsafe { query::<4, F4, Q, C>(tree, ray, c) }
}

/// `Q` through an 8-wide tree, compiled with AVX2.
///
/// # Safety
/// The CPU must have AVX2 and POPCNT ([`NodeWidth::eight_available`](super::NodeWidth::eight_available)).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
pub(crate) unsafe fn query8<Q: Query, C: Counter>(
    tree: &Tree<'_, 8>,
    ray: &Ray,
    c: &mut C,
) -> Q::Answer {
    // SAFETY: forwarded from the caller.
    unsafe { query::<8, F8, Q, C>(tree, ray, c) }
}

/// The closest hit through a 4-wide tree.
#[inline]
pub(crate) fn closest_hit4<C: Counter>(tree: &Tree<'_, 4>, ray: &Ray, c: &mut C) -> Option<Hit> {
    query4::<Closest, C>(tree, ray, c)
}

/// Any hit through a 4-wide tree.
#[inline]
pub(crate) fn any_hit4<C: Counter>(tree: &Tree<'_, 4>, ray: &Ray, c: &mut C) -> bool {
    query4::<Any, C>(tree, ray, c)
}

/// The closest hit through an 8-wide tree.
///
/// # Safety
/// As [`query8`].
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) unsafe fn closest_hit8<C: Counter>(
    tree: &Tree<'_, 8>,
    ray: &Ray,
    c: &mut C,
) -> Option<Hit> {
    // SAFETY: forwarded from the caller.
    unsafe { query8::<Closest, C>(tree, ray, c) }
}

/// Any hit through an 8-wide tree.
///
/// # Safety
/// As [`query8`].
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) unsafe fn any_hit8<C: Counter>(tree: &Tree<'_, 8>, ray: &Ray, c: &mut C) -> bool {
    // SAFETY: forwarded from the caller.
    unsafe { query8::<Any, C>(tree, ray, c) }
}
