//! What every plane-bounded volume shares — the oriented box, the k-DOPs, the hull, the prism
//! and the cylinder's caps: a conservative support along a direction, and a conservative clip
//! of a ray against a slab `lo ≤ n·x ≤ hi` or a half-space `n·x ≤ d`.
//!
//! # The error bound of a clip
//!
//! A plane test solves `n·(o + t·d) = h` for `t = (h − n·o) / (n·d)`. Unlike an axis-aligned
//! slab, where `h − o` is one rounded subtraction, `n·o` is a sum of products that can cancel:
//! an origin near a diagonal plane has a tiny `h − n·o` but an absolute error that scales with
//! `Σ|nⱼ·oⱼ|`. So the arithmetic is done in f64 (every product of two f32 is exact there, and
//! no product of f32 inputs overflows) and each root is widened by
//!
//! - `REL·max(|t₀|, |t₁|)` at both ends, relative to the farther root of the slab (so that a
//!   ray starting on one face still gets room for the rounding of what is inside). `REL` is
//!   `2γ(3)`, the bound on the slab test's own roundings, plus `4·MARGIN` (32 ulps): the final
//!   rounding to f32 is half an ulp, but the `t` a primitive reports can be off by more — the
//!   watertight triangle test's error bound (pbrt-v4 §6.8.4) reaches 10–20 ulps of `t` when
//!   the ray starts far away relative to the triangle, and the stress tests met 8;
//! - `4u·Σ|nⱼ·dⱼ| / |n·d|` relative — the f64 rounding of `n·d`, which matters only for a
//!   ray within ~1e-8 rad of the plane;
//! - `MARGIN·|n|₁·max|oⱼ| / |n·d|` absolute — 8 ulps of the origin's magnitude, spatially.
//!   That bounds the error of `n·o` by a factor 2²⁹ to spare, but it is there for the hit
//!   point a primitive reports: a primitive test works in coordinates relative to the origin
//!   (`v − o`, then a shear that mixes the axes), so its hit point is off by ulps of the
//!   *largest* origin coordinate in *every* direction. For a ray nearly parallel to a plane
//!   that becomes a long stretch of `t` — and a ray from far away can hit a triangle that its
//!   exact line misses by that much, which no relative widening of `t` covers. (The axis
//!   slab of [`Aabb`] has the same term: [`Aabb::origin_pad`].)
//!
//! The primitives' own magnitude is covered at fit time instead: [`support_upper`] pads every
//! support by `8ε` of the primitive's coordinate magnitude ([`pad_by_magnitude`]), so a volume
//! is fat by a few ulps of what it encloses and a reported hit point that rounding moved by a
//! few ulps is still inside it.

use glam::{DVec3, Vec3};

use super::polytope::Polytope;
use super::{Aabb, Interval};
use crate::bvh::pca::principal_axes;
use crate::geometry::float::{f64_upper, gamma, pad_by_magnitude, MACHINE_EPSILON};
use crate::geometry::{PrimHit, Primitive, Ray};

/// Relative spatial margin of every ray test: 8 ulps (of f32) of the magnitudes involved.
pub(crate) const MARGIN: f64 = 8.0 * MACHINE_EPSILON as f64;

/// The unit roundoff of f64.
const U64: f64 = f64::EPSILON * 0.5;

/// The relative widening of every root (see the module documentation).
pub(crate) const REL: f64 = 2.0 * gamma(3) as f64 + 4.0 * MARGIN;

/// The relative error allowed for points that f64 arithmetic derived from others (polytope
/// vertices, a box's corners): a few hundred f64 roundings, with a wide safety factor.
pub(crate) const DERIVED: f64 = 1.0 / (1u64 << 40) as f64;

/// The largest absolute coordinate of a box: the scale of a primitive's rounding errors.
#[inline]
pub(crate) fn magnitude(b: &Aabb) -> f32 {
    b.min.abs().max(b.max.abs()).max_element()
}

/// An upper bound of `max n·x` over the points `x` of `p`, whatever the rounding of `p`'s own
/// support: a triangle's `support` is a plain f32 dot product, off by up to `γ(3)·Σ|xⱼ·nⱼ|`,
/// which `8ε·magnitude·|n|₁` bounds.
#[inline]
pub(crate) fn support_upper<P: Primitive>(p: &P, n: Vec3, mag: f32) -> f32 {
    pad_by_magnitude(p.support(n), mag * n.abs().element_sum())
}

/// A lower bound of `min n·x` over the points `x` of `p`.
#[inline]
pub(crate) fn support_lower<P: Primitive>(p: &P, n: Vec3, mag: f32) -> f32 {
    -support_upper(p, -n, mag)
}

/// `[min n·x, max n·x]` over every primitive `prims[i]`, `i ∈ indices`, bounded outward.
/// `mags[k]` is the magnitude of `prims[indices[k]]`.
pub(crate) fn support_range<P: Primitive>(
    prims: &[P],
    indices: &[u32],
    mags: &[f32],
    n: Vec3,
) -> (f32, f32) {
    indices
        .iter()
        .zip(mags)
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), (&i, &m)| {
            let p = &prims[i as usize];
            (
                lo.min(support_lower(p, n, m)),
                hi.max(support_upper(p, n, m)),
            )
        })
}

/// The magnitudes of `prims[i]`, `i ∈ indices`, for [`support_range`].
pub(crate) fn magnitudes<P: Primitive>(prims: &[P], indices: &[u32]) -> Vec<f32> {
    indices
        .iter()
        .map(|&i| magnitude(&prims[i as usize].bounds()))
        .collect()
}

/// The sample points of `prims[i]`, `i ∈ indices`: they choose a fit's shape (PCA axes, hull
/// faces), never its extent.
pub(crate) fn sample_points<P: Primitive>(prims: &[P], indices: &[u32]) -> Vec<Vec3> {
    let mut points = Vec::with_capacity(indices.len() * 3);
    for &i in indices {
        prims[i as usize].sample_points(&mut points);
    }
    points
}

/// The sample points of `prims[i]`, `i ∈ indices` ([`sample_points`]) and their principal
/// axes (the world axes when they have none): the frame the oriented fits start from.
pub(crate) fn sampled_frame<P: Primitive>(prims: &[P], indices: &[u32]) -> (Vec<Vec3>, [Vec3; 3]) {
    let points = sample_points(prims, indices);
    let axes = principal_axes(&points).map_or([Vec3::X, Vec3::Y, Vec3::Z], |p| p.axes);
    (points, axes)
}

/// The largest f32 not above `x`.
#[inline]
pub(crate) fn f64_lower(x: f64) -> f32 {
    -f64_upper(-x)
}

/// A point given in f64 — an input point, or a vertex or corner that f64 arithmetic derived —
/// posing as a primitive, so that `fit_points` and the unions that refit vertex sets reuse each
/// kind's `fit`. A derived vertex is off by a few f64 roundings of the magnitudes it came from
/// (`scale`: a polytope's largest coordinate), which may be far larger than its own
/// coordinates; its support, box and distances are rounded outward by [`DERIVED`] of both. It
/// is never traced (it has no area).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Vertex {
    /// The point.
    pub p: DVec3,
    /// The magnitude of the arithmetic that produced it (zero for an exact input point).
    pub scale: f64,
}

impl Vertex {
    /// Exact points (f32 input) as vertices, with their indices.
    pub fn points(points: &[Vec3]) -> (Vec<Vertex>, Vec<u32>) {
        Self::all(points.iter().map(|p| p.as_dvec3()), 0.0)
    }

    /// The vertices of polytopes, with their indices.
    pub fn of_polytopes(polytopes: &[&Polytope]) -> (Vec<Vertex>, Vec<u32>) {
        let scale = polytopes.iter().map(|p| p.scale()).fold(0.0, f64::max);
        Self::all(polytopes.iter().flat_map(|p| p.vertices()), scale)
    }

    fn all(points: impl Iterator<Item = DVec3>, scale: f64) -> (Vec<Vertex>, Vec<u32>) {
        let v: Vec<Vertex> = points.map(|p| Vertex { p, scale }).collect();
        let idx = (0..v.len() as u32).collect();
        (v, idx)
    }

    /// The outward rounding of a coordinate.
    fn pad(&self) -> DVec3 {
        (self.p.abs() + self.scale) * DERIVED
    }
}

impl Primitive for Vertex {
    fn bounds(&self) -> Aabb {
        padded_box(self.p - self.pad(), self.p + self.pad(), 0.0)
    }

    fn centroid(&self) -> Vec3 {
        self.p.as_vec3()
    }

    fn support(&self, dir: Vec3) -> f32 {
        let n = dir.as_dvec3();
        f64_upper(n.dot(self.p) + n.abs().dot(self.pad()))
    }

    fn farthest_distance(&self, from: Vec3) -> f32 {
        let pad = (self.pad().max_element() + from.abs().max_element() as f64 * DERIVED) * 2.0;
        f64_upper(self.p.distance(from.as_dvec3()) + pad)
    }

    fn sample_points(&self, out: &mut Vec<Vec3>) {
        out.push(self.p.as_vec3());
    }

    fn intersect(&self, _: &Ray) -> Option<PrimHit> {
        None
    }

    fn normal(&self, ray: &Ray, _: &PrimHit) -> Vec3 {
        -ray.dir.normalize_or_zero()
    }
}

/// A ray in f64, with its origin's magnitude: what every plane test of the ray needs, made
/// once per ray (the `RayCache` of the kinds whose planes differ from node to node).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlaneRay {
    origin: DVec3,
    dir: DVec3,
    /// `MARGIN · max|oⱼ|`: the spatial slack for the origin's magnitude.
    origin_slack: f64,
}

impl PlaneRay {
    /// The ray in f64.
    #[inline]
    pub fn new(ray: &Ray) -> Self {
        Self {
            origin: ray.origin.as_dvec3(),
            dir: ray.dir.as_dvec3(),
            origin_slack: MARGIN * ray.origin.abs().max_element() as f64,
        }
    }
}

/// One plane direction `n` as one ray sees it: `n·o`, `1/(n·d)` and the widening terms of the
/// module documentation, computed once per ray for a fixed direction (the k-DOPs' `RayCache`)
/// or once per node for a node's own directions.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DirRay {
    /// `n·origin`.
    a: f64,
    /// `1 / (n·dir)`; unused when `parallel`.
    inv_b: f64,
    /// Relative widening of a root.
    rel: f64,
    /// Absolute widening of a root; when `parallel`, the tolerance of `n·origin` instead.
    abs: f64,
    /// `n·dir == 0`: the ray runs inside the planes, and only its origin decides.
    parallel: bool,
}

impl DirRay {
    /// The direction `n` (any length) as the ray sees it.
    #[inline]
    pub fn new(n: Vec3, ray: &PlaneRay) -> Self {
        let n = n.as_dvec3();
        let (a, b) = (n.dot(ray.origin), n.dot(ray.dir));
        let n1 = n.abs().element_sum();
        if b == 0.0 {
            return Self {
                a,
                inv_b: 0.0,
                rel: 0.0,
                abs: ray.origin_slack * n1,
                parallel: true,
            };
        }
        let inv_b = 1.0 / b;
        Self {
            a,
            inv_b,
            rel: REL + 4.0 * U64 * n.abs().dot(ray.dir.abs()) * inv_b.abs(),
            abs: ray.origin_slack * n1 * inv_b.abs(),
            parallel: false,
        }
    }

    /// `t` where the ray meets `n·x = h`, and its widening.
    #[inline]
    fn root(&self, h: f32) -> f64 {
        (h as f64 - self.a) * self.inv_b
    }

    /// The widening of a root, relative to `scale` (at least the root's own magnitude).
    #[inline]
    fn slack(&self, scale: f64) -> f64 {
        self.rel * scale + self.abs
    }
}

/// The part `[near, far]` of a ray that survived the clips so far, in f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    near: f64,
    far: f64,
}

impl Span {
    /// The query's range.
    #[inline]
    pub fn new(t_min: f32, t_max: f32) -> Self {
        Self {
            near: t_min as f64,
            far: t_max as f64,
        }
    }

    /// Narrows to `[near, far]`; false when nothing is left. A NaN bound (from `∞ − ∞` on a
    /// volume with an infinite bound) leaves the span as it is: unbounded on that plane.
    #[inline]
    fn narrow(&mut self, near: f64, far: f64) -> bool {
        if near > self.near {
            self.near = near;
        }
        if far < self.far {
            self.far = far;
        }
        self.near <= self.far
    }

    /// Clips by the slab `lo ≤ n·x ≤ hi`; false when nothing is left.
    #[inline]
    pub fn slab(&mut self, lo: f32, hi: f32, r: &DirRay) -> bool {
        if r.parallel {
            let inside = lo as f64 - r.abs <= r.a && r.a <= hi as f64 + r.abs;
            return inside && self.near <= self.far;
        }
        let (t0, t1) = (r.root(lo), r.root(hi));
        // Relative to the farther plane at both ends: a ray starting on one face (`t ≈ 0`
        // there) still gets room for the rounding of what the slab encloses.
        let s = r.slack(t0.abs().max(t1.abs()));
        self.narrow(t0.min(t1) - s, t0.max(t1) + s)
    }

    /// Clips by the half-space `n·x ≤ d`; false when nothing is left.
    #[inline]
    pub fn below(&mut self, d: f32, r: &DirRay) -> bool {
        if r.parallel {
            return r.a <= d as f64 + r.abs && self.near <= self.far;
        }
        let t = r.root(d);
        // Relative to the span so far too (when finite: a box's interval, for the hull), for
        // the same reason as a slab's far plane.
        let ends = [self.near, self.far, t].map(f64::abs);
        let s = r.slack(
            ends.into_iter()
                .filter(|x| x.is_finite())
                .fold(0.0, f64::max),
        );
        if r.inv_b > 0.0 {
            self.narrow(f64::NEG_INFINITY, t + s)
        } else {
            self.narrow(t - s, f64::INFINITY)
        }
    }

    /// Clips by an interval computed elsewhere (already widened).
    #[inline]
    pub fn within(&mut self, near: f64, far: f64) -> bool {
        self.narrow(near, far)
    }

    /// The span as an f32 interval, or `None` when empty. Both ends lie within the query's f32
    /// range, so rounding them to f32 cannot leave it, and `near ≤ far` survives (rounding is
    /// monotone); the half ulp it may move them is far inside the widening.
    #[inline]
    pub fn interval(&self) -> Option<Interval> {
        (self.near <= self.far).then_some(Interval {
            near: self.near as f32,
            far: self.far as f32,
        })
    }

    /// The ends, in f64.
    #[inline]
    pub fn ends(&self) -> (f64, f64) {
        (self.near, self.far)
    }
}

/// A half-space `n·x ≤ d` of a polytope volume.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfSpace {
    /// The outward normal (unit, up to f32 rounding; the region is defined by it as stored).
    pub normal: Vec3,
    /// The offset.
    pub offset: f32,
}

impl HalfSpace {
    /// True when `p` satisfies the constraint (in f64: exact up to f64 rounding, far inside the
    /// outward rounding of every fit).
    #[inline]
    pub fn contains(&self, p: Vec3) -> bool {
        self.normal.as_dvec3().dot(p.as_dvec3()) <= self.offset as f64
    }

    /// In f64, for the polytope geometry.
    pub(crate) fn as_dplane(&self) -> (DVec3, f64) {
        (self.normal.as_dvec3(), self.offset as f64)
    }
}

/// Pushes each unit normal out to the support of the primitives: the half-spaces enclose them
/// whatever the normals are, which is what makes a hull or prism conservative although its
/// faces were chosen from sample points only.
pub(crate) fn push_out<P: Primitive>(
    prims: &[P],
    indices: &[u32],
    mags: &[f32],
    normals: &[Vec3],
) -> Vec<HalfSpace> {
    normals
        .iter()
        .map(|&n| HalfSpace {
            normal: n,
            offset: indices
                .iter()
                .zip(mags)
                .map(|(&i, &m)| support_upper(&prims[i as usize], n, m))
                .fold(f32::NEG_INFINITY, f32::max),
        })
        .collect()
}

/// Clips `span` by every half-space; false when nothing is left.
#[inline]
pub(crate) fn clip_half_spaces(span: &mut Span, faces: &[HalfSpace], ray: &PlaneRay) -> bool {
    faces
        .iter()
        .all(|f| span.below(f.offset, &DirRay::new(f.normal, ray)))
}

/// The box of everything: what a volume whose geometry could not be computed (an infinite
/// bound) claims to hold.
pub(crate) const EVERYTHING: Aabb = Aabb::new(Vec3::NEG_INFINITY, Vec3::INFINITY);

/// The f32 box `[lo − pad, hi + pad]`, rounded outward: a conservative box of corners that f64
/// arithmetic derived from values of magnitude `pad / DERIVED`.
pub(crate) fn padded_box(lo: DVec3, hi: DVec3, pad: f64) -> Aabb {
    let lo = (lo - pad).to_array().map(f64_lower);
    let hi = (hi + pad).to_array().map(f64_upper);
    Aabb::new(Vec3::from(lo), Vec3::from(hi))
}

/// `[t0, t1]` widened by [`REL`] of the larger finite end at both ends: what an f64 root
/// computation needs before it is rounded to f32, on top of the spatial padding of the
/// quadric it solved.
#[inline]
pub(crate) fn widen(t0: f64, t1: f64) -> (f64, f64) {
    // Both ends relative to the farther finite one, as a slab's (see `Span::slab`).
    let scale = [t0, t1]
        .map(f64::abs)
        .into_iter()
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    (t0 - REL * scale, t1 + REL * scale)
}
