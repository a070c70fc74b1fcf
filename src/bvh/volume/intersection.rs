//! The intersection of two volume kinds, itself a volume kind: a node is inside both, so a ray
//! must pass both tests — each kind cuts away what the other lets through.

use glam::Vec3;

use super::{Aabb, BoundingVolume, Interval};
use crate::geometry::{Primitive, Ray};

/// The points inside both `a` and `b`, each fitted to the same primitives.
///
/// Conservative because both operands are: a ray that hits an enclosed primitive at `t` gets
/// intervals containing `t` from both, so their intersection contains it too. The cheaper or
/// more selective operand should come first (`a` is tested first, and `b` only when `a` is
/// hit). The [`BvKind`](super::BvKind) variants name a fixed set of pairs; any pair of kinds
/// works in code.
///
/// ```
/// use bvhrender::bvh::volume::{Aabb, BoundingVolume, Intersection, Sphere};
/// use bvhrender::geometry::Ray;
/// use glam::Vec3;
/// type BoxBall = Intersection<Aabb, Sphere>;
/// assert_eq!(BoxBall::NAME, "aabb,sphere");
/// // A flat square: its box is flat, its sphere round; together, a flat disc-ish square.
/// let square = [Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(-1.0, 1.0, 0.0)];
/// let v = BoxBall::fit_points(&square);
/// assert!(v.volume() <= v.a.volume() + 1e-6 && v.surface_area() <= v.b.surface_area());
/// // Through the square: both hit, and the interval is the flat box's.
/// let ray = Ray::new(Vec3::new(0.5, 0.5, -3.0), Vec3::Z);
/// let cache = BoxBall::prepare_ray(&ray);
/// let iv = v.ray_interval(&ray, &cache, f32::INFINITY).unwrap();
/// assert!(iv.near <= 3.0 && iv.far >= 3.0 && iv.far - iv.near < 1e-3);
/// // Beside the square, inside its sphere: the box says no.
/// let beside = Ray::new(Vec3::new(0.0, 1.2, -3.0), Vec3::Z);
/// assert!(v.ray_interval(&beside, &BoxBall::prepare_ray(&beside), f32::INFINITY).is_none());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intersection<A, B> {
    /// The first operand, tested first.
    pub a: A,
    /// The second operand.
    pub b: B,
}

/// `a,b` as bytes in a fixed buffer, and its length: `NAME` is built at compile time.
const fn join_names(a: &str, b: &str) -> ([u8; 64], usize) {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    assert!(a.len() + b.len() < 64, "volume names too long to join");
    let mut out = [0u8; 64];
    let mut i = 0;
    while i < a.len() {
        out[i] = a[i];
        i += 1;
    }
    out[i] = b',';
    let mut j = 0;
    while j < b.len() {
        out[i + 1 + j] = b[j];
        j += 1;
    }
    (out, a.len() + 1 + b.len())
}

impl<A: BoundingVolume, B: BoundingVolume> Intersection<A, B> {
    const JOINED: ([u8; 64], usize) = join_names(A::NAME, B::NAME);
}

impl<A: BoundingVolume, B: BoundingVolume> BoundingVolume for Intersection<A, B> {
    /// `a,b`: the operands' names joined by a comma, as `--bv` takes them.
    const NAME: &'static str = match std::str::from_utf8(Self::JOINED.0.split_at(Self::JOINED.1).0)
    {
        Ok(name) => name,
        Err(_) => panic!("volume names are UTF-8"),
    };
    type RayCache = (A::RayCache, B::RayCache);

    fn prepare_ray(ray: &Ray) -> Self::RayCache {
        (A::prepare_ray(ray), B::prepare_ray(ray))
    }

    fn fit<P: Primitive>(prims: &[P], indices: &[u32]) -> Self {
        Self {
            a: A::fit(prims, indices),
            b: B::fit(prims, indices),
        }
    }

    fn fit_points(points: &[Vec3]) -> Self {
        Self {
            a: A::fit_points(points),
            b: B::fit_points(points),
        }
    }

    /// Each operand's union: `(A ∪ A') ∩ (B ∪ B') ⊇ (A ∩ B) ∪ (A' ∩ B')`.
    fn union(&self, other: &Self) -> Self {
        Self {
            a: self.a.union(&other.a),
            b: self.b.union(&other.b),
        }
    }

    /// Empty when either operand is (an intersection of two non-empty volumes may be empty
    /// too, but a fit never makes one: both hold the same primitives).
    fn is_empty(&self) -> bool {
        self.a.is_empty() || self.b.is_empty()
    }

    fn ray_interval(&self, ray: &Ray, cache: &Self::RayCache, t_max: f32) -> Option<Interval> {
        let ia = self.a.ray_interval(ray, &cache.0, t_max)?;
        let ib = self.b.ray_interval(ray, &cache.1, ia.far)?;
        let near = ia.near.max(ib.near);
        let far = ia.far.min(ib.far);
        (near <= far).then_some(Interval { near, far })
    }

    /// The smaller operand's area: an upper bound, since a convex subset of a convex body has
    /// no more surface than the body (for the non-convex shell, of its hull).
    fn surface_area(&self) -> f32 {
        self.a.surface_area().min(self.b.surface_area())
    }

    /// The smaller operand's volume: an upper bound.
    fn volume(&self) -> f32 {
        self.a.volume().min(self.b.volume())
    }

    fn contains_point(&self, p: Vec3) -> bool {
        self.a.contains_point(p) && self.b.contains_point(p)
    }

    /// The overlap of both operands' boxes.
    fn aabb(&self) -> Aabb {
        self.a.aabb().intersection(self.b.aabb())
    }

    /// Both operands must meet the box.
    fn overlaps_box(&self, region: &Aabb) -> bool {
        self.a.overlaps_box(region) && self.b.overlaps_box(region)
    }

    /// The larger operand's bound.
    fn distance_lower_bound(&self, p: Vec3) -> f32 {
        self.a
            .distance_lower_bound(p)
            .max(self.b.distance_lower_bound(p))
    }
}
