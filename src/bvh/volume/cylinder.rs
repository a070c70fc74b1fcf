//! The capped cylinder (Weghorst, Hooper & Greenberg 1984): the volume for long, thin things.

use std::f64::consts::PI;

use glam::{DVec3, Vec3};

use super::planes::{
    magnitudes, padded_box, sample_points, support_lower, support_range, support_upper, widen,
    DirRay, PlaneRay, Span, DERIVED, EVERYTHING, MARGIN,
};
use super::{Aabb, BoundingVolume, Interval};
use crate::bvh::pca::principal_axes;
use crate::geometry::float::{f64_upper, round_out};
use crate::geometry::{PrimHit, Primitive, Ray};

/// A capped cylinder: the points `x` with `lo ≤ axis·x ≤ hi` within `radius` of the line
/// through `center` along `axis`.
///
/// **Fit.** The axis is whichever principal axis of the sample points gives the smallest
/// surface area (the largest-variance one for rods, the normal for coins); the line passes
/// through the middle of the points' projection. The caps are the primitives' supports along
/// the axis. A primitive's distance from the line cannot be read off its sample points when it
/// is curved, so it is bounded from the `Primitive` questions, taking the smaller of
///
/// - its farthest distance from the foot of its centroid on the line (exact for a sphere), and
/// - its support along 16 directions around the line: the projection onto the cross-section
///   then lies in a 16-gon whose inradius is the largest support, so its distance is at most
///   that over `cos(π/16)` (≤ 2 % loose; exact directions are not needed, only their spacing).
///
/// **Ray test.** The cap slab like any plane (see the `planes` module), then the exact roots of
/// `|(o + t·d − c)⊥|² = r²` in f64, with the radius padded by 8 ulps of the magnitudes involved:
/// the f64 roots of the padded tube are conservative by a factor of thousands, since for a
/// ray that hits the true tube the discriminant is at least the padding squared.
///
/// The line's unit direction is `axis` normalised in f64, so the fit, the ray test and
/// [`contains_point`](BoundingVolume::contains_point) agree on the region. A negative radius is
/// the empty cylinder.
///
/// ```
/// use bvhrender::bvh::volume::{BoundingVolume, Cylinder};
/// use bvhrender::geometry::Ray;
/// use glam::Vec3;
/// // Rings of radius 1 around the z axis, at z = 0 to 4.
/// let ring: Vec<Vec3> = (0..80)
///     .map(|i| { let a = (i % 16) as f32 * 0.3927; Vec3::new(a.cos(), a.sin(), (i / 16) as f32) })
///     .collect();
/// let c = Cylinder::fit_points(&ring);
/// assert!((c.radius - 1.0).abs() < 0.03 && c.contains_point(Vec3::new(0.0, 0.0, 2.0)));
/// let across = Ray::new(Vec3::new(-5.0, 0.0, 2.0), Vec3::X);
/// let iv = c.ray_interval(&across, &Cylinder::prepare_ray(&across), f32::INFINITY).unwrap();
/// assert!(iv.near <= 4.0 && iv.far >= 6.0 && iv.near > 3.9);
/// // Through the box's corner, outside the tube.
/// let corner = Ray::new(Vec3::new(0.95, 0.95, -1.0), Vec3::Z);
/// assert!(c.ray_interval(&corner, &Cylinder::prepare_ray(&corner), f32::INFINITY).is_none());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    /// The axis direction (unit up to f32 rounding).
    pub axis: Vec3,
    /// A point of the axis line.
    pub center: Vec3,
    /// The radius (negative: empty).
    pub radius: f32,
    /// The smallest `axis·x` (the lower cap's plane).
    pub lo: f32,
    /// The largest `axis·x` (the upper cap's plane).
    pub hi: f32,
}

/// Directions around the line for the support bound of a primitive's distance from it.
const RING: usize = 16;

/// A line through a point, with the ring of perpendicular directions that bound a primitive's
/// distance from it through supports (shared with the spherical shell's cone bound).
pub(crate) struct Line {
    center: Vec3,
    w32: Vec3,
    w: DVec3,
    /// Each ring direction as stored (f32), its perpendicular length and its `|u·ŵ|` in f64.
    ring: [(Vec3, f64, f64); RING],
}

impl Line {
    /// The line through `center` along `axis` (normalised in f64).
    pub fn new(center: Vec3, axis: Vec3) -> Self {
        let w = axis.as_dvec3().normalize_or(DVec3::Z);
        let (e1, e2) = w.any_orthonormal_pair();
        let ring = std::array::from_fn(|k| {
            let theta = 2.0 * PI * k as f64 / RING as f64;
            let u = (e1 * theta.cos() + e2 * theta.sin()).as_vec3();
            let along = u.as_dvec3().dot(w);
            let perp = (u.as_dvec3() - w * along).length();
            (u, perp, along.abs())
        });
        Self {
            center,
            w32: axis,
            w,
            ring,
        }
    }

    /// `x`'s distance from the line, in f64.
    pub fn distance(&self, x: DVec3) -> f64 {
        (x - self.center.as_dvec3())
            .reject_from_normalized(self.w)
            .length()
    }

    /// An upper bound of the distance from the line of any point of `p` (magnitude `mag`).
    pub fn radial_upper<P: Primitive>(&self, p: &P, mag: f32) -> f64 {
        self.by_foot(p).min(self.by_ring(p, mag))
    }

    /// `dist(x, line) ≤ |x − q|` for any `q` on the line; `q` is the centroid's foot, rounded
    /// to f32, so its own distance from the line is added.
    fn by_foot<P: Primitive>(&self, p: &P) -> f64 {
        let c = self.center.as_dvec3();
        let g = p.centroid().as_dvec3();
        let q = (c + self.w * self.w.dot(g - c)).as_vec3();
        (p.farthest_distance(q) as f64 + self.distance(q.as_dvec3())) * (1.0 + DERIVED)
    }

    /// The 16-gon bound of [`Cylinder`]'s documentation. A ring direction `u` is off the
    /// perpendicular plane by `|u·ŵ|` (f32 rounding), so `u·(x − c)` also holds that much of
    /// `ŵ·(x − c)`, which `reach` bounds.
    fn by_ring<P: Primitive>(&self, p: &P, mag: f32) -> f64 {
        let c = self.center.as_dvec3();
        let (lo, hi) = (
            support_lower(p, self.w32, mag),
            support_upper(p, self.w32, mag),
        );
        let reach = ((lo.abs().max(hi.abs()) as f64) / self.w32.as_dvec3().length()
            + self.w.dot(c).abs())
            * (1.0 + 1e-6);
        let inradius = self
            .ring
            .iter()
            .map(|&(u, perp, along)| {
                (support_upper(p, u, mag) as f64 - u.as_dvec3().dot(c) + along * reach) / perp
            })
            .fold(0.0f64, f64::max);
        // The stored directions' angles are off by ~1e-7 rad: allow a slightly wider gap.
        let half_gap = PI / RING as f64 + 1e-6;
        inradius / half_gap.cos() * (1.0 + DERIVED)
    }
}

/// A capped cylinder posing as a primitive — its support and distances in f64, rounded
/// outward — so that [`Cylinder::union`] can refit two of them with [`Cylinder::fit`].
struct Tube {
    ends: [DVec3; 2],
    w: DVec3,
    radius: f64,
    scale: f64,
}

impl Tube {
    fn of(c: &Cylinder) -> Self {
        let line = Line::new(c.center, c.axis);
        let ends = [c.lo, c.hi].map(|s| c.end(s as f64, line.w));
        let scale = ends[0].abs().max(ends[1].abs()).max_element() + c.radius as f64;
        Self {
            ends,
            w: line.w,
            radius: c.radius as f64,
            scale,
        }
    }
}

impl Primitive for Tube {
    fn bounds(&self) -> Aabb {
        let lo = self.ends[0].min(self.ends[1]);
        let hi = self.ends[0].max(self.ends[1]);
        let r = (DVec3::ONE - self.w * self.w)
            .max(DVec3::ZERO)
            .map(f64::sqrt)
            * self.radius;
        padded_box(lo - r, hi + r, self.scale * DERIVED)
    }

    fn centroid(&self) -> Vec3 {
        ((self.ends[0] + self.ends[1]) * 0.5).as_vec3()
    }

    /// A disc of centre `e`, radius `r`, normal `ŵ` reaches `e·n + r·|n − (n·ŵ)ŵ|` along `n`.
    fn support(&self, dir: Vec3) -> f32 {
        let n = dir.as_dvec3();
        let spread = n.reject_from_normalized(self.w).length();
        let s = self
            .ends
            .iter()
            .map(|e| e.dot(n) + self.radius * spread)
            .fold(f64::NEG_INFINITY, f64::max);
        f64_upper(s + self.scale * n.length() * DERIVED)
    }

    fn farthest_distance(&self, from: Vec3) -> f32 {
        let f = from.as_dvec3();
        let d = self
            .ends
            .iter()
            .map(|&e| {
                let q = f - e;
                let along = q.dot(self.w);
                let across = q.reject_from_normalized(self.w).length() + self.radius;
                (along * along + across * across).sqrt()
            })
            .fold(0.0, f64::max);
        f64_upper(d + (self.scale + f.abs().max_element()) * DERIVED)
    }

    fn sample_points(&self, out: &mut Vec<Vec3>) {
        let (p, q) = self.w.any_orthonormal_pair();
        for e in self.ends {
            for u in [p, -p, q, -q] {
                out.push((e + u * self.radius).as_vec3());
            }
        }
    }

    fn intersect(&self, _: &Ray) -> Option<PrimHit> {
        None
    }

    fn normal(&self, ray: &Ray, _: &PrimHit) -> Vec3 {
        -ray.dir.normalize_or_zero()
    }
}

/// Both roots of `|f + t·d|² = r²` for vectors already projected onto the cross-section, in the
/// stable form of [`crate::geometry::ray_sphere_roots`] (the discriminant from the squared
/// distance of the line, the roots as `c/q` and `q/a`). `None` when the line misses.
fn circle_roots(f: DVec3, d: DVec3, r: f64) -> Option<(f64, f64)> {
    let a = d.length_squared();
    let b = f.dot(d);
    let disc = r * r - (f - d * (b / a)).length_squared();
    if !(disc >= 0.0) {
        return None;
    }
    let q = -b - (a * disc).sqrt().copysign(b);
    if q == 0.0 {
        return Some((-b / a, -b / a));
    }
    let (t0, t1) = ((f.length_squared() - r * r) / q, q / a);
    Some((t0.min(t1), t0.max(t1)))
}

impl Cylinder {
    /// The cylinder that contains nothing.
    pub const EMPTY: Self = Self {
        axis: Vec3::Z,
        center: Vec3::ZERO,
        radius: -1.0,
        lo: f32::INFINITY,
        hi: f32::NEG_INFINITY,
    };

    /// The cylinder around the line through `center` along `axis` enclosing `prims[i]`,
    /// `i ∈ indices`.
    pub fn fit_line<P: Primitive>(prims: &[P], indices: &[u32], center: Vec3, axis: Vec3) -> Self {
        if indices.is_empty() {
            return Self::EMPTY;
        }
        let line = Line::new(center, axis);
        let mags = magnitudes(prims, indices);
        let radius = indices
            .iter()
            .zip(&mags)
            .map(|(&i, &m)| line.radial_upper(&prims[i as usize], m))
            .fold(0.0f64, f64::max);
        let (lo, hi) = support_range(prims, indices, &mags, axis);
        Self {
            axis,
            center,
            radius: round_out(f64_upper(radius), 1.0, 2.0),
            lo,
            hi,
        }
    }

    /// The height `(hi − lo) / |axis|`.
    pub fn height(&self) -> f32 {
        ((self.hi - self.lo) / self.axis.length()).max(0.0)
    }

    /// The centre of the cap where `axis·x = s`.
    fn end(&self, s: f64, w: DVec3) -> DVec3 {
        let c = self.center.as_dvec3();
        c + w * ((s - self.axis.as_dvec3().dot(c)) / self.axis.as_dvec3().length())
    }

    /// The ray's interval inside the infinite tube, widened; `(−∞, ∞)` for a ray along the
    /// axis inside it.
    fn tube(&self, ray: &Ray) -> Option<(f64, f64)> {
        let w = self.axis.as_dvec3().normalize_or(DVec3::Z);
        let f = (ray.origin.as_dvec3() - self.center.as_dvec3()).reject_from_normalized(w);
        let d = ray.dir.as_dvec3().reject_from_normalized(w);
        let scale = ray.origin.abs().max_element() + self.center.abs().max_element() + self.radius;
        let r = self.radius as f64 + MARGIN * scale as f64;
        if d == DVec3::ZERO {
            return (f.length() <= r).then_some((f64::NEG_INFINITY, f64::INFINITY));
        }
        let (t0, t1) = circle_roots(f, d, r)?;
        Some(widen(t0, t1))
    }

    /// The candidate line for one choice of axis among the principal axes: its centre, and
    /// the surface area of the cylinder it gives the sample points.
    fn candidate(points: &[Vec3], axes: [Vec3; 3], along: usize) -> (f64, Vec3, Vec3) {
        let w = axes[along];
        let (u, v) = (axes[(along + 1) % 3], axes[(along + 2) % 3]);
        let project = |a: Vec3| {
            points
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    let x = a.as_dvec3().dot(p.as_dvec3());
                    (lo.min(x), hi.max(x))
                })
        };
        let ((u0, u1), (v0, v1), (w0, w1)) = (project(u), project(v), project(w));
        let (cu, cv) = ((u0 + u1) * 0.5, (v0 + v1) * 0.5);
        let r = points
            .iter()
            .map(|p| {
                let (x, y) = (
                    u.as_dvec3().dot(p.as_dvec3()) - cu,
                    v.as_dvec3().dot(p.as_dvec3()) - cv,
                );
                (x * x + y * y).sqrt()
            })
            .fold(0.0f64, f64::max);
        let area = 2.0 * PI * r * (r + (w1 - w0));
        let center = (u.as_dvec3() * cu + v.as_dvec3() * cv).as_vec3();
        (area, center, w)
    }
}

impl BoundingVolume for Cylinder {
    const NAME: &'static str = "cylinder";
    type RayCache = PlaneRay;

    fn prepare_ray(ray: &Ray) -> PlaneRay {
        PlaneRay::new(ray)
    }

    fn fit<P: Primitive>(prims: &[P], indices: &[u32]) -> Self {
        if indices.is_empty() {
            return Self::EMPTY;
        }
        let points = sample_points(prims, indices);
        let axes = principal_axes(&points).map_or([Vec3::X, Vec3::Y, Vec3::Z], |p| p.axes);
        let (_, center, axis) = (0..3)
            .map(|i| Self::candidate(&points, axes, i))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap_or((0.0, Vec3::ZERO, Vec3::Z));
        Self::fit_line(prims, indices, center, axis)
    }

    /// No closed form: both cylinders, as exact support functions in f64, refitted.
    fn union(&self, other: &Self) -> Self {
        if self.is_empty() {
            return *other;
        }
        if other.is_empty() {
            return *self;
        }
        Self::fit(&[Tube::of(self), Tube::of(other)], &[0, 1])
    }

    fn is_empty(&self) -> bool {
        !(self.radius >= 0.0 && self.lo <= self.hi)
    }

    fn ray_interval(&self, ray: &Ray, cache: &PlaneRay, t_max: f32) -> Option<Interval> {
        if self.is_empty() {
            return None;
        }
        let mut span = Span::new(ray.t_min, t_max);
        if !span.slab(self.lo, self.hi, &DirRay::new(self.axis, cache)) {
            return None;
        }
        let (t0, t1) = self.tube(ray)?;
        span.within(t0, t1);
        span.interval()
    }

    /// Exact: two caps and the side.
    fn surface_area(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let (r, h) = (self.radius as f64, self.height() as f64);
        (2.0 * PI * r * (r + h)) as f32
    }

    fn volume(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let r = self.radius as f64;
        (PI * r * r * self.height() as f64) as f32
    }

    fn contains_point(&self, p: Vec3) -> bool {
        let s = self.axis.as_dvec3().dot(p.as_dvec3());
        let line = Line::new(self.center, self.axis);
        !self.is_empty()
            && self.lo as f64 <= s
            && s <= self.hi as f64
            && line.distance(p.as_dvec3()) <= self.radius as f64
    }

    /// The box of the two cap discs: a disc of radius `r` and normal `ŵ` spans
    /// `r·√(1 − ŵⱼ²)` either side of its centre along axis `j`.
    fn aabb(&self) -> Aabb {
        if self.is_empty() {
            return Aabb::EMPTY;
        }
        let tube = Tube::of(self);
        if !tube.scale.is_finite() {
            return EVERYTHING;
        }
        tube.bounds()
    }
}
