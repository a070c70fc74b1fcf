//! Brute force: every primitive, no tree. The oracle and the lecture's baseline column.

use super::{ClosestHitSoFar, Counter, Traversal};
use crate::bvh::volume::BoundingVolume;
use crate::bvh::Bvh;
use crate::geometry::{Hit, Primitive, Ray};

/// Tests every primitive in index order and ignores the tree it is given.
#[derive(Clone, Copy, Debug, Default)]
pub struct BruteForce;

impl BruteForce {
    /// The closest hit among `prims`, without any tree.
    pub fn closest<P: Primitive, C: Counter>(
        prims: &[P],
        ray: &Ray,
        counter: &mut C,
    ) -> Option<Hit> {
        if !ray.is_valid() {
            return None;
        }
        let mut best = ClosestHitSoFar::new(ray);
        for i in 0..prims.len() as u32 {
            best.test(prims, i, ray, counter);
        }
        best.finish(prims, ray)
    }

    /// True when any of `prims` occludes the ray.
    pub fn occluded<P: Primitive, C: Counter>(prims: &[P], ray: &Ray, counter: &mut C) -> bool {
        ray.is_valid()
            && prims.iter().any(|p| {
                counter.prim_test();
                p.occludes(ray)
            })
    }
}

impl Traversal for BruteForce {
    const NAME: &'static str = "brute";

    fn closest_hit<V: BoundingVolume, P: Primitive, C: Counter>(
        _: &Bvh<V>,
        prims: &[P],
        ray: &Ray,
        counter: &mut C,
    ) -> Option<Hit> {
        Self::closest(prims, ray, counter)
    }

    fn any_hit<V: BoundingVolume, P: Primitive, C: Counter>(
        _: &Bvh<V>,
        prims: &[P],
        ray: &Ray,
        counter: &mut C,
    ) -> bool {
        Self::occluded(prims, ray, counter)
    }
}
