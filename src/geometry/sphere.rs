//! Sphere primitives and the stable ray–sphere root finder both spheres (primitive and
//! bounding volume) share.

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
    /// `u` is the hit's cosine against +z and `v` zero.
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        let (t0, t1) = ray_sphere_roots(ray.origin, ray.dir, self.center, self.radius)?;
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
