//! `Shape`: one primitive type for scenes that mix triangles, spheres and cones.

use glam::Vec3;

use super::{Aabb, Cone, PrimHit, Primitive, Ray, SpherePrim, Triangle};

/// A triangle, a sphere or a cone, dispatched by a `match` (no trait object in the hot loop).
///
/// Scenes that hold only triangles can use [`Triangle`] directly and pay for nothing else.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A triangle.
    Triangle(Triangle),
    /// A sphere.
    Sphere(SpherePrim),
    /// A truncated cone or cylinder without caps.
    Cone(Cone),
}

impl Shape {
    /// The triangle, if the shape is one.
    ///
    /// ```
    /// use bvhrender::geometry::{Shape, SpherePrim, Triangle};
    /// use glam::Vec3;
    /// let t = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y);
    /// assert_eq!(Shape::Triangle(t).as_triangle(), Some(t));
    /// assert_eq!(Shape::Sphere(SpherePrim::new(Vec3::ZERO, 1.0)).as_triangle(), None);
    /// ```
    pub fn as_triangle(&self) -> Option<Triangle> {
        match self {
            Shape::Triangle(t) => Some(*t),
            _ => None,
        }
    }

    /// The shape scaled by `scale` about the origin, then moved by `offset` (for testing the
    /// same scene at other magnitudes and far from the origin).
    pub fn transformed(&self, scale: f32, offset: Vec3) -> Shape {
        let p = |v: Vec3| v * scale + offset;
        let r = |x: f32| x * scale.abs();
        match *self {
            Shape::Triangle(t) => Shape::Triangle(Triangle { v: t.v.map(p) }),
            Shape::Sphere(s) => Shape::Sphere(SpherePrim::new(p(s.center), r(s.radius))),
            Shape::Cone(c) => Shape::Cone(Cone::new(
                p(c.base),
                r(c.base_radius),
                p(c.apex),
                r(c.apex_radius),
            )),
        }
    }
}

macro_rules! dispatch {
    ($self:ident, $p:ident => $e:expr) => {
        match $self {
            Shape::Triangle($p) => $e,
            Shape::Sphere($p) => $e,
            Shape::Cone($p) => $e,
        }
    };
}

impl Primitive for Shape {
    #[inline]
    fn bounds(&self) -> Aabb {
        dispatch!(self, p => p.bounds())
    }
    #[inline]
    fn centroid(&self) -> Vec3 {
        dispatch!(self, p => p.centroid())
    }
    fn support(&self, dir: Vec3) -> f32 {
        dispatch!(self, p => p.support(dir))
    }
    fn farthest_distance(&self, from: Vec3) -> f32 {
        dispatch!(self, p => p.farthest_distance(from))
    }
    fn sample_points(&self, out: &mut Vec<Vec3>) {
        dispatch!(self, p => p.sample_points(out))
    }
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        dispatch!(self, p => p.intersect(ray))
    }
    #[inline]
    fn occludes(&self, ray: &Ray) -> bool {
        dispatch!(self, p => p.occludes(ray))
    }
    fn hit_point(&self, ray: &Ray, hit: &PrimHit) -> (Vec3, Vec3) {
        dispatch!(self, p => p.hit_point(ray, hit))
    }
    fn normal(&self, ray: &Ray, hit: &PrimHit) -> Vec3 {
        dispatch!(self, p => p.normal(ray, hit))
    }
    fn is_finite(&self) -> bool {
        dispatch!(self, p => p.is_finite())
    }
    #[inline]
    fn overlaps_box(&self, region: &Aabb) -> bool {
        dispatch!(self, p => p.overlaps_box(region))
    }
    #[inline]
    fn distance_to(&self, point: Vec3) -> f32 {
        dispatch!(self, p => p.distance_to(point))
    }
}

impl From<Triangle> for Shape {
    fn from(t: Triangle) -> Self {
        Shape::Triangle(t)
    }
}
impl From<SpherePrim> for Shape {
    fn from(s: SpherePrim) -> Self {
        Shape::Sphere(s)
    }
}
impl From<Cone> for Shape {
    fn from(c: Cone) -> Self {
        Shape::Cone(c)
    }
}
