//! The occlusion loop of a packet: children in slot order, a lane retired as soon as it is
//! found occluded, the packet done when every lane is.

use super::cull::{walk, Goal, Occlusion};
use super::{load, Packet, PacketQuery};
use crate::bvh::traverse::Counter;
use crate::bvh::wide::batch::{PacketCounts, PACKET};
use crate::bvh::wide::node::{leaf_blocks, EMPTY_CHILD, LEAF_BIT};
use crate::bvh::wide::simd::{Lanes, F8};
use crate::bvh::wide::traverse::{Any, Tree};
use crate::geometry::Ray;

/// The leaf `code` for the `alive` lanes of an occlusion packet: the lanes found occluded.
/// The one place a packet tests a leaf for occlusion: another block kind would be
/// dispatched here.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn leaf_any<const W: usize, L: Lanes<PACKET>, C: Counter>(
    tree: &Tree<'_, W>,
    code: u32,
    p: &Packet<L>,
    rays: &[Ray],
    mut alive: u32,
    t_max: L,
    counter: &mut C,
    stats: &mut PacketCounts,
) -> u32 {
    let start = alive;
    for bi in leaf_blocks(code) {
        let block = tree.block(bi);
        let len = block.len();
        let lanes = u64::from(alive.count_ones());
        counter.add_prim_tests(len as u64 * lanes);
        stats.leaf_lane_slots += (len * PACKET) as u64;
        stats.leaf_lanes_active += lanes * len as u64;
        for j in 0..len {
            let Some(h) = p.test_triangle(block, j, t_max, alive) else {
                continue;
            };
            alive &= !h.hit;
            let mut fb = h.fallback & alive;
            while fb != 0 {
                let lane = fb.trailing_zeros() as usize;
                fb &= fb - 1;
                if block
                    .triangle(j)
                    .intersect_watertight(&rays[lane])
                    .is_some()
                {
                    alive &= !(1 << lane);
                }
            }
            if alive == 0 {
                return start;
            }
        }
    }
    start & !alive
}

impl PacketQuery for Any {
    /// A child's code and the lanes that hit it.
    type Pending = (u32, u32);

    #[inline(always)]
    fn packet<const W: usize, L: Lanes<PACKET>, C: Counter, const NONNEG_T_MIN: bool>(
        tree: &Tree<'_, W>,
        p: &Packet<L>,
        rays: &[Ray],
        out: &mut [bool],
        stack: &mut Vec<(u32, u32)>,
        counter: &mut C,
        stats: &mut PacketCounts,
    ) {
        let mut t_max = ranges_of(rays);
        let mut alive = p.lanes();
        let mut occluded = 0u32;
        stack.clear();
        let mut cur = (0u32, alive);
        // SAFETY (the loads): a `Packet` exists, so the CPU runs `L`.
        let mut t_max_v = unsafe { load::<L>(&t_max) };
        loop {
            let active = cur.1 & alive;
            if active != 0 {
                counter.node_visit();
                if cur.0 & LEAF_BIT == 0 {
                    let node = tree.node(cur.0);
                    let lanes = u64::from(active.count_ones());
                    let mut first = None;
                    for k in 0..W {
                        if node.child[k] == EMPTY_CHILD {
                            continue;
                        }
                        counter.add_bv_tests(lanes);
                        let (mask, _) = p.test_child::<W, NONNEG_T_MIN>(node, k, t_max_v);
                        let mask = mask & active;
                        if mask == 0 {
                            continue;
                        }
                        counter.add_bv_hits(u64::from(mask.count_ones()));
                        match first {
                            None => first = Some((node.child[k], mask)),
                            Some(_) => stack.push((node.child[k], mask)),
                        }
                    }
                    if let Some(f) = first {
                        cur = f;
                        continue;
                    }
                } else {
                    let hit = leaf_any(tree, cur.0, p, rays, active, t_max_v, counter, stats);
                    if hit != 0 {
                        occluded |= hit;
                        alive &= !hit;
                        if alive == 0 {
                            break;
                        }
                        retire(&mut t_max, hit);
                        t_max_v = unsafe { load::<L>(&t_max) };
                    }
                }
            }
            match stack.pop() {
                Some(next) => cur = next,
                None => break,
            }
        }
        write_occluded(occluded, out);
    }

    #[inline(always)]
    unsafe fn culled<C: Counter>(
        tree: &Tree<'_, 8>,
        p: &Packet<F8>,
        rays: &[Ray],
        out: &mut [bool],
        counter: &mut C,
        stats: &mut PacketCounts,
    ) {
        let mut goal = Occlusion::start(rays, p);
        // SAFETY: forwarded from the caller.
        unsafe { walk(tree, p, rays, &mut goal, counter, stats) };
        goal.answer(tree, out);
    }
}

/// The lanes' ranges' ends, `−∞` past the packet's rays (a lane no box test accepts).
#[inline(always)]
pub(super) fn ranges_of(rays: &[Ray]) -> [f32; PACKET] {
    let mut t_max = [f32::NEG_INFINITY; PACKET];
    for (lane, r) in rays.iter().enumerate() {
        t_max[lane] = r.t_max;
    }
    t_max
}

/// Ends the ranges of the lanes in `hit`: an occluded ray needs no further test.
#[inline(always)]
pub(super) fn retire(t_max: &mut [f32; PACKET], hit: u32) {
    for (lane, t) in t_max.iter_mut().enumerate() {
        if hit & (1 << lane) != 0 {
            *t = f32::NEG_INFINITY;
        }
    }
}

/// The answers of the packet's rays from the mask of its occluded lanes.
#[inline(always)]
pub(super) fn write_occluded(occluded: u32, out: &mut [bool]) {
    for (lane, o) in out.iter_mut().enumerate() {
        *o = occluded & (1 << lane) != 0;
    }
}
