//! Eight f32 lanes as plain arrays, and the sphere and cone tests written on them.
//!
//! Every operation is an `inline(always)` function over `[f32; 8]` (or `[bool; 8]` for
//! masks) with a loop the compiler unrolls: inlined into the 8-wide traversal, which is
//! compiled with AVX2, each one becomes one AVX2 instruction on a `ymm` register
//! (`vsubps`, `vmulps`, `vsqrtps`, `vdivps`, `vcmpps`, `vblendvps`); in the 4-wide traversal
//! (SSE2) two `xmm` ones. There are no closures here: a closure is a function of its own,
//! compiled without the caller's AVX2 feature (see `traverse.rs`).
//!
//! The tests are [`sphere_roots`](crate::geometry::sphere_roots) and
//! [`cone_root`](crate::geometry::cone_root) statement for statement: the same IEEE
//! operations on the same operands in the same order, no fused multiply-add in either, so
//! every lane gives the scalar test's bits.

use crate::geometry::{F32_SCALE_MAX, F32_SCALE_MIN};

/// Lanes per test.
pub(super) const N: usize = 8;
/// Eight f32 lanes.
pub(super) type F = [f32; N];
/// Eight lane flags.
pub(super) type M = [bool; N];

#[inline(always)]
pub(super) fn splat(x: f32) -> F {
    [x; N]
}

#[inline(always)]
pub(super) fn add(a: F, b: F) -> F {
    let mut r = [0.0; N];
    for i in 0..N {
        r[i] = a[i] + b[i];
    }
    r
}

#[inline(always)]
pub(super) fn sub(a: F, b: F) -> F {
    let mut r = [0.0; N];
    for i in 0..N {
        r[i] = a[i] - b[i];
    }
    r
}

#[inline(always)]
pub(super) fn mul(a: F, b: F) -> F {
    let mut r = [0.0; N];
    for i in 0..N {
        r[i] = a[i] * b[i];
    }
    r
}

#[inline(always)]
pub(super) fn div(a: F, b: F) -> F {
    let mut r = [0.0; N];
    for i in 0..N {
        r[i] = a[i] / b[i];
    }
    r
}

#[inline(always)]
pub(super) fn sqrt(a: F) -> F {
    let mut r = [0.0; N];
    for i in 0..N {
        r[i] = a[i].sqrt();
    }
    r
}

#[inline(always)]
pub(super) fn abs(a: F) -> F {
    let mut r = [0.0; N];
    for i in 0..N {
        r[i] = a[i].abs();
    }
    r
}

#[inline(always)]
pub(super) fn neg(a: F) -> F {
    let mut r = [0.0; N];
    for i in 0..N {
        r[i] = -a[i];
    }
    r
}

/// `x` with the sign of `s` (a bit operation, exact).
#[inline(always)]
pub(super) fn copysign(x: F, s: F) -> F {
    let mut r = [0.0; N];
    for i in 0..N {
        r[i] = x[i].copysign(s[i]);
    }
    r
}

/// `a > b ? a : b`, lane by lane, as [`max_f32`](crate::geometry::max_f32).
#[inline(always)]
pub(super) fn max(a: F, b: F) -> F {
    let mut r = [0.0; N];
    for i in 0..N {
        r[i] = if a[i] > b[i] { a[i] } else { b[i] };
    }
    r
}

/// `a·b` for three-lane vectors, `(x + y) + z` as [`dot_f32`](crate::geometry::dot_f32).
#[inline(always)]
pub(super) fn dot(a: [F; 3], b: [F; 3]) -> F {
    add(add(mul(a[0], b[0]), mul(a[1], b[1])), mul(a[2], b[2]))
}

#[inline(always)]
pub(super) fn ge(a: F, b: F) -> M {
    let mut r = [false; N];
    for i in 0..N {
        r[i] = a[i] >= b[i];
    }
    r
}

#[inline(always)]
pub(super) fn le(a: F, b: F) -> M {
    let mut r = [false; N];
    for i in 0..N {
        r[i] = a[i] <= b[i];
    }
    r
}

#[inline(always)]
pub(super) fn lt(a: F, b: F) -> M {
    let mut r = [false; N];
    for i in 0..N {
        r[i] = a[i] < b[i];
    }
    r
}

#[inline(always)]
pub(super) fn and(a: M, b: M) -> M {
    let mut r = [false; N];
    for i in 0..N {
        r[i] = a[i] & b[i];
    }
    r
}

#[inline(always)]
pub(super) fn or(a: M, b: M) -> M {
    let mut r = [false; N];
    for i in 0..N {
        r[i] = a[i] | b[i];
    }
    r
}

/// `m ? a : b`, lane by lane.
#[inline(always)]
pub(super) fn select(m: M, a: F, b: F) -> F {
    let mut r = [0.0; N];
    for i in 0..N {
        r[i] = if m[i] { a[i] } else { b[i] };
    }
    r
}

/// The flags as bits, lane `i` in bit `i`.
#[inline(always)]
pub(super) fn bits(m: M) -> u32 {
    let mut r = 0u32;
    for (i, &x) in m.iter().enumerate() {
        r |= (x as u32) << i;
    }
    r
}

/// `t ∈ [t_min, t_max]` and finite, as [`Ray::accepts`](crate::geometry::Ray::accepts).
#[inline(always)]
pub(super) fn accepts(t: F, t_min: F, t_max: F) -> M {
    and(
        and(ge(t, t_min), le(t, t_max)),
        lt(abs(t), splat(f32::INFINITY)),
    )
}

/// Whether a scale is within the f32 tests' range
/// ([`scale_in_f32_range`](crate::geometry::scale_in_f32_range)).
#[inline(always)]
pub(super) fn in_scale_range(s: F) -> M {
    and(ge(s, splat(F32_SCALE_MIN)), le(s, splat(F32_SCALE_MAX)))
}

/// A ray's values splatted over the lanes: origin, direction, `1 / d·d`, the interval.
pub(super) struct RayLanes {
    pub o: [F; 3],
    pub d: [F; 3],
    pub inv_a: F,
    pub t_min: F,
}

impl RayLanes {
    #[inline(always)]
    pub fn new(o: glam::Vec3, d: glam::Vec3, inv_a: f32, t_min: f32) -> Self {
        Self {
            o: [splat(o.x), splat(o.y), splat(o.z)],
            d: [splat(d.x), splat(d.y), splat(d.z)],
            inv_a: splat(inv_a),
            t_min: splat(t_min),
        }
    }
}

/// Eight spheres against a ray: the lanes whose nearer accepted root lies in
/// `[t_min, t_max]`, their `t`, and the lanes outside the f32 range (their answer is the
/// scalar test's f64 one). [`sphere_roots`](crate::geometry::sphere_roots) and
/// [`SpherePrim`](crate::geometry::SpherePrim)'s choice of root, statement for statement.
#[inline(always)]
pub(super) fn spheres(c: &[F; 3], radius: F, r: &RayLanes, t_max: F) -> (u32, F, u32) {
    let f = [sub(c[0], r.o[0]), sub(c[1], r.o[1]), sub(c[2], r.o[2])];
    let scale = max(max(abs(f[0]), abs(f[1])), max(abs(f[2]), radius));
    let in_range = in_scale_range(scale);
    let b = dot(f, r.d);
    let tp = mul(b, r.inv_a);
    let p = [
        sub(f[0], mul(r.d[0], tp)),
        sub(f[1], mul(r.d[1], tp)),
        sub(f[2], mul(r.d[2], tp)),
    ];
    let l2 = dot(p, p);
    let disc = sub(mul(radius, radius), l2);
    let ok = ge(disc, splat(0.0));
    let td = sqrt(mul(disc, r.inv_a));
    let (t0, t1) = (sub(tp, td), add(tp, td));
    let near = accepts(t0, r.t_min, t_max);
    let t = select(near, t0, t1);
    let hit = and(and(ok, in_range), accepts(t, r.t_min, t_max));
    (bits(hit), t, !bits(in_range) & 0xff)
}

/// Eight cones (base, base radius, apex, apex radius per lane) against a ray: the lanes hit
/// within `[t_min, t_max]`, their `t` and `u`, and the lanes outside the f32 range.
/// [`cone_root`](crate::geometry::cone_root), statement for statement.
#[inline(always)]
pub(super) fn cones(
    base: &[F; 3],
    apex: &[F; 3],
    r0: F,
    r1: F,
    r: &RayLanes,
    t_max: F,
) -> (u32, F, F, u32) {
    let half = splat(0.5);
    let e = [
        sub(apex[0], base[0]),
        sub(apex[1], base[1]),
        sub(apex[2], base[2]),
    ];
    let m = [
        mul(add(base[0], apex[0]), half),
        mul(add(base[1], apex[1]), half),
        mul(add(base[2], apex[2]), half),
    ];
    let g = [sub(m[0], r.o[0]), sub(m[1], r.o[1]), sub(m[2], r.o[2])];
    let ee = dot(e, e);
    let scale = max(
        max(max(abs(g[0]), abs(g[1])), max(abs(g[2]), abs(e[0]))),
        max(max(abs(e[1]), abs(e[2])), max(r0, r1)),
    );
    let in_range = and(
        in_scale_range(scale),
        ge(ee, splat(F32_SCALE_MIN * F32_SCALE_MIN)),
    );
    let d = &r.d;
    let dt = mul(dot(g, *d), r.inv_a);
    let f = [
        sub(mul(d[0], dt), g[0]),
        sub(mul(d[1], dt), g[1]),
        sub(mul(d[2], dt), g[2]),
    ];
    let inv_e = div(splat(1.0), ee);
    let yf = mul(dot(f, e), inv_e);
    let yd = mul(dot(*d, e), inv_e);
    let fp = [
        sub(f[0], mul(e[0], yf)),
        sub(f[1], mul(e[1], yf)),
        sub(f[2], mul(e[2], yf)),
    ];
    let dp = [
        sub(d[0], mul(e[0], yd)),
        sub(d[1], mul(e[1], yd)),
        sub(d[2], mul(e[2], yd)),
    ];
    let rm = mul(add(r0, r1), half);
    let dr = sub(r1, r0);
    let rc = add(rm, mul(dr, yf));
    let k = mul(dr, yd);
    let qa = sub(dot(dp, dp), mul(k, k));
    let qb = sub(dot(fp, dp), mul(rc, k));
    let qc = sub(dot(fp, fp), mul(rc, rc));
    let disc = sub(mul(qb, qb), mul(qa, qc));
    let q = sub(neg(qb), copysign(sqrt(disc), qb));
    let (x0, x1) = (div(qc, q), div(q, qa));
    let first = lt(x0, x1);
    let (lo, hi) = (select(first, x0, x1), select(first, x1, x0));
    let (ylo, yhi) = (add(yf, mul(yd, lo)), add(yf, mul(yd, hi)));
    let (tlo, thi) = (add(lo, dt), add(hi, dt));
    let near = and(on_height(ylo), accepts(tlo, r.t_min, t_max));
    let far = and(on_height(yhi), accepts(thi, r.t_min, t_max));
    let t = select(near, tlo, thi);
    let u = add(select(near, ylo, yhi), half);
    let hit = and(in_range, or(near, far));
    (bits(hit), t, u, !bits(in_range) & 0xff)
}

/// A height fraction from the cone's centre within `[−½, ½]`.
#[inline(always)]
fn on_height(y: F) -> M {
    and(ge(y, splat(-0.5)), le(y, splat(0.5)))
}
