//! The closest-hit loop of a packet: children visited nearest entry first (the least entry
//! over the lanes that hit), each lane's closest hit so far clipping its own range.

use super::any::ranges_of;
use super::cull::{walk, Goal};
use super::{load, Packet, PacketQuery};
use crate::bvh::traverse::Counter;
use crate::bvh::wide::batch::{PacketCounts, PACKET};
use crate::bvh::wide::node::{leaf_blocks, EMPTY_CHILD, LEAF_BIT};
use crate::bvh::wide::simd::{Lanes, F8};
use crate::bvh::wide::traverse::{Closest, Tree};
use crate::geometry::{closer, Hit, Ray};

/// Each lane's closest hit so far.
pub(super) struct Best {
    pub(super) t: [f32; PACKET],
    pub(super) prim: [u32; PACKET],
    pub(super) u: [f32; PACKET],
    pub(super) v: [f32; PACKET],
    /// Block and lane of the hit, for its normal.
    pub(super) at: [(u32, u32); PACKET],
}

impl Best {
    /// No hit yet: each lane's range is its ray's (the lanes past the rays at `−∞`, so
    /// they never widen a bound taken over the lanes).
    #[inline(always)]
    pub(super) fn start(rays: &[Ray]) -> Self {
        Best {
            t: ranges_of(rays),
            prim: [u32::MAX; PACKET],
            u: [0.0; PACKET],
            v: [0.0; PACKET],
            at: [(0, 0); PACKET],
        }
    }

    /// Each ray's closest hit, into `out`.
    #[inline(always)]
    pub(super) fn answers<const W: usize>(&self, tree: &Tree<'_, W>, out: &mut [Option<Hit>]) {
        for (lane, o) in out.iter_mut().enumerate() {
            *o = if self.prim[lane] == u32::MAX {
                None
            } else {
                let (b, l) = self.at[lane];
                let tri = tree.blocks[b as usize].triangle(l as usize);
                Some(Hit {
                    t: self.t[lane],
                    prim: self.prim[lane],
                    u: self.u[lane],
                    v: self.v[lane],
                    normal: tri.scaled_normal().normalize_or_zero(),
                })
            };
        }
    }
}

/// The leaf `code` for the `active` lanes, closest hits. The one place a packet tests a
/// leaf for closest hits: another block kind would be dispatched here.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn leaf_closest<const W: usize, L: Lanes<PACKET>, C: Counter>(
    tree: &Tree<'_, W>,
    code: u32,
    p: &Packet<L>,
    rays: &[Ray],
    active: u32,
    best: &mut Best,
    counter: &mut C,
    stats: &mut PacketCounts,
) {
    let lanes = u64::from(active.count_ones());
    for bi in leaf_blocks(code) {
        let block = tree.block(bi);
        let len = block.len();
        counter.add_prim_tests(len as u64 * lanes);
        stats.leaf_lane_slots += (len * PACKET) as u64;
        stats.leaf_lanes_active += lanes * len as u64;
        for j in 0..len {
            // SAFETY: a `Packet` exists, so the CPU runs `L`.
            let t_max = unsafe { load::<L>(&best.t) };
            let Some(h) = p.test_triangle(block, j, t_max, active) else {
                continue;
            };
            let prim = block.prim[j];
            let mut hits = h.hit | h.fallback;
            while hits != 0 {
                let lane = hits.trailing_zeros() as usize;
                hits &= hits - 1;
                let (t, u, v) = if h.fallback & (1 << lane) != 0 {
                    let clipped = Ray {
                        t_max: best.t[lane],
                        ..rays[lane]
                    };
                    match block.triangle(j).intersect_watertight(&clipped) {
                        Some(h) => (h.t, h.u, h.v),
                        None => continue,
                    }
                } else {
                    (h.t[lane], h.u[lane], h.v[lane])
                };
                if closer(t, prim, best.t[lane], best.prim[lane]) {
                    best.t[lane] = t;
                    best.prim[lane] = prim;
                    best.u[lane] = u;
                    best.v[lane] = v;
                    best.at[lane] = (bi as u32, j as u32);
                }
            }
        }
    }
}

impl PacketQuery for Closest {
    /// A child's code and its entry per lane (+∞ for the lanes that missed it).
    type Pending = (u32, [f32; PACKET]);

    #[inline(always)]
    fn packet<const W: usize, L: Lanes<PACKET>, C: Counter, const NONNEG_T_MIN: bool>(
        tree: &Tree<'_, W>,
        p: &Packet<L>,
        rays: &[Ray],
        out: &mut [Option<Hit>],
        stack: &mut Vec<(u32, [f32; PACKET])>,
        counter: &mut C,
        stats: &mut PacketCounts,
    ) {
        let mut best = Best::start(rays);
        stack.clear();
        let mut cur = 0u32;
        let mut active = p.lanes();
        'outer: loop {
            counter.node_visit();
            if cur & LEAF_BIT == 0 {
                let node = tree.node(cur);
                // SAFETY (the loads): a `Packet` exists, so the CPU runs `L`.
                let t_max = unsafe { load::<L>(&best.t) };
                // Hit children as (key, code, entries), nearest key first.
                let mut order = [(0.0f32, 0u32, [0.0f32; PACKET]); W];
                let mut n = 0;
                let lanes = u64::from(active.count_ones());
                for k in 0..W {
                    if node.child[k] == EMPTY_CHILD {
                        continue;
                    }
                    counter.add_bv_tests(lanes);
                    let (mask, near) = p.test_child::<W, NONNEG_T_MIN>(node, k, t_max);
                    let mask = mask & active;
                    if mask == 0 {
                        continue;
                    }
                    counter.add_bv_hits(u64::from(mask.count_ones()));
                    // Lanes that missed get +∞ entries, so they are never active in the child.
                    let mut near = near.to_array();
                    let mut key = f32::INFINITY;
                    for (lane, x) in near.iter_mut().enumerate() {
                        if mask & (1 << lane) == 0 {
                            *x = f32::INFINITY;
                        }
                        key = key.min(*x);
                    }
                    let mut j = n;
                    while j > 0 && order[j - 1].0 > key {
                        order[j] = order[j - 1];
                        j -= 1;
                    }
                    order[j] = (key, node.child[k], near);
                    n += 1;
                }
                if n > 0 {
                    for &(_, code, near) in order[1..n].iter().rev() {
                        stack.push((code, near));
                    }
                    cur = order[0].1;
                    active = unsafe { load::<L>(&order[0].2) }.le_mask(t_max) & p.lanes();
                    continue;
                }
            } else {
                leaf_closest(tree, cur, p, rays, active, &mut best, counter, stats);
            }
            // SAFETY: as above.
            let t_max = unsafe { load::<L>(&best.t) };
            loop {
                let Some((code, near)) = stack.pop() else {
                    break 'outer;
                };
                let a = unsafe { load::<L>(&near) }.le_mask(t_max) & p.lanes();
                if a != 0 {
                    cur = code;
                    active = a;
                    break;
                }
            }
        }
        best.answers(tree, out);
    }

    #[inline(always)]
    unsafe fn culled<C: Counter>(
        tree: &Tree<'_, 8>,
        p: &Packet<F8>,
        rays: &[Ray],
        out: &mut [Option<Hit>],
        counter: &mut C,
        stats: &mut PacketCounts,
    ) {
        let mut goal = Best::start(rays);
        // SAFETY: forwarded from the caller.
        unsafe { walk(tree, p, rays, &mut goal, counter, stats) };
        goal.answer(tree, out);
    }
}
