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
mod convex_hull;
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

/// The box and the ray interval live in [`crate::geometry`] (primitives report their bounds
/// as a box); they are re-exported here, where they have always been found.
pub use crate::geometry::{Aabb, Interval};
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

use super::names::named_kinds;
use super::UnknownName;
use crate::geometry::{Primitive, Ray};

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
    /// The volume enclosing a point set. By default, the fit of the points as primitives
    /// (each its own exact support).
    fn fit_points(points: &[Vec3]) -> Self {
        let (vertices, indices) = planes::Vertex::points(points);
        Self::fit(&vertices, &indices)
    }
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

/// The one table of bounding-volume kinds: variant, type and aliases, in the order of
/// [`BvKind::ALL`]. It generates [`BvKind`] (with its names, aliases, `ALL`, `Display`) and the
/// dispatch of [`with_bv_kind!`](crate::with_bv_kind): adding a kind is one line here plus
/// its file. Not for direct use: it hands the table to the macro named in brackets.
#[doc(hidden)]
#[macro_export]
macro_rules! __bv_kind_table {
    ([$($callback:tt)*] $($args:tt)*) => {
        $($callback)*! { [$($args)*]
            /// [`Aabb`] (`aabb`, also `kdop6`).
            Aabb: $crate::bvh::volume::Aabb, aliases ["kdop6"];
            /// [`Sphere`].
            Sphere: $crate::bvh::volume::Sphere;
            /// [`Obb`].
            Obb: $crate::bvh::volume::Obb;
            /// [`Kdop14`].
            Kdop14: $crate::bvh::volume::Kdop14;
            /// [`Kdop18`].
            Kdop18: $crate::bvh::volume::Kdop18;
            /// [`Kdop26`].
            Kdop26: $crate::bvh::volume::Kdop26;
            /// [`Cylinder`].
            Cylinder: $crate::bvh::volume::Cylinder;
            /// [`Hull`].
            Hull: $crate::bvh::volume::Hull;
            /// [`Prism`].
            Prism: $crate::bvh::volume::Prism;
            /// [`Shell`].
            Shell: $crate::bvh::volume::Shell;
            /// [`Intersection`]`<`[`Aabb`]`, `[`Sphere`]`>` (`aabb,sphere`).
            AabbSphere: $crate::bvh::volume::Intersection<
                $crate::bvh::volume::Aabb, $crate::bvh::volume::Sphere>;
            /// [`Intersection`]`<`[`Aabb`]`, `[`Obb`]`>` (`aabb,obb`).
            AabbObb: $crate::bvh::volume::Intersection<
                $crate::bvh::volume::Aabb, $crate::bvh::volume::Obb>;
            /// [`Intersection`]`<`[`Sphere`]`, `[`Obb`]`>` (`sphere,obb`).
            SphereObb: $crate::bvh::volume::Intersection<
                $crate::bvh::volume::Sphere, $crate::bvh::volume::Obb>;
            /// [`Intersection`]`<`[`Kdop18`]`, `[`Sphere`]`>` (`kdop18,sphere`).
            Kdop18Sphere: $crate::bvh::volume::Intersection<
                $crate::bvh::volume::Kdop18, $crate::bvh::volume::Sphere>;
        }
    };
}

/// Runs `$m!(Type)` for the volume type of a [`BvKind`](crate::bvh::volume::BvKind) value: a
/// run-time kind becomes a type in one `match`, generated from the kinds' table, so
/// everything below it is monomorphised and nothing is dynamic in a traversal.
///
/// ```
/// use bvhrender::bvh::volume::{BoundingVolume, BvKind};
/// fn name_of<V: BoundingVolume>() -> &'static str {
///     V::NAME
/// }
/// macro_rules! name {
///     ($v:ty) => {
///         name_of::<$v>()
///     };
/// }
/// for kind in BvKind::ALL {
///     assert_eq!(bvhrender::with_bv_kind!(kind, name), kind.name());
/// }
/// ```
#[macro_export]
macro_rules! with_bv_kind {
    ($kind:expr, $m:ident) => {
        $crate::__bv_kind_table!([$crate::__bv_kind_match] ($kind) $m)
    };
}

/// The `match` of [`with_bv_kind!`](crate::with_bv_kind), from the kinds' table.
#[doc(hidden)]
#[macro_export]
macro_rules! __bv_kind_match {
    (
        [($kind:expr) $m:ident]
        $( $(#[$meta:meta])* $variant:ident: $ty:ty $(, aliases [$($alias:literal),*])?; )+
    ) => {
        match $kind {
            $( $crate::bvh::volume::BvKind::$variant => $m!($ty), )+
        }
    };
}

/// [`BvKind`] from the kinds' table.
macro_rules! define_bv_kind {
    (
        []
        $( $(#[$meta:meta])* $variant:ident: $ty:ty $(, aliases [$($alias:literal),*])?; )+
    ) => {
        named_kinds! {
            /// The bounding-volume kinds by the names `--bv` uses, for choosing one at run time
            /// (the caller matches once — [`with_bv_kind!`](crate::with_bv_kind) — and calls
            /// generic code, so nothing is dynamic in a traversal).
            ///
            /// Intersections are written `a,b` (in either order; `kdop6` may stand for
            /// `aabb`). A run-time enum cannot name every pair without a combinatorial
            /// explosion, so it holds a fixed set — [`Intersection`] itself works for any pair
            /// in code.
            ///
            /// ```
            /// use bvhrender::bvh::volume::BvKind;
            /// assert_eq!("sphere,aabb".parse::<BvKind>(), Ok(BvKind::AabbSphere));
            /// assert_eq!(BvKind::Kdop18Sphere.name(), "kdop18,sphere");
            /// let err = "obb,hull".parse::<BvKind>().unwrap_err();
            /// assert!(err.to_string().contains("aabb,obb"));
            /// ```
            #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
            pub enum BvKind: "bounding volume" {
                $(
                    $(#[$meta])*
                    $variant = <$ty as BoundingVolume>::NAME $(, aliases [$($alias),*])?;
                )+
            }
        }
    };
}

crate::__bv_kind_table!([define_bv_kind]);

impl std::str::FromStr for BvKind {
    type Err = UnknownName;
    /// A kind's name or alias; an intersection's parts in either order, each by its name or
    /// alias.
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        fn canonical(part: &str) -> String {
            let part = part.trim();
            BvKind::from_name(part).map_or_else(|| part.to_owned(), |k| k.name().to_owned())
        }
        let found = match s.split_once(',') {
            None => Self::from_name(s.trim()),
            Some((a, b)) => {
                let (a, b) = (canonical(a), canonical(b));
                Self::from_name(&format!("{a},{b}"))
                    .or_else(|| Self::from_name(&format!("{b},{a}")))
            }
        };
        found.ok_or_else(|| Self::unknown(s))
    }
}
