//! The sphere and cone tests on eight f32 lanes (AVX2), two blocks at a time.
//!
//! [`sphere_roots`](crate::geometry::sphere_roots) and
//! [`cone_root`](crate::geometry::cone_root) statement for statement: the same IEEE
//! operations on the same operands in the same order, no fused multiply-add in either
//! (`vmaxps` is `a > b ? a : b`, as `max_f32`; the compares are the ordered ones, false on
//! NaN, as Rust's), so every lane gives the scalar test's bits.
//!
//! Every function here is a `target_feature(enable = "avx2")` one, reached only after
//! `is_x86_feature_detected!("avx2")` (see `closest_in_leaf`): inlined into the 8-wide
//! traversal, which is compiled with AVX2, they become straight-line AVX2 code. No closure
//! touches a lane value: a closure is a function of its own, compiled without the feature
//! (see `traverse.rs`). A first version on plain `[f32; 8]` arrays left to the compiler's
//! vectorizer came out as 4-wide halves, lane inserts and scalar compares.

use std::arch::x86_64::*;

use crate::bvh::traverse::Counter;
use crate::geometry::{closer, Cone, Primitive, Ray, F32_SCALE_MAX, F32_SCALE_MIN};

use super::{pair, pair_len, At, ClosestLaneSoFar, ConeBlock, MixedLeaf, SphereBlock};

/// Eight f32 lanes; a mask is a `V8` whose true lanes have every bit set.
#[derive(Clone, Copy)]
#[repr(transparent)]
struct V8(__m256);

const _: () = assert!(std::mem::size_of::<Cone>() == 32);
const _: () = assert!(std::mem::offset_of!(Cone, base_radius) == 12);
const _: () = assert!(std::mem::offset_of!(Cone, apex) == 16);
const _: () = assert!(std::mem::offset_of!(Cone, apex_radius) == 28);

// The lane operations: one AVX2 instruction each (two for `copysign` and `abs`).
impl V8 {
    #[inline]
    #[target_feature(enable = "avx2")]
    fn splat(x: f32) -> Self {
        V8(_mm256_set1_ps(x))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn load2(lo: &[f32; 4], hi: &[f32; 4]) -> Self {
        // SAFETY: two in-bounds reads of four f32.
        V8(unsafe { _mm256_loadu2_m128(hi.as_ptr(), lo.as_ptr()) })
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn to_array(self) -> [f32; 8] {
        let mut out = [0.0f32; 8];
        // SAFETY: an in-bounds write of eight f32.
        unsafe { _mm256_storeu_ps(out.as_mut_ptr(), self.0) };
        out
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn add(self, o: Self) -> Self {
        V8(_mm256_add_ps(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn sub(self, o: Self) -> Self {
        V8(_mm256_sub_ps(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn mul(self, o: Self) -> Self {
        V8(_mm256_mul_ps(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn div(self, o: Self) -> Self {
        V8(_mm256_div_ps(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn sqrt(self) -> Self {
        V8(_mm256_sqrt_ps(self.0))
    }
    /// `self > o ? self : o` (what `vmaxps` computes, NaN giving `o`), as `max_f32`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn max(self, o: Self) -> Self {
        V8(_mm256_max_ps(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn abs(self) -> Self {
        V8(_mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn neg(self) -> Self {
        V8(_mm256_xor_ps(_mm256_set1_ps(-0.0), self.0))
    }
    /// `self` with the sign of `s`, as `f32::copysign`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn copysign(self, s: Self) -> Self {
        let sign = _mm256_set1_ps(-0.0);
        V8(_mm256_or_ps(
            _mm256_andnot_ps(sign, self.0),
            _mm256_and_ps(sign, s.0),
        ))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn ge(self, o: Self) -> Self {
        V8(_mm256_cmp_ps::<_CMP_GE_OQ>(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn le(self, o: Self) -> Self {
        V8(_mm256_cmp_ps::<_CMP_LE_OQ>(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn lt(self, o: Self) -> Self {
        V8(_mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn and(self, o: Self) -> Self {
        V8(_mm256_and_ps(self.0, o.0))
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn or(self, o: Self) -> Self {
        V8(_mm256_or_ps(self.0, o.0))
    }
    /// `m ? a : b` per lane, `m` a mask.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn select(m: Self, a: Self, b: Self) -> Self {
        V8(_mm256_blendv_ps(b.0, a.0, m.0))
    }
    /// A mask's lanes as bits, lane `i` in bit `i`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn bits(self) -> u32 {
        _mm256_movemask_ps(self.0) as u32
    }
}

/// `a·b` of three-lane vectors, `(x + y) + z` as `dot_f32`.
#[inline]
#[target_feature(enable = "avx2")]
fn dot(a: &[V8; 3], b: &[V8; 3]) -> V8 {
    a[0].mul(b[0]).add(a[1].mul(b[1])).add(a[2].mul(b[2]))
}

/// `t ∈ [t_min, t_max]` and finite, as `Ray::accepts`.
#[inline]
#[target_feature(enable = "avx2")]
fn accepts(t: V8, t_min: V8, t_max: V8) -> V8 {
    t.ge(t_min)
        .and(t.le(t_max))
        .and(t.abs().lt(V8::splat(f32::INFINITY)))
}

/// A scale within the f32 tests' range (`scale_in_f32_range`).
#[inline]
#[target_feature(enable = "avx2")]
fn in_scale_range(s: V8) -> V8 {
    s.ge(V8::splat(F32_SCALE_MIN))
        .and(s.le(V8::splat(F32_SCALE_MAX)))
}

/// A ray's values in every lane: origin, direction, `1 / d·d`, `t_min`.
struct RayLanes {
    o: [V8; 3],
    d: [V8; 3],
    inv_a: V8,
    t_min: V8,
}

impl RayLanes {
    #[inline]
    #[target_feature(enable = "avx2")]
    fn new(ray: &Ray, inv_a: f32) -> Self {
        let (o, d) = (ray.origin, ray.dir);
        Self {
            o: [V8::splat(o.x), V8::splat(o.y), V8::splat(o.z)],
            d: [V8::splat(d.x), V8::splat(d.y), V8::splat(d.z)],
            inv_a: V8::splat(inv_a),
            t_min: V8::splat(ray.t_min),
        }
    }
}

/// Eight spheres (blocks `b0`, `b1`) against a ray: the lanes whose nearer accepted root
/// lies in `[t_min, t_max]`, their `t`, and the lanes outside the f32 range.
#[inline]
#[target_feature(enable = "avx2")]
fn spheres(b0: &SphereBlock, b1: &SphereBlock, r: &RayLanes, t_max: V8) -> (u32, [f32; 8], u32) {
    let f = [
        V8::load2(&b0.center[0], &b1.center[0]).sub(r.o[0]),
        V8::load2(&b0.center[1], &b1.center[1]).sub(r.o[1]),
        V8::load2(&b0.center[2], &b1.center[2]).sub(r.o[2]),
    ];
    let radius = V8::load2(&b0.radius, &b1.radius);
    let scale = f[0].abs().max(f[1].abs()).max(f[2].abs().max(radius));
    let in_range = in_scale_range(scale);
    let tp = dot(&f, &r.d).mul(r.inv_a);
    let p = [
        f[0].sub(r.d[0].mul(tp)),
        f[1].sub(r.d[1].mul(tp)),
        f[2].sub(r.d[2].mul(tp)),
    ];
    let disc = radius.mul(radius).sub(dot(&p, &p));
    let ok = disc.ge(V8::splat(0.0));
    let td = disc.mul(r.inv_a).sqrt();
    let (t0, t1) = (tp.sub(td), tp.add(td));
    let t = V8::select(accepts(t0, r.t_min, t_max), t0, t1);
    let hit = ok.and(in_range).and(accepts(t, r.t_min, t_max));
    (hit.bits(), t.to_array(), !in_range.bits() & 0xff)
}

/// One cone as a row of eight floats (base, base radius, apex, apex radius).
#[inline]
#[target_feature(enable = "avx2")]
fn cone_row(c: &Cone) -> __m256 {
    // SAFETY: `Cone` is `repr(C)`, eight f32 (asserted above): an in-bounds read.
    unsafe { _mm256_loadu_ps((c as *const Cone).cast::<f32>()) }
}

/// Two cone blocks' cones in lanes: base `[0..3]`, base radius, apex `[4..7]`, apex radius,
/// by an 8×8 transpose of their rows.
#[inline]
#[target_feature(enable = "avx2")]
fn cone_lanes(b0: &ConeBlock, b1: &ConeBlock) -> [V8; 8] {
    let r = [
        cone_row(&b0.cones[0]),
        cone_row(&b0.cones[1]),
        cone_row(&b0.cones[2]),
        cone_row(&b0.cones[3]),
        cone_row(&b1.cones[0]),
        cone_row(&b1.cones[1]),
        cone_row(&b1.cones[2]),
        cone_row(&b1.cones[3]),
    ];
    let t0 = _mm256_unpacklo_ps(r[0], r[1]);
    let t1 = _mm256_unpackhi_ps(r[0], r[1]);
    let t2 = _mm256_unpacklo_ps(r[2], r[3]);
    let t3 = _mm256_unpackhi_ps(r[2], r[3]);
    let t4 = _mm256_unpacklo_ps(r[4], r[5]);
    let t5 = _mm256_unpackhi_ps(r[4], r[5]);
    let t6 = _mm256_unpacklo_ps(r[6], r[7]);
    let t7 = _mm256_unpackhi_ps(r[6], r[7]);
    let s0 = _mm256_shuffle_ps::<0x44>(t0, t2);
    let s1 = _mm256_shuffle_ps::<0xee>(t0, t2);
    let s2 = _mm256_shuffle_ps::<0x44>(t1, t3);
    let s3 = _mm256_shuffle_ps::<0xee>(t1, t3);
    let s4 = _mm256_shuffle_ps::<0x44>(t4, t6);
    let s5 = _mm256_shuffle_ps::<0xee>(t4, t6);
    let s6 = _mm256_shuffle_ps::<0x44>(t5, t7);
    let s7 = _mm256_shuffle_ps::<0xee>(t5, t7);
    [
        V8(_mm256_permute2f128_ps::<0x20>(s0, s4)),
        V8(_mm256_permute2f128_ps::<0x20>(s1, s5)),
        V8(_mm256_permute2f128_ps::<0x20>(s2, s6)),
        V8(_mm256_permute2f128_ps::<0x20>(s3, s7)),
        V8(_mm256_permute2f128_ps::<0x31>(s0, s4)),
        V8(_mm256_permute2f128_ps::<0x31>(s1, s5)),
        V8(_mm256_permute2f128_ps::<0x31>(s2, s6)),
        V8(_mm256_permute2f128_ps::<0x31>(s3, s7)),
    ]
}

/// Eight cones (blocks `b0`, `b1`) against a ray: the lanes hit within `[t_min, t_max]`,
/// their `t` and `u`, and the lanes outside the f32 range.
#[inline]
#[target_feature(enable = "avx2")]
fn cones(
    b0: &ConeBlock,
    b1: &ConeBlock,
    r: &RayLanes,
    t_max: V8,
) -> (u32, [f32; 8], [f32; 8], u32) {
    let c = cone_lanes(b0, b1);
    let (base, r0, apex, r1) = ([c[0], c[1], c[2]], c[3], [c[4], c[5], c[6]], c[7]);
    let half = V8::splat(0.5);
    let e = [
        apex[0].sub(base[0]),
        apex[1].sub(base[1]),
        apex[2].sub(base[2]),
    ];
    let g = [
        base[0].add(apex[0]).mul(half).sub(r.o[0]),
        base[1].add(apex[1]).mul(half).sub(r.o[1]),
        base[2].add(apex[2]).mul(half).sub(r.o[2]),
    ];
    let ee = dot(&e, &e);
    let scale = g[0]
        .abs()
        .max(g[1].abs())
        .max(g[2].abs().max(e[0].abs()))
        .max(e[1].abs().max(e[2].abs()).max(r0.max(r1)));
    let in_range = in_scale_range(scale).and(ee.ge(V8::splat(F32_SCALE_MIN * F32_SCALE_MIN)));
    let d = &r.d;
    let dt = dot(&g, d).mul(r.inv_a);
    let f = [
        d[0].mul(dt).sub(g[0]),
        d[1].mul(dt).sub(g[1]),
        d[2].mul(dt).sub(g[2]),
    ];
    let inv_e = V8::splat(1.0).div(ee);
    let yf = dot(&f, &e).mul(inv_e);
    let yd = dot(d, &e).mul(inv_e);
    let fp = [
        f[0].sub(e[0].mul(yf)),
        f[1].sub(e[1].mul(yf)),
        f[2].sub(e[2].mul(yf)),
    ];
    let dp = [
        d[0].sub(e[0].mul(yd)),
        d[1].sub(e[1].mul(yd)),
        d[2].sub(e[2].mul(yd)),
    ];
    let rm = r0.add(r1).mul(half);
    let dr = r1.sub(r0);
    let rc = rm.add(dr.mul(yf));
    let k = dr.mul(yd);
    let qa = dot(&dp, &dp).sub(k.mul(k));
    let qb = dot(&fp, &dp).sub(rc.mul(k));
    let qc = dot(&fp, &fp).sub(rc.mul(rc));
    let disc = qb.mul(qb).sub(qa.mul(qc));
    let q = qb.neg().sub(disc.sqrt().copysign(qb));
    let (x0, x1) = (qc.div(q), q.div(qa));
    let first = x0.lt(x1);
    let (lo, hi) = (V8::select(first, x0, x1), V8::select(first, x1, x0));
    let (ylo, yhi) = (yf.add(yd.mul(lo)), yf.add(yd.mul(hi)));
    let (tlo, thi) = (lo.add(dt), hi.add(dt));
    let near = on_height(ylo).and(accepts(tlo, r.t_min, t_max));
    let far = on_height(yhi).and(accepts(thi, r.t_min, t_max));
    let t = V8::select(near, tlo, thi);
    let u = V8::select(near, ylo, yhi).add(half);
    let hit = in_range.and(near.or(far));
    (
        hit.bits(),
        t.to_array(),
        u.to_array(),
        !in_range.bits() & 0xff,
    )
}

/// A height fraction from the cone's centre within `[−½, ½]`.
#[inline]
#[target_feature(enable = "avx2")]
fn on_height(y: V8) -> V8 {
    y.ge(V8::splat(-0.5)).and(y.le(V8::splat(0.5)))
}

/// `closest_in_leaf` on lanes, for a ray within the f32 range (`inv_a = 1 / d·d`).
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn closest<C: Counter>(
    spheres_: &[SphereBlock],
    cones_: &[ConeBlock],
    leaf: &MixedLeaf,
    ray: &Ray,
    inv_a: f32,
    best: &mut ClosestLaneSoFar,
    counter: &mut C,
) {
    let r = RayLanes::new(ray, inv_a);
    let mut k = 0;
    while k < spheres_.len() {
        let (b0, b1, valid) = pair(spheres_, k);
        if C::ENABLED {
            counter.add_prim_tests(pair_len(b0.len(), b1.len(), valid));
        }
        let (hit, t, slow) = spheres(b0, b1, &r, V8::splat(best.t));
        let mut hit = hit & valid;
        while hit != 0 {
            let l = hit.trailing_zeros() as usize;
            hit &= hit - 1;
            let (b, bl) = if l < 4 { (b0, l) } else { (b1, l - 4) };
            if closer(t[l], b.prim[bl], best.t, best.prim) {
                let at = At::Sphere(leaf.spheres[0] + (k + l / 4) as u32, bl as u32);
                *best = ClosestLaneSoFar {
                    t: t[l],
                    prim: b.prim[bl],
                    u: 0.0,
                    v: 0.0,
                    at,
                };
            }
        }
        let mut slow = slow & valid;
        while slow != 0 {
            let l = slow.trailing_zeros() as usize;
            slow &= slow - 1;
            let (b, bl) = if l < 4 { (b0, l) } else { (b1, l - 4) };
            let at = At::Sphere(leaf.spheres[0] + (k + l / 4) as u32, bl as u32);
            super::scalar_closest(&b.sphere(bl), b.prim[bl], at, ray, best);
        }
        k += 2;
    }
    let mut k = 0;
    while k < cones_.len() {
        let (b0, b1, valid) = pair(cones_, k);
        if C::ENABLED {
            counter.add_prim_tests(pair_len(b0.len(), b1.len(), valid));
        }
        let (hit, t, u, slow) = cones(b0, b1, &r, V8::splat(best.t));
        let mut hit = hit & valid;
        while hit != 0 {
            let l = hit.trailing_zeros() as usize;
            hit &= hit - 1;
            let (b, bl) = if l < 4 { (b0, l) } else { (b1, l - 4) };
            if closer(t[l], b.prim[bl], best.t, best.prim) {
                let at = At::Cone(leaf.cones[0] + (k + l / 4) as u32, bl as u32);
                *best = ClosestLaneSoFar {
                    t: t[l],
                    prim: b.prim[bl],
                    u: u[l],
                    v: 0.0,
                    at,
                };
            }
        }
        let mut slow = slow & valid;
        while slow != 0 {
            let l = slow.trailing_zeros() as usize;
            slow &= slow - 1;
            let (b, bl) = if l < 4 { (b0, l) } else { (b1, l - 4) };
            let at = At::Cone(leaf.cones[0] + (k + l / 4) as u32, bl as u32);
            super::scalar_closest(&b.cones[bl], b.prim[bl], at, ray, best);
        }
        k += 2;
    }
}

/// `any_in_leaf` on lanes, for a ray within the f32 range (`inv_a = 1 / d·d`).
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn any<C: Counter>(
    spheres_: &[SphereBlock],
    cones_: &[ConeBlock],
    ray: &Ray,
    inv_a: f32,
    counter: &mut C,
) -> bool {
    let r = RayLanes::new(ray, inv_a);
    let t_max = V8::splat(ray.t_max);
    let mut k = 0;
    while k < spheres_.len() {
        let (b0, b1, valid) = pair(spheres_, k);
        if C::ENABLED {
            counter.add_prim_tests(pair_len(b0.len(), b1.len(), valid));
        }
        let (hit, _, slow) = spheres(b0, b1, &r, t_max);
        if hit & valid != 0 {
            return true;
        }
        let mut slow = slow & valid;
        while slow != 0 {
            let l = slow.trailing_zeros() as usize;
            slow &= slow - 1;
            let (b, bl) = if l < 4 { (b0, l) } else { (b1, l - 4) };
            if b.sphere(bl).occludes(ray) {
                return true;
            }
        }
        k += 2;
    }
    let mut k = 0;
    while k < cones_.len() {
        let (b0, b1, valid) = pair(cones_, k);
        if C::ENABLED {
            counter.add_prim_tests(pair_len(b0.len(), b1.len(), valid));
        }
        let (hit, _, _, slow) = cones(b0, b1, &r, t_max);
        if hit & valid != 0 {
            return true;
        }
        let mut slow = slow & valid;
        while slow != 0 {
            let l = slow.trailing_zeros() as usize;
            slow &= slow - 1;
            let (b, bl) = if l < 4 { (b0, l) } else { (b1, l - 4) };
            if b.cones[bl].occludes(ray) {
                return true;
            }
        }
        k += 2;
    }
    false
}
