//! The traverser's stack: pending children with their entry distances, pushed eight lanes
//! at a time, popped without a distance test, and compacted when a hit shortens the ray.

use std::arch::x86_64::*;
use std::mem::MaybeUninit;

use super::super::node::Node8;
use super::super::order::COMPRESS;
use super::splat;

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

/// The pending children: codes and entry distances in two arrays, uninitialised until
/// pushed.
pub(super) struct Stack {
    codes: [MaybeUninit<u32>; STACK + SPILL],
    dists: [MaybeUninit<f32>; STACK + SPILL],
    len: usize,
}

impl Stack {
    #[inline(always)]
    pub(super) fn new() -> Self {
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
    pub(super) fn push(&mut self, code: u32, near: f32) {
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
    pub(super) fn pop(&mut self) -> Option<u32> {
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
pub(super) unsafe fn compact(stack: &mut Stack, t: f32) {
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
pub(super) unsafe fn push_ordered(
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
pub(super) fn push_sorted(node: &Node8, mut mask: u32, near: &[f32; 8], stack: &mut Stack) -> u32 {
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
pub(super) unsafe fn push_unordered(node: &Node8, mask: u32, stack: &mut Stack) -> u32 {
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
