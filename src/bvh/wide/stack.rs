//! The general wide traversal's stack (`traverse.rs`, both widths): the pending children's
//! codes and entry distances in two arrays, held in place for ordinary trees and on the heap
//! for deep ones. The 8-wide kernel (`ray8/`) has its own fixed stack, `ray8/stack.rs`;
//! how a node's hit children are pushed is `order.rs`.

use std::mem::MaybeUninit;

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
        // Uninitialised as a whole: `[MaybeUninit::uninit(); N]` compiled to a `memset` of
        // zeros of both arrays per ray, in the 8-wide entry point's prologue, which showed
        // as a large share of a close view's closest-hit samples under `perf`.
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
    pub(super) fn pop_pushed(&mut self) -> u32 {
        debug_assert!(self.len > 0);
        self.len -= 1;
        // SAFETY: the caller has just pushed, so the entry exists.
        unsafe { self.codes.get_unchecked(self.len).assume_init() }
    }
}

#[cfg(target_arch = "x86_64")]
impl Stack<'_> {
    /// Stores eight codes and distances at the top and keeps the first `n`.
    ///
    /// # Safety
    /// The CPU must have AVX2 and POPCNT ([`NodeWidth::eight_available`](super::NodeWidth::eight_available)).
    #[inline]
    #[target_feature(enable = "avx2,popcnt")]
    pub(super) unsafe fn push8(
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
