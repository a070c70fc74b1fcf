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

use super::any::leaf_any;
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

/// Whether the inner children that pass the frustum get the per-lane test too. Off: only
/// leaf children do (as Embree's coherent path tests rays at leaves only), and an inner
/// child inherits the packet's active lanes, keyed by the frustum's entry — a lower bound of
/// every lane's, so the pop still drops the lanes already closer. Off traced faster in the
/// interleaved A/B of `docs/benchmarks.md` (issue #25, session 9).
const LANES_AT_INNER: bool = false;

/// Pending children: per entry a word of code and lanes, and the least entry distance of
/// those lanes. Uninitialised until pushed.
struct Stack {
    words: [MaybeUninit<u64>; STACK],
    keys: [MaybeUninit<f32>; STACK],
    len: usize,
}

impl Stack {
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
        let (mask, key) = if LANES_AT_INNER || code & LEAF_BIT != 0 {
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

/// The closest hits of a packet (rays sharing their direction signs, `t_min ≥ 0`) through
/// an 8-wide tree that [`fits`], into `out`.
///
/// # Safety
/// The CPU must have AVX2.
#[inline(always)]
pub(super) unsafe fn closest<C: Counter>(
    tree: &Tree<'_, 8>,
    p: &Packet<F8>,
    rays: &[Ray],
    out: &mut [Option<Hit>],
    counter: &mut C,
    stats: &mut PacketCounts,
) {
    // SAFETY (here and below): AVX2 forwarded from the caller.
    let f = unsafe { Frustum::new(p) };
    let mut best = Best::start(rays);
    let mut t_max = unsafe { F8::load(&best.t) };
    let mut reach = unsafe { hmax(t_max.raw()) };
    let mut stack = Stack::new();
    let mut cur = 0u32;
    let mut active = p.lanes();
    'traverse: loop {
        counter.node_visit();
        if cur & LEAF_BIT == 0 {
            let node = tree.node(cur);
            let (order, n) = unsafe { children(&f, p, node, (t_max, reach), active, counter) };
            if n > 0 {
                for &(key, code, lanes) in order[1..n].iter().rev() {
                    stack.push(code, lanes, key);
                }
                (cur, active) = (order[0].1, order[0].2);
                continue;
            }
        } else {
            let before = reach;
            leaf_closest(tree, cur, p, rays, active, &mut best, counter, stats);
            t_max = unsafe { F8::load(&best.t) };
            reach = unsafe { hmax(t_max.raw()) };
            debug_assert!(reach <= before);
        }
        // ---- pop: drop the lanes whose closest hit lies before the entry's key ----
        loop {
            let Some((code, lanes, key)) = stack.pop() else {
                break 'traverse;
            };
            if key > reach {
                continue;
            }
            let a = lanes & unsafe { F8::splat(key) }.le_mask(t_max);
            if a != 0 {
                (cur, active) = (code, a);
                break;
            }
        }
    }
    best.answers(tree, out);
}

/// Whether each ray of a packet (rays sharing their direction signs, `t_min ≥ 0`) hits
/// anything in its range, through an 8-wide tree that [`fits`], into `out`.
///
/// # Safety
/// The CPU must have AVX2.
#[inline(always)]
pub(super) unsafe fn any<C: Counter>(
    tree: &Tree<'_, 8>,
    p: &Packet<F8>,
    rays: &[Ray],
    out: &mut [bool],
    counter: &mut C,
    stats: &mut PacketCounts,
) {
    // SAFETY (here and below): AVX2 forwarded from the caller.
    let f = unsafe { Frustum::new(p) };
    let mut ranges = [f32::NEG_INFINITY; PACKET];
    for (lane, r) in rays.iter().enumerate() {
        ranges[lane] = r.t_max;
    }
    let mut t_max = unsafe { F8::load(&ranges) };
    let mut reach = unsafe { hmax(t_max.raw()) };
    let mut alive = p.lanes();
    let mut occluded = 0u32;
    let mut stack = Stack::new();
    let mut cur = 0u32;
    let mut active = alive;
    'traverse: loop {
        counter.node_visit();
        if cur & LEAF_BIT == 0 {
            let node = tree.node(cur);
            // Nearest first, as the closest loop goes: any hit will do, and a near one is
            // likelier to occlude. The keys are not read.
            let (order, n) = unsafe { children(&f, p, node, (t_max, reach), active, counter) };
            if n > 0 {
                for &(key, code, lanes) in order[1..n].iter().rev() {
                    stack.push(code, lanes, key);
                }
                (cur, active) = (order[0].1, order[0].2);
                continue;
            }
        } else {
            let hit = leaf_any(tree, cur, p, rays, active, t_max, counter, stats);
            if hit != 0 {
                occluded |= hit;
                alive &= !hit;
                if alive == 0 {
                    break;
                }
                for (lane, t) in ranges.iter_mut().enumerate() {
                    if hit & (1 << lane) != 0 {
                        *t = f32::NEG_INFINITY;
                    }
                }
                t_max = unsafe { F8::load(&ranges) };
                reach = unsafe { hmax(t_max.raw()) };
            }
        }
        loop {
            let Some((code, lanes, _)) = stack.pop() else {
                break 'traverse;
            };
            let a = lanes & alive;
            if a != 0 {
                (cur, active) = (code, a);
                break;
            }
        }
    }
    for (lane, o) in out.iter_mut().enumerate() {
        *o = occluded & (1 << lane) != 0;
    }
}
