//! Rays, hits and the primitives a ray can hit.

mod cylinder;
pub mod distance;
mod fast;
pub mod float;
mod hit;
pub mod overlap;
mod primitive;
mod ray;
pub mod reference;
mod shape;
pub(crate) mod sphere;
mod triangle;

pub use cylinder::Cone;
pub use fast::{Fast, FastIntersect};
pub use float::offset_ray_origin;
pub use hit::{closer, Hit, PrimHit};
pub use primitive::Primitive;
pub use ray::Ray;
pub use shape::Shape;
pub use sphere::{ray_sphere_roots, SpherePrim};
pub(crate) use triangle::watertight_shear;
pub use triangle::Triangle;
