//! The single-ray queries of the 8-wide layout, each one function that reads top to bottom in
//! labelled phases — node test, order, pop, leaf — as Embree's and tinybvh's kernels do:
//!
//! - **node test** (the node intersector, [`node_test`]): the eight child boxes against the
//!   ray in one AVX2 slab test, conservative (`kernel::slab_test`'s argument:
//!   `(plane − o)·(1/d)` with the `2γ(3)` widening folded into the ray's prescaled `1/d`).
//!   The entry and exit rows are chosen at compile time: each query is instantiated once per
//!   ray-direction octant (`NX`, `NY`, `NZ`: the axes the ray travels down);
//! - **order** (the traverser): one hit child is taken directly, two go nearer first, three
//!   or four are sorted by entry distance ([`push_sorted`]), five or more are pushed in the
//!   node's precomputed order for the octant ([`push_ordered`]: one permutation and one
//!   compaction); the nearest is taken next;
//! - **pop**: the top entry, with no distance test. The stack is compacted instead whenever
//!   a hit shortens the ray ([`compact`]), so every entry left on it starts no later than the
//!   closest hit — exactly the entries a test on each pop would let through, at a cost paid
//!   once per hit rather than once per pop (tinybvh's `BVH8_CPU` does the same);
//! - **leaf** (the primitive intersector, [`tri_test`]): the leaf's 4-triangle blocks two at
//!   a time through the watertight test; spheres and cones of a mixed leaf through
//!   `shapes.rs`.
//!
//! Only rays with `t_min ≥ 0` come here (the prescaled node test needs it), and only trees
//! whose depth fits the fixed stack ([`fits`]); the others take the general traversal of
//! `traverse.rs`.
//!
//! Every helper is an `inline(always)` function reached only from the `target_feature`
//! entry points at the bottom, and no closure touches a lane value (a closure is a function
//! of its own, compiled without the feature).

use std::arch::x86_64::*;
use std::mem::MaybeUninit;

use super::kernel::{sure_of_t, SLACK};
use super::node::{leaf_blocks, Node8, TriBlock, LEAF_BIT, MIXED_BIT};
use super::order::COMPRESS;
use super::shapes::{self, At, Best};
use super::simd::F8;
use super::traverse::Tree;
use crate::bvh::traverse::Counter;
use crate::geometry::{closer, t_error_bound, watertight_shear, Hit, Ray};

/// Entries of the fixed stack.
const STACK: usize = 256;
/// Room above the top for a whole node's eight lanes stored at once.
const SPILL: usize = 8;

/// Whether a tree `depth` levels deep fits the fixed stack: a node pushes at most seven
/// siblings, so a path of `depth` nodes holds at most `7·depth` entries.
#[inline(always)]
pub(crate) fn fits(depth: usize) -> bool {
    7 * depth < STACK
}

/// The ray's slab-test values in every lane: origin, and `1/d` prescaled by `1 ∓ 2γ(3)` for
/// the entry and exit planes (see `kernel::slab_test`).
struct SlabRay {
    o: [__m256; 3],
    inv_near: [__m256; 3],
    inv_far: [__m256; 3],
    t_min: __m256,
}

/// # Safety
/// The CPU must have AVX2 (as for every function here).
#[inline(always)]
unsafe fn slab_ray(ray: &Ray) -> SlabRay {
    let (near, far) = (1.0 - SLACK, 1.0 + SLACK);
    let (o, inv) = (ray.origin, ray.inv_dir);
    // SAFETY: forwarded from the caller.
    unsafe {
        SlabRay {
            o: [splat(o.x), splat(o.y), splat(o.z)],
            inv_near: [
                splat(inv.x * near),
                splat(inv.y * near),
                splat(inv.z * near),
            ],
            inv_far: [splat(inv.x * far), splat(inv.y * far), splat(inv.z * far)],
            t_min: splat(ray.t_min),
        }
    }
}

#[inline(always)]
unsafe fn splat(x: f32) -> __m256 {
    // SAFETY: AVX2, forwarded from the caller.
    unsafe { _mm256_set1_ps(x) }
}

/// `(row − o)·inv` for one slab plane of the eight children.
#[inline(always)]
unsafe fn plane(row: &[f32; 8], o: __m256, inv: __m256) -> __m256 {
    // SAFETY: the node's rows are 32-byte aligned (`WideNode` is `align(32)`, a row is 32
    // bytes); AVX2 forwarded from the caller.
    unsafe { _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(row.as_ptr()), o), inv) }
}

/// The node intersector: the lanes whose boxes the ray enters within `[t_min, t_max]`, and
/// their entry distances. A NaN distance (`0·∞`, a ray parallel to a slab with its origin on
/// the plane) is dropped by `max`/`min`, which return their second operand then: that slab
/// does not restrict, as in [`crate::bvh::volume::Aabb::slab_interval`]. Empty slots
/// (`[+∞, −∞]`) enter at `+∞` and never hit.
#[inline(always)]
unsafe fn node_test<const NX: bool, const NY: bool, const NZ: bool>(
    node: &Node8,
    r: &SlabRay,
    t_max: __m256,
) -> (u32, __m256) {
    let b = &node.bounds;
    let (nx, ny, nz) = (NX as usize, NY as usize, NZ as usize);
    // SAFETY: AVX2, forwarded from the caller.
    unsafe {
        let tx0 = plane(&b[nx], r.o[0], r.inv_near[0]);
        let ty0 = plane(&b[2 + ny], r.o[1], r.inv_near[1]);
        let tz0 = plane(&b[4 + nz], r.o[2], r.inv_near[2]);
        let tx1 = plane(&b[1 - nx], r.o[0], r.inv_far[0]);
        let ty1 = plane(&b[3 - ny], r.o[1], r.inv_far[1]);
        let tz1 = plane(&b[5 - nz], r.o[2], r.inv_far[2]);
        let near = _mm256_max_ps(tz0, _mm256_max_ps(ty0, _mm256_max_ps(tx0, r.t_min)));
        let far = _mm256_min_ps(tz1, _mm256_min_ps(ty1, _mm256_min_ps(tx1, t_max)));
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(near, far)) as u32;
        (mask, near)
    }
}

/// The pending children: codes and entry distances in two arrays, uninitialised until
/// pushed.
struct Stack {
    codes: [MaybeUninit<u32>; STACK + SPILL],
    dists: [MaybeUninit<f32>; STACK + SPILL],
    len: usize,
}

impl Stack {
    #[inline(always)]
    fn new() -> Self {
        // SAFETY: arrays of `MaybeUninit` are valid uninitialised, made so as a whole
        // (`[MaybeUninit::uninit(); N]` compiles to a `memset` per ray); only slots below
        // `len`, all written by a push, are read as values.
        unsafe {
            Stack {
                codes: MaybeUninit::uninit().assume_init(),
                dists: MaybeUninit::uninit().assume_init(),
                len: 0,
            }
        }
    }

    #[inline(always)]
    fn push(&mut self, code: u32, near: f32) {
        // `fits` bounds every path below STACK entries; this guards that invariant.
        assert!(self.len < STACK);
        self.codes[self.len].write(code);
        self.dists[self.len].write(near);
        self.len += 1;
    }

    /// Stores eight codes and distances at the top and keeps the first `n`.
    #[inline(always)]
    unsafe fn push8(&mut self, codes: __m256i, dists: __m256, n: usize) {
        assert!(self.len < STACK);
        // SAFETY: eight slots from `len < STACK` lie in both arrays (SPILL); AVX2 forwarded.
        unsafe {
            _mm256_storeu_si256(self.codes.as_mut_ptr().add(self.len).cast(), codes);
            _mm256_storeu_ps(self.dists.as_mut_ptr().add(self.len).cast(), dists);
        }
        self.len += n;
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<u32> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        // SAFETY: slots below the old `len` were written by a push.
        Some(unsafe { self.codes[self.len].assume_init() })
    }
}

/// The lanes of an 8-bit mask's set bits, lowest first, as a permutation.
#[inline(always)]
unsafe fn compress(mask: u32) -> __m256i {
    // SAFETY: AVX2 forwarded; the table has an entry for every 8-bit mask.
    unsafe { _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(COMPRESS[mask as usize & 0xff] as i64)) }
}

/// Drops the entries that start beyond `t` (a hit has just shortened the ray to it), eight
/// at a time, keeping their order. Entries at exactly `t` stay: a tie may still go to a
/// lower primitive index.
#[inline(always)]
unsafe fn compact(stack: &mut Stack, t: f32) {
    let (codes, dists) = (stack.codes.as_mut_ptr(), stack.dists.as_mut_ptr());
    let (mut out, mut i) = (0, 0);
    while i < stack.len {
        // SAFETY: `i < len ≤ STACK`, so eight slots from `i` and from `out ≤ i` lie in the
        // arrays (SPILL). Slots at or past `len` are copied as bits and masked off, never
        // kept: only slots below the new `len` are read as values later. AVX2 forwarded.
        unsafe {
            let c = _mm256_loadu_si256(codes.add(i).cast());
            let d = _mm256_loadu_ps(dists.add(i).cast());
            let live = (1u32 << (stack.len - i).min(8)) - 1;
            let keep = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(d, splat(t))) as u32 & live;
            let pick = compress(keep);
            _mm256_storeu_si256(codes.add(out).cast(), _mm256_permutevar8x32_epi32(c, pick));
            _mm256_storeu_ps(dists.add(out).cast(), _mm256_permutevar8x32_ps(d, pick));
            out += keep.count_ones() as usize;
        }
        i += 8;
    }
    stack.len = out;
}

/// The order phase for three or more hit children: pushes them farthest first in the node's
/// order for the octant whose bits start at `shift`, and takes the nearest off again.
#[inline(always)]
unsafe fn push_ordered(
    node: &Node8,
    mask: u32,
    near: __m256,
    shift: u32,
    stack: &mut Stack,
) -> u32 {
    // SAFETY: the loads read the node's own 32-byte aligned arrays; AVX2 forwarded.
    unsafe {
        let order = _mm256_load_si256(node.order.as_ptr().cast());
        let child = _mm256_load_si256(node.child.as_ptr().cast());
        // Lane j: the slot of the j-th child from the farthest; then which of them were hit.
        let slots = _mm256_and_si256(
            _mm256_srl_epi32(order, _mm_cvtsi32_si128(shift as i32)),
            _mm256_set1_epi32(7),
        );
        let hit = _mm256_slli_epi32(_mm256_srlv_epi32(_mm256_set1_epi32(mask as i32), slots), 31);
        let ordered = _mm256_movemask_ps(_mm256_castsi256_ps(hit)) as u32;
        let sel = _mm256_permutevar8x32_epi32(slots, compress(ordered));
        let codes = _mm256_permutevar8x32_epi32(child, sel);
        stack.push8(
            codes,
            _mm256_permutevar8x32_ps(near, sel),
            mask.count_ones() as usize,
        );
    }
    stack.len -= 1;
    // SAFETY: just pushed.
    unsafe { stack.codes[stack.len].assume_init() }
}

/// The order phase for three or four hit children: sorted by entry distance (farthest
/// pushed first), and the nearest taken — as Embree's traverser sorts small counts. Against
/// the octant order for them: +6 % closest hits on one view, level on another
/// (`docs/benchmarks.md`, issue #24).
#[inline(always)]
fn push_sorted(node: &Node8, mut mask: u32, near: &[f32; 8], stack: &mut Stack) -> u32 {
    let mut e = [(0.0f32, 0u32); 4];
    let mut n = 0;
    while mask != 0 {
        let k = mask.trailing_zeros() as usize;
        mask &= mask - 1;
        // Insertion by descending distance: the farthest first.
        let mut j = n;
        while j > 0 && e[j - 1].0 < near[k] {
            e[j] = e[j - 1];
            j -= 1;
        }
        e[j] = (near[k], node.child[k]);
        n += 1;
    }
    for &(d, code) in &e[..n - 1] {
        stack.push(code, d);
    }
    e[n - 1].1
}

/// Pushes the children in `mask` (two or more) in slot order and takes the last one off
/// again: an any-hit query needs no order.
#[inline(always)]
unsafe fn push_unordered(node: &Node8, mask: u32, stack: &mut Stack) -> u32 {
    // SAFETY: the load reads the node's own aligned array; AVX2 forwarded.
    unsafe {
        let child = _mm256_load_si256(node.child.as_ptr().cast());
        let codes = _mm256_permutevar8x32_epi32(child, compress(mask));
        stack.push8(codes, _mm256_setzero_ps(), mask.count_ones() as usize);
    }
    stack.len -= 1;
    // SAFETY: just pushed.
    unsafe { stack.codes[stack.len].assume_init() }
}

/// What the leaf test reads of the ray beyond the slab values, made the first time the ray
/// reaches a leaf (most rays of a framed view miss the scene's boxes altogether): for the
/// watertight test its frame — `Triangle::intersect_watertight`'s axes `k` and shear `s`, so
/// that the hits are bit-identical —, for Möller–Trumbore the direction in `s` (and `k`
/// unused).
struct Frame {
    k: [usize; 3],
    s: [__m256; 3],
}

#[inline(always)]
unsafe fn frame<const FAST: bool>(ray: &Ray) -> Frame {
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

/// What a leaf test found: the lanes hit (in range, past the error bound of `t`), the lanes
/// that need the scalar test's f64 path, and per lane `t`, the barycentrics' numerators and
/// `1/det` to scale them by.
struct LaneHits {
    hit: u32,
    fallback: u32,
    t: [f32; 8],
    u: [f32; 8],
    v: [f32; 8],
    inv_det: [f32; 8],
}

/// Coordinate `k` of vertex `i` of two blocks: `a` in lanes 0–3, `b` in 4–7.
#[inline(always)]
unsafe fn rows(a: &TriBlock, b: &TriBlock, i: usize, k: usize) -> __m256 {
    // SAFETY: two in-bounds 4-float rows; AVX2 forwarded.
    unsafe { _mm256_loadu2_m128(b.v[i][k].as_ptr(), a.v[i][k].as_ptr()) }
}

/// Vertex `i` of two blocks (`a` in lanes 0–3, `b` in 4–7) in the ray's sheared frame:
/// `Triangle::intersect_watertight`'s `(a_x − s_x·a_z, a_y − s_y·a_z, s_z·a_z)` with
/// `a = v − o` permuted by the frame's axes.
#[inline(always)]
unsafe fn sheared(a: &TriBlock, b: &TriBlock, i: usize, r: &SlabRay, s: &Frame) -> [__m256; 3] {
    let [kx, ky, kz] = s.k;
    let [sx, sy, sz] = s.s;
    // SAFETY: in-bounds 4-float rows of the two blocks; AVX2 forwarded.
    unsafe {
        let ax = _mm256_sub_ps(rows(a, b, i, kx), r.o[kx]);
        let ay = _mm256_sub_ps(rows(a, b, i, ky), r.o[ky]);
        let az = _mm256_sub_ps(rows(a, b, i, kz), r.o[kz]);
        [
            _mm256_sub_ps(ax, _mm256_mul_ps(sx, az)),
            _mm256_sub_ps(ay, _mm256_mul_ps(sy, az)),
            _mm256_mul_ps(sz, az),
        ]
    }
}

/// Lanes where `x` is finite.
#[inline(always)]
unsafe fn finite(x: __m256) -> u32 {
    // SAFETY: AVX2 forwarded.
    unsafe {
        let abs = _mm256_andnot_ps(splat(-0.0), x);
        _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(abs, splat(f32::INFINITY))) as u32
    }
}

#[inline(always)]
unsafe fn to_array(x: __m256) -> [f32; 8] {
    let mut out = [0.0f32; 8];
    // SAFETY: eight floats into an 8-float array; AVX2 forwarded.
    unsafe { _mm256_storeu_ps(out.as_mut_ptr(), x) };
    out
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
unsafe fn tri_test(
    (b0, b1, lanes): (&TriBlock, &TriBlock, u32),
    r: &SlabRay,
    s: &Frame,
    t_max: f32,
) -> Option<LaneHits> {
    // SAFETY: AVX2 forwarded.
    unsafe {
        let [ax, ay, az] = sheared(b0, b1, 0, r, s);
        let [bx, by, bz] = sheared(b0, b1, 1, r, s);
        let [cx, cy, cz] = sheared(b0, b1, 2, r, s);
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
            u: to_array(v),
            v: to_array(w),
            inv_det: to_array(inv_det),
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
unsafe fn mt_test(
    (b0, b1, lanes): (&TriBlock, &TriBlock, u32),
    r: &SlabRay,
    f: &Frame,
    (t_max, best_t): (f32, f32),
) -> Option<LaneHits> {
    let [dx, dy, dz] = f.s;
    // SAFETY: AVX2 forwarded; the rows are the blocks' own.
    unsafe {
        let (v0x, v0y, v0z) = (rows(b0, b1, 0, 0), rows(b0, b1, 0, 1), rows(b0, b1, 0, 2));
        let e1x = _mm256_sub_ps(rows(b0, b1, 1, 0), v0x);
        let e1y = _mm256_sub_ps(rows(b0, b1, 1, 1), v0y);
        let e1z = _mm256_sub_ps(rows(b0, b1, 1, 2), v0z);
        let e2x = _mm256_sub_ps(rows(b0, b1, 2, 0), v0x);
        let e2y = _mm256_sub_ps(rows(b0, b1, 2, 1), v0y);
        let e2z = _mm256_sub_ps(rows(b0, b1, 2, 2), v0z);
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
            u: to_array(u),
            v: to_array(v),
            inv_det: to_array(inv_det),
        })
    }
}

/// The leaf test the tree was built for.
#[inline(always)]
unsafe fn leaf_test<const FAST: bool>(
    pair: (&TriBlock, &TriBlock, u32),
    r: &SlabRay,
    f: &Frame,
    (t_max, best_t): (f32, f32),
) -> Option<LaneHits> {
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
fn block_pairs<'a>(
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
fn lanes_tested(b0: &TriBlock, b1: &TriBlock, lanes: u32) -> u64 {
    (b0.len() + if lanes > 0x0f { b1.len() } else { 0 }) as u64
}

/// A leaf code's triangle blocks, and its mixed leaf (spheres and cones) when it is one.
#[inline(always)]
fn leaf_parts<'a>(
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

/// The octant of a ray: which axes it travels down (the sign bits of `1/d`, so that a −0
/// direction, whose `1/d` is −∞, enters through the max plane).
#[inline(always)]
fn octant(ray: &Ray) -> (bool, bool, bool) {
    let inv = ray.inv_dir;
    (
        inv.x.is_sign_negative(),
        inv.y.is_sign_negative(),
        inv.z.is_sign_negative(),
    )
}

/// The closest hit of a valid ray with `t_min ≥ 0` through an 8-wide tree that [`fits`].
#[inline(always)]
unsafe fn closest<const NX: bool, const NY: bool, const NZ: bool, const FAST: bool, C: Counter>(
    tree: &Tree<'_, 8>,
    ray: &Ray,
    counter: &mut C,
) -> Option<Hit> {
    // SAFETY: AVX2 forwarded from the entry point.
    let r = unsafe { slab_ray(ray) };
    let shift = (NX as u32 | (NY as u32) << 1 | (NZ as u32) << 2) * 3;
    let mut leaf_frame: Option<Frame> = None;
    let mut stack = Stack::new();
    let mut best = Best {
        t: ray.t_max,
        prim: u32::MAX,
        u: 0.0,
        v: 0.0,
        at: At::Tri(0, 0),
    };
    // SAFETY: AVX2 forwarded.
    let mut t_max = unsafe { splat(best.t) };
    let mut cur = 0u32;
    'traverse: loop {
        while cur & LEAF_BIT == 0 {
            // ---- node test ----
            counter.node_visit();
            let node = tree.node(cur);
            // SAFETY: AVX2 forwarded.
            let (mask, near) = unsafe { node_test::<NX, NY, NZ>(node, &r, t_max) };
            if C::ENABLED {
                counter.add_bv_tests(u64::from(node.children()));
                counter.add_bv_hits(u64::from(mask.count_ones()));
            }
            // ---- order ----
            let rest = mask & mask.wrapping_sub(1);
            cur = if mask == 0 {
                // ---- pop (nothing hit here) ----
                match stack.pop() {
                    Some(code) => code,
                    None => break 'traverse,
                }
            } else if rest == 0 {
                node.child[mask.trailing_zeros() as usize]
            } else if rest & (rest - 1) == 0 {
                // Two children: the nearer entry first, the other pushed.
                let (i, j) = (
                    mask.trailing_zeros() as usize,
                    rest.trailing_zeros() as usize,
                );
                // SAFETY: AVX2 forwarded.
                let n = unsafe { to_array(near) };
                let (first, second) = if n[j] < n[i] { (j, i) } else { (i, j) };
                stack.push(node.child[second], n[second]);
                node.child[first]
            } else if mask.count_ones() <= 4 {
                // SAFETY: AVX2 forwarded.
                let n = unsafe { to_array(near) };
                push_sorted(node, mask, &n, &mut stack)
            } else {
                // SAFETY: AVX2 forwarded.
                unsafe { push_ordered(node, mask, near, shift, &mut stack) }
            };
        }
        // ---- leaf ----
        counter.node_visit();
        let before = best.t;
        let (tri_blocks, mixed) = leaf_parts(tree, cur);
        if let Some(leaf) = mixed {
            shapes::closest_in_leaf(tree.shapes, leaf, ray, &mut best, counter);
        }
        if leaf_frame.is_none() {
            // SAFETY: AVX2 forwarded.
            leaf_frame = Some(unsafe { frame::<FAST>(ray) });
        }
        let Some(s) = &leaf_frame else {
            unreachable!("made just above")
        };
        for (b0, b1, lanes, bi) in block_pairs(tree, tri_blocks) {
            if C::ENABLED {
                counter.add_prim_tests(lanes_tested(b0, b1, lanes));
            }
            // SAFETY: AVX2 forwarded.
            let Some(h) =
                (unsafe { leaf_test::<FAST>((b0, b1, lanes), &r, s, (ray.t_max, best.t)) })
            else {
                continue;
            };
            let mut lanes_hit = h.hit | h.fallback;
            while lanes_hit != 0 {
                let lane = lanes_hit.trailing_zeros() as usize;
                lanes_hit &= lanes_hit - 1;
                let (block, l) = if lane < 4 { (b0, lane) } else { (b1, lane - 4) };
                let prim = block.prim[l];
                let (t, u, v) = if h.fallback & (1 << lane) != 0 {
                    let clipped = Ray {
                        t_max: best.t,
                        ..*ray
                    };
                    match block.triangle(l).intersect_watertight(&clipped) {
                        Some(p) => (p.t, p.u, p.v),
                        None => continue,
                    }
                } else {
                    let inv = h.inv_det[lane];
                    (h.t[lane], h.u[lane] * inv, h.v[lane] * inv)
                };
                if closer(t, prim, best.t, best.prim) {
                    let at = At::Tri((bi + lane / 4) as u32, l as u32);
                    best = Best { t, prim, u, v, at };
                }
            }
        }
        if best.t < before {
            // SAFETY: AVX2 forwarded.
            unsafe {
                t_max = splat(best.t);
                compact(&mut stack, best.t);
            }
        }
        // ---- pop ----
        match stack.pop() {
            Some(code) => cur = code,
            None => break,
        }
    }
    if best.prim == u32::MAX {
        return None;
    }
    let (u, v, normal) = shapes::finish(tree.shapes, tree.blocks, ray, &best);
    Some(Hit {
        t: best.t,
        prim: best.prim,
        u,
        v,
        normal,
    })
}

/// Whether a valid ray with `t_min ≥ 0` hits anything in its range, through an 8-wide tree
/// that [`fits`].
#[inline(always)]
unsafe fn any<const NX: bool, const NY: bool, const NZ: bool, const FAST: bool, C: Counter>(
    tree: &Tree<'_, 8>,
    ray: &Ray,
    counter: &mut C,
) -> bool {
    // SAFETY: AVX2 forwarded from the entry point.
    let (r, t_max) = unsafe { (slab_ray(ray), splat(ray.t_max)) };
    let mut leaf_frame: Option<Frame> = None;
    let mut stack = Stack::new();
    let mut cur = 0u32;
    loop {
        while cur & LEAF_BIT == 0 {
            // ---- node test ----
            counter.node_visit();
            let node = tree.node(cur);
            // SAFETY: AVX2 forwarded.
            let (mask, _) = unsafe { node_test::<NX, NY, NZ>(node, &r, t_max) };
            if C::ENABLED {
                counter.add_bv_tests(u64::from(node.children()));
                counter.add_bv_hits(u64::from(mask.count_ones()));
            }
            // ---- order: any hit will do, children in slot order ----
            cur = if mask == 0 {
                // ---- pop (nothing hit here) ----
                match stack.pop() {
                    Some(code) => code,
                    None => return false,
                }
            } else if mask & (mask - 1) == 0 {
                node.child[mask.trailing_zeros() as usize]
            } else {
                // SAFETY: AVX2 forwarded.
                unsafe { push_unordered(node, mask, &mut stack) }
            };
        }
        // ---- leaf ----
        counter.node_visit();
        let (tri_blocks, mixed) = leaf_parts(tree, cur);
        if let Some(leaf) = mixed {
            if shapes::any_in_leaf(tree.shapes, leaf, ray, counter) {
                return true;
            }
        }
        if leaf_frame.is_none() {
            // SAFETY: AVX2 forwarded.
            leaf_frame = Some(unsafe { frame::<FAST>(ray) });
        }
        let Some(s) = &leaf_frame else {
            unreachable!("made just above")
        };
        for (b0, b1, lanes, _) in block_pairs(tree, tri_blocks) {
            if C::ENABLED {
                counter.add_prim_tests(lanes_tested(b0, b1, lanes));
            }
            // SAFETY: AVX2 forwarded.
            let Some(h) =
                (unsafe { leaf_test::<FAST>((b0, b1, lanes), &r, s, (ray.t_max, ray.t_max)) })
            else {
                continue;
            };
            if h.hit != 0 {
                return true;
            }
            let mut fb = h.fallback;
            while fb != 0 {
                let lane = fb.trailing_zeros() as usize;
                fb &= fb - 1;
                let (block, l) = if lane < 4 { (b0, lane) } else { (b1, lane - 4) };
                if block.triangle(l).intersect_watertight(ray).is_some() {
                    return true;
                }
            }
        }
        // ---- pop ----
        match stack.pop() {
            Some(code) => cur = code,
            None => return false,
        }
    }
}

/// Picks the instantiation of `$query` for the ray's octant and the tree's leaf test.
macro_rules! by_octant {
    ($query:ident, $tree:expr, $ray:expr, $c:expr) => {
        match ($tree.fast, octant($ray)) {
            (false, (false, false, false)) => {
                $query::<false, false, false, false, C>($tree, $ray, $c)
            }
            (false, (false, false, true)) => {
                $query::<false, false, true, false, C>($tree, $ray, $c)
            }
            (false, (false, true, false)) => {
                $query::<false, true, false, false, C>($tree, $ray, $c)
            }
            (false, (false, true, true)) => $query::<false, true, true, false, C>($tree, $ray, $c),
            (false, (true, false, false)) => {
                $query::<true, false, false, false, C>($tree, $ray, $c)
            }
            (false, (true, false, true)) => $query::<true, false, true, false, C>($tree, $ray, $c),
            (false, (true, true, false)) => $query::<true, true, false, false, C>($tree, $ray, $c),
            (false, (true, true, true)) => $query::<true, true, true, false, C>($tree, $ray, $c),
            (true, (false, false, false)) => {
                $query::<false, false, false, true, C>($tree, $ray, $c)
            }
            (true, (false, false, true)) => $query::<false, false, true, true, C>($tree, $ray, $c),
            (true, (false, true, false)) => $query::<false, true, false, true, C>($tree, $ray, $c),
            (true, (false, true, true)) => $query::<false, true, true, true, C>($tree, $ray, $c),
            (true, (true, false, false)) => $query::<true, false, false, true, C>($tree, $ray, $c),
            (true, (true, false, true)) => $query::<true, false, true, true, C>($tree, $ray, $c),
            (true, (true, true, false)) => $query::<true, true, false, true, C>($tree, $ray, $c),
            (true, (true, true, true)) => $query::<true, true, true, true, C>($tree, $ray, $c),
        }
    };
}

/// The closest hit of a valid ray with `t_min ≥ 0` through an 8-wide tree that [`fits`].
///
/// # Safety
/// The CPU must have AVX2 and POPCNT ([`NodeWidth::eight_available`](super::NodeWidth::eight_available)).
#[target_feature(enable = "avx2,popcnt")]
pub(crate) unsafe fn closest_hit<C: Counter>(
    tree: &Tree<'_, 8>,
    ray: &Ray,
    c: &mut C,
) -> Option<Hit> {
    debug_assert!(ray.t_min >= 0.0 && fits(tree.depth));
    // SAFETY: this function runs with AVX2.
    unsafe { by_octant!(closest, tree, ray, c) }
}

/// Whether a valid ray with `t_min ≥ 0` hits anything, through an 8-wide tree that [`fits`].
///
/// # Safety
/// As [`closest_hit`].
#[target_feature(enable = "avx2,popcnt")]
pub(crate) unsafe fn any_hit<C: Counter>(tree: &Tree<'_, 8>, ray: &Ray, c: &mut C) -> bool {
    debug_assert!(ray.t_min >= 0.0 && fits(tree.depth));
    // SAFETY: this function runs with AVX2.
    unsafe { by_octant!(any, tree, ray, c) }
}
