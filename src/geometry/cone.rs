//! Open cylinders and truncated cones, as NFF's `c` primitive defines them.

use glam::Vec3;

use super::float::{f64_upper, inset_radius, pad_by_magnitude};
use super::sphere::{dir_in_f32_range, dot_f32, max_f32, scale_in_f32_range, F32_SCALE_MIN};
use super::{Aabb, PrimHit, Primitive, Ray};

/// What the f32 cone test reuses of a ray: origin, direction and `1 / d·d`.
#[derive(Clone, Copy, Debug)]
pub struct ConeRay {
    /// The ray's origin.
    pub origin: Vec3,
    /// Its direction.
    pub dir: Vec3,
    /// `1 / d·d`, `d·d` from [`dot_f32`].
    pub inv_a: f32,
    /// The accepted interval.
    pub t_min: f32,
    /// The accepted interval.
    pub t_max: f32,
}

impl ConeRay {
    /// The ray's values, or `None` when its direction is outside the f32 tests' range
    /// ([`super::F32_SCALE_MIN`]).
    #[inline(always)]
    pub fn new(ray: &Ray) -> Option<Self> {
        let a = dot_f32(ray.dir, ray.dir);
        dir_in_f32_range(a).then(|| Self {
            origin: ray.origin,
            dir: ray.dir,
            inv_a: 1.0 / a,
            t_min: ray.t_min,
            t_max: ray.t_max,
        })
    }
}

/// The f32 cone test's answer: a hit `(t, u)`, none, or a cone outside the f32 range (then
/// [`Cone::intersect_f64`] answers).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConeRoot {
    /// The nearer accepted root and its height fraction from the base.
    Hit(f32, f32),
    /// No root on the surface within `[t_min, t_max]`.
    Miss,
    /// Outside the range of the f32 test.
    OutOfRange,
}

/// The f32 cone test, in the form Embree's cone test takes: the ray's origin is first moved
/// along the ray to the point nearest the cone's centre `m` (by `dt = (m − o)·d / d·d`), and
/// the quadratic is solved from there, in coordinates relative to `m`, with the unnormalised
/// axis `e = apex − base` and the height as a fraction `y ∈ [−½, ½]` of it. From a far
/// origin the quadratic's coefficients would be of size `|m − o|²` and its discriminant the
/// difference of two such numbers; from the moved origin they are of the cone's own size, so
/// the cancellation is gone and the hit distance is `dt` plus a small root.
///
/// Branch-free: the roots are `C/q` and `q/A` with `q = −B − sign(B)·√(B² − AC)`, which
/// also covers a ray parallel to a generating line (`A = 0`: `C/q` is the linear equation's
/// root and `q/A` is infinite); a negative discriminant gives NaNs that no test accepts.
/// The operations, their order and the absence of fused multiply-adds are exactly those of
/// the wide layout's cone lanes (`bvh::wide`), which give the same hits bit for bit.
#[inline(always)]
pub fn cone_root(c: &Cone, r: &ConeRay) -> ConeRoot {
    let e = c.apex - c.base;
    let m = (c.base + c.apex) * 0.5;
    let g = m - r.origin;
    let ee = dot_f32(e, e);
    let (ga, ea) = (g.abs(), e.abs());
    let scale = max_f32(
        max_f32(max_f32(ga.x, ga.y), max_f32(ga.z, ea.x)),
        max_f32(max_f32(ea.y, ea.z), max_f32(c.base_radius, c.apex_radius)),
    );
    if !(scale_in_f32_range(scale) && ee >= F32_SCALE_MIN * F32_SCALE_MIN) {
        return ConeRoot::OutOfRange;
    }
    let d = r.dir;
    let dt = dot_f32(g, d) * r.inv_a;
    let f = d * dt - g;
    let inv_e = 1.0 / ee;
    let yf = dot_f32(f, e) * inv_e;
    let yd = dot_f32(d, e) * inv_e;
    let fp = f - e * yf;
    let dp = d - e * yd;
    let rm = (c.base_radius + c.apex_radius) * 0.5;
    let dr = c.apex_radius - c.base_radius;
    let rc = rm + dr * yf;
    let k = dr * yd;
    let qa = dot_f32(dp, dp) - k * k;
    let qb = dot_f32(fp, dp) - rc * k;
    let qc = dot_f32(fp, fp) - rc * rc;
    let disc = qb * qb - qa * qc;
    let q = -qb - disc.sqrt().copysign(qb);
    let (r0, r1) = (qc / q, q / qa);
    let (lo, hi) = if r0 < r1 { (r0, r1) } else { (r1, r0) };
    let (ylo, yhi) = (yf + yd * lo, yf + yd * hi);
    let (tlo, thi) = (lo + dt, hi + dt);
    let on = |y: f32, t: f32| {
        (-0.5..=0.5).contains(&y) && t >= r.t_min && t <= r.t_max && t.abs() < f32::INFINITY
    };
    if on(ylo, tlo) {
        ConeRoot::Hit(tlo, ylo + 0.5)
    } else if on(yhi, thi) {
        ConeRoot::Hit(thi, yhi + 0.5)
    } else {
        ConeRoot::Miss
    }
}

/// A truncated cone (a cylinder when both radii are equal) between a base disc and an apex
/// disc, **without end caps**, as in NFF: the lateral surface only.
///
/// ```
/// use bvhrender::geometry::{Cone, Primitive, Ray};
/// use glam::Vec3;
/// let c = Cone::new(Vec3::ZERO, 1.0, Vec3::new(0.0, 0.0, 2.0), 1.0);
/// let hit = c.intersect(&Ray::new(Vec3::new(-5.0, 0.0, 1.0), Vec3::X)).unwrap();
/// assert!((hit.t - 4.0).abs() < 1e-6);
/// ```
///
/// `repr(C)`: eight f32 in the order base, base radius, apex, apex radius (the saved wide
/// tree's order too), which the wide layout's cone lanes load as one 32-byte row per cone.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct Cone {
    /// Centre of the base disc.
    pub base: Vec3,
    /// Radius at the base.
    pub base_radius: f32,
    /// Centre of the apex disc.
    pub apex: Vec3,
    /// Radius at the apex (zero for a pointed cone).
    pub apex_radius: f32,
}

impl Cone {
    /// The cone from `base` (radius `base_radius`) to `apex` (radius `apex_radius`); negative
    /// radii are taken by absolute value.
    pub fn new(base: Vec3, base_radius: f32, apex: Vec3, apex_radius: f32) -> Self {
        Self {
            base,
            base_radius: base_radius.abs(),
            apex,
            apex_radius: apex_radius.abs(),
        }
    }

    /// Unit axis and height; `None` for a degenerate cone of zero height (it has no area).
    /// In f64: the squared length of a cone 1e-20 long underflows in f32.
    fn axis(&self) -> Option<(Vec3, f32)> {
        let d = self.apex.as_dvec3() - self.base.as_dvec3();
        let h = d.length();
        (h > 0.0 && h.is_finite()).then(|| ((d / h).as_vec3(), h as f32))
    }

    /// Radius change per unit of height.
    fn slope(&self, height: f32) -> f32 {
        (self.apex_radius - self.base_radius) / height
    }

    /// The largest coordinate or radius: the scale of this cone's rounding errors.
    fn magnitude(&self) -> f32 {
        self.base
            .abs()
            .max_element()
            .max(self.apex.abs().max_element())
            + self.base_radius.max(self.apex_radius)
    }

    /// The cone test in f64 (the form before the f32 [`cone_root`]): solves
    /// `|f⊥ + t·d⊥|² = (r₀ + k·s(t))²` with `s(t)` the height along the axis from the base and
    /// keeps roots whose height is within `[0, h]`. In f64 no product of f32 inputs overflows,
    /// so it answers for every finite cone: [`Primitive::intersect`] falls back to it outside
    /// the f32 range, and the precision reference (`geometry::reference`) measures against it.
    pub fn intersect_f64(&self, ray: &Ray) -> Option<PrimHit> {
        let (w, h) = self.axis()?;
        let (w, h) = (w.as_dvec3(), h as f64);
        let (r0, k) = (self.base_radius as f64, self.slope(h as f32) as f64);
        let f = ray.origin.as_dvec3() - self.base.as_dvec3();
        let d = ray.dir.as_dvec3();
        let (fs, ds) = (f.dot(w), d.dot(w));
        let (fp, dp) = (f - w * fs, d - w * ds);
        let r_at_origin = r0 + k * fs;
        let a = dp.length_squared() - k * k * ds * ds;
        let b = fp.dot(dp) - k * r_at_origin * ds;
        let c = fp.length_squared() - r_at_origin * r_at_origin;
        let roots = if a.abs() <= 1e-12 * dp.length_squared().max(k * k * ds * ds) {
            // The ray runs parallel to a generating line: the equation is linear.
            if b == 0.0 {
                return None;
            }
            let t = -c / (2.0 * b);
            [t, t]
        } else {
            let disc = b * b - a * c;
            if !(disc >= 0.0) {
                return None;
            }
            let q = -b - disc.sqrt().copysign(b);
            let (t0, t1) = if q == 0.0 {
                (-b / a, -b / a)
            } else {
                (c / q, q / a)
            };
            [t0.min(t1), t0.max(t1)]
        };
        roots.into_iter().find_map(|t| {
            let s = fs + t * ds;
            let on_surface = (0.0..=h).contains(&s) && r0 + k * s >= 0.0;
            let t = t as f32;
            (on_surface && ray.accepts(t)).then_some(PrimHit {
                t,
                u: (s / h) as f32,
                v: 0.0,
            })
        })
    }

    fn ends(&self) -> [(Vec3, f32); 2] {
        [(self.base, self.base_radius), (self.apex, self.apex_radius)]
    }
}

/// Length of the part of `dir` perpendicular to the unit `axis`.
fn perpendicular_length(dir: Vec3, axis: Vec3) -> f32 {
    let (d, w) = (dir.as_dvec3(), axis.as_dvec3());
    f64_upper((d - w * d.dot(w)).length())
}

impl Primitive for Cone {
    fn bounds(&self) -> Aabb {
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for (axis, e) in [Vec3::X, Vec3::Y, Vec3::Z].into_iter().enumerate() {
            hi[axis] = self.support(e);
            lo[axis] = -self.support(-e);
        }
        Aabb::new(Vec3::from(lo), Vec3::from(hi))
    }

    fn centroid(&self) -> Vec3 {
        (self.base + self.apex) * 0.5
    }

    /// The farther of the two end discs along `dir`; a disc of centre `c`, radius `r` and
    /// normal `w` reaches `c·dir + r·|dir − (dir·w)w|`.
    fn support(&self, dir: Vec3) -> f32 {
        let spread = match self.axis() {
            Some((w, _)) => perpendicular_length(dir, w),
            None => dir.length(),
        };
        let s = self
            .ends()
            .iter()
            .map(|&(c, r)| c.dot(dir) + r * spread)
            .fold(f32::NEG_INFINITY, f32::max);
        pad_by_magnitude(s, self.magnitude() * dir.length())
    }

    /// The farthest point of a disc (centre `c`, radius `r`, normal `w`) from `p` lies on its
    /// rim: at `√(along² + (across + r)²)`. In f64, so that tiny and huge cones neither
    /// underflow nor overflow.
    fn farthest_distance(&self, from: Vec3) -> f32 {
        let w = self.axis().map_or(glam::DVec3::Z, |(w, _)| w.as_dvec3());
        let d = self
            .ends()
            .iter()
            .map(|&(c, r)| {
                let q = from.as_dvec3() - c.as_dvec3();
                let along = q.dot(w);
                let across = (q - w * along).length() + r as f64;
                (along * along + across * across).sqrt()
            })
            .fold(0.0, f64::max);
        pad_by_magnitude(f64_upper(d), self.magnitude() + from.abs().max_element())
    }

    fn sample_points(&self, out: &mut Vec<Vec3>) {
        let w = self.axis().map_or(Vec3::Z, |(w, _)| w);
        let (p, q) = w.any_orthonormal_pair();
        for (c, r) in self.ends() {
            let r = inset_radius(c, r);
            out.extend([c + p * r, c - p * r, c + q * r, c - q * r]);
        }
    }

    /// [`cone_root`] in f32 within its range, [`Cone::intersect_f64`] outside it. `u` is the
    /// hit's height fraction from the base, `v` zero.
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        match ConeRay::new(ray).map_or(ConeRoot::OutOfRange, |r| cone_root(self, &r)) {
            ConeRoot::Hit(t, u) => Some(PrimHit { t, u, v: 0.0 }),
            ConeRoot::Miss => None,
            ConeRoot::OutOfRange => self.intersect_f64(ray),
        }
    }

    /// [`super::overlap::cone_box`]: the lateral surface.
    fn overlaps_box(&self, region: &Aabb) -> bool {
        super::overlap::cone_box(
            self.base,
            self.base_radius,
            self.apex,
            self.apex_radius,
            region,
        )
    }

    /// [`super::distance::point_cone`]: to the lateral surface and its rims.
    fn distance_to(&self, point: Vec3) -> f32 {
        super::distance::point_cone(
            self.base,
            self.base_radius,
            self.apex,
            self.apex_radius,
            point,
        )
    }

    fn normal(&self, ray: &Ray, hit: &PrimHit) -> Vec3 {
        let Some((w, h)) = self.axis() else {
            return -ray.dir.normalize_or_zero();
        };
        let q = ray.at(hit.t) - self.base;
        let radial = (q - w * q.dot(w)).normalize_or_zero();
        (radial - w * self.slope(h))
            .try_normalize()
            .unwrap_or_else(|| -ray.dir.normalize_or_zero())
    }

    fn is_finite(&self) -> bool {
        self.base.is_finite()
            && self.apex.is_finite()
            && self.base_radius.is_finite()
            && self.apex_radius.is_finite()
    }
}
