//! Bounding volumes: what a BVH node stores, behind one trait.
//!
//! The lecture's trade lives here: a simple volume ([`Aabb`], [`Sphere`]) has a cheap ray test
//! `B` but lets through many rays that miss what is inside (a large `m` in `T = n·B + m·l`); a
//! tight one lets through few but costs more per test. Every builder and traversal is generic
//! over [`BoundingVolume`], so the kinds can be swapped and measured on the same scene.
//!
//! The catalogue: [`Aabb`], [`Sphere`], [`Cylinder`] (Weghorst et al. 1984), [`Obb`]
//! (Gottschalk et al. 1996), the k-DOPs [`Kdop14`], [`Kdop18`], [`Kdop26`] (Klosowski et al.
//! 1998), [`Prism`] (Barequet et al. 1996), [`Shell`] (Krishnan et al. 1998), the capped
//! convex [`Hull`], and any [`Intersection`] of two kinds. `examples/bv_costs.rs` measures
//! each one's `n`, `m`, `B` and `l` on real scenes. All are conservative in the same sense: every fit is padded by a few ulps of the
//! magnitudes it was computed from, and every ray test widens its roots by more than their
//! rounding (the plane kinds share that machinery; its error bound is documented there).

mod aabb;
mod convex;
mod cylinder;
mod hull;
mod intersection;
mod kdop;
mod obb;
mod planes;
mod polytope;
mod prism;
mod shell;
mod sphere;

pub use aabb::Aabb;
pub use cylinder::Cylinder;
pub use hull::{BoxRay, Hull};
pub use intersection::Intersection;
pub use kdop::{Kdop, Kdop14, Kdop18, Kdop26, KdopRay};
pub use obb::Obb;
pub use planes::{HalfSpace, PlaneRay};
pub use prism::Prism;
pub use shell::Shell;
pub use sphere::Sphere;

use std::fmt::Debug;

use glam::Vec3;

use crate::geometry::{Primitive, Ray};

/// The part of a ray inside a volume: `near ≤ t ≤ far`, already clipped to the query's range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Where the ray enters (or the query's `t_min`, if it starts inside).
    pub near: f32,
    /// Where it leaves (or the query's current `t_max`).
    pub far: f32,
}

/// A bounding volume kind.
///
/// Implementations must be **conservative**: `fit` encloses every point of every primitive
/// given (not just their vertices: a sphere primitive's surface too), `union` encloses both
/// operands, and `ray_interval` never rejects a ray that hits an enclosed primitive within
/// `[ray.t_min, t_max]` — whatever the rounding. The traversals rely on nothing else, so a
/// user's own volume kind works with every builder and traversal.
///
/// `RayCache` holds what a kind wants to compute once per ray rather than once per node (a
/// k-DOP's reciprocal projected directions, for instance); kinds that need nothing use `()`.
pub trait BoundingVolume: Clone + Debug + Send + Sync + 'static {
    /// The name `--bv` uses for this kind.
    const NAME: &'static str;
    /// Per-ray data shared by every test of one ray.
    type RayCache;

    /// Computes the per-ray data.
    fn prepare_ray(ray: &Ray) -> Self::RayCache;
    /// The volume enclosing the primitives `prims[i]` for every `i` in `indices`.
    fn fit<P: Primitive>(prims: &[P], indices: &[u32]) -> Self;
    /// The volume enclosing a point set.
    fn fit_points(points: &[Vec3]) -> Self;
    /// A volume enclosing both (exact where a closed form exists, else conservative).
    fn union(&self, other: &Self) -> Self;
    /// True when the volume holds no point (the fit of no primitive).
    fn is_empty(&self) -> bool;
    /// The ray's interval inside the volume, clipped to `[ray.t_min, t_max]`, or `None`.
    fn ray_interval(&self, ray: &Ray, cache: &Self::RayCache, t_max: f32) -> Option<Interval>;
    /// The surface area: the SAH's measure of how likely a random ray hits the volume.
    fn surface_area(&self) -> f32;
    /// The enclosed volume.
    fn volume(&self) -> f32;
    /// True when `p` lies inside or on the boundary.
    fn contains_point(&self, p: Vec3) -> bool;
    /// An axis-aligned box enclosing the volume.
    fn aabb(&self) -> Aabb;
    /// False only when the volume certainly does not meet the closed box `region`: never false
    /// for a box that meets an enclosed primitive, whatever the rounding (the box queries'
    /// analogue of [`BoundingVolume::ray_interval`]'s guarantee; see
    /// [`crate::geometry::overlap`] for the slack). The default tests [`BoundingVolume::aabb`]
    /// against the box — conservative for every kind, so a user's own kind needs nothing more;
    /// the sphere, OBB, k-DOPs and intersections override it with their own shape.
    fn overlaps_box(&self, region: &Aabb) -> bool {
        crate::bvh::query::bounds::box_overlaps(&self.aabb(), region)
    }
    /// A lower bound on the distance from `p` to every point inside the volume: never above the
    /// distance an enclosed primitive reports ([`Primitive::distance_to`]), whatever the
    /// rounding; `+∞` for the empty volume. The default is the distance to
    /// [`BoundingVolume::aabb`], overridden where a kind can do better.
    fn distance_lower_bound(&self, p: Vec3) -> f32 {
        crate::bvh::query::bounds::box_distance(&self.aabb(), p)
    }
}

/// The bounding-volume kinds by the names `--bv` uses, for choosing one at run time (the
/// caller matches once and calls generic code, so nothing is dynamic in a traversal).
///
/// Intersections are written `a,b` (in either order; `kdop6` may stand for `aabb`). A run-time
/// enum cannot name every pair without a combinatorial explosion, so it holds a fixed set —
/// [`Intersection`] itself works for any pair in code.
///
/// ```
/// use bvhrender::bvh::volume::BvKind;
/// assert_eq!("sphere,aabb".parse::<BvKind>(), Ok(BvKind::AabbSphere));
/// assert_eq!(BvKind::Kdop18Sphere.name(), "kdop18,sphere");
/// assert!("obb,hull".parse::<BvKind>().unwrap_err().contains("aabb,obb"));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BvKind {
    /// [`Aabb`] (`aabb`, also `kdop6`).
    Aabb,
    /// [`Sphere`].
    Sphere,
    /// [`Obb`].
    Obb,
    /// [`Kdop14`].
    Kdop14,
    /// [`Kdop18`].
    Kdop18,
    /// [`Kdop26`].
    Kdop26,
    /// [`Cylinder`].
    Cylinder,
    /// [`Hull`].
    Hull,
    /// [`Prism`].
    Prism,
    /// [`Shell`].
    Shell,
    /// [`Intersection`]`<`[`Aabb`]`, `[`Sphere`]`>` (`aabb,sphere`).
    AabbSphere,
    /// [`Intersection`]`<`[`Aabb`]`, `[`Obb`]`>` (`aabb,obb`).
    AabbObb,
    /// [`Intersection`]`<`[`Sphere`]`, `[`Obb`]`>` (`sphere,obb`).
    SphereObb,
    /// [`Intersection`]`<`[`Kdop18`]`, `[`Sphere`]`>` (`kdop18,sphere`).
    Kdop18Sphere,
}

impl BvKind {
    /// Every kind.
    pub const ALL: [BvKind; 14] = [
        BvKind::Aabb,
        BvKind::Sphere,
        BvKind::Obb,
        BvKind::Kdop14,
        BvKind::Kdop18,
        BvKind::Kdop26,
        BvKind::Cylinder,
        BvKind::Hull,
        BvKind::Prism,
        BvKind::Shell,
        BvKind::AabbSphere,
        BvKind::AabbObb,
        BvKind::SphereObb,
        BvKind::Kdop18Sphere,
    ];

    /// The name `--bv` uses.
    pub const fn name(self) -> &'static str {
        match self {
            BvKind::Aabb => Aabb::NAME,
            BvKind::Sphere => Sphere::NAME,
            BvKind::Obb => Obb::NAME,
            BvKind::Kdop14 => Kdop14::NAME,
            BvKind::Kdop18 => Kdop18::NAME,
            BvKind::Kdop26 => Kdop26::NAME,
            BvKind::Cylinder => Cylinder::NAME,
            BvKind::Hull => Hull::NAME,
            BvKind::Prism => Prism::NAME,
            BvKind::Shell => Shell::NAME,
            BvKind::AabbSphere => Intersection::<Aabb, Sphere>::NAME,
            BvKind::AabbObb => Intersection::<Aabb, Obb>::NAME,
            BvKind::SphereObb => Intersection::<Sphere, Obb>::NAME,
            BvKind::Kdop18Sphere => Intersection::<Kdop18, Sphere>::NAME,
        }
    }

    /// The kind named `name` exactly (no aliases, one order).
    fn named(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl std::fmt::Display for BvKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for BvKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let alias = |n: &str| {
            if n.trim() == "kdop6" {
                "aabb".to_owned()
            } else {
                n.trim().to_owned()
            }
        };
        let found = match s.split_once(',') {
            None => Self::named(&alias(s)),
            Some((a, b)) => {
                let (a, b) = (alias(a), alias(b));
                Self::named(&format!("{a},{b}")).or_else(|| Self::named(&format!("{b},{a}")))
            }
        };
        found.ok_or_else(|| {
            let names: Vec<_> = Self::ALL.iter().map(|k| k.name()).collect();
            format!(
                "unknown bounding volume '{s}' (one of: {})",
                names.join(", ")
            )
        })
    }
}
