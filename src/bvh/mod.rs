//! The bounding-volume hierarchy: volumes, builders, traversals and the tree.
//!
//! Nothing here knows about files, images or flags.
//!
//! ```
//! use bvhrender::bvh::{build::{BuildParams, BuilderKind}, volume::Aabb, Bvh};
//! use bvhrender::geometry::{Ray, Triangle};
//! use glam::Vec3;
//!
//! let tris: Vec<Triangle> = (0..100)
//!     .map(|i| {
//!         let z = i as f32;
//!         Triangle::new(Vec3::new(-1.0, -1.0, z), Vec3::new(1.0, -1.0, z), Vec3::new(0.0, 1.0, z))
//!     })
//!     .collect();
//! let bvh = Bvh::<Aabb>::build(&tris, BuilderKind::Sah, &BuildParams::new()).unwrap();
//! let hit = bvh.closest_hit(&tris, &Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z)).unwrap();
//! assert_eq!((hit.prim, hit.t), (0, 5.0));
//! ```

pub mod build;
pub mod instance;
pub mod io;
mod metrics;
pub(crate) mod names;
pub mod pca;
pub mod precision;
pub mod query;
pub mod refit;
pub mod traverse;
mod tree;
pub mod volume;
pub mod wide;

pub use build::{BuildError, BuildParams, BuilderKind};
pub use metrics::TreeStats;
pub use names::UnknownName;
pub use refit::{sah_growth, RefitError, SahGrowth};
pub use traverse::{Counter, Counts, NoCount, Traversal, TraversalKind};
pub use tree::{Bvh, InvalidTree, Node};

use crate::geometry::{Hit, Primitive, Ray};
use traverse::Ordered;
use volume::BoundingVolume;

impl<V: BoundingVolume> Bvh<V> {
    /// Builds a tree over `prims` with the given builder. Fails on a primitive with a NaN or
    /// infinite coordinate, naming it; an empty slice gives an empty tree.
    pub fn build<P: Primitive>(
        prims: &[P],
        builder: BuilderKind,
        params: &BuildParams,
    ) -> Result<Self, BuildError> {
        builder.build(prims, params)
    }

    /// The closest hit, by ordered traversal.
    pub fn closest_hit<P: Primitive>(&self, prims: &[P], ray: &Ray) -> Option<Hit> {
        Ordered::closest_hit(self, prims, ray, &mut NoCount)
    }

    /// Whether anything is hit within the ray's range, by ordered traversal.
    pub fn any_hit<P: Primitive>(&self, prims: &[P], ray: &Ray) -> bool {
        Ordered::any_hit(self, prims, ray, &mut NoCount)
    }

    /// The closest hit of every ray, into `out` (one entry per ray, in order): a loop over
    /// [`Bvh::closest_hit`], so exactly its answers. The same call as
    /// [`wide::WideBvh::closest_hits`], which traces coherent rays as packets.
    ///
    /// Panics if `out` and `rays` differ in length.
    pub fn closest_hits<P: Primitive>(&self, prims: &[P], rays: &[Ray], out: &mut [Option<Hit>]) {
        assert_eq!(rays.len(), out.len(), "closest_hits: one output per ray");
        for (r, o) in rays.iter().zip(out) {
            *o = self.closest_hit(prims, r);
        }
    }

    /// Whether each ray hits anything within its range, into `out`: a loop over
    /// [`Bvh::any_hit`].
    ///
    /// Panics if `out` and `rays` differ in length.
    pub fn any_hits<P: Primitive>(&self, prims: &[P], rays: &[Ray], out: &mut [bool]) {
        assert_eq!(rays.len(), out.len(), "any_hits: one output per ray");
        for (r, o) in rays.iter().zip(out) {
            *o = self.any_hit(prims, r);
        }
    }

    /// The closest hit with a chosen strategy and counter.
    pub fn closest_hit_with<T: Traversal, P: Primitive, C: Counter>(
        &self,
        prims: &[P],
        ray: &Ray,
        counter: &mut C,
    ) -> Option<Hit> {
        T::closest_hit(self, prims, ray, counter)
    }

    /// Any hit with a chosen strategy and counter.
    pub fn any_hit_with<T: Traversal, P: Primitive, C: Counter>(
        &self,
        prims: &[P],
        ray: &Ray,
        counter: &mut C,
    ) -> bool {
        T::any_hit(self, prims, ray, counter)
    }
}
