//! Four f32 lanes: SSE2 on x86_64 (always there, so no run-time detection is needed), plain
//! arrays elsewhere. Both give bit-identical results: every operation is a single correctly
//! rounded IEEE 754 operation, and `min`/`max` follow the x86 rule — `a < b ? a : b` — so a
//! NaN in either operand yields the *second* one. The traversal relies on that rule to ignore
//! the `0 · ∞ = NaN` of a ray parallel to a slab whose plane holds its origin.

#[cfg(target_arch = "x86_64")]
mod imp {
    use std::arch::x86_64::*;

    /// Four f32 lanes in an SSE register.
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub(crate) struct F4(__m128);

    // SAFETY (all blocks below): SSE and SSE2 are part of the x86_64 baseline, so these
    // intrinsics are always available; loads are unaligned loads of four in-bounds f32.
    impl F4 {
        #[inline(always)]
        pub fn splat(x: f32) -> Self {
            unsafe { F4(_mm_set1_ps(x)) }
        }
        #[inline(always)]
        pub fn load(a: &[f32; 4]) -> Self {
            unsafe { F4(_mm_loadu_ps(a.as_ptr())) }
        }
        #[inline(always)]
        pub fn to_array(self) -> [f32; 4] {
            let mut out = [0.0f32; 4];
            unsafe { _mm_storeu_ps(out.as_mut_ptr(), self.0) };
            out
        }
        #[inline(always)]
        pub fn add(self, o: Self) -> Self {
            unsafe { F4(_mm_add_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn sub(self, o: Self) -> Self {
            unsafe { F4(_mm_sub_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn mul(self, o: Self) -> Self {
            unsafe { F4(_mm_mul_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn div(self, o: Self) -> Self {
            unsafe { F4(_mm_div_ps(self.0, o.0)) }
        }
        /// `self < o ? self : o` per lane (NaN in either gives `o`).
        #[inline(always)]
        pub fn min(self, o: Self) -> Self {
            unsafe { F4(_mm_min_ps(self.0, o.0)) }
        }
        /// `self > o ? self : o` per lane (NaN in either gives `o`).
        #[inline(always)]
        pub fn max(self, o: Self) -> Self {
            unsafe { F4(_mm_max_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn abs(self) -> Self {
            unsafe { F4(_mm_andnot_ps(_mm_set1_ps(-0.0), self.0)) }
        }
        /// Bit `i` set where lane `i` satisfies `self <= o` (false for NaN).
        #[inline(always)]
        pub fn le_mask(self, o: Self) -> u32 {
            unsafe { _mm_movemask_ps(_mm_cmple_ps(self.0, o.0)) as u32 }
        }
        /// Bit `i` set where lane `i` satisfies `self < o`.
        #[inline(always)]
        pub fn lt_mask(self, o: Self) -> u32 {
            unsafe { _mm_movemask_ps(_mm_cmplt_ps(self.0, o.0)) as u32 }
        }
        /// Bit `i` set where lane `i` satisfies `self > o`.
        #[inline(always)]
        pub fn gt_mask(self, o: Self) -> u32 {
            unsafe { _mm_movemask_ps(_mm_cmpgt_ps(self.0, o.0)) as u32 }
        }
        /// Bit `i` set where lane `i` satisfies `self == o`.
        #[inline(always)]
        pub fn eq_mask(self, o: Self) -> u32 {
            unsafe { _mm_movemask_ps(_mm_cmpeq_ps(self.0, o.0)) as u32 }
        }
        /// Bit `i` set where lane `i` is finite (not NaN, not ±∞).
        #[inline(always)]
        pub fn finite_mask(self) -> u32 {
            // |x| < ∞ is false for ∞ and NaN.
            self.abs().lt_mask(F4::splat(f32::INFINITY))
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod imp {
    /// Four f32 lanes as a plain array (the portable fallback).
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct F4([f32; 4]);

    impl F4 {
        #[inline(always)]
        fn map2(self, o: Self, f: impl Fn(f32, f32) -> f32) -> Self {
            F4([
                f(self.0[0], o.0[0]),
                f(self.0[1], o.0[1]),
                f(self.0[2], o.0[2]),
                f(self.0[3], o.0[3]),
            ])
        }
        #[inline(always)]
        fn mask(self, o: Self, f: impl Fn(f32, f32) -> bool) -> u32 {
            (0..4).fold(0, |m, i| m | ((f(self.0[i], o.0[i]) as u32) << i))
        }
        #[inline(always)]
        pub fn splat(x: f32) -> Self {
            F4([x; 4])
        }
        #[inline(always)]
        pub fn load(a: &[f32; 4]) -> Self {
            F4(*a)
        }
        #[inline(always)]
        pub fn to_array(self) -> [f32; 4] {
            self.0
        }
        #[inline(always)]
        pub fn add(self, o: Self) -> Self {
            self.map2(o, |a, b| a + b)
        }
        #[inline(always)]
        pub fn sub(self, o: Self) -> Self {
            self.map2(o, |a, b| a - b)
        }
        #[inline(always)]
        pub fn mul(self, o: Self) -> Self {
            self.map2(o, |a, b| a * b)
        }
        #[inline(always)]
        pub fn div(self, o: Self) -> Self {
            self.map2(o, |a, b| a / b)
        }
        /// `self < o ? self : o` per lane (NaN in either gives `o`), as x86 `minps`.
        #[inline(always)]
        pub fn min(self, o: Self) -> Self {
            self.map2(o, |a, b| if a < b { a } else { b })
        }
        /// `self > o ? self : o` per lane (NaN in either gives `o`), as x86 `maxps`.
        #[inline(always)]
        pub fn max(self, o: Self) -> Self {
            self.map2(o, |a, b| if a > b { a } else { b })
        }
        #[inline(always)]
        pub fn abs(self) -> Self {
            F4(self.0.map(f32::abs))
        }
        #[inline(always)]
        pub fn le_mask(self, o: Self) -> u32 {
            self.mask(o, |a, b| a <= b)
        }
        #[inline(always)]
        pub fn lt_mask(self, o: Self) -> u32 {
            self.mask(o, |a, b| a < b)
        }
        #[inline(always)]
        pub fn gt_mask(self, o: Self) -> u32 {
            self.mask(o, |a, b| a > b)
        }
        #[inline(always)]
        pub fn eq_mask(self, o: Self) -> u32 {
            self.mask(o, |a, b| a == b)
        }
        #[inline(always)]
        pub fn finite_mask(self) -> u32 {
            (0..4).fold(0, |m, i| m | ((self.0[i].is_finite() as u32) << i))
        }
    }
}

pub(crate) use imp::F4;

/// Eight f32 lanes in an AVX register, for the 8-wide layout. The operations are the same
/// correctly rounded IEEE 754 operations as [`F4`]'s, with the same NaN rule for `min`/`max`,
/// so the two compute the same lanes bit for bit.
///
/// Only the constructors (`splat`, `load`, `load2`) are `unsafe`: their caller promises that
/// the CPU has AVX2 (checked with `is_x86_feature_detected!` before an 8-wide tree is
/// built). No `F8` exists without that promise, so the methods on one are safe. They are
/// `inline(always)` rather than `target_feature` functions so that they inline into the
/// generic traversal, which is compiled with AVX2 enabled where it is instantiated 8 wide.
#[cfg(target_arch = "x86_64")]
mod imp8 {
    use std::arch::x86_64::*;

    /// Eight f32 lanes.
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub(crate) struct F8(__m256);

    // SAFETY (every `unsafe` block below): these functions run with AVX2 enabled; loads and
    // stores touch eight (or twice four) in-bounds f32.
    impl F8 {
        /// # Safety
        /// The CPU must have AVX2.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub unsafe fn splat(x: f32) -> Self {
            F8(_mm256_set1_ps(x))
        }
        /// # Safety
        /// The CPU must have AVX2.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub unsafe fn load(a: &[f32; 8]) -> Self {
            unsafe { F8(_mm256_loadu_ps(a.as_ptr())) }
        }
        /// `lo` in lanes 0–3, `hi` in lanes 4–7.
        ///
        /// # Safety
        /// The CPU must have AVX2.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub unsafe fn load2(lo: &[f32; 4], hi: &[f32; 4]) -> Self {
            unsafe { F8(_mm256_loadu2_m128(hi.as_ptr(), lo.as_ptr())) }
        }
        /// Lanes from a register (made by AVX2 code, so the CPU has it).
        #[inline(always)]
        pub const fn from_raw(x: __m256) -> Self {
            F8(x)
        }
        /// The register.
        #[inline]
        pub fn raw(self) -> __m256 {
            self.0
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn to_array(self) -> [f32; 8] {
            let mut out = [0.0f32; 8];
            unsafe { _mm256_storeu_ps(out.as_mut_ptr(), self.0) };
            out
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn add(self, o: Self) -> Self {
            F8(_mm256_add_ps(self.0, o.0))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn sub(self, o: Self) -> Self {
            F8(_mm256_sub_ps(self.0, o.0))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn mul(self, o: Self) -> Self {
            F8(_mm256_mul_ps(self.0, o.0))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn div(self, o: Self) -> Self {
            F8(_mm256_div_ps(self.0, o.0))
        }
        /// `self < o ? self : o` per lane (NaN in either gives `o`).
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn min(self, o: Self) -> Self {
            F8(_mm256_min_ps(self.0, o.0))
        }
        /// `self > o ? self : o` per lane (NaN in either gives `o`).
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn max(self, o: Self) -> Self {
            F8(_mm256_max_ps(self.0, o.0))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn abs(self) -> Self {
            F8(_mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0))
        }
        /// Bit `i` set where lane `i` satisfies `self <= o` (false for NaN).
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn le_mask(self, o: Self) -> u32 {
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(self.0, o.0)) as u32
        }
        /// Bit `i` set where lane `i` satisfies `self < o`.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn lt_mask(self, o: Self) -> u32 {
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0)) as u32
        }
        /// Bit `i` set where lane `i` satisfies `self > o`.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn gt_mask(self, o: Self) -> u32 {
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(self.0, o.0)) as u32
        }
        /// Bit `i` set where lane `i` satisfies `self == o`.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn eq_mask(self, o: Self) -> u32 {
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, o.0)) as u32
        }
        /// Bit `i` set where lane `i` is finite (not NaN, not ±∞).
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn finite_mask(self) -> u32 {
            // SAFETY: this function runs with AVX2.
            self.abs().lt_mask(unsafe { F8::splat(f32::INFINITY) })
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use imp8::F8;

/// `W` f32 lanes, as the one wide traversal sees them: [`F4`] for 4-wide nodes, [`F8`] for
/// 8-wide ones. The operations are the same IEEE 754 operations whatever the width, so the
/// traversal's arithmetic is lane for lane the same at both widths.
///
/// The constructors are `unsafe`: the caller promises the CPU runs this width's instructions
/// (always for `F4`; AVX2 for `F8`). Everything on a value is then safe.
pub(crate) trait Lanes<const W: usize>: Copy {
    /// 4-triangle blocks tested together by one leaf test: `W / 4`.
    const BLOCKS: usize;
    /// # Safety
    /// The CPU must run this width (see the trait).
    unsafe fn splat(x: f32) -> Self;
    /// # Safety
    /// As [`Lanes::splat`].
    unsafe fn load(a: &[f32; W]) -> Self;
    /// One row of [`Lanes::BLOCKS`] blocks: `lo` in lanes 0–3 and, 8 wide, `hi` in 4–7
    /// (4 wide ignores `hi`).
    ///
    /// # Safety
    /// As [`Lanes::splat`].
    unsafe fn load_blocks(lo: &[f32; 4], hi: &[f32; 4]) -> Self;
    fn to_array(self) -> [f32; W];
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    fn div(self, o: Self) -> Self;
    /// `self < o ? self : o` per lane (NaN in either gives `o`).
    fn min(self, o: Self) -> Self;
    /// `self > o ? self : o` per lane (NaN in either gives `o`).
    fn max(self, o: Self) -> Self;
    fn abs(self) -> Self;
    fn le_mask(self, o: Self) -> u32;
    fn lt_mask(self, o: Self) -> u32;
    fn gt_mask(self, o: Self) -> u32;
    fn eq_mask(self, o: Self) -> u32;
    fn finite_mask(self) -> u32;
}

/// Forwards the methods of [`Lanes`] on a value to the type's own (`unsafe` calls for a
/// type whose methods are `target_feature` functions: a value exists only where the CPU has
/// the feature).
macro_rules! forward_lanes {
    ($w:literal, safe) => {
        #[inline(always)]
        fn to_array(self) -> [f32; $w] {
            Self::to_array(self)
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            Self::add(self, o)
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            Self::sub(self, o)
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            Self::mul(self, o)
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            Self::div(self, o)
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            Self::min(self, o)
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            Self::max(self, o)
        }
        #[inline(always)]
        fn abs(self) -> Self {
            Self::abs(self)
        }
        #[inline(always)]
        fn le_mask(self, o: Self) -> u32 {
            Self::le_mask(self, o)
        }
        #[inline(always)]
        fn lt_mask(self, o: Self) -> u32 {
            Self::lt_mask(self, o)
        }
        #[inline(always)]
        fn gt_mask(self, o: Self) -> u32 {
            Self::gt_mask(self, o)
        }
        #[inline(always)]
        fn eq_mask(self, o: Self) -> u32 {
            Self::eq_mask(self, o)
        }
        #[inline(always)]
        fn finite_mask(self) -> u32 {
            Self::finite_mask(self)
        }
    };
    ($w:literal, unsafe) => {
        #[inline(always)]
        fn to_array(self) -> [f32; $w] {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::to_array(self) }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::add(self, o) }
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::sub(self, o) }
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::mul(self, o) }
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::div(self, o) }
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::min(self, o) }
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::max(self, o) }
        }
        #[inline(always)]
        fn abs(self) -> Self {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::abs(self) }
        }
        #[inline(always)]
        fn le_mask(self, o: Self) -> u32 {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::le_mask(self, o) }
        }
        #[inline(always)]
        fn lt_mask(self, o: Self) -> u32 {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::lt_mask(self, o) }
        }
        #[inline(always)]
        fn gt_mask(self, o: Self) -> u32 {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::gt_mask(self, o) }
        }
        #[inline(always)]
        fn eq_mask(self, o: Self) -> u32 {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::eq_mask(self, o) }
        }
        #[inline(always)]
        fn finite_mask(self) -> u32 {
            // SAFETY: `self` exists, so the CPU has AVX2 (see `F8`).
            unsafe { Self::finite_mask(self) }
        }
    };
}

impl Lanes<4> for F4 {
    const BLOCKS: usize = 1;
    #[inline(always)]
    unsafe fn splat(x: f32) -> Self {
        F4::splat(x)
    }
    #[inline(always)]
    unsafe fn load(a: &[f32; 4]) -> Self {
        F4::load(a)
    }
    #[inline(always)]
    unsafe fn load_blocks(lo: &[f32; 4], _hi: &[f32; 4]) -> Self {
        F4::load(lo)
    }
    forward_lanes!(4, safe);
}

#[cfg(target_arch = "x86_64")]
impl Lanes<8> for F8 {
    const BLOCKS: usize = 2;
    #[inline(always)]
    unsafe fn splat(x: f32) -> Self {
        // SAFETY: forwarded from the caller.
        unsafe { F8::splat(x) }
    }
    #[inline(always)]
    unsafe fn load(a: &[f32; 8]) -> Self {
        // SAFETY: forwarded from the caller.
        unsafe { F8::load(a) }
    }
    #[inline(always)]
    unsafe fn load_blocks(lo: &[f32; 4], hi: &[f32; 4]) -> Self {
        // SAFETY: forwarded from the caller.
        unsafe { F8::load2(lo, hi) }
    }
    forward_lanes!(8, unsafe);
}
