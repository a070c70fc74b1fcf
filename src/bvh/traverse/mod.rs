//! Traversal strategies, one file each, all generic over the volume kind, the primitive type and
//! a [`Counter`].
//!
//! Every strategy returns exactly the hit brute force returns: the smallest `t` in the ray's
//! range, ties to the lower primitive index. Pruning is by the closest hit found so far, and
//! only ever of volumes whose (conservative) entry lies strictly beyond it, because the
//! closest BV and the closest primitive may lie in different BVs.

mod brute;
mod counter;
mod dfs;
mod ordered;
mod pqueue;
pub(crate) mod stack;

pub use brute::BruteForce;
pub use counter::{Counter, Counts, NoCount};
pub use dfs::Dfs;
pub use ordered::Ordered;
pub use pqueue::PriorityQueue;

use std::fmt;
use std::str::FromStr;

use super::volume::BoundingVolume;
use super::{Bvh, Node};
use crate::geometry::{closer, Hit, PrimHit, Primitive, Ray};

/// A traversal strategy.
pub trait Traversal {
    /// The name `--traverse` uses.
    const NAME: &'static str;

    /// The closest hit of `ray` among `prims`, or `None`.
    fn closest_hit<V: BoundingVolume, P: Primitive, C: Counter>(
        bvh: &Bvh<V>,
        prims: &[P],
        ray: &Ray,
        counter: &mut C,
    ) -> Option<Hit>;

    /// True when `ray` hits any primitive within its range (a shadow ray's question).
    fn any_hit<V: BoundingVolume, P: Primitive, C: Counter>(
        bvh: &Bvh<V>,
        prims: &[P],
        ray: &Ray,
        counter: &mut C,
    ) -> bool;
}

/// The traversal strategies by the names `--traverse` uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TraversalKind {
    /// [`Dfs`].
    Dfs,
    /// [`Ordered`].
    Ordered,
    /// [`PriorityQueue`].
    PriorityQueue,
}

impl TraversalKind {
    /// Every strategy.
    pub const ALL: [TraversalKind; 3] = [
        TraversalKind::Dfs,
        TraversalKind::Ordered,
        TraversalKind::PriorityQueue,
    ];

    /// The name `--traverse` uses.
    pub const fn name(self) -> &'static str {
        match self {
            TraversalKind::Dfs => Dfs::NAME,
            TraversalKind::Ordered => Ordered::NAME,
            TraversalKind::PriorityQueue => PriorityQueue::NAME,
        }
    }
}

impl fmt::Display for TraversalKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TraversalKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Self::ALL.iter().map(|k| k.name()).collect();
                format!("unknown traversal '{s}' (one of: {})", names.join(", "))
            })
    }
}

/// The closest hit so far. Starts at the ray's `t_max` with no primitive, so a hit exactly at
/// `t_max` still counts.
pub(crate) struct Best {
    pub t: f32,
    pub prim: u32,
    pub hit: Option<PrimHit>,
}

impl Best {
    #[inline]
    pub fn new(ray: &Ray) -> Self {
        Self {
            t: ray.t_max,
            prim: u32::MAX,
            hit: None,
        }
    }

    /// Tests primitive `index` and keeps it if it is closer (ties to the lower index).
    #[inline]
    pub fn test<P: Primitive, C: Counter>(
        &mut self,
        prims: &[P],
        index: u32,
        ray: &Ray,
        counter: &mut C,
    ) {
        counter.prim_test();
        let clipped = Ray {
            t_max: self.t,
            ..*ray
        };
        if let Some(h) = prims[index as usize].intersect(&clipped) {
            if closer(h.t, index, self.t, self.prim) {
                self.t = h.t;
                self.prim = index;
                self.hit = Some(h);
            }
        }
    }

    /// Tests every primitive of a leaf.
    #[inline]
    pub fn test_leaf<V, P: Primitive, C: Counter>(
        &mut self,
        bvh: &Bvh<V>,
        node: &Node<V>,
        prims: &[P],
        ray: &Ray,
        counter: &mut C,
    ) {
        for &i in &bvh.prim_indices[node.range()] {
            self.test(prims, i, ray, counter);
        }
    }

    /// The final [`Hit`], with the normal computed once.
    #[inline]
    pub fn finish<P: Primitive>(self, prims: &[P], ray: &Ray) -> Option<Hit> {
        let h = self.hit?;
        Some(Hit {
            t: h.t,
            prim: self.prim,
            u: h.u,
            v: h.v,
            normal: prims[self.prim as usize].normal(ray, &h),
        })
    }
}

/// True when a primitive of the leaf occludes the ray.
#[inline]
pub(crate) fn leaf_occludes<V, P: Primitive, C: Counter>(
    bvh: &Bvh<V>,
    node: &Node<V>,
    prims: &[P],
    ray: &Ray,
    counter: &mut C,
) -> bool {
    bvh.prim_indices[node.range()].iter().any(|&i| {
        counter.prim_test();
        prims[i as usize].occludes(ray)
    })
}

/// Tests a node's volume against `[ray.t_min, t_max]`, counting; the entry distance on a hit.
#[inline]
pub(crate) fn enter<V: BoundingVolume, C: Counter>(
    node: &Node<V>,
    ray: &Ray,
    cache: &V::RayCache,
    t_max: f32,
    counter: &mut C,
) -> Option<f32> {
    counter.bv_test();
    let interval = node.bv.ray_interval(ray, cache, t_max)?;
    counter.bv_hit();
    Some(interval.near)
}
