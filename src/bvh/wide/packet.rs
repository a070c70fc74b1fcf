//! Packet traversal: eight coherent rays traced together through a 4- or 8-wide tree, one
//! ray per AVX2 lane (Wald et al. 2001's packets, with per-lane masks).
//!
//! # Grouping
//!
//! A batch is cut into consecutive groups of [`PACKET`] rays (a 4×4 tile gives two packets of
//! 4×2 pixels, a scanline runs of eight). A group is traced as a packet when its rays agree
//! on what the single-ray code decides once per ray — the sign of every direction component
//! (so the slab test picks the same near plane for every lane), the watertight test's axis
//! permutation (so the shear selects the same vertex rows), and whether `t_min ≥ 0` (the
//! node test's widening) — and are all valid. Anything else (random directions almost
//! always) is traced ray by ray with the single-ray code: the check is a few comparisons per
//! ray. A last group of fewer than [`MIN_PACKET`] rays is traced ray by ray too.
//!
//! # Same answers as single rays
//!
//! Each lane runs the single-ray arithmetic on its own ray:
//!
//! - the node test is `traverse.rs`'s slab test lane for lane (the same operations in the same
//!   order, the same `2γ(3)` widening, against the lane's own closest hit so far), so a lane
//!   accepts exactly the boxes its ray accepts alone at the same `t_max`; a packet enters a
//!   child when any active lane hits it, and a lane can only test *more* boxes than alone;
//! - the triangle test is `Triangle::intersect_watertight`'s arithmetic with the triangle
//!   broadcast and the rays in the lanes (the same operations as the single-ray SIMD test, with
//!   the same scalar fallback per lane and the same δt check), so every (ray, triangle) pair
//!   gives the same `t`, `u`, `v` bit for bit;
//! - the closest hit is the minimum by `(t, primitive)` ([`closer`]) over the hits in range,
//!   which does not depend on the order the leaves are reached in, and a pending child is
//!   dropped for a lane only when its entry lies strictly beyond that lane's closest hit.
//!
//! # Leaf dispatch
//!
//! A leaf's blocks are [`TriBlock`]s today; [`leaf_closest`] and [`leaf_any`] are the one place
//! a leaf is tested, so another block kind can be dispatched there (tested per active lane
//! with its single-ray code, say).

use super::node::{leaf_blocks, TriBlock, WideNode, EMPTY_CHILD, LEAF_BIT};
use super::simd::{Lanes, F8};
use super::traverse::{sure_of_t, t_error_bound, Tree, SLACK};
use crate::bvh::traverse::Counter;
use crate::geometry::{closer, watertight_shear, Hit, Ray};

use super::batch::{PacketCounts, MIN_PACKET, PACKET};

/// What every ray of a packet shares, and each lane's own ray data.
struct Packet<L> {
    /// Rays in the packet (lanes from `n` on repeat the last ray and are never active).
    n: usize,
    origin: [L; 3],
    /// `1/d` for the entry and the exit planes, prescaled by `1 ∓ 2γ(3)` where `t_min ≥ 0`,
    /// exactly as `traverse.rs` makes them.
    inv_near: [L; 3],
    inv_far: [L; 3],
    t_min: L,
    /// The shared near plane per axis (0: min, 1: max), as `traverse.rs` picks it.
    near_plane: [usize; 3],
    /// The shared axis permutation of the watertight test and each lane's shear.
    k: [usize; 3],
    shear: [L; 3],
}

/// What must agree across a packet's rays: direction signs, shear permutation, `t_min ≥ 0`.
#[inline(always)]
fn shape(ray: &Ray) -> Option<(u32, [usize; 3], bool)> {
    if !ray.is_valid() {
        return None;
    }
    let inv = ray.inv_dir;
    let signs = inv.x.is_sign_negative() as u32
        | (inv.y.is_sign_negative() as u32) << 1
        | (inv.z.is_sign_negative() as u32) << 2;
    let (k, _) = watertight_shear(ray.dir);
    Some((signs, k, ray.t_min >= 0.0))
}

/// Whether `rays` (1 to [`PACKET`]) agree (see the module documentation), and whether they
/// start at `t_min ≥ 0`.
#[inline(always)]
fn coherent(rays: &[Ray]) -> Option<bool> {
    let first = shape(&rays[0])?;
    for r in &rays[1..] {
        if shape(r)? != first {
            return None;
        }
    }
    Some(first.2)
}

impl<L: Lanes<PACKET>> Packet<L> {
    /// The packet of `rays` (1 to [`PACKET`], agreeing: [`coherent`]).
    ///
    /// # Safety
    /// The CPU must run `L`.
    #[inline(always)]
    unsafe fn new<const NONNEG_T_MIN: bool>(rays: &[Ray]) -> Self {
        let (scale_near, scale_far) = if NONNEG_T_MIN {
            (1.0 - SLACK, 1.0 + SLACK)
        } else {
            (1.0, 1.0)
        };
        let mut lanes = [[0.0f32; PACKET]; 13];
        let mut k = [0; 3];
        for lane in 0..PACKET {
            let r = &rays[lane.min(rays.len() - 1)];
            let (kk, s) = watertight_shear(r.dir);
            k = kk;
            let inv = r.inv_dir;
            let row = [
                r.origin.x,
                r.origin.y,
                r.origin.z,
                inv.x * scale_near,
                inv.y * scale_near,
                inv.z * scale_near,
                inv.x * scale_far,
                inv.y * scale_far,
                inv.z * scale_far,
                r.t_min,
                s[0],
                s[1],
                s[2],
            ];
            for (i, x) in row.into_iter().enumerate() {
                lanes[i][lane] = x;
            }
        }
        let inv = rays[0].inv_dir;
        // SAFETY: forwarded from the caller.
        unsafe {
            Packet {
                n: rays.len(),
                origin: [L::load(&lanes[0]), L::load(&lanes[1]), L::load(&lanes[2])],
                inv_near: [L::load(&lanes[3]), L::load(&lanes[4]), L::load(&lanes[5])],
                inv_far: [L::load(&lanes[6]), L::load(&lanes[7]), L::load(&lanes[8])],
                t_min: L::load(&lanes[9]),
                near_plane: [
                    inv.x.is_sign_negative() as usize,
                    inv.y.is_sign_negative() as usize,
                    inv.z.is_sign_negative() as usize,
                ],
                k,
                shear: [
                    L::load(&lanes[10]),
                    L::load(&lanes[11]),
                    L::load(&lanes[12]),
                ],
            }
        }
    }

    /// The lanes that hold rays.
    #[inline(always)]
    fn lanes(&self) -> u32 {
        (1 << self.n) - 1
    }
}

/// The slab test of child `k` of `node` against every lane, `traverse.rs`'s arithmetic lane
/// for lane: the lanes hit and their widened entry distances.
#[inline(always)]
fn intersect_child<const W: usize, L: Lanes<PACKET>, const NONNEG_T_MIN: bool>(
    node: &WideNode<W>,
    k: usize,
    p: &Packet<L>,
    t_max: L,
) -> (u32, L) {
    // SAFETY (the splats): a `Packet` exists, so its maker promised the CPU runs `L`.
    let mut near = unsafe { L::splat(f32::NEG_INFINITY) };
    let mut far = unsafe { L::splat(f32::INFINITY) };
    for axis in 0..3 {
        let n = p.near_plane[axis];
        let (lo, hi) = unsafe {
            (
                L::splat(node.bounds[2 * axis + n][k]),
                L::splat(node.bounds[2 * axis + 1 - n][k]),
            )
        };
        let t0 = lo.sub(p.origin[axis]).mul(p.inv_near[axis]);
        let t1 = hi.sub(p.origin[axis]).mul(p.inv_far[axis]);
        near = t0.max(near);
        far = t1.min(far);
    }
    let (near, far) = if NONNEG_T_MIN {
        (near, far)
    } else {
        let slack = unsafe { L::splat(SLACK) };
        (
            near.sub(near.abs().mul(slack)).min(near),
            far.add(far.abs().mul(slack)).max(far),
        )
    };
    let near = near.max(p.t_min);
    let far = far.min(t_max);
    (near.le_mask(far), near)
}

/// One triangle against every lane's ray.
struct TriHits {
    hit: u32,
    fallback: u32,
    t: [f32; PACKET],
    u: [f32; PACKET],
    v: [f32; PACKET],
}

/// Vertex `i` of triangle `j` of `block` in each lane's sheared frame.
#[inline(always)]
fn sheared_vertex<L: Lanes<PACKET>>(block: &TriBlock, j: usize, i: usize, p: &Packet<L>) -> [L; 3] {
    let [kx, ky, kz] = p.k;
    let [sx, sy, sz] = p.shear;
    // SAFETY: a `Packet` exists, so the CPU runs `L`.
    let (vx, vy, vz) = unsafe {
        (
            L::splat(block.v[i][kx][j]),
            L::splat(block.v[i][ky][j]),
            L::splat(block.v[i][kz][j]),
        )
    };
    let a_x = vx.sub(p.origin[kx]);
    let a_y = vy.sub(p.origin[ky]);
    let a_z = vz.sub(p.origin[kz]);
    [a_x.sub(sx.mul(a_z)), a_y.sub(sy.mul(a_z)), sz.mul(a_z)]
}

/// The watertight test of one triangle (lane `j` of `block`) against every lane's ray: the
/// single-ray SIMD test's arithmetic with the roles of the lanes swapped. `None` when no
/// active lane can hit.
#[inline(always)]
fn intersect_triangle<L: Lanes<PACKET>>(
    block: &TriBlock,
    j: usize,
    p: &Packet<L>,
    t_max: L,
    lanes: u32,
) -> Option<TriHits> {
    let [ax, ay, az] = sheared_vertex(block, j, 0, p);
    let [bx, by, bz] = sheared_vertex(block, j, 1, p);
    let [cx, cy, cz] = sheared_vertex(block, j, 2, p);
    let u = cx.mul(by).sub(cy.mul(bx));
    let v = ax.mul(cy).sub(ay.mul(cx));
    let w = bx.mul(ay).sub(by.mul(ax));
    let det = u.add(v).add(w);
    let t_scaled = u.mul(az).add(v.mul(bz)).add(w.mul(cz));
    // SAFETY (the splats): a `Packet` exists, so the CPU runs `L`.
    let zero = unsafe { L::splat(0.0) };
    let exact_zero = u.eq_mask(zero) | v.eq_mask(zero) | w.eq_mask(zero);
    let fallback = (exact_zero | !(t_scaled.finite_mask() & det.finite_mask())) & lanes;
    let negative = u.lt_mask(zero) | v.lt_mask(zero) | w.lt_mask(zero);
    let positive = u.gt_mask(zero) | v.gt_mask(zero) | w.gt_mask(zero);
    let inside = !(negative & positive) & !det.eq_mask(zero);
    if (inside & lanes) | fallback == 0 {
        return None;
    }
    let inv_det = unsafe { L::splat(1.0) }.div(det);
    let t = t_scaled.mul(inv_det);
    let in_range = p.t_min.le_mask(t) & t.le_mask(t_max) & t.finite_mask();
    let mut hit = inside & in_range & !fallback & lanes;
    let t_arr = t.to_array();
    if hit != 0 {
        let sure = sure_of_t(t, [ax, ay, az, bx, by, bz, cx, cy, cz], [u, v, w], inv_det);
        let mut m = hit & !sure;
        if m != 0 {
            let (xs, ys, zs) = (
                [ax.to_array(), bx.to_array(), cx.to_array()],
                [ay.to_array(), by.to_array(), cy.to_array()],
                [az.to_array(), bz.to_array(), cz.to_array()],
            );
            let (es, dets) = ([u.to_array(), v.to_array(), w.to_array()], det.to_array());
            while m != 0 {
                let lane = m.trailing_zeros() as usize;
                m &= m - 1;
                let f = |v: &[[f32; PACKET]; 3]| [0, 1, 2].map(|i| f64::from(v[i][lane]));
                let bound = t_error_bound(f(&xs), f(&ys), f(&zs), f(&es), f64::from(dets[lane]));
                if !(f64::from(t_arr[lane]) > bound) {
                    hit &= !(1 << lane);
                }
            }
        }
    }
    Some(TriHits {
        hit,
        fallback,
        t: t_arr,
        u: v.mul(inv_det).to_array(),
        v: w.mul(inv_det).to_array(),
    })
}

/// Each lane's closest hit so far.
struct Best {
    t: [f32; PACKET],
    prim: [u32; PACKET],
    u: [f32; PACKET],
    v: [f32; PACKET],
    /// Block and lane of the hit, for its normal.
    at: [(u32, u32); PACKET],
}

/// The lanes of `a`.
///
/// # Safety
/// The CPU must run `L`.
#[inline(always)]
unsafe fn load<L: Lanes<PACKET>>(a: &[f32; PACKET]) -> L {
    // SAFETY: forwarded from the caller.
    unsafe { L::load(a) }
}

/// The leaf `code` for the `active` lanes, closest hits. The one place a packet tests a
/// leaf: another block kind would be dispatched here.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn leaf_closest<const W: usize, L: Lanes<PACKET>, C: Counter>(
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
            let Some(h) = intersect_triangle(block, j, p, t_max, active) else {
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

/// The leaf `code` for the `alive` lanes of an occlusion packet: the lanes found occluded.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn leaf_any<const W: usize, L: Lanes<PACKET>, C: Counter>(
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
            let Some(h) = intersect_triangle(block, j, p, t_max, alive) else {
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

/// Closest hits of one packet into `out` (`rays.len()` entries).
#[inline(always)]
fn closest_packet<const W: usize, L: Lanes<PACKET>, C: Counter, const NONNEG_T_MIN: bool>(
    tree: &Tree<'_, W>,
    p: &Packet<L>,
    rays: &[Ray],
    out: &mut [Option<Hit>],
    stack: &mut Vec<(u32, [f32; PACKET])>,
    counter: &mut C,
    stats: &mut PacketCounts,
) {
    let mut best = Best {
        t: [f32::NEG_INFINITY; PACKET],
        prim: [u32::MAX; PACKET],
        u: [0.0; PACKET],
        v: [0.0; PACKET],
        at: [(0, 0); PACKET],
    };
    for (lane, r) in rays.iter().enumerate() {
        best.t[lane] = r.t_max;
    }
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
                let (mask, near) = intersect_child::<W, L, NONNEG_T_MIN>(node, k, p, t_max);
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
    for (lane, o) in out.iter_mut().enumerate() {
        *o = if best.prim[lane] == u32::MAX {
            None
        } else {
            let (b, l) = best.at[lane];
            let tri = tree.blocks[b as usize].triangle(l as usize);
            Some(Hit {
                t: best.t[lane],
                prim: best.prim[lane],
                u: best.u[lane],
                v: best.v[lane],
                normal: tri.scaled_normal().normalize_or_zero(),
            })
        };
    }
}

/// Occlusion of one packet into `out`.
#[inline(always)]
fn any_packet<const W: usize, L: Lanes<PACKET>, C: Counter, const NONNEG_T_MIN: bool>(
    tree: &Tree<'_, W>,
    p: &Packet<L>,
    rays: &[Ray],
    out: &mut [bool],
    stack: &mut Vec<(u32, u32)>,
    counter: &mut C,
    stats: &mut PacketCounts,
) {
    let mut t_max = [f32::NEG_INFINITY; PACKET];
    for (lane, r) in rays.iter().enumerate() {
        t_max[lane] = r.t_max;
    }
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
                    let (mask, _) = intersect_child::<W, L, NONNEG_T_MIN>(node, k, p, t_max_v);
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
                    for (lane, t) in t_max.iter_mut().enumerate() {
                        if hit & (1 << lane) != 0 {
                            *t = f32::NEG_INFINITY;
                        }
                    }
                    t_max_v = unsafe { load::<L>(&t_max) };
                }
            }
        }
        match stack.pop() {
            Some(next) => cur = next,
            None => break,
        }
    }
    for (lane, o) in out.iter_mut().enumerate() {
        *o = occluded & (1 << lane) != 0;
    }
}

/// Closest hits of a batch through `tree`: packets where the rays agree, else `single`.
///
/// # Safety
/// The CPU must have AVX2.
#[inline(always)]
pub(crate) unsafe fn closest_hits<const W: usize, C: Counter>(
    tree: &Tree<'_, W>,
    rays: &[Ray],
    out: &mut [Option<Hit>],
    counter: &mut C,
    stats: &mut PacketCounts,
    single: impl Fn(&Ray, &mut C) -> Option<Hit>,
) {
    let mut stack = Vec::with_capacity((W - 1) * tree.depth + 1);
    for (group, out) in rays.chunks(PACKET).zip(out.chunks_mut(PACKET)) {
        let packet = if group.len() >= MIN_PACKET {
            coherent(group)
        } else {
            None
        };
        match packet {
            Some(nonneg) => {
                stats.packets += 1;
                stats.packet_rays += group.len() as u64;
                // SAFETY (`Packet::new`): forwarded from the caller.
                if nonneg {
                    let p = unsafe { Packet::<F8>::new::<true>(group) };
                    closest_packet::<W, F8, C, true>(
                        tree, &p, group, out, &mut stack, counter, stats,
                    );
                } else {
                    let p = unsafe { Packet::<F8>::new::<false>(group) };
                    closest_packet::<W, F8, C, false>(
                        tree, &p, group, out, &mut stack, counter, stats,
                    );
                }
            }
            None => {
                stats.single_rays += group.len() as u64;
                for (r, o) in group.iter().zip(out) {
                    *o = single(r, counter);
                }
            }
        }
    }
}

/// Occlusion of a batch through `tree`, as [`closest_hits`].
///
/// # Safety
/// The CPU must have AVX2.
#[inline(always)]
pub(crate) unsafe fn any_hits<const W: usize, C: Counter>(
    tree: &Tree<'_, W>,
    rays: &[Ray],
    out: &mut [bool],
    counter: &mut C,
    stats: &mut PacketCounts,
    single: impl Fn(&Ray, &mut C) -> bool,
) {
    let mut stack = Vec::with_capacity((W - 1) * tree.depth + 1);
    for (group, out) in rays.chunks(PACKET).zip(out.chunks_mut(PACKET)) {
        let packet = if group.len() >= MIN_PACKET {
            coherent(group)
        } else {
            None
        };
        match packet {
            Some(nonneg) => {
                stats.packets += 1;
                stats.packet_rays += group.len() as u64;
                // SAFETY (`Packet::new`): forwarded from the caller.
                if nonneg {
                    let p = unsafe { Packet::<F8>::new::<true>(group) };
                    any_packet::<W, F8, C, true>(tree, &p, group, out, &mut stack, counter, stats);
                } else {
                    let p = unsafe { Packet::<F8>::new::<false>(group) };
                    any_packet::<W, F8, C, false>(tree, &p, group, out, &mut stack, counter, stats);
                }
            }
            None => {
                stats.single_rays += group.len() as u64;
                for (r, o) in group.iter().zip(out) {
                    *o = single(r, counter);
                }
            }
        }
    }
}

/// [`closest_hits`] through an 8-wide tree, compiled with AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn closest_hits8<C: Counter>(
    tree: &Tree<'_, 8>,
    rays: &[Ray],
    out: &mut [Option<Hit>],
    counter: &mut C,
    stats: &mut PacketCounts,
) {
    // SAFETY: forwarded from the caller (twice: the packets, and the single rays' AVX2 code).
    unsafe {
        closest_hits(tree, rays, out, counter, stats, |r, c| {
            super::traverse::closest_hit8(tree, r, c)
        })
    }
}

/// [`any_hits`] through an 8-wide tree, compiled with AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn any_hits8<C: Counter>(
    tree: &Tree<'_, 8>,
    rays: &[Ray],
    out: &mut [bool],
    counter: &mut C,
    stats: &mut PacketCounts,
) {
    // SAFETY: as in `closest_hits8`.
    unsafe {
        any_hits(tree, rays, out, counter, stats, |r, c| {
            super::traverse::any_hit8(tree, r, c)
        })
    }
}

/// [`closest_hits`] through a 4-wide tree, rays in AVX2 lanes.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn closest_hits4<C: Counter>(
    tree: &Tree<'_, 4>,
    rays: &[Ray],
    out: &mut [Option<Hit>],
    counter: &mut C,
    stats: &mut PacketCounts,
) {
    // SAFETY: forwarded from the caller.
    unsafe {
        closest_hits(tree, rays, out, counter, stats, |r, c| {
            super::traverse::closest_hit4(tree, r, c)
        })
    }
}

/// [`any_hits`] through a 4-wide tree, rays in AVX2 lanes.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn any_hits4<C: Counter>(
    tree: &Tree<'_, 4>,
    rays: &[Ray],
    out: &mut [bool],
    counter: &mut C,
    stats: &mut PacketCounts,
) {
    // SAFETY: forwarded from the caller.
    unsafe {
        any_hits(tree, rays, out, counter, stats, |r, c| {
            super::traverse::any_hit4(tree, r, c)
        })
    }
}
