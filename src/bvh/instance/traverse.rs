//! The two-level traversal: the TLAS in world space, nearest child first, each instance's
//! BLAS with the ray carried into its coordinates.

use glam::Vec3;

use super::{Blas, Placed, TwoLevelBvh, SQRT3};
use crate::bvh::traverse::{Counter, NoCount};
use crate::bvh::volume::Aabb;
use crate::geometry::{closer, Hit, Ray};

impl<B: Blas> TwoLevelBvh<B> {
    /// The ray's interval in TLAS node `n`'s box grown by the ray-dependent part of the
    /// rounding bound: `√3·relative·(2|o|∞ + |box|∞)`, since a hit inside the box at `t` has
    /// `t·|d|∞ ≤ |o|∞ + |box|∞` (see the module documentation).
    #[inline]
    fn node_interval<C: Counter>(
        &self,
        n: usize,
        ray: &Ray,
        o_inf: f32,
        t_max: f32,
        counter: &mut C,
    ) -> Option<(f32, f32)> {
        let node = &self.tlas.nodes()[n];
        let b = &node.bv;
        counter.bv_test();
        if b.is_empty() {
            return None;
        }
        let reach = 2.0 * o_inf + b.min.abs().max(b.max.abs()).max_element();
        let pad = Vec3::splat(SQRT3 * self.node_relative[n] * reach);
        let grown = Aabb::new(b.min - pad, b.max + pad);
        let i = grown.slab_interval(ray, t_max)?;
        counter.bv_hit();
        Some((i.near, i.far))
    }

    /// Visits the instances whose boxes the ray meets, nearest first; `visit` gets each
    /// placed instance, the current `t_max` and the counter, and returns a new `t_max` (or
    /// `None` to stop). The counter gets a BV test (and hit) per TLAS box and a node visit per
    /// TLAS node taken from the stack; the BLASes add their own counts.
    #[inline]
    fn walk<C: Counter>(
        &self,
        ray: &Ray,
        counter: &mut C,
        mut visit: impl FnMut(&Placed, f32, &mut C) -> Option<f32>,
    ) {
        if self.tlas.nodes().is_empty() || !ray.is_valid() {
            return;
        }
        let o_inf = ray.origin.abs().max_element();
        let mut t_max = ray.t_max;
        let mut stack: Vec<(usize, f32)> = Vec::with_capacity(64);
        let Some((near, _)) = self.node_interval(0, ray, o_inf, t_max, counter) else {
            return;
        };
        stack.push((0, near));
        let mut kids: Vec<(usize, f32)> = Vec::with_capacity(8);
        while let Some((n, near)) = stack.pop() {
            // Strictly beyond the closest hit: a tie at equal t may still hold a lower id.
            if near > t_max {
                continue;
            }
            counter.node_visit();
            let node = &self.tlas.nodes()[n];
            if node.is_leaf {
                for &i in self.tlas.leaf_prims(node) {
                    match visit(&self.placed[i as usize], t_max, counter) {
                        Some(t) => t_max = t,
                        None => return,
                    }
                }
                continue;
            }
            kids.clear();
            for c in node.range() {
                if let Some((near, _)) = self.node_interval(c, ray, o_inf, t_max, counter) {
                    kids.push((c, near));
                }
            }
            // Farthest pushed first, so the nearest is taken next.
            kids.sort_by(|a, b| b.1.total_cmp(&a.1));
            stack.extend_from_slice(&kids);
        }
    }

    /// The closest hit: world `t`, the flat id ([`TwoLevelBvh::locate`] takes it apart), the
    /// flattened triangle's normal; ties at equal `t` to the lower flat id.
    pub fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        self.closest_hit_with(ray, &mut NoCount)
    }

    /// [`TwoLevelBvh::closest_hit`], counting the TLAS's box tests and node visits and each
    /// BLAS's own ([`Blas::closest_hit_with`]) into `counter`.
    pub fn closest_hit_with<C: Counter>(&self, ray: &Ray, counter: &mut C) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        self.walk(ray, counter, |p, t_max, counter| {
            let (local, s) = Self::local_ray(p, ray, t_max);
            if let Some(h) = self.blases[p.blas as usize].closest_hit_with(&local, counter) {
                let h = Self::world_hit(p, h, s);
                // The world range once more: `t_max · s` may have overflowed to ∞.
                let better = h.t <= t_max
                    && match &best {
                        None => true,
                        Some(b) => closer(h.t, h.prim, b.t, b.prim),
                    };
                if better {
                    best = Some(h);
                }
            }
            Some(best.map_or(t_max, |b| b.t))
        });
        best
    }

    /// Whether anything is hit within the ray's range (a shadow ray's question).
    pub fn any_hit(&self, ray: &Ray) -> bool {
        self.any_hit_with(ray, &mut NoCount)
    }

    /// [`TwoLevelBvh::any_hit`], counting as [`TwoLevelBvh::closest_hit_with`] does.
    pub fn any_hit_with<C: Counter>(&self, ray: &Ray, counter: &mut C) -> bool {
        let mut hit = false;
        self.walk(ray, counter, |p, t_max, counter| {
            let (local, _) = Self::local_ray(p, ray, t_max);
            if self.blases[p.blas as usize].any_hit_with(&local, counter) {
                hit = true;
                None
            } else {
                Some(t_max)
            }
        });
        hit
    }

    /// The closest hit of every ray, into `out` (one per ray, in order): a loop over
    /// [`TwoLevelBvh::closest_hit`], so exactly its answers.
    ///
    /// Panics if `out` and `rays` differ in length.
    pub fn closest_hits(&self, rays: &[Ray], out: &mut [Option<Hit>]) {
        assert_eq!(rays.len(), out.len(), "closest_hits: one output per ray");
        for (r, o) in rays.iter().zip(out) {
            *o = self.closest_hit(r);
        }
    }

    /// Whether each ray hits anything within its range, into `out`: a loop over
    /// [`TwoLevelBvh::any_hit`].
    ///
    /// Panics if `out` and `rays` differ in length.
    pub fn any_hits(&self, rays: &[Ray], out: &mut [bool]) {
        assert_eq!(rays.len(), out.len(), "any_hits: one output per ray");
        for (r, o) in rays.iter().zip(out) {
            *o = self.any_hit(r);
        }
    }

    /// The world point of a hit [`TwoLevelBvh::closest_hit`] returned for `ray`, and a bound
    /// on its error per component, for [`crate::geometry::offset_ray_origin`]: the BLAS's
    /// own point and bound in mesh coordinates ([`Blas::hit_point`]), carried to the world
    /// (`|A|·error + γ·(|A|·|p| + |b|)`), plus the error of carrying a ray from that point
    /// back into the instance (the origin term of the rounding bound), so that a ray
    /// offset by it starts on the right side of its own surface *in the mesh's coordinates*,
    /// where it is tested. `None` for an id past the end.
    pub fn hit_point(&self, ray: &Ray, hit: &Hit) -> Option<(Vec3, Vec3)> {
        let (i, local_id) = self.locate(hit.prim)?;
        let p = &self.placed[i];
        let (local_ray, s) = Self::local_ray(p, ray, ray.t_max);
        let local_hit = Hit {
            prim: local_id,
            t: hit.t * s,
            ..*hit
        };
        let (lp, lerr) = self.blases[p.blas as usize].hit_point(&local_ray, &local_hit);
        let abs_a = glam::Mat3A::from_cols(
            p.transform.matrix3.x_axis.abs(),
            p.transform.matrix3.y_axis.abs(),
            p.transform.matrix3.z_axis.abs(),
        );
        let abs_inv = glam::Mat3A::from_cols(
            p.inverse.matrix3.x_axis.abs(),
            p.inverse.matrix3.y_axis.abs(),
            p.inverse.matrix3.z_axis.abs(),
        );
        let g = super::GAMMA;
        let world = p.transform.transform_point3(lp);
        let lp_abs = glam::Vec3A::from(lp.abs());
        let carried =
            abs_a * glam::Vec3A::from(lerr) + (abs_a * lp_abs + p.transform.translation.abs()) * g;
        // Back into the instance: |o' error| ≤ γ·(|A⁻¹|·|p| + |c|), carried out by |A|.
        let back = abs_inv * glam::Vec3A::from(world.abs()) + p.inverse.translation.abs();
        let error = carried + abs_a * (back * g);
        Some((world, error.into()))
    }
}
