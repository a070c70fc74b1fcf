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

use super::kernel::{slab_test, watertight, SLACK};
use super::kernel::{Child, LaneHits, OneTriangle, Shear, SlabRay};
use super::node::{TriBlock, WideNode};
use super::simd::{Lanes, F8};
use super::traverse::{Query, Tree};
use crate::bvh::traverse::Counter;
use crate::geometry::Ray;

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

/// A group of up to [`PACKET`] rays with their fields in lanes (lanes from `n` on repeat the
/// last ray), read once for the coherence check and for the packet. Gathered from the rays,
/// not written lane by lane into arrays and loaded back (those vector reloads of scalar
/// stores missed store forwarding), and checked eight lanes at a time rather than ray by ray:
/// together the per-ray setup was about a fifth of a packet's samples (`docs/benchmarks.md`,
/// issue #25).
struct Columns {
    n: usize,
    origin: [F8; 3],
    dir: [F8; 3],
    inv: [F8; 3],
    t_min: F8,
    t_max: F8,
}

impl Columns {
    /// The fields of `rays` (1 to [`PACKET`]) in lanes, if their direction signs agree: the
    /// `1/d` columns are gathered first and the others only for groups that pass, so that a
    /// batch of random directions pays three gathers per group, not thirteen.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[inline(always)]
    unsafe fn gather(rays: &[Ray]) -> Option<Self> {
        let vec3 = [
            offset_of!(Vec3, x),
            offset_of!(Vec3, y),
            offset_of!(Vec3, z),
        ];
        // SAFETY: AVX2 forwarded from the caller. Each gather reads lane `i`'s f32 at byte
        // `min(i, n − 1)·size_of::<Ray>() + off` of `rays`, where `off` is the offset of an
        // f32 field inside `Ray` (from `offset_of!`, so for any field layout): inside
        // `rays[min(i, n − 1)]`, so in bounds (`n = rays.len() ≥ 1`), and aligned to 4 as an
        // f32 field is.
        unsafe {
            let last = _mm256_set1_epi32(rays.len() as i32 - 1);
            let ray = _mm256_min_epi32(_mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), last);
            let at = _mm256_mullo_epi32(ray, _mm256_set1_epi32(size_of::<Ray>() as i32));
            let base = rays.as_ptr().cast::<u8>();
            let column = |off: usize| {
                F8::from_raw(_mm256_i32gather_ps::<1>(base.add(off).cast::<f32>(), at))
            };
            let field = |of: usize| vec3.map(|c| column(of + c));
            let inv = field(offset_of!(Ray, inv_dir));
            for i in inv {
                let signs = _mm256_movemask_ps(i.raw()) as u32;
                if signs != 0 && signs != (1 << PACKET) - 1 {
                    return None;
                }
            }
            Some(Columns {
                n: rays.len(),
                origin: field(offset_of!(Ray, origin)),
                dir: field(offset_of!(Ray, dir)),
                inv,
                t_min: column(offset_of!(Ray, t_min)),
                t_max: column(offset_of!(Ray, t_max)),
            })
        }
    }

    /// Whether the rays, whose direction signs agree ([`Columns::gather`]), are all valid and
    /// agree in the rest (see the module documentation): their shared `t_min ≥ 0` and the
    /// watertight test's permutation, or `None`. Lane for lane the comparisons of
    /// `Ray::is_valid`, of `max_position` on `|dir|` (ties to the lower axis) and of
    /// `watertight_shear`'s `d[kz] < 0`, each required to come out the same in every lane.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[inline(always)]
    unsafe fn coherent(&self) -> Option<(bool, [usize; 3])> {
        const ALL: u32 = (1 << PACKET) - 1;
        let same = |m: u32| m == 0 || m == ALL;
        // SAFETY: AVX2 forwarded from the caller.
        unsafe {
            let (zero, inf) = (F8::splat(0.0), F8::splat(f32::INFINITY));
            // `Ray::is_valid`: finite origin and direction (`|x| < ∞`, false for NaN), a
            // non-zero direction, `t_min ≤ t_max`.
            let mut valid = self.t_min.le_mask(self.t_max);
            let mut zero_dir = ALL;
            for a in 0..3 {
                valid &= self.origin[a].abs().lt_mask(inf) & self.dir[a].abs().lt_mask(inf);
                zero_dir &= self.dir[a].eq_mask(zero);
            }
            if valid & !zero_dir != ALL {
                return None;
            }
            let [ax, ay, az] = self.dir.map(|d| d.abs());
            let (y_over_x, z_over_max) = (ay.gt_mask(ax), az.gt_mask(ax.max(ay)));
            let kz = match (z_over_max, y_over_x) {
                (ALL, _) => 2,
                (0, ALL) => 1,
                (0, 0) => 0,
                _ => return None,
            };
            let swapped = self.dir[kz].lt_mask(zero);
            let nonneg = zero.le_mask(self.t_min);
            if !same(swapped) || !same(nonneg) {
                return None;
            }
            let (kx, ky) = ((kz + 1) % 3, (kz + 2) % 3);
            let k = if swapped == ALL {
                [ky, kx, kz]
            } else {
                [kx, ky, kz]
            };
            Some((nonneg == ALL, k))
        }
    }
}

impl Packet<F8> {
    /// The packet of the rays in `c`, which agree with permutation `k`
    /// ([`Columns::coherent`]): each lane's [`slab_row`](super::kernel::slab_row) and
    /// watertight shear, computed eight lanes at a time. The arithmetic is `slab_row`'s and
    /// `watertight_shear`'s per lane (IEEE operations round the same in a lane as in a
    /// scalar), so the values are bit for bit the ones a single ray uses.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[inline(always)]
    unsafe fn new<const NONNEG_T_MIN: bool>(c: &Columns, k: [usize; 3]) -> Self {
        let (near, far) = if NONNEG_T_MIN {
            (1.0 - SLACK, 1.0 + SLACK)
        } else {
            (1.0, 1.0)
        };
        // SAFETY: AVX2 forwarded from the caller.
        unsafe {
            let (near, far) = (F8::splat(near), F8::splat(far));
            let sz = F8::splat(1.0).div(c.dir[k[2]]);
            // The entry plane per axis: every lane's sign bit is the same (`coherent`).
            let near_plane = c.inv.map(|i| (_mm256_movemask_ps(i.raw()) & 1) as usize);
            Packet {
                n: c.n,
                ray: SlabRay {
                    origin: c.origin,
                    inv_near: c.inv.map(|i| i.mul(near)),
                    inv_far: c.inv.map(|i| i.mul(far)),
                    near_plane,
                    t_min: c.t_min,
                },
                shear: Shear {
                    k,
                    s: [c.dir[k[0]].mul(sz), c.dir[k[1]].mul(sz), sz],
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
    culled: impl Fn(&Tree<'_, W>, &Packet<F8>, &[Ray], &mut [Q::Answer], &mut C, &mut PacketCounts),
) {
    let mut stack = Vec::new();
    for (group, out) in rays.chunks(PACKET).zip(out.chunks_mut(PACKET)) {
        // SAFETY (`Columns` and `Packet::new`, here and below): AVX2 forwarded.
        let packet = if group.len() >= MIN_PACKET {
            let c = unsafe { Columns::gather(group) };
            c.and_then(|c| unsafe { c.coherent() }.map(|(nonneg, k)| (c, nonneg, k)))
        } else {
            None
        };
        match packet {
            Some((c, nonneg, k)) => {
                stats.packets += 1;
                stats.packet_rays += group.len() as u64;
                if nonneg {
                    let p = unsafe { Packet::new::<true>(&c, k) };
                    if CULL {
                        culled(tree, &p, group, out, counter, stats);
                    } else {
                        Q::packet::<W, F8, C, true>(
                            tree, &p, group, out, &mut stack, counter, stats,
                        );
                    }
                } else {
                    let p = unsafe { Packet::new::<false>(&c, k) };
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
        trace::<4, false, Q, C>(
            tree,
            rays,
            out,
            counter,
            stats,
            single,
            |_, _, _, _, _, _| unreachable!("4-wide packets do not cull"),
        )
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
    let cull = |t: &Tree<'_, 8>,
                p: &Packet<F8>,
                r: &[Ray],
                o: &mut [Q::Answer],
                c: &mut C,
                s: &mut PacketCounts| unsafe { culled::<Q, C>(t, p, r, o, c, s) };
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
/// The CPU must have AVX2; `p` must be the packet of `rays`, which agree
/// ([`Columns::coherent`], with `t_min ≥ 0`), and `tree` must `cull::fits`.
#[target_feature(enable = "avx2,popcnt")]
unsafe fn culled<Q: PacketQuery, C: Counter>(
    tree: &Tree<'_, 8>,
    p: &Packet<F8>,
    rays: &[Ray],
    out: &mut [Q::Answer],
    counter: &mut C,
    stats: &mut PacketCounts,
) {
    // SAFETY: forwarded from the caller.
    unsafe { Q::culled::<C>(tree, p, rays, out, counter, stats) }
}

#[cfg(test)]
mod tests {
    use super::Columns;
    use crate::geometry::{watertight_shear, Ray};
    use glam::Vec3;

    /// What the lane check stands for, ray by ray: valid, and the same signs, watertight
    /// permutation and `t_min ≥ 0`.
    fn shape(r: &Ray) -> Option<([bool; 3], [usize; 3], bool)> {
        r.is_valid().then(|| {
            let i = r.inv_dir;
            let signs = [i.x, i.y, i.z].map(f32::is_sign_negative);
            (signs, watertight_shear(r.dir).0, r.t_min >= 0.0)
        })
    }

    /// `Columns::coherent` accepts a group exactly where every ray is valid and has the same
    /// [`shape`], and then returns that shape's permutation and `t_min` sign: on every pair
    /// of directions made of 0, ±0.5, ±1 (ties of the dominant axis and signed zeros), both
    /// `t_min` signs, and invalid rays (NaN and infinite origins and directions, an empty
    /// interval), placed first, last, or in a short group.
    #[test]
    fn the_lane_check_is_the_ray_check() {
        if !is_x86_feature_detected!("avx2") {
            eprintln!("skipped: no AVX2 on this CPU");
            return;
        }
        let v = [0.0f32, -0.0, 0.5, -0.5, 1.0, -1.0];
        let mut rays = Vec::new();
        for &x in &v {
            for &y in &v {
                for &z in &v {
                    for t_min in [0.0, -1.0] {
                        let mut r = Ray::new(Vec3::ZERO, Vec3::new(x, y, z));
                        r.t_min = t_min;
                        rays.push(r);
                    }
                }
            }
        }
        let d = Vec3::new(0.5, 1.0, -0.5);
        rays.push(Ray::new(Vec3::new(f32::NAN, 0.0, 0.0), d));
        rays.push(Ray::new(Vec3::new(0.0, f32::INFINITY, 0.0), d));
        rays.push(Ray::new(Vec3::ZERO, Vec3::new(0.5, f32::INFINITY, -0.5)));
        rays.push(Ray::new(Vec3::ZERO, Vec3::new(f32::NAN, 1.0, -0.5)));
        rays.push(Ray {
            t_min: 1.0,
            t_max: 0.0,
            ..Ray::new(Vec3::ZERO, d)
        });
        for a in &rays {
            for b in &rays {
                let one = [*a, *b, *b, *b, *b, *b, *b, *b];
                let last = [*b, *b, *b, *b, *b, *b, *b, *a];
                for group in [&one[..], &last[..], &one[..4]] {
                    let expect = match (shape(a), shape(b)) {
                        (Some(x), Some(y)) if x == y => Some((x.2, x.1)),
                        _ => None,
                    };
                    // SAFETY: AVX2 detected above.
                    let got = unsafe { Columns::gather(group).and_then(|c| c.coherent()) };
                    assert_eq!(got, expect, "{:?} {:?} ({} rays)", a, b, group.len());
                }
            }
        }
    }
}
