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
//! - the node test is the single-ray slab test (`kernel.rs`) lane for lane (the same
//!   operations in the same order, the same `2γ(3)` widening, against the lane's own closest
//!   hit so far), so a lane accepts exactly the boxes its ray accepts alone at the same
//!   `t_max`; a packet enters a child when any active lane hits it, and a lane can only test
//!   *more* boxes than alone;
//! - the triangle test is `Triangle::intersect_watertight`'s arithmetic with the triangle
//!   broadcast and the rays in the lanes (the single-ray SIMD test's own code, with the same
//!   scalar fallback per lane and the same δt check), so every (ray, triangle) pair gives the
//!   same `t`, `u`, `v` bit for bit;
//! - the closest hit is the minimum by `(t, primitive)` ([`closer`](crate::geometry::closer))
//!   over the hits in range, which does not depend on the order the leaves are reached in, and
//!   a pending child is dropped for a lane only when its entry lies strictly beyond that
//!   lane's closest hit.
//!
//! # Leaf dispatch
//!
//! A leaf's blocks are [`TriBlock`](super::TriBlock)s today; `leaf_closest` (in `closest.rs`)
//! and `leaf_any` (in `any.rs`) are the one place a leaf is tested, so another block kind can
//! be dispatched there (tested per active lane with its single-ray code, say).
//!
//! # Files
//!
//! Through an 8-wide tree that fits the fixed stack, packets with `t_min ≥ 0` take the
//! culling loops of `cull.rs` instead: one frustum test per node for the packet
//! (`frustum.rs`, a superset of the lanes' tests), the per-lane test for the leaf children
//! that pass, and a fixed stack. The per-lane loops below remain for 4-wide trees, negative
//! `t_min` and trees too deep for that stack.
//!
//! This file makes packets and runs a batch through them; the node and triangle tests are
//! the single-ray traversal's own (`kernel.rs`, with one box or triangle broadcast against
//! the rays in the lanes); `closest.rs` and `any.rs` hold the two traversal loops.

use std::arch::x86_64::*;
use std::mem::{offset_of, size_of};

use glam::Vec3;

use super::kernel::{near_planes, slab_test, watertight, SLACK};
use super::kernel::{Child, LaneHits, OneTriangle, Shear, SlabRay};
use super::node::{TriBlock, WideNode};
use super::simd::{Lanes, F8};
use super::traverse::{Query, Tree};
use crate::bvh::traverse::Counter;
use crate::geometry::{watertight_shear, Ray};

use super::batch::{PacketCounts, MIN_PACKET, PACKET};

mod any;
mod closest;
mod cull;
mod frustum;

/// A packet's rays, one per lane, as the node and triangle tests read them.
pub(crate) struct Packet<L> {
    /// Rays in the packet (lanes from `n` on repeat the last ray and are never active).
    n: usize,
    /// The slab test's values, prescaled where `t_min ≥ 0` exactly as a single ray's are;
    /// the near planes are shared.
    ray: SlabRay<L>,
    /// The shared axis permutation of the watertight test and each lane's shear.
    shear: Shear<L>,
}

/// What must agree across a packet's rays — direction signs, shear permutation, `t_min ≥ 0` —
/// packed into one word: the sign bits, the dominant axis `kz` and whether `d[kz] < 0` (which
/// together fix `watertight_shear`'s permutation `[kx, ky, kz]`), and the `t_min` bit. One
/// word because this runs for every ray of every batch: comparing the tuple it replaces went
/// through the stack, and its 16-byte reload of three 8-byte stores missed store forwarding
/// (8 % of the packet loop's samples on duck-side, `perf annotate`).
#[inline(always)]
fn shape(ray: &Ray) -> Option<u32> {
    if !ray.is_valid() {
        return None;
    }
    let inv = ray.inv_dir;
    let signs = inv.x.is_sign_negative() as u32
        | (inv.y.is_sign_negative() as u32) << 1
        | (inv.z.is_sign_negative() as u32) << 2;
    let kz = ray.dir.abs().max_position();
    let swapped = ray.dir[kz] < 0.0;
    Some(signs | (kz as u32) << 3 | (swapped as u32) << 5 | ((ray.t_min >= 0.0) as u32) << 6)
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
    Some(first & 1 << 6 != 0)
}

impl Packet<F8> {
    /// The packet of `rays` (1 to [`PACKET`], agreeing: [`coherent`]): each lane's
    /// [`slab_row`](super::kernel::slab_row) and watertight shear, computed eight lanes at a time from the rays'
    /// fields gathered into lanes. Gathered, not written lane by lane into arrays and loaded
    /// back: those vector reloads of eight scalar stores each missed store forwarding, and
    /// this setup was about a fifth of a packet's samples (`docs/benchmarks.md`, issue #25).
    /// The arithmetic is `slab_row`'s and `watertight_shear`'s per lane (IEEE operations
    /// round the same in a lane as in a scalar), so the values are bit for bit the ones a
    /// single ray uses.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[inline(always)]
    unsafe fn new<const NONNEG_T_MIN: bool>(rays: &[Ray]) -> Self {
        let (near, far) = if NONNEG_T_MIN {
            (1.0 - SLACK, 1.0 + SLACK)
        } else {
            (1.0, 1.0)
        };
        let (k, _) = watertight_shear(rays[0].dir);
        let vec3 = [
            offset_of!(Vec3, x),
            offset_of!(Vec3, y),
            offset_of!(Vec3, z),
        ];
        // SAFETY: AVX2 forwarded from the caller. Each gather reads lane `i`'s f32 at byte
        // `min(i, n − 1)·size_of::<Ray>() + off` of `rays`, where `off` is the offset of an
        // f32 field inside `Ray` (from `offset_of!`, so for any field layout): inside
        // `rays[min(i, n − 1)]`, so in bounds (`n = rays.len() ≥ 1`), and aligned to 4 as an
        // f32 field is. The lanes past `n` repeat the last ray, as `Packet::n` documents.
        unsafe {
            let last = _mm256_set1_epi32(rays.len() as i32 - 1);
            let ray = _mm256_min_epi32(_mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), last);
            let at = _mm256_mullo_epi32(ray, _mm256_set1_epi32(size_of::<Ray>() as i32));
            let base = rays.as_ptr().cast::<u8>();
            let column = |off: usize| {
                F8::from_raw(_mm256_i32gather_ps::<1>(base.add(off).cast::<f32>(), at))
            };
            let field = |of: usize| vec3.map(|c| column(of + c));
            let origin = field(offset_of!(Ray, origin));
            let inv = field(offset_of!(Ray, inv_dir));
            let dir = field(offset_of!(Ray, dir));
            let (near, far) = (F8::splat(near), F8::splat(far));
            let sz = F8::splat(1.0).div(dir[k[2]]);
            Packet {
                n: rays.len(),
                ray: SlabRay {
                    origin,
                    inv_near: inv.map(|i| i.mul(near)),
                    inv_far: inv.map(|i| i.mul(far)),
                    near_plane: near_planes(&rays[0]),
                    t_min: column(offset_of!(Ray, t_min)),
                },
                shear: Shear {
                    k,
                    s: [dir[k[0]].mul(sz), dir[k[1]].mul(sz), sz],
                },
            }
        }
    }
}

impl<L: Lanes<PACKET>> Packet<L> {
    /// The lanes that hold rays.
    #[inline(always)]
    fn lanes(&self) -> u32 {
        (1 << self.n) - 1
    }

    /// The slab test of child `k` of `node` against every lane: the single-ray test's
    /// arithmetic lane for lane, with the child's box broadcast. The lanes hit and their
    /// widened entry distances.
    #[inline(always)]
    fn test_child<const W: usize, const NONNEG_T_MIN: bool>(
        &self,
        node: &WideNode<W>,
        k: usize,
        t_max: L,
    ) -> (u32, L) {
        slab_test::<PACKET, L, _, NONNEG_T_MIN>(&Child(node, k), &self.ray, t_max)
    }

    /// The watertight test of triangle `j` of `block` against every lane's ray (the `lanes`
    /// that count): the single-ray test's arithmetic with the triangle broadcast. `None`
    /// when no such lane can hit.
    #[inline(always)]
    fn test_triangle(
        &self,
        block: &TriBlock,
        j: usize,
        t_max: L,
        lanes: u32,
    ) -> Option<LaneHits<PACKET>> {
        watertight(&OneTriangle(block, j), &self.ray, &self.shear, t_max, lanes)
    }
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

/// A query traced as packets: [`Closest`](super::traverse::Closest) (`closest.rs`) or
/// [`Any`](super::traverse::Any) (`any.rs`).
pub(crate) trait PacketQuery: Query {
    /// A pending child on the traversal stack.
    type Pending;

    /// The answers for one packet's `rays` into `out` (`rays.len()` entries).
    #[allow(clippy::too_many_arguments)]
    fn packet<const W: usize, L: Lanes<PACKET>, C: Counter, const NONNEG_T_MIN: bool>(
        tree: &Tree<'_, W>,
        p: &Packet<L>,
        rays: &[Ray],
        out: &mut [Self::Answer],
        stack: &mut Vec<Self::Pending>,
        counter: &mut C,
        stats: &mut PacketCounts,
    );

    /// The answers for one packet's `rays` (sharing their direction signs, `t_min ≥ 0`)
    /// through an 8-wide tree that `cull::fits`, culling whole nodes (`cull.rs`).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    unsafe fn culled<C: Counter>(
        tree: &Tree<'_, 8>,
        p: &Packet<F8>,
        rays: &[Ray],
        out: &mut [Self::Answer],
        counter: &mut C,
        stats: &mut PacketCounts,
    );
}

/// `Q` for a batch through `tree`: packets where the rays agree, else `single` (the public
/// single-ray query, so that an incoherent batch costs what its rays cost alone plus the
/// check). With `CULL` (an 8-wide tree that `cull::fits`), packets with `t_min ≥ 0` take
/// the culling loops of `cull.rs`; the others take the per-lane loops.
///
/// # Safety
/// The CPU must have AVX2.
#[inline(always)]
unsafe fn trace<const W: usize, const CULL: bool, Q: PacketQuery, C: Counter>(
    tree: &Tree<'_, W>,
    rays: &[Ray],
    out: &mut [Q::Answer],
    counter: &mut C,
    stats: &mut PacketCounts,
    single: impl Fn(&Ray, &mut C) -> Q::Answer,
    culled: impl Fn(&Tree<'_, W>, &[Ray], &mut [Q::Answer], &mut C, &mut PacketCounts),
) {
    let mut stack = Vec::new();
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
                if CULL && nonneg {
                    culled(tree, group, out, counter, stats);
                } else if nonneg {
                    let p = unsafe { Packet::<F8>::new::<true>(group) };
                    Q::packet::<W, F8, C, true>(tree, &p, group, out, &mut stack, counter, stats);
                } else {
                    let p = unsafe { Packet::<F8>::new::<false>(group) };
                    Q::packet::<W, F8, C, false>(tree, &p, group, out, &mut stack, counter, stats);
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

/// `Q` for a batch through a 4-wide tree, rays in AVX2 lanes; `single` answers a ray alone.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn trace4<Q: PacketQuery, C: Counter>(
    tree: &Tree<'_, 4>,
    rays: &[Ray],
    out: &mut [Q::Answer],
    counter: &mut C,
    stats: &mut PacketCounts,
    single: impl Fn(&Ray, &mut C) -> Q::Answer,
) {
    // SAFETY: forwarded from the caller. The culling loops are 8-wide only: never called.
    unsafe {
        trace::<4, false, Q, C>(tree, rays, out, counter, stats, single, |_, _, _, _, _| {
            unreachable!("4-wide packets do not cull")
        })
    }
}

/// `Q` for a batch through an 8-wide tree, compiled with AVX2; `single` answers a ray alone.
///
/// # Safety
/// The CPU must have AVX2 (and POPCNT, for the single rays: 8-wide trees exist only where
/// both were detected).
#[target_feature(enable = "avx2,popcnt")]
pub(crate) unsafe fn trace8<Q: PacketQuery, C: Counter>(
    tree: &Tree<'_, 8>,
    rays: &[Ray],
    out: &mut [Q::Answer],
    counter: &mut C,
    stats: &mut PacketCounts,
    single: impl Fn(&Ray, &mut C) -> Q::Answer,
) {
    // The closure touches no lane value: it passes rays on to the AVX2 function `culled`,
    // which makes its packet there.
    // SAFETY (the closure's call): the caller's AVX2, and `trace` calls it only for
    // coherent groups with `t_min ≥ 0` through a tree that fits (`CULL`).
    let cull =
        |t: &Tree<'_, 8>, r: &[Ray], o: &mut [Q::Answer], c: &mut C, s: &mut PacketCounts| unsafe {
            culled::<Q, C>(t, r, o, c, s)
        };
    // SAFETY: forwarded from the caller.
    unsafe {
        if cull::fits(tree.depth) {
            trace::<8, true, Q, C>(tree, rays, out, counter, stats, single, cull)
        } else {
            trace::<8, false, Q, C>(tree, rays, out, counter, stats, single, cull)
        }
    }
}

/// One coherent group with `t_min ≥ 0` through the culling loops.
///
/// # Safety
/// The CPU must have AVX2; `rays` must agree ([`coherent`], with `t_min ≥ 0`) and `tree`
/// must `cull::fits`.
#[target_feature(enable = "avx2,popcnt")]
unsafe fn culled<Q: PacketQuery, C: Counter>(
    tree: &Tree<'_, 8>,
    rays: &[Ray],
    out: &mut [Q::Answer],
    counter: &mut C,
    stats: &mut PacketCounts,
) {
    // SAFETY: forwarded from the caller.
    unsafe {
        let p = Packet::<F8>::new::<true>(rays);
        Q::culled::<C>(tree, &p, rays, out, counter, stats)
    }
}

#[cfg(test)]
mod tests {
    use super::shape;
    use crate::geometry::{watertight_shear, Ray};
    use glam::Vec3;

    /// The packed key agrees exactly where the tuple it stands for — signs, the watertight
    /// test's permutation, `t_min ≥ 0` — agrees: on every pair of directions made of 0, ±0.5,
    /// ±1 (ties of the dominant axis and signed zeros included) and both `t_min` signs.
    #[test]
    fn the_packed_shape_is_the_tuple() {
        let v = [0.0f32, -0.0, 0.5, -0.5, 1.0, -1.0];
        let mut rays = Vec::new();
        for &x in &v {
            for &y in &v {
                for &z in &v {
                    for t_min in [0.0, -1.0] {
                        let mut r = Ray::new(Vec3::new(0.0, 0.0, 0.0), Vec3::new(x, y, z));
                        r.t_min = t_min;
                        rays.push(r);
                    }
                }
            }
        }
        let tuple = |r: &Ray| {
            r.is_valid().then(|| {
                let i = r.inv_dir;
                let signs = [i.x, i.y, i.z].map(f32::is_sign_negative);
                (signs, watertight_shear(r.dir).0, r.t_min >= 0.0)
            })
        };
        for a in &rays {
            for b in &rays {
                let same_tuple = matches!((tuple(a), tuple(b)), (Some(x), Some(y)) if x == y);
                let same_key = matches!((shape(a), shape(b)), (Some(x), Some(y)) if x == y);
                assert_eq!(same_tuple, same_key, "{:?} {:?}", a.dir, b.dir);
            }
        }
    }
}
