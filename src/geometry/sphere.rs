//! Sphere primitives, the f32 ray–sphere test the primitive uses (projected centre, on eight
//! lanes in the wide layout), and the f64 root finder the bounding volumes and the f32
//! test's out-of-range fallback share.

use glam::Vec3;

use super::float::{distance_upper, gamma, inset_radius, pad_by_magnitude, round_out};
use super::{Aabb, PrimHit, Primitive, Ray};

/// Both roots `t0 ≤ t1` of `|o + t·d − c|² = r²`, or `None` when the line misses the ball.
///
/// The discriminant is computed as `r² − |f − (f·d / d·d)·d|²` (the squared distance of the
/// centre from the line) rather than `b² − 4ac`, and the roots as `c/q` and `q/a` with `q`
/// chosen to avoid cancellation (Haines, Günther & Akenine-Möller, Ray Tracing Gems ch. 7):
/// the naive form loses every digit when the sphere is small relative to its distance. The
/// arithmetic is done in f64 because the squares of f32 coordinates overflow past 1.8e19 —
/// and an overflowed `q = −∞` turns into a bogus root `t = c/q = 0`. In f64 no product of f32
/// inputs overflows, so the roots are right for any finite input.
#[inline]
pub fn ray_sphere_roots(origin: Vec3, dir: Vec3, center: Vec3, radius: f32) -> Option<(f32, f32)> {
    let f = origin.as_dvec3() - center.as_dvec3();
    let d = dir.as_dvec3();
    let r = radius as f64;
    let a = d.length_squared();
    let b = f.dot(d);
    let perpendicular = f - d * (b / a);
    let disc = r * r - perpendicular.length_squared();
    if !(disc >= 0.0) {
        return None;
    }
    let c = f.length_squared() - r * r;
    let q = -b - (a * disc).sqrt().copysign(b);
    if q == 0.0 {
        let t = (-b / a) as f32;
        return Some((t, t));
    }
    let (t0, t1) = ((c / q) as f32, (q / a) as f32);
    Some((t0.min(t1), t0.max(t1)))
}

/// The bounds of the range in which the f32 sphere and cone tests ([`sphere_roots`],
/// [`super::Cone`]'s `intersect`) are used: a squared direction length `d·d` within
/// `[F32_DIR2_MIN, F32_DIR2_MAX]` and a primitive scale (the largest of the centre's offset
/// from the ray origin, per axis, and the radius) within `[F32_SCALE_MIN, F32_SCALE_MAX]`.
/// Inside it no product of the tests overflows and none that matters underflows (every
/// square stays above 2⁻¹⁰⁰, far from f32's 2⁻¹²⁶), so the f32 arithmetic keeps its
/// relative accuracy; outside it (a sphere of radius 1e30, a scene of size 1e-30, a
/// direction of length 1e-25) the same answer is computed in f64 instead. Powers of two,
/// so that the scalar and the lane tests decide identically.
pub const F32_SCALE_MIN: f32 = 1.0 / (1u64 << 30) as f32;
/// See [`F32_SCALE_MIN`].
pub const F32_SCALE_MAX: f32 = (1u64 << 36) as f32;
/// See [`F32_SCALE_MIN`].
pub const F32_DIR2_MIN: f32 = 1.0 / (1u64 << 40) as f32;
/// See [`F32_SCALE_MIN`].
pub const F32_DIR2_MAX: f32 = (1u64 << 40) as f32;

/// `d·d` in the order every f32 test computes it: `(x² + y²) + z²`.
#[inline(always)]
pub fn dot_f32(a: Vec3, b: Vec3) -> f32 {
    (a.x * b.x + a.y * b.y) + a.z * b.z
}

/// Whether the f32 tests may take a ray of direction `dir`: `d·d` (from [`dot_f32`]) within
/// `[F32_DIR2_MIN, F32_DIR2_MAX]`.
#[inline(always)]
pub fn dir_in_f32_range(a: f32) -> bool {
    (F32_DIR2_MIN..=F32_DIR2_MAX).contains(&a)
}

/// Whether a primitive of scale `s` (see [`F32_SCALE_MIN`]) is tested in f32.
#[inline(always)]
pub fn scale_in_f32_range(s: f32) -> bool {
    (F32_SCALE_MIN..=F32_SCALE_MAX).contains(&s)
}

/// The larger of two floats as the lane tests compute it (`a > b ? a : b`; NaN gives `b`).
#[inline(always)]
pub fn max_f32(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// Both roots `t0 ≤ t1` of `|o + t·d − c|² = r²` in f32, in the projected-centre form
/// (Haines, Günther & Akenine-Möller, Ray Tracing Gems ch. 7; Embree's sphere test):
/// the centre is projected onto the ray first, `tp = (c − o)·d / d·d`, and the roots are
/// `tp ∓ √((r² − l²) / d·d)` with `l` the centre's distance from the line, taken from the
/// perpendicular vector `(c − o) − tp·d` rather than from `|c − o|² − tp²·d·d`. The naive
/// `b² − 4ac` subtracts two numbers of size `|c − o|²` and loses every digit of a small far
/// sphere; here the only subtraction of that size is the perpendicular vector's, whose
/// error is a few ulps of `|c − o|` — relative to the hit distance, a few ulps.
///
/// `inv_a` is `1 / (d·d)` (`d·d` from [`dot_f32`]). The operations, their order and the
/// absence of fused multiply-adds are exactly those of the wide layout's sphere lanes
/// (`bvh::wide`), which give the same roots bit for bit. Returns `None` when the line misses
/// the ball. Only valid within the f32 range (see [`F32_SCALE_MIN`]); [`SpherePrim`]'s test
/// checks it and falls back to [`ray_sphere_roots`].
#[inline(always)]
pub fn sphere_roots(
    origin: Vec3,
    dir: Vec3,
    inv_a: f32,
    center: Vec3,
    radius: f32,
) -> Option<(f32, f32)> {
    let f = center - origin;
    let b = dot_f32(f, dir);
    let tp = b * inv_a;
    let p = f - dir * tp;
    let l2 = dot_f32(p, p);
    let disc = radius * radius - l2;
    if !(disc >= 0.0) {
        return None;
    }
    let td = (disc * inv_a).sqrt();
    Some((tp - td, tp + td))
}

/// The scale the f32 range check of a sphere takes: the largest per-axis offset of its
/// centre from the ray origin, or its radius.
#[inline(always)]
pub fn sphere_scale(origin: Vec3, center: Vec3, radius: f32) -> f32 {
    let f = (center - origin).abs();
    max_f32(max_f32(f.x, f.y), max_f32(f.z, radius))
}

/// A sphere primitive.
///
/// ```
/// use bvhrender::geometry::{Primitive, Ray, SpherePrim};
/// use glam::Vec3;
/// let s = SpherePrim::new(Vec3::new(0.0, 0.0, 5.0), 1.0);
/// assert_eq!(s.intersect(&Ray::new(Vec3::ZERO, Vec3::Z)).unwrap().t, 4.0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpherePrim {
    /// The centre.
    pub center: Vec3,
    /// The radius (zero is allowed: a point that only a ray through it hits).
    pub radius: f32,
}

impl SpherePrim {
    /// The sphere at `center` with `radius` (its absolute value is used).
    pub fn new(center: Vec3, radius: f32) -> Self {
        Self {
            center,
            radius: radius.abs(),
        }
    }
}

impl Primitive for SpherePrim {
    /// Padded by `4ε` of the sphere's magnitude, not of each bound: the ray test's rounding
    /// scales with `|centre| + radius`, and a box tighter than that test's own error would
    /// reject hits it reports — e.g. a bound `c + r` that cancels to exactly 0 (found by
    /// fuzzing: tests/data/fuzz/build_trace/crash-origin-on-face).
    fn bounds(&self) -> Aabb {
        let magnitude = self.center.abs().max_element() + self.radius;
        let pad = Vec3::splat(self.radius + 4.0 * f32::EPSILON * magnitude);
        let lo = (self.center - pad)
            .to_array()
            .map(|x| round_out(x, -1.0, 2.0));
        let hi = (self.center + pad)
            .to_array()
            .map(|x| round_out(x, 1.0, 2.0));
        Aabb::new(Vec3::from(lo), Vec3::from(hi))
    }

    fn centroid(&self) -> Vec3 {
        self.center
    }

    fn support(&self, dir: Vec3) -> f32 {
        let reach = self.center.abs().max_element() + self.radius;
        pad_by_magnitude(
            self.center.dot(dir) + self.radius * dir.length(),
            reach * dir.length(),
        )
    }

    fn farthest_distance(&self, from: Vec3) -> f32 {
        let magnitude = self.center.abs().max_element() + from.abs().max_element() + self.radius;
        pad_by_magnitude(distance_upper(self.center, from) + self.radius, magnitude)
    }

    fn sample_points(&self, out: &mut Vec<Vec3>) {
        let r = inset_radius(self.center, self.radius);
        for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
            out.push(self.center + axis * r);
            out.push(self.center - axis * r);
        }
    }

    /// The nearer root inside `[t_min, t_max]`, else the farther one (the ray starts inside).
    /// `u` is the hit's cosine against +z and `v` zero. The roots come from the f32
    /// [`sphere_roots`] within its range ([`F32_SCALE_MIN`]) and from the f64
    /// [`ray_sphere_roots`] outside it.
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        let a = dot_f32(ray.dir, ray.dir);
        let in_range = dir_in_f32_range(a)
            && scale_in_f32_range(sphere_scale(ray.origin, self.center, self.radius));
        let (t0, t1) = if in_range {
            sphere_roots(ray.origin, ray.dir, 1.0 / a, self.center, self.radius)?
        } else {
            ray_sphere_roots(ray.origin, ray.dir, self.center, self.radius)?
        };
        let t = if ray.accepts(t0) {
            t0
        } else if ray.accepts(t1) {
            t1
        } else {
            return None;
        };
        let n = self.normal(ray, &PrimHit { t, u: 0.0, v: 0.0 });
        Some(PrimHit { t, u: n.z, v: 0.0 })
    }

    /// The ray's point projected back onto the sphere, whose rounding is a few ulps of the
    /// centre's and radius' magnitude (pbrt-v4 re-projects the same way).
    fn hit_point(&self, ray: &Ray, hit: &PrimHit) -> (Vec3, Vec3) {
        let n = self.normal(ray, hit);
        let p = self.center + n * self.radius;
        (p, (self.center.abs() + Vec3::splat(self.radius)) * gamma(6))
    }

    /// [`super::overlap::sphere_box`]: the surface, not the ball.
    fn overlaps_box(&self, region: &Aabb) -> bool {
        super::overlap::sphere_box(self.center, self.radius, region)
    }

    /// [`super::distance::point_sphere`]: to the surface, from inside or out.
    fn distance_to(&self, point: Vec3) -> f32 {
        super::distance::point_sphere(self.center, self.radius, point)
    }

    fn normal(&self, ray: &Ray, hit: &PrimHit) -> Vec3 {
        (ray.at(hit.t) - self.center)
            .try_normalize()
            .unwrap_or_else(|| -ray.dir.normalize_or_zero())
    }

    fn is_finite(&self) -> bool {
        self.center.is_finite() && self.radius.is_finite()
    }
}
