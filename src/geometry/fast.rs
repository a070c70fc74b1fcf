//! The speed/accuracy knob of the primitive test: a wrapper that swaps the watertight triangle
//! test for Möller–Trumbore.

use glam::Vec3;

use super::{Aabb, PrimHit, Primitive, Ray, Shape, Triangle};

/// Primitives that have a faster, non-watertight ray test besides their default one.
pub trait FastIntersect: Primitive {
    /// The faster test (same contract as [`Primitive::intersect`] except watertightness).
    fn intersect_fast(&self, ray: &Ray) -> Option<PrimHit>;
}

impl FastIntersect for Triangle {
    #[inline]
    fn intersect_fast(&self, ray: &Ray) -> Option<PrimHit> {
        Triangle::intersect_fast(self, ray)
    }
}

impl FastIntersect for Shape {
    #[inline]
    fn intersect_fast(&self, ray: &Ray) -> Option<PrimHit> {
        match self {
            Shape::Triangle(t) => t.intersect_fast(ray),
            other => other.intersect(ray),
        }
    }
}

/// `P` with its fast ray test: `Vec<Fast<Triangle>>` traces with Möller–Trumbore (`--intersect
/// fast`), which saves the per-ray permutation and shear but can let a ray through a shared
/// edge miss both triangles. `#[repr(transparent)]`, so a slice can be viewed either way.
///
/// ```
/// use bvhrender::geometry::{Fast, Primitive, Ray, Triangle};
/// use glam::Vec3;
/// let tri = Fast(Triangle::new(Vec3::new(-1.0, -1.0, 1.0), Vec3::new(1.0, -1.0, 1.0), Vec3::new(0.0, 1.0, 1.0)));
/// assert!(tri.intersect(&Ray::new(Vec3::ZERO, Vec3::Z)).is_some());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub struct Fast<P>(pub P);

impl<P: FastIntersect> Fast<P> {
    /// Views a slice of primitives as their fast variants, without copying.
    pub fn slice(prims: &[P]) -> &[Fast<P>] {
        // SAFETY: `Fast<P>` is `#[repr(transparent)]` over `P`, so both slices have the same
        // layout, length and lifetime.
        unsafe { std::slice::from_raw_parts(prims.as_ptr().cast::<Fast<P>>(), prims.len()) }
    }
}

impl<P: FastIntersect> Primitive for Fast<P> {
    #[inline]
    fn bounds(&self) -> Aabb {
        self.0.bounds()
    }
    #[inline]
    fn centroid(&self) -> Vec3 {
        self.0.centroid()
    }
    fn support(&self, dir: Vec3) -> f32 {
        self.0.support(dir)
    }
    fn farthest_distance(&self, from: Vec3) -> f32 {
        self.0.farthest_distance(from)
    }
    fn sample_points(&self, out: &mut Vec<Vec3>) {
        self.0.sample_points(out)
    }
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        self.0.intersect_fast(ray)
    }
    fn hit_point(&self, ray: &Ray, hit: &PrimHit) -> (Vec3, Vec3) {
        self.0.hit_point(ray, hit)
    }
    fn normal(&self, ray: &Ray, hit: &PrimHit) -> Vec3 {
        self.0.normal(ray, hit)
    }
    fn is_finite(&self) -> bool {
        self.0.is_finite()
    }
    fn overlaps_box(&self, region: &Aabb) -> bool {
        self.0.overlaps_box(region)
    }
    fn distance_to(&self, point: Vec3) -> f32 {
        self.0.distance_to(point)
    }
}
