//! The axis-aligned box: what every primitive reports as its bounds, and the 6-DOP, the
//! cheapest bounding volume's ray test of all.

use glam::Vec3;

use super::float::{widen_interval, MACHINE_EPSILON};
use super::Ray;

/// The part of a ray inside a volume: `near ≤ t ≤ far`, already clipped to the query's range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Where the ray enters (or the query's `t_min`, if it starts inside).
    pub near: f32,
    /// Where it leaves (or the query's current `t_max`).
    pub far: f32,
}

/// An axis-aligned box `[min, max]`. The empty box has `min = +∞`, `max = −∞`, so that
/// [`Aabb::union`] with it is the identity.
///
/// ```
/// use bvhrender::geometry::Aabb;
/// use glam::Vec3;
/// let b = Aabb::from_points(&[Vec3::ZERO, Vec3::new(1.0, 2.0, 3.0)]);
/// assert_eq!(b.extent(), Vec3::new(1.0, 2.0, 3.0));
/// assert_eq!(b.surface_area(), 22.0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// The smallest corner.
    pub min: Vec3,
    /// The largest corner.
    pub max: Vec3,
}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    /// The box that contains nothing.
    pub const EMPTY: Self = Self {
        min: Vec3::INFINITY,
        max: Vec3::NEG_INFINITY,
    };

    /// The box with the given corners.
    pub const fn new(min: Vec3, max: Vec3) -> Self {
        Self { min, max }
    }

    /// The smallest box holding every point.
    pub fn from_points(points: &[Vec3]) -> Self {
        points.iter().fold(Self::EMPTY, |b, &p| b.grow(p))
    }

    /// This box grown to hold `p`.
    #[inline]
    pub fn grow(self, p: Vec3) -> Self {
        Self::new(self.min.min(p), self.max.max(p))
    }

    /// The smallest box holding both.
    #[inline]
    pub fn union(self, other: Self) -> Self {
        Self::new(self.min.min(other.min), self.max.max(other.max))
    }

    /// The overlap of both (empty when they are disjoint).
    #[inline]
    pub fn intersection(self, other: Self) -> Self {
        Self::new(self.min.max(other.min), self.max.min(other.max))
    }

    /// True when the box holds no point.
    #[inline]
    pub fn is_empty(&self) -> bool {
        !(self.min.cmple(self.max).all())
    }

    /// True when every point of `inner` lies in this box, so an empty `inner` always does
    /// (false where a corner of either is NaN and `inner` is not empty).
    ///
    /// ```
    /// use bvhrender::geometry::Aabb;
    /// use glam::Vec3;
    /// let unit = Aabb::new(Vec3::ZERO, Vec3::ONE);
    /// assert!(unit.contains_box(&Aabb::new(Vec3::splat(0.25), Vec3::ONE)));
    /// assert!(!unit.contains_box(&Aabb::new(Vec3::splat(0.5), Vec3::splat(1.5))));
    /// assert!(unit.contains_box(&Aabb::EMPTY));
    /// ```
    #[inline]
    pub fn contains_box(&self, inner: &Aabb) -> bool {
        inner.is_empty() || (self.min.cmple(inner.min).all() && inner.max.cmple(self.max).all())
    }

    /// True when both corners are finite.
    pub fn is_finite(&self) -> bool {
        self.min.is_finite() && self.max.is_finite()
    }

    /// `max − min`, or zero for the empty box.
    #[inline]
    pub fn extent(&self) -> Vec3 {
        (self.max - self.min).max(Vec3::ZERO)
    }

    /// The centre.
    #[inline]
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// The surface area, zero for the empty box.
    #[inline]
    pub fn surface_area(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    /// Index (0, 1, 2) of the longest axis.
    #[inline]
    pub fn longest_axis(&self) -> usize {
        let e = self.extent();
        if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        }
    }

    /// The ray's parameter interval inside the box, clipped to `[ray.t_min, t_max]`.
    ///
    /// Robust by construction (Williams et al. 2005; Ize 2013):
    /// - a zero direction component would give `0 · ∞ = NaN` for an origin on a slab plane,
    ///   so that axis is decided by the origin alone: inside the slab (boundary included) the
    ///   slab does not restrict `t`, outside it the ray misses;
    /// - the interval is widened at both ends by `2γ(3)` — the proven bound on the rounding of
    ///   `(bound − origin) · inv_dir` — plus `γ(6)` for the enclosed primitive's own rounding,
    ///   both of the slab's larger distance ([`widen_interval`]), so a ray that hits an
    ///   enclosed primitive is never rejected by rounding, even at `t ≈ 0`.
    ///
    /// - each slab is also widened by [`Aabb::origin_pad`]: 8 ulps of the origin's largest
    ///   coordinate, spatially, for the hit point a primitive test reports, which works
    ///   relative to the origin and so is off by ulps of the origin's magnitude in every
    ///   direction. Without it, from 1e7–1e8 scene sizes away, about 1 ray in 1000 got another
    ///   primitive than brute force on scenes of triangles, spheres and cones
    ///   (`far_ray_origins_lose_no_hit` in tests/robustness.rs; the ones seen were cones at
    ///   the same rounded `t`). The k-DOP and OBB tests have the same term (the bounding
    ///   volumes' `planes` module). The SIMD layout of the wide trees (triangles only) has
    ///   no pad: it met no such ray at 1e7–1e8 and the same test checks it, while folding
    ///   the pad into its lanes costs primary-ray speed (`docs/benchmarks.md`, "Where the
    ///   defaults come from").
    #[inline]
    pub fn slab_interval(&self, ray: &Ray, t_max: f32) -> Option<Interval> {
        self.slab_interval_padded(ray, Aabb::origin_pad(ray), t_max)
    }

    /// The per-axis widening in `t` of [`Aabb::slab_interval`] for `ray`: 8 ulps of its
    /// origin's largest coordinate, times `|1/d|` on each axis. Computed once per ray (it is
    /// the box's per-ray cache as a bounding volume). Zero for a ray from the world origin,
    /// and on an axis where `1/d` is infinite.
    #[inline]
    pub fn origin_pad(ray: &Ray) -> Vec3 {
        const MARGIN: f32 = 8.0 * MACHINE_EPSILON;
        let m = MARGIN * ray.origin.abs().max_element();
        // An infinite `1/d` (a zero or denormal component) gets no pad: a zero component is
        // decided by the origin alone, and `m · ∞` would make the SIMD test's slab
        // unrestricted where this one rejects.
        let pad = |inv: f32| {
            let p = inv.abs() * m;
            if p.is_finite() {
                p
            } else {
                0.0
            }
        };
        Vec3::new(pad(ray.inv_dir.x), pad(ray.inv_dir.y), pad(ray.inv_dir.z))
    }

    /// [`Aabb::slab_interval`] with the origin pad given ([`Aabb::origin_pad`]).
    #[inline]
    pub fn slab_interval_padded(&self, ray: &Ray, pad: Vec3, t_max: f32) -> Option<Interval> {
        let mut near = ray.t_min;
        let mut far = t_max;
        for axis in 0..3 {
            let (o, inv) = (ray.origin[axis], ray.inv_dir[axis]);
            let (lo, hi) = (self.min[axis], self.max[axis]);
            if ray.dir[axis] == 0.0 {
                if o < lo || o > hi || lo > hi {
                    return None;
                }
                continue;
            }
            let (t0, t1) = ((lo - o) * inv, (hi - o) * inv);
            let (t0, t1) = widen_interval(t0.min(t1), t0.max(t1));
            let (t0, t1) = (t0 - pad[axis], t1 + pad[axis]);
            // Written so that a NaN (from ∞ − ∞ on a box with infinite corners) leaves the
            // bound unchanged: such a box is treated as unbounded on that axis.
            if t0 > near {
                near = t0;
            }
            if t1 < far {
                far = t1;
            }
        }
        (near <= far).then_some(Interval { near, far })
    }
}
