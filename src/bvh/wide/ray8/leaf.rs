//! The primitive intersectors of the 8-wide single rays: the watertight test and
//! Möller–Trumbore on two 4-triangle blocks at once, and the leaf's blocks as the tests take
//! them.

use std::arch::x86_64::*;

use super::super::kernel::{sure_of_t, LaneHits};
use super::super::node::{leaf_blocks, TriBlock, MIXED_BIT};
use super::super::shapes;
use super::super::simd::F8;
use super::super::traverse::Tree;
use super::arena::Tri8;
use super::{finite, splat, to_array, SlabRay};
use crate::geometry::{t_error_bound, watertight_shear, Ray};

/// What the leaf test reads of the ray beyond the slab values, made the first time the ray
/// reaches a leaf (most rays of a framed view miss the scene's boxes altogether): for the
/// watertight test its frame — `Triangle::intersect_watertight`'s axes `k` and shear `s`, so
/// that the hits are bit-identical —, for Möller–Trumbore the direction in `s` (and `k`
/// unused).
pub(super) struct Frame {
    k: [usize; 3],
    s: [__m256; 3],
}

#[inline(always)]
pub(super) unsafe fn frame<const FAST: bool>(ray: &Ray) -> Frame {
    // SAFETY (the splats): AVX2 forwarded.
    unsafe {
        if FAST {
            let d = ray.dir;
            Frame {
                k: [0, 1, 2],
                s: [splat(d.x), splat(d.y), splat(d.z)],
            }
        } else {
            let (k, [sx, sy, sz]) = watertight_shear(ray.dir);
            Frame {
                k,
                s: [splat(sx), splat(sy), splat(sz)],
            }
        }
    }
}

/// Where a leaf test reads its eight lanes of vertex coordinates from.
pub(super) trait Rows {
    /// Whether rows 1 and 2 hold the edges `v1 − v0`, `v2 − v0` rather than vertices.
    const EDGES: bool = false;

    /// Coordinate `k` of vertex `i` of the eight lanes.
    ///
    /// # Safety
    /// AVX2, as for every function here.
    unsafe fn row(&self, i: usize, k: usize) -> __m256;
}

/// Two blocks: `a` in lanes 0–3, `b` in 4–7.
impl Rows for (&TriBlock, &TriBlock) {
    #[inline(always)]
    unsafe fn row(&self, i: usize, k: usize) -> __m256 {
        // SAFETY: two in-bounds 4-float rows; AVX2 forwarded.
        unsafe { _mm256_loadu2_m128(self.1.v[i][k].as_ptr(), self.0.v[i][k].as_ptr()) }
    }
}

/// An arena's 8-lane block: whole aligned rows.
impl Rows for &Tri8 {
    #[inline(always)]
    unsafe fn row(&self, i: usize, k: usize) -> __m256 {
        // SAFETY: an in-bounds 8-float row, 32-byte aligned (`Tri8` is `align(64)` and its
        // rows are 32 bytes); AVX2 forwarded.
        unsafe { _mm256_load_ps(self.v[i][k].as_ptr()) }
    }
}

/// An arena's 8-lane block of `v0` and edges (a fast tree's arena).
pub(super) struct Edges<'a>(pub &'a Tri8);

impl Rows for Edges<'_> {
    const EDGES: bool = true;
    #[inline(always)]
    unsafe fn row(&self, i: usize, k: usize) -> __m256 {
        // SAFETY: as for `&Tri8`.
        unsafe { _mm256_load_ps(self.0.v[i][k].as_ptr()) }
    }
}

#[inline(always)]
unsafe fn rows<R: Rows>(b: &R, i: usize, k: usize) -> __m256 {
    // SAFETY: forwarded.
    unsafe { b.row(i, k) }
}

/// Vertex `i` of two blocks (`a` in lanes 0–3, `b` in 4–7) in the ray's sheared frame:
/// `Triangle::intersect_watertight`'s `(a_x − s_x·a_z, a_y − s_y·a_z, s_z·a_z)` with
/// `a = v − o` permuted by the frame's axes.
#[inline(always)]
unsafe fn sheared<R: Rows>(b: &R, i: usize, r: &SlabRay, s: &Frame) -> [__m256; 3] {
    let [kx, ky, kz] = s.k;
    let [sx, sy, sz] = s.s;
    // SAFETY: in-bounds 4-float rows of the two blocks; AVX2 forwarded.
    unsafe {
        let ax = _mm256_sub_ps(rows(b, i, kx), r.o[kx]);
        let ay = _mm256_sub_ps(rows(b, i, ky), r.o[ky]);
        let az = _mm256_sub_ps(rows(b, i, kz), r.o[kz]);
        [
            _mm256_sub_ps(ax, _mm256_mul_ps(sx, az)),
            _mm256_sub_ps(ay, _mm256_mul_ps(sy, az)),
            _mm256_mul_ps(sz, az),
        ]
    }
}

/// The primitive intersector, watertight: `Triangle::intersect_watertight` on eight lanes,
/// the same operations in the same order (no fused multiply-add) on exact copies of the
/// vertices. `lanes` masks the lanes that count (a lone block's padding). `None` when no lane
/// can hit — decided from the edge functions' signs before anything else is computed.
///
/// That early decision is exact: a lane with two edge functions of opposite signs, both
/// non-NaN and non-zero, misses in the scalar test whichever path it takes there (a non-zero
/// `fl(a) − fl(b)`, or an overflow to ±∞, has the exact sign of `a − b` for the rounded
/// products, and the scalar test's f64 path recomputes those products exactly).
#[inline(always)]
unsafe fn tri_test<R: Rows>(
    (b, lanes): (&R, u32),
    r: &SlabRay,
    s: &Frame,
    t_max: f32,
) -> Option<LaneHits<8>> {
    // SAFETY: AVX2 forwarded.
    unsafe {
        let [ax, ay, az] = sheared(b, 0, r, s);
        let [bx, by, bz] = sheared(b, 1, r, s);
        let [cx, cy, cz] = sheared(b, 2, r, s);
        let u = _mm256_sub_ps(_mm256_mul_ps(cx, by), _mm256_mul_ps(cy, bx));
        let v = _mm256_sub_ps(_mm256_mul_ps(ax, cy), _mm256_mul_ps(ay, cx));
        let w = _mm256_sub_ps(_mm256_mul_ps(bx, ay), _mm256_mul_ps(by, ax));
        let zero = _mm256_setzero_ps();
        let negative = _mm256_or_ps(
            _mm256_or_ps(
                _mm256_cmp_ps::<_CMP_LT_OQ>(u, zero),
                _mm256_cmp_ps::<_CMP_LT_OQ>(v, zero),
            ),
            _mm256_cmp_ps::<_CMP_LT_OQ>(w, zero),
        );
        let positive = _mm256_or_ps(
            _mm256_or_ps(
                _mm256_cmp_ps::<_CMP_GT_OQ>(u, zero),
                _mm256_cmp_ps::<_CMP_GT_OQ>(v, zero),
            ),
            _mm256_cmp_ps::<_CMP_GT_OQ>(w, zero),
        );
        let exact_zero = _mm256_or_ps(
            _mm256_or_ps(
                _mm256_cmp_ps::<_CMP_EQ_OQ>(u, zero),
                _mm256_cmp_ps::<_CMP_EQ_OQ>(v, zero),
            ),
            _mm256_cmp_ps::<_CMP_EQ_OQ>(w, zero),
        );
        let inside = !(_mm256_movemask_ps(_mm256_and_ps(negative, positive)) as u32) & lanes;
        let exact_zero = _mm256_movemask_ps(exact_zero) as u32 & lanes;
        if inside | exact_zero == 0 {
            return None;
        }
        let det = _mm256_add_ps(_mm256_add_ps(u, v), w);
        let t_scaled = _mm256_add_ps(
            _mm256_add_ps(_mm256_mul_ps(u, az), _mm256_mul_ps(v, bz)),
            _mm256_mul_ps(w, cz),
        );
        // The scalar test's f64 path: an edge function of exactly zero, or an overflow.
        let fallback = (exact_zero | !(finite(t_scaled) & finite(det))) & lanes;
        // Same signs, none zero: `det` cannot be zero either.
        let mut hit = inside & !fallback;
        let inv_det = _mm256_div_ps(splat(1.0), det);
        let t = _mm256_mul_ps(t_scaled, inv_det);
        if hit != 0 {
            let in_range = _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_LE_OQ>(r.t_min, t),
                _mm256_cmp_ps::<_CMP_LE_OQ>(t, splat(t_max)),
            );
            hit &= _mm256_movemask_ps(in_range) as u32 & finite(t);
        }
        if hit != 0 {
            // The scalar test also rejects a `t` within its own rounding error bound
            // (pbrt-v4's δt, in f64): only lanes the cheap f32 bound cannot vouch for go
            // through that.
            let sure = sure_of_t::<8, F8>(
                F8::from_raw(t),
                [ax, ay, az, bx, by, bz, cx, cy, cz].map(F8::from_raw),
                [u, v, w].map(F8::from_raw),
                F8::from_raw(inv_det),
            );
            let mut unsure = hit & !sure;
            if unsure != 0 {
                let xs = [to_array(ax), to_array(bx), to_array(cx)];
                let ys = [to_array(ay), to_array(by), to_array(cy)];
                let zs = [to_array(az), to_array(bz), to_array(cz)];
                let es = [to_array(u), to_array(v), to_array(w)];
                let (dets, ts) = (to_array(det), to_array(t));
                while unsure != 0 {
                    let lane = unsure.trailing_zeros() as usize;
                    unsure &= unsure - 1;
                    let at = |a: &[[f32; 8]; 3]| a.map(|x| f64::from(x[lane]));
                    let bound =
                        t_error_bound(at(&xs), at(&ys), at(&zs), at(&es), dets[lane].into());
                    if !(f64::from(ts[lane]) > bound) {
                        hit &= !(1 << lane);
                    }
                }
            }
        }
        if hit | fallback == 0 {
            return None;
        }
        Some(LaneHits {
            hit,
            fallback,
            t: to_array(t),
            u: to_array(_mm256_mul_ps(v, inv_det)),
            v: to_array(_mm256_mul_ps(w, inv_det)),
        })
    }
}

/// `a × b` on lanes, as glam's `Vec3::cross` orders it.
#[inline(always)]
unsafe fn cross([ax, ay, az]: [__m256; 3], [bx, by, bz]: [__m256; 3]) -> [__m256; 3] {
    // SAFETY: AVX2 forwarded.
    unsafe {
        [
            _mm256_sub_ps(_mm256_mul_ps(ay, bz), _mm256_mul_ps(by, az)),
            _mm256_sub_ps(_mm256_mul_ps(az, bx), _mm256_mul_ps(bz, ax)),
            _mm256_sub_ps(_mm256_mul_ps(ax, by), _mm256_mul_ps(bx, ay)),
        ]
    }
}

/// `a · b` on lanes, as glam's `Vec3::dot` orders it.
#[inline(always)]
unsafe fn dot([ax, ay, az]: [__m256; 3], [bx, by, bz]: [__m256; 3]) -> __m256 {
    // SAFETY: AVX2 forwarded.
    unsafe {
        _mm256_add_ps(
            _mm256_add_ps(_mm256_mul_ps(ax, bx), _mm256_mul_ps(ay, by)),
            _mm256_mul_ps(az, bz),
        )
    }
}

/// The primitive intersector, fast: Möller–Trumbore on eight lanes, exactly
/// [`crate::geometry::Triangle::intersect_fast`]'s operations in its order (edges from the
/// stored vertices, the decision on `u`, `v` and `t·det` with `det` made positive, the
/// division only for lanes that pass). Its range test is the ray's own, as the scalar
/// test's; `best_t` only prefilters, by a bound that keeps every lane whose divided `t`
/// could still reach `best_t` (`t·det ≤ fl(best_t·det)·(1 + 2⁻²⁰)`, above the three
/// roundings between them), so a tie at `best_t` is never lost.
#[inline(always)]
unsafe fn mt_test<R: Rows>(
    (b, lanes): (&R, u32),
    r: &SlabRay,
    f: &Frame,
    (t_max, best_t): (f32, f32),
) -> Option<LaneHits<8>> {
    let [dx, dy, dz] = f.s;
    // SAFETY: AVX2 forwarded; the rows are the blocks' own.
    unsafe {
        let (v0x, v0y, v0z) = (rows(b, 0, 0), rows(b, 0, 1), rows(b, 0, 2));
        let (e1x, e1y, e1z, e2x, e2y, e2z) = if R::EDGES {
            (
                rows(b, 1, 0),
                rows(b, 1, 1),
                rows(b, 1, 2),
                rows(b, 2, 0),
                rows(b, 2, 1),
                rows(b, 2, 2),
            )
        } else {
            (
                _mm256_sub_ps(rows(b, 1, 0), v0x),
                _mm256_sub_ps(rows(b, 1, 1), v0y),
                _mm256_sub_ps(rows(b, 1, 2), v0z),
                _mm256_sub_ps(rows(b, 2, 0), v0x),
                _mm256_sub_ps(rows(b, 2, 1), v0y),
                _mm256_sub_ps(rows(b, 2, 2), v0z),
            )
        };
        let [px, py, pz] = cross([dx, dy, dz], [e2x, e2y, e2z]);
        let det = dot([e1x, e1y, e1z], [px, py, pz]);
        let (sx, sy, sz) = (
            _mm256_sub_ps(r.o[0], v0x),
            _mm256_sub_ps(r.o[1], v0y),
            _mm256_sub_ps(r.o[2], v0z),
        );
        let [qx, qy, qz] = cross([sx, sy, sz], [e1x, e1y, e1z]);
        let sign = _mm256_and_ps(det, splat(-0.0));
        let det = _mm256_xor_ps(det, sign);
        let u = _mm256_xor_ps(dot([sx, sy, sz], [px, py, pz]), sign);
        let v = _mm256_xor_ps(dot([dx, dy, dz], [qx, qy, qz]), sign);
        let t = _mm256_xor_ps(dot([e2x, e2y, e2z], [qx, qy, qz]), sign);
        let zero = _mm256_setzero_ps();
        let inside = _mm256_and_ps(
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GE_OQ>(u, zero),
                _mm256_cmp_ps::<_CMP_GE_OQ>(v, zero),
            ),
            _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_add_ps(u, v), det),
        );
        let mut hit = _mm256_movemask_ps(inside) as u32 & lanes;
        if hit == 0 {
            return None;
        }
        let near = _mm256_mul_ps(r.t_min, det);
        let far = _mm256_mul_ps(splat(t_max), det);
        let reach = _mm256_mul_ps(
            _mm256_mul_ps(splat(best_t), det),
            splat(1.0 + 1.0 / 1048576.0),
        );
        let ok = _mm256_and_ps(
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GE_OQ>(t, near),
                _mm256_cmp_ps::<_CMP_LE_OQ>(t, far),
            ),
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_LE_OQ>(t, reach),
                _mm256_cmp_ps::<_CMP_GT_OQ>(det, zero),
            ),
        );
        hit &= _mm256_movemask_ps(ok) as u32 & finite(det);
        if hit == 0 {
            return None;
        }
        let inv_det = _mm256_div_ps(splat(1.0), det);
        Some(LaneHits {
            hit,
            fallback: 0,
            t: to_array(_mm256_mul_ps(t, inv_det)),
            u: to_array(_mm256_mul_ps(u, inv_det)),
            v: to_array(_mm256_mul_ps(v, inv_det)),
        })
    }
}

/// The leaf test the tree was built for.
#[inline(always)]
pub(super) unsafe fn leaf_test<const FAST: bool, R: Rows>(
    pair: (&R, u32),
    r: &SlabRay,
    f: &Frame,
    (t_max, best_t): (f32, f32),
) -> Option<LaneHits<8>> {
    // SAFETY: AVX2 forwarded.
    unsafe {
        if FAST {
            mt_test(pair, r, f, (t_max, best_t))
        } else {
            tri_test(pair, r, f, best_t)
        }
    }
}

/// A leaf's triangle blocks two per test: the blocks, the lanes that count, and the index
/// of the first.
#[inline(always)]
pub(super) fn block_pairs<'a>(
    tree: &'a Tree<'_, 8>,
    blocks: std::ops::Range<usize>,
) -> impl Iterator<Item = (&'a TriBlock, &'a TriBlock, u32, usize)> + 'a {
    let end = blocks.end;
    blocks.step_by(2).map(move |bi| {
        let pair = bi + 1 < end;
        let lanes = if pair { 0xff } else { 0x0f };
        (tree.block(bi), tree.block(bi + pair as usize), lanes, bi)
    })
}

/// Distinct triangles among a test's lanes, for the counters.
#[inline(always)]
pub(super) fn lanes_tested(b0: &TriBlock, b1: &TriBlock, lanes: u32) -> u64 {
    (b0.len() + if lanes > 0x0f { b1.len() } else { 0 }) as u64
}

/// A leaf code's triangle blocks, and its mixed leaf (spheres and cones) when it is one.
#[inline(always)]
pub(super) fn leaf_parts<'a>(
    tree: &'a Tree<'_, 8>,
    code: u32,
) -> (std::ops::Range<usize>, Option<&'a shapes::MixedLeaf>) {
    if code & MIXED_BIT == 0 {
        (leaf_blocks(code), None)
    } else {
        let leaf = tree.shapes.leaf(code);
        (leaf.tri_blocks(), Some(leaf))
    }
}
