//! The order in which a node's hit children are visited, and how they go onto the
//! traversal's stack (`stack.rs`).
//!
//! A node's hit children are pushed farthest first in the node's precomputed order for the
//! ray's direction octant ([`WideNode::order`]), and the nearest is taken at once: no sort
//! by entry distance. Eight wide that is branch-free: one permutation of the slots into
//! the octant's order, one compaction of the hit ones (a 256-entry table), and one
//! eight-lane store each of the codes and the entry distances onto a structure-of-arrays
//! stack. Four wide (SSE2 has no variable permutation) it is a loop over the four slots in
//! the same order.

use super::node::WideNode;
#[cfg(target_arch = "x86_64")]
use super::simd::F8;
use super::simd::{Lanes, F4};
use super::stack::Stack;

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
