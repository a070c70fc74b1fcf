//! The axis-aligned bounding box as a bounding volume: the 6-DOP, cheapest ray test of all.
//! The box itself ([`Aabb`]) lives in [`crate::geometry`], where primitives report it as
//! their bounds.

use glam::Vec3;

use super::{BoundingVolume, Interval};
use crate::geometry::{Aabb, Primitive, Ray};

impl BoundingVolume for Aabb {
    const NAME: &'static str = "aabb";
    /// [`Aabb::origin_pad`].
    type RayCache = Vec3;

    #[inline]
    fn prepare_ray(ray: &Ray) -> Vec3 {
        Aabb::origin_pad(ray)
    }

    fn fit_points(points: &[Vec3]) -> Self {
        Aabb::from_points(points)
    }

    fn fit<P: Primitive>(prims: &[P], indices: &[u32]) -> Self {
        indices
            .iter()
            .fold(Self::EMPTY, |b, &i| b.union(prims[i as usize].bounds()))
    }

    fn union(&self, other: &Self) -> Self {
        Aabb::union(*self, *other)
    }

    fn is_empty(&self) -> bool {
        Aabb::is_empty(self)
    }

    #[inline]
    fn ray_interval(&self, ray: &Ray, pad: &Vec3, t_max: f32) -> Option<Interval> {
        self.slab_interval_padded(ray, *pad, t_max)
    }

    fn surface_area(&self) -> f32 {
        Aabb::surface_area(self)
    }

    fn volume(&self) -> f32 {
        let e = self.extent();
        e.x * e.y * e.z
    }

    fn contains_point(&self, p: Vec3) -> bool {
        self.min.cmple(p).all() && p.cmple(self.max).all()
    }

    fn aabb(&self) -> Aabb {
        *self
    }

    fn overlaps_box(&self, region: &Aabb) -> bool {
        crate::bvh::query::bounds::box_overlaps(self, region)
    }

    fn distance_lower_bound(&self, p: Vec3) -> f32 {
        crate::bvh::query::bounds::box_distance(self, p)
    }
}
