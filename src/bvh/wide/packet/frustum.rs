//! One interval ("frustum") test per 8-wide node for a whole packet, built from the lanes'
//! own prescaled slab values, that accepts every child any lane's own slab test accepts
//! (Embree's coherent node test, `node_intersector_frustum.h`, with our rounding argument).
//!
//! # Why it accepts a superset of what the lanes accept
//!
//! Only packets whose rays share every direction sign and start at `t_min ≥ 0` come here
//! (`packet.rs` traces a mixed-sign packet ray by ray, and a negative `t_min` through the
//! per-lane loop of `closest.rs`/`any.rs`), so on each axis every lane reads the same entry
//! plane `p` and exit plane `q` of a child box, and its prescaled `1/d` values (`inv_near`
//! `s_l`, `inv_far` `f_l`) all have one sign. A lane's slab distances on that axis are
//! `t0_l = fl(fl(p − o_l)·s_l)` and `t1_l = fl(fl(q − o_l)·f_l)`; it accepts the child when
//! `max(t0_x, t0_y, t0_z, t_min_l) ≤ min(t1_x, t1_y, t1_z, t_max_l)`, where a NaN distance
//! (`0·∞`: origin on the plane of an axis the ray runs parallel to) is dropped by the
//! NaN-ignoring `max`/`min`.
//!
//! The frustum replaces each lane value by a bound over all eight lanes (the lanes past a
//! short packet's end repeat its last ray, so they add nothing):
//!
//! - **entry, axis travelled up** (`s > 0`): `d_l = fl(p − o_l) ≥ fl(p − max o) = d` (the
//!   difference and its rounding are monotone), so `t0_l ≥ fl(d·s_l)`, and for fixed `d`,
//!   `fl(d·s)` is monotone in `s`, so it lies between `fl(d·s_small)` and `fl(d·s_big)`
//!   (the lanes' least and greatest `|s|`). The bound is their `min`. Travelled down
//!   (`s < 0`) the same holds with `d = fl(p − min o)`: `t0` falls as `d` grows.
//! - **exit**, mirrored: `d = fl(q − min o)` up, `fl(q − max o)` down, and the `max` of the
//!   two products bounds every `t1_l` from above.
//! - **NaN and zero directions.** A lane's `t0_l` is NaN only where `d_l = 0` and
//!   `|s_l| = ∞`; then `|s_big| = ∞` and the bound's `d` lies on the far side of zero from
//!   the lane's (or at it), so `fl(d·s_big)` is `−∞` or NaN. Likewise a NaN `fl(d·s_small)`
//!   implies a NaN `fl(d·s_big)` (`|s_small| = ∞` forces `|s_big| = ∞`; a zero `s` needs an
//!   infinite direction, which no valid ray has; an infinite `d` comes only from an empty
//!   slot, masked off below). `_mm256_min_ps(a, b)` returns `b` when either is NaN, so with
//!   `b = fl(d·s_big)` the bound is NaN whenever either product is, and the final
//!   NaN-ignoring `max` drops it: that axis does not restrict the packet, which is `−∞`,
//!   below every lane's entry. The exit bound mirrors this (`+∞`).
//! - **ranges**: the packet's `t_min` is the least lane `t_min`, its `t_max` the greatest
//!   lane `t_max` (the caller's closest hits so far, so it tightens after hits).
//!
//! So a lane that accepts a child has `frustum entry ≤ its entry ≤ its exit ≤ frustum exit`,
//! and the frustum accepts the child too. Empty slots are masked by their code, not by
//! their `[+∞, −∞]` box, so no rounding argument is needed for them.

use std::arch::x86_64::*;

use super::Packet;
use crate::bvh::wide::node::{Node8, EMPTY_CHILD};
use crate::bvh::wide::simd::F8;

/// The packet's bounds for the frustum test, in every lane (one child per lane).
pub(super) struct Frustum {
    /// Per axis, the origin bound for the entry planes and for the exit planes.
    o_near: [__m256; 3],
    o_far: [__m256; 3],
    /// Per axis, the lanes' prescaled entry `1/d` of least and of greatest magnitude.
    near_small: [__m256; 3],
    near_big: [__m256; 3],
    /// The same for the exit `1/d`.
    far_small: [__m256; 3],
    far_big: [__m256; 3],
    /// Per axis, the node's row of the entry plane and of the exit plane.
    near_row: [usize; 3],
    far_row: [usize; 3],
    /// The least lane `t_min`.
    t_min: __m256,
    /// Whether every lane starts at the same origin (a camera's primary rays). Then the
    /// frustum is tight, and only the leaf children that pass it get the per-lane test: an
    /// inner child inherits the packet's lanes, keyed by the frustum's entry (a lower bound of
    /// every lane's, so the pop still drops the lanes already closer), as Embree's coherent
    /// path tests rays at leaves only — faster on primary rays in the A/B of
    /// `docs/benchmarks-history-2.md` (issue #25, session 9). Where the origins differ (shadow
    /// rays from the hits) the frustum spans them all and passes children no lane enters, so
    /// every child that passes gets the per-lane test (`docs/benchmarks.md`, session 12).
    pub(super) shared_origin: bool,
}

/// The least lane of `x`.
///
/// # Safety
/// The CPU must have AVX2.
#[inline(always)]
pub(super) unsafe fn hmin(x: __m256) -> f32 {
    // SAFETY: AVX2 forwarded from the caller.
    unsafe {
        let m = _mm_min_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps::<1>(x));
        let m = _mm_min_ps(m, _mm_movehl_ps(m, m));
        _mm_cvtss_f32(_mm_min_ss(m, _mm_shuffle_ps::<0b01>(m, m)))
    }
}

/// The greatest lane of `x`.
///
/// # Safety
/// The CPU must have AVX2.
#[inline(always)]
pub(super) unsafe fn hmax(x: __m256) -> f32 {
    // SAFETY: AVX2 forwarded from the caller.
    unsafe {
        let m = _mm_max_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps::<1>(x));
        let m = _mm_max_ps(m, _mm_movehl_ps(m, m));
        _mm_cvtss_f32(_mm_max_ss(m, _mm_shuffle_ps::<0b01>(m, m)))
    }
}

/// `x` in every lane.
///
/// # Safety
/// The CPU must have AVX2.
#[inline(always)]
unsafe fn splat(x: f32) -> __m256 {
    // SAFETY: AVX2 forwarded from the caller.
    unsafe { _mm256_set1_ps(x) }
}

/// `row − o` for one plane of the eight children.
///
/// # Safety
/// The CPU must have AVX2.
#[inline(always)]
unsafe fn dist(row: &[f32; 8], o: __m256) -> __m256 {
    // SAFETY: a node row is 32 bytes inside a 32-byte aligned node; AVX2 forwarded.
    unsafe { _mm256_sub_ps(_mm256_load_ps(row.as_ptr()), o) }
}

impl Frustum {
    /// The frustum of a packet whose rays share their direction signs and have `t_min ≥ 0`,
    /// from the lanes' prescaled values (`Packet::new::<true>`).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[inline(always)]
    pub(super) unsafe fn new(p: &Packet<F8>) -> Self {
        // SAFETY: AVX2 forwarded from the caller.
        unsafe {
            let mut f = Frustum {
                o_near: [_mm256_setzero_ps(); 3],
                o_far: [_mm256_setzero_ps(); 3],
                near_small: [_mm256_setzero_ps(); 3],
                near_big: [_mm256_setzero_ps(); 3],
                far_small: [_mm256_setzero_ps(); 3],
                far_big: [_mm256_setzero_ps(); 3],
                near_row: [0; 3],
                far_row: [0; 3],
                t_min: splat(hmin(p.ray.t_min.raw())),
                shared_origin: true,
            };
            for a in 0..3 {
                let down = p.ray.near_plane[a] == 1;
                let o = p.ray.origin[a].raw();
                let (lo, hi) = (hmin(o), hmax(o));
                f.shared_origin &= lo == hi;
                let (n, x) = (p.ray.inv_near[a].raw(), p.ray.inv_far[a].raw());
                // Up: the entry bound from the greatest origin, the exit from the least;
                // down the other way round. `small`/`big` by magnitude.
                let (on, of, ns, nb, fs, fb) = if down {
                    (lo, hi, hmax(n), hmin(n), hmax(x), hmin(x))
                } else {
                    (hi, lo, hmin(n), hmax(n), hmin(x), hmax(x))
                };
                f.o_near[a] = splat(on);
                f.o_far[a] = splat(of);
                f.near_small[a] = splat(ns);
                f.near_big[a] = splat(nb);
                f.far_small[a] = splat(fs);
                f.far_big[a] = splat(fb);
                f.near_row[a] = 2 * a + down as usize;
                f.far_row[a] = 2 * a + 1 - down as usize;
            }
            f
        }
    }

    /// The occupied children of `node` the frustum enters within `[t_min, t_max]`, and its
    /// entry distance per child (a lower bound of every lane's entry).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[inline(always)]
    pub(super) unsafe fn test(&self, node: &Node8, t_max: __m256) -> (u32, __m256) {
        let b = &node.bounds;
        // SAFETY: AVX2 forwarded; the child codes are a 32-byte aligned row of the node.
        unsafe {
            let mut near = self.t_min;
            let mut far = t_max;
            for a in 0..3 {
                let d0 = dist(&b[self.near_row[a]], self.o_near[a]);
                // `min`/`max` return their second operand on a NaN: the `big` product, NaN
                // whenever either is (see the module documentation).
                let t0 = _mm256_min_ps(
                    _mm256_mul_ps(d0, self.near_small[a]),
                    _mm256_mul_ps(d0, self.near_big[a]),
                );
                let d1 = dist(&b[self.far_row[a]], self.o_far[a]);
                let t1 = _mm256_max_ps(
                    _mm256_mul_ps(d1, self.far_small[a]),
                    _mm256_mul_ps(d1, self.far_big[a]),
                );
                // A NaN bound yields the running bound: that axis does not restrict.
                near = _mm256_max_ps(t0, near);
                far = _mm256_min_ps(t1, far);
            }
            let hit = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(near, far)) as u32;
            let child = _mm256_load_si256(node.child.as_ptr().cast());
            let empty = _mm256_cmpeq_epi32(child, _mm256_set1_epi32(EMPTY_CHILD as i32));
            let empty = _mm256_movemask_ps(_mm256_castsi256_ps(empty)) as u32;
            (hit & !empty, near)
        }
    }
}
