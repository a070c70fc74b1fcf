//! The traversal stack and the order in which a node's hit children are visited.
//!
//! A node's hit children are pushed farthest first in the node's precomputed order for the
//! ray's direction octant ([`WideNode::order`]), and the nearest is taken at once: no sort
//! by entry distance. Eight wide that is branch-free: one permutation of the slots into
//! the octant's order, one compaction of the hit ones (a 256-entry table), and one
//! eight-lane store each of the codes and the entry distances onto a structure-of-arrays
//! stack. Four wide (SSE2 has no variable permutation) it is a loop over the four slots in
//! the same order.

use std::mem::MaybeUninit;

use super::node::WideNode;
#[cfg(target_arch = "x86_64")]
use super::simd::F8;
use super::simd::{Lanes, F4};

/// Stack entries held in place (2 KiB, left uninitialised); deeper trees use a heap stack.
const INLINE_STACK: usize = 256;

/// Room above the deepest entry for a whole node's children stored at once.
const SPILL: usize = 8;

/// The pending children: codes and their entry distances, in two arrays.
pub(crate) struct Stack<'a> {
    codes: &'a mut [MaybeUninit<u32>],
    dists: &'a mut [MaybeUninit<f32>],
    len: usize,
}

/// The storage of a [`Stack`]: in place for ordinary trees, on the heap for deep ones.
pub(crate) struct StackSpace {
    codes: [MaybeUninit<u32>; INLINE_STACK + SPILL],
    dists: [MaybeUninit<f32>; INLINE_STACK + SPILL],
    heap_codes: Vec<MaybeUninit<u32>>,
    heap_dists: Vec<MaybeUninit<f32>>,
}

impl StackSpace {
    #[inline(always)]
    pub(crate) fn new() -> Self {
        // Uninitialised as a whole: `[MaybeUninit::uninit(); N]` compiled to a 2 KiB
        // `memset` of zeros per ray (the two arrays, in the 8-wide entry point's prologue),
        // 12.8 % of all samples of a close view's closest hits (`perf`, armadillo-back).
        // SAFETY: an array of `MaybeUninit` is valid uninitialised (the pattern of
        // `MaybeUninit`'s documentation); `Stack` reads only the slots it wrote.
        let (codes, dists) = unsafe {
            (
                MaybeUninit::<[MaybeUninit<u32>; INLINE_STACK + SPILL]>::uninit().assume_init(),
                MaybeUninit::<[MaybeUninit<f32>; INLINE_STACK + SPILL]>::uninit().assume_init(),
            )
        };
        Self {
            codes,
            dists,
            heap_codes: Vec::new(),
            heap_dists: Vec::new(),
        }
    }

    /// A stack for a tree of `width`-wide nodes `depth` levels deep. A node pushes at most
    /// `width − 1` siblings, so a path of `depth` nodes never holds more than
    /// `(width − 1)·depth` entries; [`SPILL`] more make room for the eight-lane stores.
    #[inline(always)]
    pub(crate) fn stack(&mut self, width: usize, depth: usize) -> Stack<'_> {
        let need = (width - 1) * depth + 1;
        if need <= INLINE_STACK {
            Stack {
                codes: &mut self.codes,
                dists: &mut self.dists,
                len: 0,
            }
        } else {
            self.heap_codes.resize(need + SPILL, MaybeUninit::uninit());
            self.heap_dists.resize(need + SPILL, MaybeUninit::uninit());
            Stack {
                codes: &mut self.heap_codes,
                dists: &mut self.heap_dists,
                len: 0,
            }
        }
    }
}

impl Stack<'_> {
    #[inline(always)]
    pub(crate) fn push(&mut self, code: u32, near: f32) {
        // No path exceeds the capacity (see `StackSpace::stack`); the check stays as a
        // cheap, well-predicted guard against a broken invariant.
        assert!(self.len < self.codes.len());
        // SAFETY: just checked (`dists` is as long as `codes`).
        unsafe {
            self.codes.get_unchecked_mut(self.len).write(code);
            self.dists.get_unchecked_mut(self.len).write(near);
        }
        self.len += 1;
    }

    /// Takes the top entry.
    #[inline(always)]
    pub(crate) fn pop(&mut self) -> Option<(u32, f32)> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        // SAFETY: entries below `len` were written by `push` or `push8`.
        unsafe {
            Some((
                self.codes.get_unchecked(self.len).assume_init(),
                self.dists.get_unchecked(self.len).assume_init(),
            ))
        }
    }

    /// Takes the top code of a stack just pushed to (not empty).
    #[inline(always)]
    fn pop_pushed(&mut self) -> u32 {
        debug_assert!(self.len > 0);
        self.len -= 1;
        // SAFETY: the caller has just pushed, so the entry exists.
        unsafe { self.codes.get_unchecked(self.len).assume_init() }
    }
}

/// How a node's hit children go onto the stack, per width.
pub(crate) trait Order<const W: usize>: Lanes<W> {
    /// Pushes the children in `mask` (the node test's hits, two or more) with their entry
    /// distances `near`, farthest first in the node's order for the octant whose order bits
    /// start at `shift` ([`WideNode::order`]), and takes the nearest off again: its code.
    fn descend(node: &WideNode<W>, mask: u32, near: Self, shift: u32, stack: &mut Stack<'_>)
        -> u32;

    /// Pushes the children in `mask` (two or more) in slot order and takes the last pushed
    /// off again: an any-hit query needs no order.
    ///
    /// # Safety
    /// The CPU must run `Self` (see [`Lanes`]).
    unsafe fn push_hits(node: &WideNode<W>, mask: u32, stack: &mut Stack<'_>) -> u32;
}

impl Order<4> for F4 {
    #[inline(always)]
    fn descend(node: &WideNode<4>, mask: u32, near: F4, shift: u32, stack: &mut Stack<'_>) -> u32 {
        let near = near.to_array();
        for j in 0..4 {
            let k = (node.order[j] >> shift & 3) as usize;
            if mask >> k & 1 != 0 {
                stack.push(node.child[k], near[k]);
            }
        }
        stack.pop_pushed()
    }

    #[inline(always)]
    unsafe fn push_hits(node: &WideNode<4>, mask: u32, stack: &mut Stack<'_>) -> u32 {
        let mut m = mask;
        while m != 0 {
            let k = m.trailing_zeros() as usize;
            m &= m - 1;
            stack.push(node.child[k], 0.0);
        }
        stack.pop_pushed()
    }
}

/// For each 8-bit mask, the positions of its set bits, lowest first, one per byte.
#[cfg(target_arch = "x86_64")]
pub(crate) static COMPRESS: [u64; 256] = {
    let mut table = [0u64; 256];
    let mut m = 0;
    while m < 256 {
        let (mut bits, mut n, mut k) = (0u64, 0, 0);
        while k < 8 {
            if m >> k & 1 != 0 {
                bits |= (k as u64) << (8 * n);
                n += 1;
            }
            k += 1;
        }
        table[m] = bits;
        m += 1;
    }
    table
};

#[cfg(target_arch = "x86_64")]
impl Stack<'_> {
    /// Stores eight codes and distances at the top and keeps the first `n`.
    ///
    /// # Safety
    /// The CPU must have AVX2 and POPCNT ([`NodeWidth::eight_available`](super::NodeWidth::eight_available)).
    #[inline]
    #[target_feature(enable = "avx2,popcnt")]
    unsafe fn push8(
        &mut self,
        codes: std::arch::x86_64::__m256i,
        dists: std::arch::x86_64::__m256,
        n: usize,
    ) {
        use std::arch::x86_64::*;
        // Room for all eight lanes: the capacity has SPILL entries above any path's need.
        assert!(self.len + SPILL <= self.codes.len());
        // SAFETY: eight entries from `len` on lie in both arrays (just checked).
        unsafe {
            _mm256_storeu_si256(self.codes.as_mut_ptr().add(self.len).cast(), codes);
            _mm256_storeu_ps(self.dists.as_mut_ptr().add(self.len).cast(), dists);
        }
        self.len += n;
    }
}

/// [`Order::descend`] eight wide. A `target_feature` function, so that its intrinsics
/// inline into it (and it into the AVX2 traversal).
///
/// # Safety
/// The CPU must have AVX2 and POPCNT ([`NodeWidth::eight_available`](super::NodeWidth::eight_available)).
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn descend8(
    node: &WideNode<8>,
    mask: u32,
    near: std::arch::x86_64::__m256,
    shift: u32,
    stack: &mut Stack<'_>,
) -> u32 {
    use std::arch::x86_64::*;
    // SAFETY: the loads read the node's own arrays.
    let (order, child) = unsafe {
        (
            _mm256_loadu_si256(node.order.as_ptr().cast()),
            _mm256_loadu_si256(node.child.as_ptr().cast()),
        )
    };
    // Lane j: the slot of the j-th child from the farthest.
    let slots = _mm256_and_si256(
        _mm256_srl_epi32(order, _mm_cvtsi32_si128(shift as i32)),
        _mm256_set1_epi32(7),
    );
    // Which of them were hit, in that order.
    let hit = _mm256_slli_epi32(_mm256_srlv_epi32(_mm256_set1_epi32(mask as i32), slots), 31);
    let ordered = _mm256_movemask_ps(_mm256_castsi256_ps(hit)) as usize;
    let pick = _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(COMPRESS[ordered] as i64));
    let sel = _mm256_permutevar8x32_epi32(slots, pick);
    let codes = _mm256_permutevar8x32_epi32(child, sel);
    let dists = _mm256_permutevar8x32_ps(near, sel);
    // SAFETY: AVX2 is this function's own requirement.
    unsafe { stack.push8(codes, dists, mask.count_ones() as usize) };
    stack.pop_pushed()
}

/// [`Order::push_hits`] eight wide.
///
/// # Safety
/// The CPU must have AVX2 and POPCNT ([`NodeWidth::eight_available`](super::NodeWidth::eight_available)).
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn push_hits8(node: &WideNode<8>, mask: u32, stack: &mut Stack<'_>) -> u32 {
    use std::arch::x86_64::*;
    // SAFETY: the load reads the node's own array.
    let child = unsafe { _mm256_loadu_si256(node.child.as_ptr().cast()) };
    let pick = _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(COMPRESS[mask as usize] as i64));
    let codes = _mm256_permutevar8x32_epi32(child, pick);
    // SAFETY: AVX2 is this function's own requirement.
    unsafe { stack.push8(codes, _mm256_setzero_ps(), mask.count_ones() as usize) };
    stack.pop_pushed()
}

#[cfg(target_arch = "x86_64")]
impl Order<8> for F8 {
    #[inline(always)]
    fn descend(node: &WideNode<8>, mask: u32, near: F8, shift: u32, stack: &mut Stack<'_>) -> u32 {
        // SAFETY: an `F8` exists, so the CPU has AVX2.
        unsafe { descend8(node, mask, near.raw(), shift, stack) }
    }

    #[inline(always)]
    unsafe fn push_hits(node: &WideNode<8>, mask: u32, stack: &mut Stack<'_>) -> u32 {
        // SAFETY: forwarded from the caller.
        unsafe { push_hits8(node, mask, stack) }
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_compress_table_lists_set_bits_in_order() {
        for m in 0..256usize {
            let want: Vec<u64> = (0..8).filter(|k| m >> k & 1 != 0).collect();
            let got: Vec<u64> = (0..want.len())
                .map(|n| super::COMPRESS[m] >> (8 * n) & 0xff)
                .collect();
            assert_eq!(got, want, "mask {m:#010b}");
        }
    }
}
