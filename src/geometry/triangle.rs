//! Triangles with the watertight ray test of Woop, Benthin and Wald (2013).

use glam::{DVec3, Vec3};

use super::float::{distance_upper, gamma};
use super::{Aabb, PrimHit, Primitive, Ray};

/// A triangle given by its three vertices, counter-clockwise seen from its normal's side.
///
/// ```
/// use bvhrender::geometry::{Primitive, Ray, Triangle};
/// use glam::Vec3;
/// let tri = Triangle::new(Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(0.0, 1.0, 0.0));
/// let hit = tri.intersect(&Ray::new(Vec3::new(0.0, 0.0, -2.0), Vec3::Z)).unwrap();
/// assert_eq!(hit.t, 2.0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    /// The vertices.
    pub v: [Vec3; 3],
}

impl Triangle {
    /// The triangle `a, b, c`.
    pub const fn new(a: Vec3, b: Vec3, c: Vec3) -> Self {
        Self { v: [a, b, c] }
    }

    /// `(b − a) × (c − a)`: twice the area times the unit normal.
    pub fn scaled_normal(&self) -> Vec3 {
        (self.v[1] - self.v[0]).cross(self.v[2] - self.v[0])
    }

    /// The watertight test.
    ///
    /// The ray is turned into a unit +z ray by a permutation and a shear, after which the hit
    /// test is three 2-D edge functions `U, V, W` of the sheared vertices. Neighbouring
    /// triangles evaluate the *same* expression for a shared edge, so a ray through the edge
    /// gives one of them a hit: nothing leaks through. When an edge function rounds to exactly
    /// zero its sign is ambiguous, and the three are recomputed in f64, where the products of
    /// f32 inputs are exact (the fallback of the paper, §4).
    #[inline]
    pub fn intersect_watertight(&self, ray: &Ray) -> Option<PrimHit> {
        let ([kx, ky, kz], [sx, sy, sz]) = watertight_shear(ray.dir);
        let [a, b, c] = self.v.map(|p| p - ray.origin);
        let shear = |p: Vec3| (p[kx] - sx * p[kz], p[ky] - sy * p[kz]);
        let ((ax, ay), (bx, by), (cx, cy)) = (shear(a), shear(b), shear(c));
        let (az, bz, cz) = (sz * a[kz], sz * b[kz], sz * c[kz]);
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        let det = u + v + w;
        let t_scaled = u * az + v * bz + w * cz;
        if u == 0.0 || v == 0.0 || w == 0.0 || !t_scaled.is_finite() || !det.is_finite() {
            // An edge function of exactly zero has an ambiguous sign (it may have underflowed),
            // and past ~1e19 the products overflow. f64 holds every product of two f32 exactly
            // and cannot overflow on them, so the recomputed signs are the true ones (Woop et
            // al., §4). The whole decision is made in f64: rounding the edge functions back to
            // f32 first would flush a tiny one to zero and lose its sign (found by fuzzing:
            // tests/data/fuzz/build_trace/crash-tiny-ray).
            let [ax, ay, bx, by, cx, cy] = [ax, ay, bx, by, cx, cy].map(f64::from);
            let (u, v, w) = (cx * by - cy * bx, ax * cy - ay * cx, bx * ay - by * ax);
            if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
                return None;
            }
            let det = u + v + w;
            let t_scaled = u * f64::from(az) + v * f64::from(bz) + w * f64::from(cz);
            let bound = t_error_bound(
                [ax, bx, cx],
                [ay, by, cy],
                [az, bz, cz].map(f64::from),
                [u, v, w],
                det,
            );
            return Self::hit_at(
                ray,
                det != 0.0,
                (t_scaled / det) as f32,
                bound,
                (v / det) as f32,
                (w / det) as f32,
            );
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let inv_det = 1.0 / det;
        let wide = |x: [f32; 3]| x.map(f64::from);
        let bound = t_error_bound(
            wide([ax, bx, cx]),
            wide([ay, by, cy]),
            wide([az, bz, cz]),
            wide([u, v, w]),
            f64::from(det),
        );
        Self::hit_at(
            ray,
            det != 0.0,
            t_scaled * inv_det,
            bound,
            v * inv_det,
            w * inv_det,
        )
    }

    /// The hit, if the determinant was non-zero, `t` lies in the ray's range, and `t` is
    /// certainly in front of the origin: larger than its own error bound.
    #[inline]
    fn hit_at(
        ray: &Ray,
        nondegenerate: bool,
        t: f32,
        t_error: f64,
        u: f32,
        v: f32,
    ) -> Option<PrimHit> {
        (nondegenerate && f64::from(t) > t_error && ray.accepts(t)).then_some(PrimHit { t, u, v })
    }

    /// The Möller–Trumbore (1997) test: fewer operations and no per-ray permutation, but not
    /// watertight — a ray through a shared edge can miss both triangles, which
    /// `tests/watertight.rs` measures.
    ///
    /// The decision is made on the unnormalised quantities, as Embree's and tinybvh's
    /// kernels make it: with `det` made positive (the others' signs flipped with it, which is
    /// exact), the hit needs `u ≥ 0`, `v ≥ 0`, `u + v ≤ det` and `t·det` in
    /// `[t_min·det, t_max·det]`, and only then are the three divided by `det`. The wide
    /// layout's fast leaf test ([`crate::bvh::wide::LeafTest::Fast`]) runs exactly these
    /// operations on eight lanes, so its hits are this test's bit for bit.
    #[inline]
    pub fn intersect_fast(&self, ray: &Ray) -> Option<PrimHit> {
        let e1 = self.v[1] - self.v[0];
        let e2 = self.v[2] - self.v[0];
        let p = ray.dir.cross(e2);
        let det = e1.dot(p);
        let s = ray.origin - self.v[0];
        let q = s.cross(e1);
        let (u, v, t) = (s.dot(p), ray.dir.dot(q), e2.dot(q));
        let (det, u, v, t) = if det < 0.0 {
            (-det, -u, -v, -t)
        } else {
            (det, u, v, t)
        };
        let inside = u >= 0.0 && v >= 0.0 && u + v <= det;
        let in_range = t >= ray.t_min * det && t <= ray.t_max * det;
        if !(inside && in_range && det > 0.0 && det.is_finite()) {
            return None;
        }
        let inv_det = 1.0 / det;
        Some(PrimHit {
            t: t * inv_det,
            u: u * inv_det,
            v: v * inv_det,
        })
    }

    /// The f64 reference intersection (Möller–Trumbore in double precision), for precision
    /// reports and tests: `None` on a miss, else the hit distance.
    pub fn intersect_f64(&self, origin: DVec3, dir: DVec3) -> Option<f64> {
        let [a, b, c] = self.v.map(|p| p.as_dvec3());
        let (e1, e2) = (b - a, c - a);
        let p = dir.cross(e2);
        let det = e1.dot(p);
        if det == 0.0 {
            return None;
        }
        let s = origin - a;
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let v = dir.dot(q) / det;
        (u >= 0.0 && v >= 0.0 && u + v <= 1.0).then(|| e2.dot(q) / det)
    }
}

/// The watertight test's ray frame: axes `[kx, ky, kz]` with `kz` the direction's largest
/// component (`kx`, `ky` swapped when it is negative, keeping the winding), and the shear
/// `[sx, sy, sz]` that maps the direction to +z. Every implementation of the test (this one,
/// the SIMD fast path) must use exactly this frame to return bit-identical hits.
#[inline(always)]
pub(crate) fn watertight_shear(d: Vec3) -> ([usize; 3], [f32; 3]) {
    let kz = d.abs().max_position();
    let mut kx = (kz + 1) % 3;
    let mut ky = (kx + 1) % 3;
    if d[kz] < 0.0 {
        std::mem::swap(&mut kx, &mut ky);
    }
    let sz = 1.0 / d[kz];
    ([kx, ky, kz], [d[kx] * sz, d[ky] * sz, sz])
}

/// A bound on the rounding error of the watertight test's `t`, from the sheared vertex
/// coordinates `x, y, z` and the edge functions `e` (pbrt-v4 §6.8.4, after Woop et al.): a
/// computed `t` no larger than this cannot be told from a hit behind the origin. Rejecting
/// such hits removes the garbage distances of nearly edge-on triangles whose coordinates span
/// many orders of magnitude — a `t` of 2e14 for a plane the ray really crossed at `t = −1`
/// (found by fuzzing: tests/data/fuzz/build_trace/crash-tiny-sphere) — and re-hits of the
/// surface a secondary ray starts on. Evaluated in f64 so the bound itself cannot overflow.
pub(crate) fn t_error_bound(x: [f64; 3], y: [f64; 3], z: [f64; 3], e: [f64; 3], det: f64) -> f64 {
    let g = |n: i32| f64::from(gamma(n));
    let max_abs = |v: [f64; 3]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let (max_x, max_y, max_z, max_e) = (max_abs(x), max_abs(y), max_abs(z), max_abs(e));
    let delta_z = g(3) * max_z;
    let delta_x = g(5) * (max_x + max_z);
    let delta_y = g(5) * (max_y + max_z);
    let delta_e = 2.0 * (g(2) * max_x * max_y + delta_y * max_x + delta_x * max_y);
    3.0 * (g(3) * max_e * max_z + delta_e * max_z + delta_z * max_e) / det.abs()
}

impl Primitive for Triangle {
    #[inline]
    fn bounds(&self) -> Aabb {
        Aabb::new(
            self.v[0].min(self.v[1]).min(self.v[2]),
            self.v[0].max(self.v[1]).max(self.v[2]),
        )
    }

    #[inline]
    fn centroid(&self) -> Vec3 {
        (self.v[0] + self.v[1] + self.v[2]) * (1.0 / 3.0)
    }

    fn support(&self, dir: Vec3) -> f32 {
        self.v
            .iter()
            .map(|p| p.dot(dir))
            .fold(f32::NEG_INFINITY, f32::max)
    }

    fn farthest_distance(&self, from: Vec3) -> f32 {
        self.v
            .iter()
            .map(|&p| distance_upper(p, from))
            .fold(0.0, f32::max)
    }

    fn sample_points(&self, out: &mut Vec<Vec3>) {
        out.extend_from_slice(&self.v);
    }

    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        self.intersect_watertight(ray)
    }

    /// The point from the barycentrics, which lies on the triangle's plane up to the rounding
    /// of a three-term sum: `γ(7)·Σ|bᵢ·vᵢ|` (pbrt-v4, §6.8.5), independent of the ray's length.
    fn hit_point(&self, _: &Ray, hit: &PrimHit) -> (Vec3, Vec3) {
        let b = [1.0 - hit.u - hit.v, hit.u, hit.v];
        let terms = [self.v[0] * b[0], self.v[1] * b[1], self.v[2] * b[2]];
        let error = (terms[0].abs() + terms[1].abs() + terms[2].abs()) * gamma(7);
        (terms[0] + terms[1] + terms[2], error)
    }

    fn normal(&self, _: &Ray, _: &PrimHit) -> Vec3 {
        self.scaled_normal().normalize_or_zero()
    }

    /// [`super::overlap::triangle_box`]: Akenine-Möller's separating-axis test.
    fn overlaps_box(&self, region: &Aabb) -> bool {
        super::overlap::triangle_box(&self.v, region)
    }

    /// [`super::distance::point_triangle`]: Ericson's closest point.
    fn distance_to(&self, point: Vec3) -> f32 {
        super::distance::point_triangle(&self.v, point)
    }

    fn is_finite(&self) -> bool {
        self.v.iter().all(|p| p.is_finite())
    }
}
