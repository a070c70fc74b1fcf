//! The bounding sphere: a rotation-invariant volume with an exact, cheap ray test.

use glam::{DVec3, Vec3};

use super::{Aabb, BoundingVolume, Interval};
use crate::geometry::float::{distance_upper, round_out, widen_interval, MACHINE_EPSILON};
use crate::geometry::{ray_sphere_roots, Primitive, Ray};

/// A ball `|p − center| ≤ radius`. A negative radius is the empty sphere.
///
/// Fitted by Ritter's (1990) two-pass method on the primitives' sample points, which gives a
/// sphere within about 5–20 % of the optimal radius, then grown to the exact farthest distance
/// of every primitive (their support, not just their vertices), so a sphere primitive's whole
/// surface is enclosed too.
///
/// ```
/// use bvhrender::bvh::volume::{BoundingVolume, Sphere};
/// use glam::{DVec3, Vec3};
/// let s = Sphere::fit_points(&[Vec3::new(-1.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0)]);
/// assert!(s.contains_point(Vec3::ZERO) && s.radius < 1.001);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// The centre.
    pub center: Vec3,
    /// The radius (negative: empty).
    pub radius: f32,
}

impl Sphere {
    /// The sphere that contains nothing.
    pub const EMPTY: Self = Self {
        center: Vec3::ZERO,
        radius: -1.0,
    };

    /// Ritter's approximate bounding sphere of a point set: a sphere through the two ends of an
    /// approximate diameter, grown once over the outliers. In f64, so that squared distances
    /// of tiny or huge coordinates stay representable; only the centre is kept, the radius is
    /// recomputed exactly from the primitives.
    fn ritter_center(points: &[Vec3]) -> Option<Vec3> {
        let points: Vec<DVec3> = points.iter().map(|p| p.as_dvec3()).collect();
        let first = *points.first()?;
        let farthest = |from: DVec3| {
            points
                .iter()
                .copied()
                .max_by(|a, b| {
                    a.distance_squared(from)
                        .total_cmp(&b.distance_squared(from))
                })
                .unwrap_or(from)
        };
        let y = farthest(first);
        let z = farthest(y);
        let mut center = (y + z) * 0.5;
        let mut radius = y.distance(z) * 0.5;
        for &p in &points {
            let d = p.distance(center);
            if d > radius {
                let grown = (radius + d) * 0.5;
                center += (p - center) * ((grown - radius) / d);
                radius = grown;
            }
        }
        Some(center.as_vec3())
    }

    /// The sphere at `center` whose radius is an upper bound of `distance`, rounded outward
    /// for the rounding of the distances it came from.
    fn enclosing(center: Vec3, distance: f32) -> Self {
        Self {
            center,
            radius: round_out(distance, 1.0, 4.0),
        }
    }
}

impl BoundingVolume for Sphere {
    const NAME: &'static str = "sphere";
    type RayCache = ();

    fn prepare_ray(_: &Ray) {}

    fn fit<P: Primitive>(prims: &[P], indices: &[u32]) -> Self {
        let mut points = Vec::with_capacity(indices.len() * 3);
        for &i in indices {
            prims[i as usize].sample_points(&mut points);
        }
        let Some(center) = Self::ritter_center(&points) else {
            return Self::EMPTY;
        };
        let distance = indices
            .iter()
            .map(|&i| prims[i as usize].farthest_distance(center))
            .fold(0.0f32, f32::max);
        Self::enclosing(center, distance)
    }

    fn fit_points(points: &[Vec3]) -> Self {
        let Some(center) = Self::ritter_center(points) else {
            return Self::EMPTY;
        };
        let distance = points
            .iter()
            .map(|&p| distance_upper(p, center))
            .fold(0.0f32, f32::max);
        Self::enclosing(center, distance)
    }

    fn union(&self, other: &Self) -> Self {
        if self.radius < 0.0 {
            return *other;
        }
        if other.radius < 0.0 {
            return *self;
        }
        let (c0, c1) = (self.center.as_dvec3(), other.center.as_dvec3());
        let (r0, r1) = (self.radius as f64, other.radius as f64);
        let d = c0.distance(c1);
        if d + r1 <= r0 {
            return *self;
        }
        if d + r0 <= r1 {
            return *other;
        }
        let radius = (d + r0 + r1) * 0.5;
        let center = (c0 + (c1 - c0) * ((radius - r0) / d)).as_vec3();
        // The rounded centre moved: measure both spheres' reach from where it really is.
        let reach = |s: &Self| distance_upper(s.center, center) + s.radius;
        Self::enclosing(center, reach(self).max(reach(other)))
    }

    fn is_empty(&self) -> bool {
        !(self.radius >= 0.0)
    }

    /// Exact roots of `|o + t·d − c|² = r²` in the numerically stable form of Haines et al.
    /// (Ray Tracing Gems, ch. 7), which loses no precision when the sphere is small and far.
    /// Its rounding is bounded by a few ulps of `|o − c|` (the perpendicular distance is
    /// computed from it), so the radius is padded by `8ε·(|o − c| + r)` and the interval
    /// widened like a slab's: conservative, at the cost of a sliver of extra hits.
    fn ray_interval(&self, ray: &Ray, _: &(), t_max: f32) -> Option<Interval> {
        if self.radius < 0.0 {
            return None;
        }
        let offset = (ray.origin - self.center).length();
        let padded = self.radius + 8.0 * MACHINE_EPSILON * (offset + self.radius);
        let (t0, t1) = ray_sphere_roots(ray.origin, ray.dir, self.center, padded)?;
        let slack = 8.0 * MACHINE_EPSILON * (offset + padded) / ray.dir.length();
        let (t0, t1) = widen_interval(t0 - slack, t1 + slack);
        let near = t0.max(ray.t_min);
        let far = t1.min(t_max);
        (near <= far).then_some(Interval { near, far })
    }

    fn surface_area(&self) -> f32 {
        if self.radius < 0.0 {
            return 0.0;
        }
        4.0 * std::f32::consts::PI * self.radius * self.radius
    }

    fn volume(&self) -> f32 {
        if self.radius < 0.0 {
            return 0.0;
        }
        4.0 / 3.0 * std::f32::consts::PI * self.radius.powi(3)
    }

    fn contains_point(&self, p: Vec3) -> bool {
        p.as_dvec3().distance(self.center.as_dvec3()) <= self.radius as f64
    }

    fn aabb(&self) -> Aabb {
        if self.radius < 0.0 {
            return Aabb::EMPTY;
        }
        let r = Vec3::splat(self.radius);
        let lo = (self.center - r)
            .to_array()
            .map(|x| round_out(x, -1.0, 2.0));
        let hi = (self.center + r).to_array().map(|x| round_out(x, 1.0, 2.0));
        Aabb::new(Vec3::from(lo), Vec3::from(hi))
    }

    fn overlaps_box(&self, region: &Aabb) -> bool {
        crate::bvh::query::bounds::sphere_overlaps(self, region)
    }

    fn distance_lower_bound(&self, p: Vec3) -> f32 {
        crate::bvh::query::bounds::sphere_distance(self, p)
    }
}
