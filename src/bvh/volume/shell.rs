//! The spherical shell (Krishnan, Pattekar, Lin & Manocha 1998): the part of a thick
//! spherical layer inside a cone from its centre — the volume for curved surface patches.

use std::f64::consts::{FRAC_PI_2, PI};

use glam::{DVec3, Vec3};

use super::cylinder::Line;
use super::planes::{f64_lower, magnitude, sample_points, support_lower, widen, Span, MARGIN, REL};
use super::{Aabb, BoundingVolume, Interval, Sphere};
use crate::bvh::pca::principal_axes;
use crate::geometry::float::{f64_upper, round_out};
use crate::geometry::{ray_sphere_roots, Primitive, Ray};

/// A spherical shell: the points `x` with `inner ≤ |x − center| ≤ outer` whose direction from
/// the centre lies within the half-angle of `axis` (`â·(x − c) ≥ cos_half_angle·|x − c|`), or
/// in every direction when `cos_half_angle ≤ 0` (a full shell: half-angles of 90° and more are
/// not kept, as the cone would no longer be convex).
///
/// **Fit.** Candidate centres lie on the normal of the sample points' best plane (their
/// smallest-variance principal axis), on either side at 0.5 to 16 times their radius, with the
/// axis pointing back at them; a full shell about Ritter's centre is one more candidate. The one
/// whose shell around the sample points has the smallest surface area is refitted
/// conservatively to the primitives:
///
/// - `outer`: their farthest distance from the centre (exact for spheres and cones);
/// - `inner`: for each primitive, the largest of `min u·(x − c)` over two directions `u` (to its
///   centroid and to its nearest sample point) — a lower bound of its distance from the centre
///   by Cauchy–Schwarz, read off its support; exact for a sphere;
/// - the half-angle: per primitive, the smaller of two bounds — the angular radius of its
///   bounding ball seen from the centre, and `atan(radial / axial)` with `axial` its smallest
///   height along the axis (from the support) and `radial` its largest distance from the axis
///   (the cylinder's bound) — plus 1e-6 rad for the f64 trigonometry.
///
/// **Ray test** (a superset of the true interval, which need not be connected): the outer
/// sphere's interval, its radius padded by 8 ulps of the magnitudes involved; then, with a
/// cone, the exact interval within the cone, whose apex is moved back along the axis so that
/// every point within the padding of the true cone is inside; then the inner sphere (shrunk by
/// the padding) is cut away where the interval starts or ends inside it — the ray leaving the
/// concave side, or stopping short of it. An inner sphere strictly inside the interval cannot
/// be cut without splitting it.
///
/// **Surface area** is that of the shell's convex hull (outer cap, cone frustum, and the flat
/// disc over the inner cap; the ball for a full shell): for a non-convex volume, the hull's
/// area is what the probability of a random line hitting it is proportional to. **Union**: the
/// outer spheres' union as a full shell without a hole — a conservative closed form.
///
/// ```
/// use bvhrender::bvh::volume::{BoundingVolume, Shell};
/// use bvhrender::geometry::Ray;
/// use glam::Vec3;
/// // A cap of the unit sphere around +z, within 30° of the pole.
/// let cap: Vec<Vec3> = (0..200)
///     .map(|i| {
///         let (t, p) = ((i % 10) as f32 * 0.052, (i / 10) as f32 * 0.314);
///         Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
///     })
///     .collect();
/// let s = Shell::fit_points(&cap);
/// assert!(s.contains_point(Vec3::new(0.0, 0.0, 1.0)));
/// assert!(!s.contains_point(Vec3::new(0.0, 0.0, 0.8))); // far inside the curved patch
/// let down = Ray::new(Vec3::new(0.0, 0.0, 3.0), -Vec3::Z);
/// let iv = s.ray_interval(&down, &(), f32::INFINITY).unwrap();
/// assert!(iv.near <= 2.0 && iv.far >= 2.0 && iv.far < 2.5);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shell {
    /// The common centre of both spheres and apex of the cone.
    pub center: Vec3,
    /// The inner radius (zero: no hole).
    pub inner: f32,
    /// The outer radius (negative: empty).
    pub outer: f32,
    /// The cone's axis (unit up to f32 rounding).
    pub axis: Vec3,
    /// The cosine of the cone's half-angle; `≤ 0` for a full shell.
    pub cos_half_angle: f32,
}

/// Half-angles beyond this give a full shell instead (the cone's clip gains little there).
const MAX_HALF_ANGLE: f64 = 85.0 * PI / 180.0;

/// Distances of candidate centres from the points, in units of their radius.
const CANDIDATE_DISTANCES: [f64; 5] = [0.5, 1.0, 2.0, 4.0, 16.0];

/// A candidate shell around sample points, and the area that ranks it.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    center: Vec3,
    axis: Vec3,
    cone: bool,
    area: f64,
}

impl Candidate {
    /// The shell about `center` around `points`, with the cone when `axis` is given.
    fn around(points: &[Vec3], center: Vec3, axis: Option<Vec3>) -> Self {
        let c = center.as_dvec3();
        let a = axis.unwrap_or(Vec3::Z).as_dvec3();
        let (mut r_in, mut r_out, mut cos) = (f64::INFINITY, 0.0f64, 1.0f64);
        for p in points {
            let q = p.as_dvec3() - c;
            let d = q.length();
            r_in = r_in.min(d);
            r_out = r_out.max(d);
            cos = cos.min(if d > 0.0 { a.dot(q) / d } else { -1.0 });
        }
        let cone = axis.is_some() && cos > MAX_HALF_ANGLE.cos();
        Self {
            center,
            axis: axis.unwrap_or(Vec3::Z),
            cone,
            area: hull_area(r_in.min(r_out), r_out, cone.then_some(cos)),
        }
    }
}

/// The area of the convex hull of a shell (see [`Shell`]).
fn hull_area(inner: f64, outer: f64, cos: Option<f64>) -> f64 {
    match cos {
        Some(cos) => {
            let sin = (1.0 - cos * cos).max(0.0).sqrt();
            2.0 * PI * outer * outer * (1.0 - cos)
                + PI * sin * (outer * outer - inner * inner)
                + PI * (inner * sin).powi(2)
        }
        None => 4.0 * PI * outer * outer,
    }
}

/// The angle between two vectors, in f64.
fn angle(a: DVec3, b: DVec3) -> f64 {
    (a.dot(b) / (a.length() * b.length()))
        .clamp(-1.0, 1.0)
        .acos()
}

impl Shell {
    /// The shell that contains nothing.
    pub const EMPTY: Self = Self {
        center: Vec3::ZERO,
        inner: 0.0,
        outer: -1.0,
        axis: Vec3::Z,
        cos_half_angle: -1.0,
    };

    /// True when the cone restricts the shell.
    pub fn has_cone(&self) -> bool {
        self.cos_half_angle > 0.0
    }

    fn outer_sphere(&self) -> Sphere {
        Sphere {
            center: self.center,
            radius: self.outer,
        }
    }

    /// The candidate of least area (see the type's documentation).
    fn choose(points: &[Vec3]) -> Candidate {
        let ball = Sphere::fit_points(points);
        let full = Candidate::around(points, ball.center, None);
        let Some(pca) = principal_axes(points) else {
            return full;
        };
        let radius = ball.radius.max(0.0) as f64;
        let w = pca.axes[2].as_dvec3();
        let mut best = full;
        for sign in [1.0, -1.0] {
            for k in CANDIDATE_DISTANCES {
                let center = (pca.mean.as_dvec3() - w * (sign * k * radius)).as_vec3();
                let c = Candidate::around(points, center, Some((w * sign).as_vec3()));
                if c.area < best.area {
                    best = c;
                }
            }
        }
        best
    }

    /// A lower bound of the distance of `p`'s points from `c`: `|x − c| ≥ û·(x − c)` for the
    /// directions to its centroid and to its nearest sample point.
    fn nearest_lower<P: Primitive>(p: &P, c: Vec3, mag: f32, buf: &mut Vec<Vec3>) -> f64 {
        buf.clear();
        p.sample_points(buf);
        let nearest = buf
            .iter()
            .copied()
            .min_by(|a, b| a.distance_squared(c).total_cmp(&b.distance_squared(c)));
        [Some(p.centroid()), nearest]
            .into_iter()
            .flatten()
            .filter_map(|x| (x.as_dvec3() - c.as_dvec3()).try_normalize())
            .map(|u| {
                let u32 = u.as_vec3();
                (support_lower(p, u32, mag) as f64 - u32.as_dvec3().dot(c.as_dvec3()))
                    / u32.as_dvec3().length()
            })
            .fold(0.0f64, f64::max)
    }

    /// An upper bound of the angle from the axis of `p`'s points seen from `c`, or infinity.
    fn angle_upper<P: Primitive>(p: &P, c: Vec3, axis: Vec3, line: &Line, mag: f32) -> f64 {
        let a = axis.as_dvec3();
        let g = p.centroid();
        let to = g.as_dvec3() - c.as_dvec3();
        let rho = p.farthest_distance(g) as f64;
        let ball = if to.length() > rho {
            angle(a, to) + (rho / to.length()).asin()
        } else {
            f64::INFINITY
        };
        let axial = (support_lower(p, axis, mag) as f64 - a.dot(c.as_dvec3())) / a.length();
        let tube = if axial > 0.0 {
            (line.radial_upper(p, mag) / axial).atan()
        } else {
            f64::INFINITY
        };
        ball.min(tube)
    }

    /// The shell about `center` (with the cone around `axis` when `cone`) enclosing
    /// `prims[i]`, `i ∈ indices`.
    fn enclose<P: Primitive>(
        prims: &[P],
        indices: &[u32],
        center: Vec3,
        axis: Vec3,
        cone: bool,
    ) -> Self {
        let line = Line::new(center, axis);
        let (mut inner, mut outer, mut half) = (f64::INFINITY, 0.0f32, 0.0f64);
        let mut buf = Vec::new();
        for &i in indices {
            let p = &prims[i as usize];
            let mag = magnitude(&p.bounds());
            outer = outer.max(p.farthest_distance(center));
            inner = inner.min(Self::nearest_lower(p, center, mag, &mut buf));
            if cone {
                half = half.max(Self::angle_upper(p, center, axis, &line, mag));
            }
        }
        let half = half + 1e-6;
        let cos = if cone && half < FRAC_PI_2 {
            f64_lower(half.cos())
        } else {
            -1.0
        };
        Self {
            center,
            inner: round_out(f64_lower(inner.max(0.0) * (1.0 - 1e-9)), -1.0, 4.0).max(0.0),
            outer: round_out(outer, 1.0, 4.0),
            axis,
            cos_half_angle: cos,
        }
    }

    /// The spatial padding of the ray test: 8 ulps of the magnitudes involved.
    fn padding(&self, ray: &Ray) -> f64 {
        MARGIN
            * (ray.origin.abs().max_element() + self.center.abs().max_element() + self.outer) as f64
    }

    /// The ray's interval within the cone, whose apex is moved back by the padding over
    /// `sin α` (so that it holds every point within the padding of the true cone), widened;
    /// `None` when the ray misses it. Where the quadratic is too close to call — a ray through
    /// the apex (a double root), or parallel to a generator — the half-space in front of the
    /// apex, which holds the cone, is used instead.
    fn cone_interval(&self, ray: &Ray, pad: f64) -> Option<(f64, f64)> {
        let cos = self.cos_half_angle as f64;
        let sin = (1.0 - cos * cos).sqrt();
        let a = self.axis.as_dvec3().normalize_or(DVec3::Z);
        let apex = self.center.as_dvec3() - a * (pad / sin);
        let (f, d) = (ray.origin.as_dvec3() - apex, ray.dir.as_dvec3());
        let (h0, h1) = (a.dot(f), a.dot(d));
        let k = cos * cos;
        let qa = h1 * h1 - k * d.length_squared();
        let qb = h0 * h1 - k * f.dot(d);
        let qc = h0 * h0 - k * f.length_squared();
        let disc = qb * qb - qa * qc;
        let front = || Self::in_front(h0, h1);
        if qa.abs() <= 1e-9 * (h1 * h1 + k * d.length_squared())
            || disc.abs() <= 1e-9 * (qb * qb + (qa * qc).abs())
            || !disc.is_finite()
        {
            return front();
        }
        if disc < 0.0 {
            // No root: the line stays outside the double cone (qa < 0) — or inside it, which
            // no line can do without crossing the apex, so that would be rounding.
            return if qa < 0.0 { None } else { front() };
        }
        let q = -qb - disc.sqrt().copysign(qb);
        let (r0, r1) = (q / qa, qc / q);
        let (r0, r1) = (r0.min(r1), r0.max(r1));
        if qa > 0.0 {
            // Outside the roots: one end of the line in each nappe; ours is where h grows.
            let (lo, hi) = if h1 > 0.0 {
                (r1, f64::INFINITY)
            } else {
                (f64::NEG_INFINITY, r0)
            };
            return Some(widen(lo, hi));
        }
        // Between the roots, on one nappe: ours, or the ray misses.
        let mid = (r0 + r1) * 0.5;
        let h = h0 + h1 * mid;
        if h.abs() <= 1e-9 * (h0.abs() + (h1 * mid).abs()) {
            return front();
        }
        (h > 0.0).then(|| widen(r0, r1))
    }

    /// Where `h0 + t·h1 ≥ 0`: the ray in front of the apex plane.
    fn in_front(h0: f64, h1: f64) -> Option<(f64, f64)> {
        if h1 == 0.0 {
            return (h0 >= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY));
        }
        let t = -h0 / h1;
        Some(if h1 > 0.0 {
            widen(t, f64::INFINITY)
        } else {
            widen(f64::NEG_INFINITY, t)
        })
    }

    /// The roots of the sphere of radius `r` about the centre (rounded to f32 by the root
    /// finder, which the callers' widening covers).
    fn ball_roots(&self, ray: &Ray, r: f32) -> Option<(f64, f64)> {
        ray_sphere_roots(ray.origin, ray.dir, self.center, r).map(|(a, b)| (a as f64, b as f64))
    }

    /// Cuts the inner sphere (shrunk by `pad`) away where the span starts or ends inside it.
    fn cut_inner(&self, span: &mut Span, ray: &Ray, pad: f64) -> bool {
        let r = self.inner as f64 - pad;
        if !(r > 0.0) {
            return true;
        }
        let Some((s0, s1)) = self.ball_roots(ray, f64_lower(r)) else {
            return true;
        };
        // The roots were rounded to f32: narrow by more than that, so that what is cut lies
        // inside the shrunk sphere.
        let tiny = f32::MIN_POSITIVE as f64;
        let s0 = s0 + REL * s0.abs() + tiny;
        let s1 = s1 - REL * s1.abs() - tiny;
        let (near, far) = span.ends();
        let starts_inside = s0 < near && near < s1;
        let ends_inside = s0 < far && far < s1;
        match (starts_inside, ends_inside) {
            (true, true) => false,
            (true, false) => span.within(s1, far),
            (false, true) => span.within(near, s0),
            (false, false) => true,
        }
    }
}

impl BoundingVolume for Shell {
    const NAME: &'static str = "shell";
    type RayCache = ();

    fn prepare_ray(_: &Ray) {}

    fn fit<P: Primitive>(prims: &[P], indices: &[u32]) -> Self {
        if indices.is_empty() {
            return Self::EMPTY;
        }
        let mut points = sample_points(prims, indices);
        if points.is_empty() {
            points.extend(indices.iter().map(|&i| prims[i as usize].centroid()));
        }
        let c = Self::choose(&points);
        Self::enclose(prims, indices, c.center, c.axis, c.cone)
    }

    fn union(&self, other: &Self) -> Self {
        let ball = self.outer_sphere().union(&other.outer_sphere());
        Self {
            center: ball.center,
            inner: 0.0,
            outer: ball.radius,
            axis: Vec3::Z,
            cos_half_angle: -1.0,
        }
    }

    fn is_empty(&self) -> bool {
        !(self.outer >= 0.0)
    }

    fn ray_interval(&self, ray: &Ray, _: &(), t_max: f32) -> Option<Interval> {
        if self.is_empty() {
            return None;
        }
        let pad = self.padding(ray);
        let mut span = Span::new(ray.t_min, t_max);
        let (t0, t1) = self.ball_roots(ray, f64_upper(self.outer as f64 + pad))?;
        if !span.within(t0 - REL * t0.abs(), t1 + REL * t1.abs()) {
            return None;
        }
        if self.has_cone() {
            let (lo, hi) = self.cone_interval(ray, pad)?;
            if !span.within(lo, hi) {
                return None;
            }
        }
        if !self.cut_inner(&mut span, ray, pad) {
            return None;
        }
        span.interval()
    }

    fn surface_area(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let cone = self.has_cone().then_some(self.cos_half_angle as f64);
        hull_area(self.inner as f64, self.outer as f64, cone) as f32
    }

    /// Exact: `(2π/3)(1 − cos α)(outer³ − inner³)`, with `cos α = −1` for a full shell.
    fn volume(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let cos = if self.has_cone() {
            self.cos_half_angle as f64
        } else {
            -1.0
        };
        let (r, s) = (self.outer as f64, self.inner as f64);
        (2.0 * PI / 3.0 * (1.0 - cos) * (r.powi(3) - s.powi(3))) as f32
    }

    fn contains_point(&self, p: Vec3) -> bool {
        let q = p.as_dvec3() - self.center.as_dvec3();
        let d = q.length();
        let in_cone = !self.has_cone()
            || self.axis.as_dvec3().normalize_or(DVec3::Z).dot(q) >= self.cos_half_angle as f64 * d;
        !self.is_empty() && self.inner as f64 <= d && d <= self.outer as f64 && in_cone
    }

    /// The outer sphere's box (a cap's box could be smaller; this one is simple and safe).
    fn aabb(&self) -> Aabb {
        self.outer_sphere().aabb()
    }
}
