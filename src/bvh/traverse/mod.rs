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

use super::names::named_choice;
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

named_choice! {
    /// The traversal strategies by the names `--traverse` uses.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    pub enum TraversalKind: "traversal" {
        /// [`Dfs`].
        Dfs = Dfs::NAME;
        /// [`Ordered`].
        Ordered = Ordered::NAME;
        /// [`PriorityQueue`].
        PriorityQueue = PriorityQueue::NAME;
    }
}

/// The closest hit so far. Starts at the ray's `t_max` with no primitive, so a hit exactly at
/// `t_max` still counts.
pub(crate) struct ClosestHitSoFar {
    pub t: f32,
    pub prim: u32,
    pub hit: Option<PrimHit>,
}

impl ClosestHitSoFar {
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

/// What a search keeps as it walks: the closest hit so far, or (`ANY`, a shadow ray's
/// question) whether an occluder was found. Each strategy writes its walk once, generic over
/// `ANY`, and [`search_traversal!`] makes its [`Traversal`] of it.
pub(crate) struct Search<const ANY: bool> {
    best: ClosestHitSoFar,
    occluded: bool,
}

impl<const ANY: bool> Search<ANY> {
    /// Nothing found yet.
    #[inline]
    pub fn new(ray: &Ray) -> Self {
        Self {
            best: ClosestHitSoFar::new(ray),
            occluded: false,
        }
    }

    /// How far along the ray a volume must be entered to matter: the closest hit so far (for
    /// any hit, that stays the ray's `t_max`).
    #[inline]
    pub fn t_max(&self) -> f32 {
        self.best.t
    }

    /// Tests a leaf's primitives; true when the search is over (an occluder was found).
    #[inline]
    pub fn leaf<V, P: Primitive, C: Counter>(
        &mut self,
        bvh: &Bvh<V>,
        node: &Node<V>,
        prims: &[P],
        ray: &Ray,
        counter: &mut C,
    ) -> bool {
        let leaf = &bvh.prim_indices[node.range()];
        if ANY {
            self.occluded = leaf.iter().any(|&i| {
                counter.prim_test();
                prims[i as usize].occludes(ray)
            });
        } else {
            for &i in leaf {
                self.best.test(prims, i, ray, counter);
            }
        }
        self.occluded
    }

    /// The closest hit found.
    #[inline]
    pub fn closest<P: Primitive>(self, prims: &[P], ray: &Ray) -> Option<Hit> {
        self.best.finish(prims, ray)
    }

    /// Whether an occluder was found.
    #[inline]
    pub fn occluded(&self) -> bool {
        self.occluded
    }
}

/// What every search starts with: the per-ray cache of the volume kind, or `None` when the
/// tree is empty or the ray invalid (nothing can be hit).
#[inline]
pub(crate) fn start<V: BoundingVolume>(bvh: &Bvh<V>, ray: &Ray) -> Option<V::RayCache> {
    (!bvh.nodes.is_empty() && ray.is_valid()).then(|| V::prepare_ray(ray))
}

/// A strategy's [`Traversal`] from its walk, written once for both queries: the walk gets
/// the tree, primitives, ray, the volume kind's per-ray cache, the [`Search`] (generic over
/// `ANY`) and the counter, and runs only when [`start`] finds something to search. Closest
/// hit is the walk with `ANY = false`, any hit with `ANY = true`.
macro_rules! search_traversal {
    (
        $strategy:ty, $name:literal,
        |$bvh:ident, $prims:ident, $ray:ident, $cache:ident, $query:ident, $counter:ident|
        $walk:block
    ) => {
        impl $strategy {
            /// The walk, for either query.
            #[inline]
            fn search<V: BoundingVolume, P: Primitive, C: Counter, const ANY: bool>(
                $bvh: &Bvh<V>,
                $prims: &[P],
                $ray: &Ray,
                $counter: &mut C,
            ) -> $crate::bvh::traverse::Search<ANY> {
                let mut $query = $crate::bvh::traverse::Search::new($ray);
                if let Some($cache) = $crate::bvh::traverse::start($bvh, $ray) {
                    $walk
                }
                $query
            }
        }

        impl $crate::bvh::traverse::Traversal for $strategy {
            const NAME: &'static str = $name;

            fn closest_hit<V: BoundingVolume, P: Primitive, C: Counter>(
                bvh: &Bvh<V>,
                prims: &[P],
                ray: &Ray,
                counter: &mut C,
            ) -> Option<Hit> {
                Self::search::<V, P, C, false>(bvh, prims, ray, counter).closest(prims, ray)
            }

            fn any_hit<V: BoundingVolume, P: Primitive, C: Counter>(
                bvh: &Bvh<V>,
                prims: &[P],
                ray: &Ray,
                counter: &mut C,
            ) -> bool {
                Self::search::<V, P, C, true>(bvh, prims, ray, counter).occluded()
            }
        }
    };
}
pub(crate) use search_traversal;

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
