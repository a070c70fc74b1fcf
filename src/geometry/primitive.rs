//! The `Primitive` trait: what a user stores in a BVH.

use glam::Vec3;

use super::{Aabb, PrimHit, Ray};

/// A geometric primitive the BVH can bound and a ray can hit.
///
/// Every bounding-volume kind fits primitives through three questions — [`bounds`],
/// [`support`] and [`farthest_distance`] — which each kind answers exactly for its own shape, so
/// a k-DOP or an oriented box encloses a sphere or a cone as tightly as a triangle.
/// [`sample_points`] only guides the *shape* of a fit (PCA axes, a hull's faces, Ritter's
/// start); enclosure never depends on it.
///
/// The ray tests must be deterministic: the `t` a primitive reports for a ray may not depend on
/// `ray.t_max` other than through the final range check, so that a traversal (which shrinks
/// `t_max` as it goes) and brute force see the same candidate hits.
///
/// [`bounds`]: Primitive::bounds
/// [`support`]: Primitive::support
/// [`farthest_distance`]: Primitive::farthest_distance
/// [`sample_points`]: Primitive::sample_points
pub trait Primitive: Sync {
    /// An axis-aligned box enclosing the primitive.
    fn bounds(&self) -> Aabb;
    /// A representative interior point; builders partition primitives by it.
    fn centroid(&self) -> Vec3;
    /// `max(p · dir)` over the primitive's points `p`: its extent along `dir` (any length).
    fn support(&self, dir: Vec3) -> f32;
    /// `max |p − from|` over the primitive's points `p`.
    fn farthest_distance(&self, from: Vec3) -> f32;
    /// Appends a few points of the primitive that show its shape (a triangle's vertices, a
    /// sphere's six poles).
    fn sample_points(&self, out: &mut Vec<Vec3>);
    /// The closest intersection with `t` in `[ray.t_min, ray.t_max]`.
    fn intersect(&self, ray: &Ray) -> Option<PrimHit>;
    /// True when the ray hits the primitive anywhere in `[ray.t_min, ray.t_max]`.
    fn occludes(&self, ray: &Ray) -> bool {
        self.intersect(ray).is_some()
    }
    /// The hit point and a bound on its rounding error per component, for starting secondary
    /// rays with [`crate::geometry::offset_ray_origin`]. The default evaluates the ray at `t`
    /// and bounds the error by `γ(6)·(|o| + |t·d|)`: the evaluation's own rounding plus a `t`
    /// accurate to a few ulps. Primitives that can reconstruct the point on their surface more
    /// exactly (triangles from barycentrics, spheres by projection) override it.
    fn hit_point(&self, ray: &Ray, hit: &PrimHit) -> (Vec3, Vec3) {
        let along = ray.dir * hit.t;
        let error = (ray.origin.abs() + along.abs()) * crate::geometry::float::gamma(6);
        (ray.origin + along, error)
    }
    /// The unit geometric normal at a hit this primitive reported (not flipped).
    fn normal(&self, ray: &Ray, hit: &PrimHit) -> Vec3;
    /// True when the primitive's geometry meets the closed box `region` (touching counts), for
    /// [`crate::bvh::Bvh::overlapping`].
    ///
    /// The default tests [`Primitive::bounds`] against the box
    /// ([`crate::geometry::overlap::box_box`]): it never misses a box the primitive meets, but
    /// it is **not exact** — a box that meets only the primitive's bounding box overlaps too.
    /// The crate's primitives override it with exact tests (see [`crate::geometry::overlap`]);
    /// an override must stay within that module's slack of the exact answer, so that the
    /// volumes' tests (which are conservative up to four times that slack) never reject a box
    /// it accepts.
    fn overlaps_box(&self, region: &Aabb) -> bool {
        crate::geometry::overlap::box_box(&self.bounds(), region)
    }
    /// The Euclidean distance from `point` to the primitive's geometry, for
    /// [`crate::bvh::Bvh::nearest`]; `+∞` for a primitive with no points.
    ///
    /// The default is the distance to [`Primitive::bounds`]
    /// ([`crate::geometry::distance::aabb_lower_bound`]): a **lower bound**, exact only for
    /// points the box's nearest point is a point of the primitive for. The crate's primitives
    /// override it with exact distances (see [`crate::geometry::distance`]); an override must
    /// never fall below the distance to its bounds by more than that module's slack, so
    /// that the volumes' lower bounds never prune it wrongly.
    fn distance_to(&self, point: Vec3) -> f32 {
        crate::geometry::distance::aabb_lower_bound(&self.bounds(), point)
    }
    /// False when any defining coordinate is NaN or infinite. BVH construction rejects such
    /// primitives with `BuildError::NonFinite`.
    fn is_finite(&self) -> bool {
        self.bounds().is_finite() && self.centroid().is_finite()
    }
}
