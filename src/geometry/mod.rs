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
pub use cone::Cone;
pub use fast::{Fast, FastIntersect};
pub use float::offset_ray_origin;
pub use hit::{closer, Hit, PrimHit};
pub use primitive::Primitive;
pub use ray::Ray;
pub use shape::Shape;
pub use sphere::{ray_sphere_roots, SpherePrim};
pub(crate) use triangle::watertight_shear;
pub use triangle::Triangle;
