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

/// Eight f32 lanes in an AVX register, for the 8-wide layout. Every method is compiled with
/// AVX2 enabled, so it may only be called from code that has checked for it at run time
/// (`is_x86_feature_detected!("avx2")`) — which is why they are all `target_feature`
/// functions, callable without `unsafe` only from functions with the same features. The
/// operations are the same correctly rounded IEEE 754 operations as [`F4`]'s, with the same
/// NaN rule for `min`/`max`, so the two compute the same lanes bit for bit.
#[cfg(target_arch = "x86_64")]
mod imp8 {
    use std::arch::x86_64::*;

    /// Eight f32 lanes.
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub(crate) struct F8(__m256);

    // SAFETY (all blocks below): the functions are compiled with AVX2 enabled and called only
    // once the CPU is known to have it; loads read eight (or twice four) in-bounds f32.
    impl F8 {
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn splat(x: f32) -> Self {
            F8(_mm256_set1_ps(x))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn load(a: &[f32; 8]) -> Self {
            unsafe { F8(_mm256_loadu_ps(a.as_ptr())) }
        }
        /// `lo` in lanes 0–3, `hi` in lanes 4–7.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub fn load2(lo: &[f32; 4], hi: &[f32; 4]) -> Self {
            unsafe { F8(_mm256_loadu2_m128(hi.as_ptr(), lo.as_ptr())) }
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
            self.abs().lt_mask(F8::splat(f32::INFINITY))
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use imp8::F8;
