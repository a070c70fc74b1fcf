//! Queries beyond the closest hit (issue #16): every hit along a ray, every primitive meeting a
//! box, and the primitive nearest a point.
//!
//! Each query returns exactly what brute force over the primitives' own tests returns — the
//! volumes only prune, conservatively ([`BoundingVolume::ray_interval`],
//! [`BoundingVolume::overlaps_box`], [`BoundingVolume::distance_lower_bound`]) — and each comes
//! in three forms: the plain one ([`Bvh::all_hits`], [`Bvh::overlapping`], [`Bvh::nearest`]),
//! a counted one taking a [`Counter`] (`*_with`), and a visitor that allocates nothing for
//! ordinary trees ([`Bvh::for_each_hit`], [`Bvh::for_each_overlapping`]; [`Bvh::nearest_with`]
//! allocates nothing either). The counters mean what they mean for rays: `bv_tests` volume
//! tests (ray, box or distance), `bv_hits` the ones that passed, `prim_tests` primitive tests,
//! `nodes_visited` nodes taken from the stack or queue.
//!
//! ```
//! use bvhrender::bvh::{build::{BuildParams, BuilderKind}, volume::{Aabb, Sphere}, Bvh};
//! use bvhrender::geometry::{Ray, SpherePrim};
//! use glam::Vec3;
//!
//! let balls: Vec<SpherePrim> = (0..10).map(|i| SpherePrim::new(Vec3::new(3.0 * i as f32, 0.0, 0.0), 1.0)).collect();
//! let bvh = Bvh::<Sphere>::build(&balls, BuilderKind::Sah, &BuildParams::new()).unwrap();
//! // Along the row: one hit per ball (its entry), sorted by t.
//! let hits = bvh.all_hits(&balls, &Ray::new(Vec3::new(-5.0, 0.0, 0.0), Vec3::X));
//! assert_eq!(hits.iter().map(|h| h.prim).collect::<Vec<_>>(), (0..10).collect::<Vec<_>>());
//! // The balls whose surface meets a thin box from inside the second to short of the fourth
//! // (the box is closed: one reaching x = 8 would touch the fourth ball and count it).
//! let region = Aabb::new(Vec3::new(3.5, -0.1, -0.1), Vec3::new(7.5, 0.1, 0.1));
//! assert_eq!(bvh.overlapping(&balls, &region), vec![1, 2]);
//! // The ball nearest a point above the sixth.
//! assert_eq!(bvh.nearest(&balls, Vec3::new(15.0, 4.0, 0.0)), Some((5, 3.0)));
//! ```

pub(crate) mod bounds;
mod closest;
mod flat4;

pub use closest::{fold_crossings, same_contact, ClosestPoint};
pub use flat4::QueryTree;

use std::ops::ControlFlow;

use glam::Vec3;

use super::traverse::stack::{SmallHeap, SmallStack};
use super::traverse::{Counter, NoCount};
use super::volume::{Aabb, BoundingVolume};
use super::Bvh;
use crate::geometry::overlap::valid_region;
use crate::geometry::{closer, Hit, Primitive, Ray};

/// Sorts hits by `t`, ties by primitive index: the order [`Bvh::all_hits`] returns.
pub fn sort_hits(hits: &mut [Hit]) {
    hits.sort_unstable_by(|a, b| a.t.total_cmp(&b.t).then(a.prim.cmp(&b.prim)));
}

/// The brute-force answers of the three queries: every primitive tested, in index order — the
/// oracle the tests compare the tree queries with, and the baseline the benchmarks measure.
pub mod brute {
    use super::*;

    pub use super::closest::brute_closest_point as closest_point;

    /// [`Bvh::all_hits`] without a tree.
    pub fn all_hits<P: Primitive>(prims: &[P], ray: &Ray) -> Vec<Hit> {
        if !ray.is_valid() {
            return Vec::new();
        }
        let mut hits: Vec<Hit> = (0..prims.len() as u32)
            .filter_map(|i| hit_of(prims, i, ray))
            .collect();
        sort_hits(&mut hits);
        hits
    }

    /// [`Bvh::overlapping`] without a tree.
    pub fn overlapping<P: Primitive>(prims: &[P], region: &Aabb) -> Vec<u32> {
        if !valid_region(region) {
            return Vec::new();
        }
        (0..prims.len() as u32)
            .filter(|&i| prims[i as usize].overlaps_box(region))
            .collect()
    }

    /// [`Bvh::nearest`] without a tree.
    pub fn nearest<P: Primitive>(prims: &[P], point: Vec3) -> Option<(u32, f32)> {
        if !point.is_finite() {
            return None;
        }
        let mut best = Nearest::new();
        for i in 0..prims.len() as u32 {
            best.offer(i, prims[i as usize].distance_to(point));
        }
        best.finish()
    }
}

/// Primitive `i`'s hit of the whole ray, as a [`Hit`] with its normal.
#[inline]
fn hit_of<P: Primitive>(prims: &[P], i: u32, ray: &Ray) -> Option<Hit> {
    let p = &prims[i as usize];
    let h = p.intersect(ray)?;
    Some(Hit {
        t: h.t,
        prim: i,
        u: h.u,
        v: h.v,
        normal: p.normal(ray, &h),
    })
}

/// The nearest primitive so far: the smallest finite distance, ties to the lower index.
struct Nearest {
    distance: f32,
    prim: u32,
}

impl Nearest {
    fn new() -> Self {
        Self {
            distance: f32::INFINITY,
            prim: u32::MAX,
        }
    }

    #[inline]
    fn offer(&mut self, prim: u32, distance: f32) {
        if distance.is_finite() && closer(distance, prim, self.distance, self.prim) {
            self.distance = distance;
            self.prim = prim;
        }
    }

    fn finish(self) -> Option<(u32, f32)> {
        (self.prim != u32::MAX).then_some((self.prim, self.distance))
    }
}

impl<V: BoundingVolume> Bvh<V> {
    /// Every hit of `ray` within `[ray.t_min, ray.t_max]`, sorted by `t`, ties by primitive
    /// index. Each is exactly what the primitive's own test ([`Primitive::intersect`], e.g.
    /// [`crate::geometry::Triangle::intersect_watertight`]) returns for the whole ray, with
    /// its normal — so one hit per primitive: a sphere's entry (or its exit, for a ray from
    /// inside). For a sphere's or cone's far side, ask again with `t_min` just past the first.
    pub fn all_hits<P: Primitive>(&self, prims: &[P], ray: &Ray) -> Vec<Hit> {
        self.all_hits_with(prims, ray, &mut NoCount)
    }

    /// [`Bvh::all_hits`], counting.
    pub fn all_hits_with<P: Primitive, C: Counter>(
        &self,
        prims: &[P],
        ray: &Ray,
        counter: &mut C,
    ) -> Vec<Hit> {
        let mut hits = Vec::new();
        let _ = self.for_each_hit(prims, ray, counter, |h| {
            hits.push(h);
            ControlFlow::<()>::Continue(())
        });
        sort_hits(&mut hits);
        hits
    }

    /// Calls `visit` with every hit [`Bvh::all_hits`] returns, in traversal order (not sorted),
    /// without allocating for trees up to 64 levels deep; stops early when `visit` breaks, and
    /// returns its break value.
    pub fn for_each_hit<P: Primitive, C: Counter, B>(
        &self,
        prims: &[P],
        ray: &Ray,
        counter: &mut C,
        mut visit: impl FnMut(Hit) -> ControlFlow<B>,
    ) -> ControlFlow<B> {
        if self.nodes.is_empty() || !ray.is_valid() {
            return ControlFlow::Continue(());
        }
        let cache = V::prepare_ray(ray);
        let enter = |bv: &V| bv.ray_interval(ray, &cache, ray.t_max).is_some();
        self.depth_first(counter, enter, |p| match hit_of(prims, p, ray) {
            Some(h) => visit(h),
            None => ControlFlow::Continue(()),
        })
    }

    /// The indices, ascending, of every primitive whose geometry (not just its bounding box)
    /// meets the closed box `region` — by each primitive's [`Primitive::overlaps_box`]: the
    /// separating-axis test for triangles, exact tests for spheres and cones (see
    /// [`crate::geometry::overlap`]). A box with a NaN or infinite corner, or with
    /// `min > max` on an axis, meets nothing; a flat box or a point is a valid region.
    pub fn overlapping<P: Primitive>(&self, prims: &[P], region: &Aabb) -> Vec<u32> {
        self.overlapping_with(prims, region, &mut NoCount)
    }

    /// [`Bvh::overlapping`], counting.
    pub fn overlapping_with<P: Primitive, C: Counter>(
        &self,
        prims: &[P],
        region: &Aabb,
        counter: &mut C,
    ) -> Vec<u32> {
        let mut found = Vec::new();
        let _ = self.for_each_overlapping(prims, region, counter, |i| {
            found.push(i);
            ControlFlow::<()>::Continue(())
        });
        found.sort_unstable();
        found
    }

    /// Calls `visit` with every index [`Bvh::overlapping`] returns, in traversal order (not
    /// sorted), without allocating for trees up to 64 levels deep; stops early when `visit`
    /// breaks (a "does anything overlap" query), and returns its break value.
    pub fn for_each_overlapping<P: Primitive, C: Counter, B>(
        &self,
        prims: &[P],
        region: &Aabb,
        counter: &mut C,
        mut visit: impl FnMut(u32) -> ControlFlow<B>,
    ) -> ControlFlow<B> {
        if self.nodes.is_empty() || !valid_region(region) {
            return ControlFlow::Continue(());
        }
        self.depth_first(
            counter,
            |bv| bv.overlaps_box(region),
            |p| {
                if prims[p as usize].overlaps_box(region) {
                    visit(p)
                } else {
                    ControlFlow::Continue(())
                }
            },
        )
    }

    /// The depth-first walk of [`Bvh::for_each_hit`] and [`Bvh::for_each_overlapping`]: the
    /// nodes whose volume passes `enter` (children in order), and `prim` for every primitive
    /// of the leaves reached (each counted as a primitive test); stops when `prim` breaks.
    /// The tree must not be empty.
    fn depth_first<C: Counter, B>(
        &self,
        counter: &mut C,
        enter: impl Fn(&V) -> bool,
        mut prim: impl FnMut(u32) -> ControlFlow<B>,
    ) -> ControlFlow<B> {
        let mut stack = SmallStack::<u32>::new();
        stack.push(0);
        while let Some(i) = stack.pop() {
            counter.node_visit();
            let node = &self.nodes[i as usize];
            counter.bv_test();
            if !enter(&node.bv) {
                continue;
            }
            counter.bv_hit();
            if node.is_leaf {
                for &p in &self.prim_indices[node.range()] {
                    counter.prim_test();
                    prim(p)?;
                }
            } else {
                for child in node.range().rev() {
                    stack.push(child as u32);
                }
            }
        }
        ControlFlow::Continue(())
    }

    /// The primitive nearest `point` and its Euclidean distance ([`Primitive::distance_to`]),
    /// ties to the lower index; `None` for an empty tree, a non-finite point, or primitives
    /// that all have no points (a zero-height cone). Best-first by each volume's
    /// [`BoundingVolume::distance_lower_bound`]: a node is dropped only when its bound is
    /// strictly above the best distance so far, so the answer is brute force's exactly.
    pub fn nearest<P: Primitive>(&self, prims: &[P], point: Vec3) -> Option<(u32, f32)> {
        self.nearest_with(prims, point, f32::INFINITY, &mut NoCount)
    }

    /// [`Bvh::nearest`] among primitives no farther than `max_distance`, counting; allocates
    /// nothing for trees up to 64 levels deep.
    pub fn nearest_with<P: Primitive, C: Counter>(
        &self,
        prims: &[P],
        point: Vec3,
        max_distance: f32,
        counter: &mut C,
    ) -> Option<(u32, f32)> {
        if self.nodes.is_empty() || !point.is_finite() || !(max_distance >= 0.0) {
            return None;
        }
        let mut best = Nearest::new();
        let limit = |best: &Nearest| best.distance.min(max_distance);
        let mut heap = SmallHeap::new();
        counter.bv_test();
        let root = self.nodes[0].bv.distance_lower_bound(point);
        if root > max_distance {
            return None;
        }
        counter.bv_hit();
        heap.push(root, 0);
        while let Some((bound, i)) = heap.pop() {
            if bound > limit(&best) {
                break;
            }
            counter.node_visit();
            let node = &self.nodes[i as usize];
            if node.is_leaf {
                for &p in &self.prim_indices[node.range()] {
                    counter.prim_test();
                    let d = prims[p as usize].distance_to(point);
                    if d <= max_distance {
                        best.offer(p, d);
                    }
                }
                continue;
            }
            for child in node.range() {
                counter.bv_test();
                let b = self.nodes[child].bv.distance_lower_bound(point);
                if !(b > limit(&best)) {
                    counter.bv_hit();
                    heap.push(b, child as u32);
                }
            }
        }
        best.finish()
    }
}
