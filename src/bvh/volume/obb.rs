//! The oriented bounding box (Gottschalk, Lin & Manocha 1996, "OBBTree"): a box turned to
//! the principal axes of what it holds.

use glam::{DVec3, Vec3};

use super::planes::{
    magnitudes, sample_points, support_range, DirRay, PlaneRay, Span, Vertex, EVERYTHING,
};
use super::polytope::{DSlab, Polytope};
use super::{Aabb, BoundingVolume, Interval};
use crate::bvh::pca::principal_axes;
use crate::geometry::{Primitive, Ray};

/// An oriented box: the points `x` with `lo[i] ≤ axes[i]·x ≤ hi[i]` for the three axes.
///
/// The axes are the principal axes of the primitives' sample points (PCA, as Gottschalk et al.
/// do with the hull's points); the extents are the primitives' exact supports along them, so a
/// sphere or cone is enclosed as tightly as a triangle. The region is defined by the axes *as
/// stored* (f32 unit vectors, orthogonal to ~1e-7), so the fit, the ray test and
/// [`contains_point`](BoundingVolume::contains_point) agree exactly on what is inside. An empty
/// box has `lo = +∞`, `hi = −∞`.
///
/// ```
/// use bvhrender::bvh::volume::{BoundingVolume, Obb};
/// use bvhrender::geometry::Ray;
/// use glam::Vec3;
/// // A thin rod along the diagonal: its box is thin too, unlike its axis-aligned box.
/// let rod: Vec<Vec3> = (0..=10).map(|i| Vec3::splat(i as f32)).collect();
/// let obb = Obb::fit_points(&rod);
/// assert!(obb.volume() < 1e-3 && obb.contains_point(Vec3::splat(5.0)));
/// let along = Ray::new(Vec3::splat(-1.0), Vec3::ONE);
/// let iv = obb.ray_interval(&along, &Obb::prepare_ray(&along), f32::INFINITY).unwrap();
/// assert!(iv.near <= 1.0 && iv.far >= 11.0);
/// let beside = Ray::new(Vec3::new(10.0, 0.0, 0.0), Vec3::Y);
/// assert!(obb.ray_interval(&beside, &Obb::prepare_ray(&beside), f32::INFINITY).is_none());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obb {
    /// The box's axes (unit, right-handed).
    pub axes: [Vec3; 3],
    /// The smallest `axes[i]·x` of the box.
    pub lo: [f32; 3],
    /// The largest `axes[i]·x` of the box.
    pub hi: [f32; 3],
}

impl Obb {
    /// The box that contains nothing.
    pub const EMPTY: Self = Self {
        axes: [Vec3::X, Vec3::Y, Vec3::Z],
        lo: [f32::INFINITY; 3],
        hi: [f32::NEG_INFINITY; 3],
    };

    /// The box with the given axes enclosing `prims[i]`, `i ∈ indices`.
    pub fn fit_with_axes<P: Primitive>(prims: &[P], indices: &[u32], axes: [Vec3; 3]) -> Self {
        let mags = magnitudes(prims, indices);
        let ranges = axes.map(|a| support_range(prims, indices, &mags, a));
        Self {
            axes,
            lo: ranges.map(|r| r.0),
            hi: ranges.map(|r| r.1),
        }
    }

    /// The principal axes of the primitives' sample points (the world axes when they have none).
    pub(crate) fn pca_axes<P: Primitive>(prims: &[P], indices: &[u32]) -> [Vec3; 3] {
        principal_axes(&sample_points(prims, indices))
            .map_or([Vec3::X, Vec3::Y, Vec3::Z], |p| p.axes)
    }

    /// The side lengths along each axis (zero for the empty box).
    pub fn extents(&self) -> [f32; 3] {
        std::array::from_fn(|i| ((self.hi[i] - self.lo[i]) / self.axes[i].length()).max(0.0))
    }

    /// The three slabs in f64.
    pub(crate) fn dslabs(&self) -> [DSlab; 3] {
        std::array::from_fn(|i| {
            (
                self.axes[i].as_dvec3(),
                self.lo[i] as f64,
                self.hi[i] as f64,
            )
        })
    }

    /// The box as a polytope; `None` when empty or unbounded.
    pub(crate) fn polytope(&self) -> Option<Polytope> {
        Polytope::parallelepiped(self.dslabs())
    }

    /// Clips `span` by the three slabs; false when nothing is left.
    #[inline]
    pub(crate) fn clip(&self, span: &mut Span, ray: &PlaneRay) -> bool {
        (0..3).all(|i| span.slab(self.lo[i], self.hi[i], &DirRay::new(self.axes[i], ray)))
    }

    /// True when `p` is inside, in f64 (exact up to f64 rounding, far inside the fit's outward
    /// rounding, so every point a fit enclosed passes).
    pub(crate) fn holds(&self, p: DVec3) -> bool {
        (0..3).all(|i| {
            let x = self.axes[i].as_dvec3().dot(p);
            self.lo[i] as f64 <= x && x <= self.hi[i] as f64
        })
    }
}

impl BoundingVolume for Obb {
    const NAME: &'static str = "obb";
    type RayCache = PlaneRay;

    fn prepare_ray(ray: &Ray) -> PlaneRay {
        PlaneRay::new(ray)
    }

    fn fit<P: Primitive>(prims: &[P], indices: &[u32]) -> Self {
        if indices.is_empty() {
            return Self::EMPTY;
        }
        Self::fit_with_axes(prims, indices, Self::pca_axes(prims, indices))
    }

    /// No closed form: the box of the sixteen corners, along whichever of both boxes' axes and
    /// the corners' principal axes gives the smallest surface area (Gottschalk's merge uses
    /// the corners' PCA alone, which is poor for cube-like boxes).
    fn union(&self, other: &Self) -> Self {
        if self.is_empty() {
            return *other;
        }
        if other.is_empty() {
            return *self;
        }
        let (Some(a), Some(b)) = (self.polytope(), other.polytope()) else {
            return Self {
                axes: self.axes,
                lo: [f32::NEG_INFINITY; 3],
                hi: [f32::INFINITY; 3],
            };
        };
        let (v, idx) = Vertex::of_polytopes(&[&a, &b]);
        [self.axes, other.axes, Self::pca_axes(&v, &idx)]
            .into_iter()
            .map(|axes| Self::fit_with_axes(&v, &idx, axes))
            .min_by(|x, y| x.surface_area().total_cmp(&y.surface_area()))
            .unwrap_or(Self::EMPTY)
    }

    fn is_empty(&self) -> bool {
        !(0..3).all(|i| self.lo[i] <= self.hi[i])
    }

    /// Three slabs in the box's frame, each clipped conservatively (see `planes`).
    fn ray_interval(&self, ray: &Ray, cache: &PlaneRay, t_max: f32) -> Option<Interval> {
        let mut span = Span::new(ray.t_min, t_max);
        if !self.clip(&mut span, cache) {
            return None;
        }
        span.interval()
    }

    /// `2(ab + bc + ca)` of the side lengths: exact for orthonormal axes, which the stored f32
    /// axes are to ~1e-7 relative.
    fn surface_area(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let [a, b, c] = self.extents().map(f64::from);
        (2.0 * (a * b + b * c + c * a)) as f32
    }

    fn volume(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        self.extents().iter().product()
    }

    fn contains_point(&self, p: Vec3) -> bool {
        self.holds(p.as_dvec3())
    }

    /// The box of the eight corners (three-plane intersections in f64), rounded outward.
    fn aabb(&self) -> Aabb {
        if self.is_empty() {
            return Aabb::EMPTY;
        }
        self.polytope().map_or(EVERYTHING, |p| p.bounding_box())
    }

    /// Its three slabs and its reach along the world axes (cheaper than [`Obb::aabb`]).
    fn overlaps_box(&self, region: &Aabb) -> bool {
        crate::bvh::query::bounds::obb_overlaps(self, region)
    }

    fn distance_lower_bound(&self, p: Vec3) -> f32 {
        crate::bvh::query::bounds::obb_distance(self, p)
    }
}
