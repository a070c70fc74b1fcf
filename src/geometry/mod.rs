//! Rays, hits, the primitives a ray can hit, their bounds ([`Aabb`]) and the float error
//! bounds that keep every test conservative.
//!
//! The ground floor: nothing here imports from [`crate::bvh`], the scene loaders or the
//! renderer.

mod aabb;
mod cone;
pub mod distance;
mod fast;
pub mod float;
mod hit;
pub mod overlap;
mod primitive;
mod ray;
pub mod reference;
mod shape;
mod sphere;
mod triangle;

pub use aabb::{Aabb, Interval};
pub use cone::{cone_root, Cone, ConeRay, ConeRoot};
pub use fast::{Fast, FastIntersect};
pub use float::offset_ray_origin;
pub use hit::{closer, Hit, PrimHit};
pub use primitive::Primitive;
pub use ray::Ray;
pub use shape::Shape;
pub use sphere::{
    dir_in_f32_range, dot_f32, max_f32, ray_sphere_roots, scale_in_f32_range, sphere_roots,
    sphere_scale, SpherePrim, F32_DIR2_MAX, F32_DIR2_MIN, F32_SCALE_MAX, F32_SCALE_MIN,
};
pub use triangle::Triangle;
pub(crate) use triangle::{t_error_bound, watertight_shear};
