//! The packet loops of 8-wide trees, culling whole nodes: at each node one frustum test for
//! the packet ([`Frustum`], all eight children at once), then the per-lane slab test only
//! for the children that pass, sort keys from horizontal minima, and a fixed stack of one
//! word (code and lanes) plus a key per entry, popped against the lanes' closest hits.
//!
//! Only packets of rays that share their direction signs and start at `t_min ≥ 0` come here,
//! through trees that [`fits`]; `packet.rs` sends the others to the per-lane loops of
//! `closest.rs` and `any.rs` (or ray by ray).
//!
//! # Same answers as single rays
//!
//! The leaves are tested exactly as in `closest.rs`/`any.rs` (`leaf_closest`, `leaf_any`:
//! the single-ray triangle arithmetic with each lane's own range), and a lane reaches at
//! least every leaf its ray reaches alone: the frustum accepts every child any lane accepts
//! (`frustum.rs`), the per-lane test is the single-ray one, and a popped entry drops only
//! the lanes whose closest hit lies strictly before its key, a lower bound of their entries
//! into it. Visiting more leaves, or in another order, never changes a closest hit (the
//! minimum by `(t, primitive)` over the hits in range) nor an occlusion answer.

use std::arch::x86_64::*;
use std::mem::MaybeUninit;

use super::any::{leaf_any, ranges_of, retire, write_occluded};
use super::closest::{leaf_closest, Best};
use super::frustum::{hmax, hmin, Frustum};
use super::Packet;
use crate::bvh::traverse::Counter;
use crate::bvh::wide::batch::{PacketCounts, PACKET};
use crate::bvh::wide::node::{Node8, LEAF_BIT};
use crate::bvh::wide::simd::F8;
use crate::bvh::wide::traverse::Tree;
use crate::geometry::{Hit, Ray};

/// Entries of the fixed stack.
const STACK: usize = 256;

/// Whether a tree `depth` levels deep fits the fixed stack: the single-ray kernel's guard
/// (`ray8::fits`), a node pushing at most seven siblings, so a path of `depth` nodes holds
/// at most `7·depth` entries. Deeper trees take the per-lane loops.
#[inline(always)]
pub(super) fn fits(depth: usize) -> bool {
    7 * depth < STACK
}

/// Pending children: per entry a word of code and lanes, and the least entry distance of
/// those lanes. Uninitialised until pushed.
struct Stack {
    words: [MaybeUninit<u64>; STACK],
    keys: [MaybeUninit<f32>; STACK],
    len: usize,
}

impl Stack {
    /// The node step of both loops: the children of `node` the packet's `active` lanes hit,
    /// nearest key first; all but the nearest pushed, the nearest (its code and lanes)
    /// returned. `None` when no lane hits a child.
    ///
    /// # Safety
    /// AVX2.
    #[inline(always)]
    unsafe fn descend<C: Counter>(
        &mut self,
        f: &Frustum,
        p: &Packet<F8>,
        node: &Node8,
        bounds: (F8, f32),
        active: u32,
        counter: &mut C,
    ) -> Option<(u32, u32)> {
        // SAFETY: AVX2 forwarded.
        let (order, n) = unsafe { children(f, p, node, bounds, active, counter) };
        if n == 0 {
            return None;
        }
        for &(key, code, lanes) in order[1..n].iter().rev() {
            self.push(code, lanes, key);
        }
        Some((order[0].1, order[0].2))
    }

    #[inline(always)]
    fn new() -> Self {
        // SAFETY: arrays of `MaybeUninit` are valid uninitialised; only slots below `len`,
        // all written by a push, are read.
        unsafe {
            Stack {
                words: MaybeUninit::uninit().assume_init(),
                keys: MaybeUninit::uninit().assume_init(),
                len: 0,
            }
        }
    }

    #[inline(always)]
    fn push(&mut self, code: u32, lanes: u32, key: f32) {
        // `fits` bounds every path below STACK entries; this guards that invariant.
        assert!(self.len < STACK);
        self.words[self.len].write(u64::from(code) | u64::from(lanes) << 32);
        self.keys[self.len].write(key);
        self.len += 1;
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<(u32, u32, f32)> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        // SAFETY: slots below the old `len` were written by a push.
        let (w, k) = unsafe {
            (
                self.words[self.len].assume_init(),
                self.keys[self.len].assume_init(),
            )
        };
        Some((w as u32, (w >> 32) as u32, k))
    }
}

/// The least of `near` over the lanes in `mask` (`+∞` for none).
///
/// # Safety
/// The CPU must have AVX2.
#[inline(always)]
unsafe fn key_of(near: F8, mask: u32) -> f32 {
    // SAFETY: AVX2 forwarded.
    unsafe {
        let bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
        let on = _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(mask as i32), bits), bits);
        let x = _mm256_blendv_ps(
            _mm256_set1_ps(f32::INFINITY),
            near.raw(),
            _mm256_castsi256_ps(on),
        );
        hmin(x)
    }
}

/// The children of `node` the packet enters, as (key, code, lanes) nearest key first, and
/// how many. `t_max` holds the lanes' ranges, `reach` their greatest.
///
/// # Safety
/// The CPU must have AVX2.
#[inline(always)]
unsafe fn children<C: Counter>(
    f: &Frustum,
    p: &Packet<F8>,
    node: &Node8,
    (t_max, reach): (F8, f32),
    active: u32,
    counter: &mut C,
) -> ([(f32, u32, u32); 8], usize) {
    // SAFETY: AVX2 forwarded.
    let (mut m, fnear) = unsafe { f.test(node, _mm256_set1_ps(reach)) };
    if C::ENABLED {
        counter.add_bv_tests(u64::from(node.children()));
    }
    let fnear = F8::from_raw(fnear).to_array();
    let mut order = [(0.0f32, 0u32, 0u32); 8];
    let mut n = 0;
    let lanes = u64::from(active.count_ones());
    while m != 0 {
        let k = m.trailing_zeros() as usize;
        m &= m - 1;
        let code = node.child[k];
        let (mask, key) = if !f.shared_origin || code & LEAF_BIT != 0 {
            if C::ENABLED {
                counter.add_bv_tests(lanes);
            }
            let (mask, near) = p.test_child::<8, true>(node, k, t_max);
            let mask = mask & active;
            if mask == 0 {
                continue;
            }
            // SAFETY: AVX2 forwarded.
            (mask, unsafe { key_of(near, mask) })
        } else {
            (active, fnear[k])
        };
        if C::ENABLED {
            counter.add_bv_hits(u64::from(mask.count_ones()));
        }
        let mut j = n;
        while j > 0 && order[j - 1].0 > key {
            order[j] = order[j - 1];
            j -= 1;
        }
        order[j] = (key, code, mask);
        n += 1;
    }
    (order, n)
}

/// What a culled packet walk looks for, and what it keeps per lane: the closest hits
/// ([`Best`]) or the occluded lanes ([`Occlusion`]). The walk itself ([`walk`]) is the same.
pub(super) trait Goal {
    /// The answers' slice.
    type Out: ?Sized;

    /// The lanes' current range ends (`−∞` for a lane that needs nothing more).
    fn ends(&self) -> &[f32; PACKET];

    /// Tests the leaf `code` for the `active` lanes; whether the range ends changed.
    fn leaf<C: Counter>(
        &mut self,
        q: (&Tree<'_, 8>, u32, &Packet<F8>, &[Ray]),
        active: u32,
        t_max: F8,
        counter: &mut C,
        stats: &mut PacketCounts,
    ) -> bool;

    /// Of a popped entry's `lanes`, the ones still to visit it (`key`: their least entry).
    ///
    /// # Safety
    /// AVX2.
    unsafe fn keep(&self, lanes: u32, key: f32, t_max: F8, reach: f32) -> u32;

    /// Writes the answers.
    fn answer(&self, tree: &Tree<'_, 8>, out: &mut Self::Out);
}

impl Goal for Best {
    type Out = [Option<Hit>];

    #[inline(always)]
    fn ends(&self) -> &[f32; PACKET] {
        &self.t
    }

    #[inline(always)]
    fn leaf<C: Counter>(
        &mut self,
        (tree, code, p, rays): (&Tree<'_, 8>, u32, &Packet<F8>, &[Ray]),
        active: u32,
        _: F8,
        counter: &mut C,
        stats: &mut PacketCounts,
    ) -> bool {
        leaf_closest(tree, code, p, rays, active, self, counter, stats);
        true
    }

    /// Drops the lanes whose closest hit lies before the entry's key.
    #[inline(always)]
    unsafe fn keep(&self, lanes: u32, key: f32, t_max: F8, reach: f32) -> u32 {
        if key > reach {
            return 0;
        }
        // SAFETY: AVX2 forwarded.
        lanes & unsafe { F8::splat(key) }.le_mask(t_max)
    }

    #[inline(always)]
    fn answer(&self, tree: &Tree<'_, 8>, out: &mut [Option<Hit>]) {
        self.answers(tree, out);
    }
}

/// The any-hit walk's lanes: the ones still looking, the occluded ones, and their ranges.
pub(super) struct Occlusion {
    ranges: [f32; PACKET],
    alive: u32,
    occluded: u32,
}

impl Occlusion {
    /// Nothing occluded yet: every lane of the packet looking over its ray's range.
    pub(super) fn start(rays: &[Ray], p: &Packet<F8>) -> Self {
        Occlusion {
            ranges: ranges_of(rays),
            alive: p.lanes(),
            occluded: 0,
        }
    }
}

impl Goal for Occlusion {
    type Out = [bool];

    #[inline(always)]
    fn ends(&self) -> &[f32; PACKET] {
        &self.ranges
    }

    #[inline(always)]
    fn leaf<C: Counter>(
        &mut self,
        (tree, code, p, rays): (&Tree<'_, 8>, u32, &Packet<F8>, &[Ray]),
        active: u32,
        t_max: F8,
        counter: &mut C,
        stats: &mut PacketCounts,
    ) -> bool {
        let hit = leaf_any(tree, code, p, rays, active, t_max, counter, stats);
        if hit == 0 {
            return false;
        }
        self.occluded |= hit;
        self.alive &= !hit;
        retire(&mut self.ranges, hit);
        true
    }

    /// Drops the lanes already occluded.
    #[inline(always)]
    unsafe fn keep(&self, lanes: u32, _: f32, _: F8, _: f32) -> u32 {
        lanes & self.alive
    }

    #[inline(always)]
    fn answer(&self, _: &Tree<'_, 8>, out: &mut [bool]) {
        write_occluded(self.occluded, out);
    }
}

/// The culled walk of a packet (rays sharing their direction signs, `t_min ≥ 0`) through an
/// 8-wide tree that [`fits`], toward `goal` (the closest hits of `closest.rs`'s [`Best`], or
/// [`Occlusion`]; the caller writes its answers), in labelled phases: node test (the frustum,
/// then the lanes at leaf children), order (nearest key first), leaf, pop.
///
/// Any hit goes nearest first too, as the closest walk does: any hit will do, and a near one
/// is likelier to occlude (kept by the A/B in `docs/benchmarks-history-2.md`).
///
/// # Safety
/// AVX2.
#[inline(always)]
pub(super) unsafe fn walk<G: Goal, C: Counter>(
    tree: &Tree<'_, 8>,
    p: &Packet<F8>,
    rays: &[Ray],
    goal: &mut G,
    counter: &mut C,
    stats: &mut PacketCounts,
) {
    // SAFETY (here and below): AVX2 forwarded from the caller.
    let f = unsafe { Frustum::new(p) };
    let mut t_max = unsafe { F8::load(goal.ends()) };
    let mut reach = unsafe { hmax(t_max.raw()) };
    let mut cur = 0u32;
    let mut active = p.lanes();
    let mut stack = Stack::new();
    'traverse: loop {
        counter.node_visit();
        if cur & LEAF_BIT == 0 {
            // ---- node test and order ----
            let node = tree.node(cur);
            if let Some(next) =
                unsafe { stack.descend(&f, p, node, (t_max, reach), active, counter) }
            {
                (cur, active) = next;
                continue;
            }
        } else if goal.leaf((tree, cur, p, rays), active, t_max, counter, stats) {
            // ---- leaf: the ranges shrank ----
            t_max = unsafe { F8::load(goal.ends()) };
            reach = unsafe { hmax(t_max.raw()) };
            if reach == f32::NEG_INFINITY {
                break;
            }
        }
        // ---- pop ----
        loop {
            let Some((code, lanes, key)) = stack.pop() else {
                break 'traverse;
            };
            let a = unsafe { goal.keep(lanes, key, t_max, reach) };
            if a != 0 {
                (cur, active) = (code, a);
                break;
            }
        }
    }
}
