//! The prism (Barequet, Chazelle, Guibas, Mitchell & Tal 1996, "BOXTREE"): a convex polygon in
//! the plane the primitives spread in, extruded along its normal.

use glam::{DVec2, DVec3, Vec3};

use super::convex_hull::{edge_normals_2d, hull_2d, select_normals};
use super::planes::{
    clip_half_spaces, magnitudes, push_out, sample_points, HalfSpace, PlaneRay, Span, EVERYTHING,
};
use super::polytope::{measure_polytope, CutPolytope, Polytope};
use super::{Aabb, BoundingVolume, Interval, Obb};
use crate::bvh::pca::principal_axes;
use crate::geometry::{Primitive, Ray};

/// A prism: an oriented box whose third axis is the extrusion direction (the normal of the
/// plane the sample points spread in: their smallest-variance principal axis), cut by up to
/// [`Prism::MAX_SIDES`] side planes parallel to it.
///
/// **Fit.** The sample points are projected onto the box's first two axes; the edges of their
/// 2-D convex hull give the side normals (at most `MAX_SIDES`, chosen like the [`Hull`]'s
/// faces: longest first, spread by 15° in a first pass), and each side is pushed out to the
/// primitives' exact support along its normal, as are the box's slabs — so the cross-section
/// is the polygon, clipped by the box's rectangle, and the volume is conservative whatever
/// the sample points missed. With fewer than three distinct projected points there are no
/// sides and the prism is its box.
///
/// **Union.** Refits the vertices of both (f64 polytopes; see [`Hull`]).
///
/// **Ray test.** The extrusion slab and the rectangle's two slabs, then one half-space per
/// side: the lecture's "2-D polygon slabs + 1-D slab".
///
/// [`Hull`]: super::Hull
///
/// ```
/// use bvhrender::bvh::volume::{BoundingVolume, Prism};
/// use bvhrender::geometry::Ray;
/// use glam::Vec3;
/// // A flat hexagon-ish disc in the plane z = x (a tilted coin), thickness 0.1.
/// let pts: Vec<Vec3> = (0..12)
///     .flat_map(|i| {
///         let a = i as f32 * std::f32::consts::PI / 6.0;
///         let (x, y) = (a.cos(), a.sin());
///         [Vec3::new(x, y, x), Vec3::new(x - 0.07, y, x + 0.07)]
///     })
///     .collect();
/// let p = Prism::fit_points(&pts);
/// assert!(!p.sides.is_empty());
/// assert!(p.volume() < 0.5); // the polygon (~3.1) times ~0.1, where the box holds ~0.4
/// let through = Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z);
/// assert!(p.ray_interval(&through, &Prism::prepare_ray(&through), f32::INFINITY).is_some());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Prism {
    /// The box: `axes[2]` is the extrusion direction, its slab the prism's caps.
    pub frame: Obb,
    /// The side planes (normals perpendicular to `frame.axes[2]`, up to rounding).
    pub sides: Vec<HalfSpace>,
}

/// Spread of the first pass of the side choice, in degrees.
const SPREAD_DEG: f64 = 15.0;

impl Prism {
    /// The most side planes kept besides the box's four.
    pub const MAX_SIDES: usize = 12;

    /// The prism that contains nothing.
    pub const EMPTY: Self = Self {
        frame: Obb::EMPTY,
        sides: Vec::new(),
    };

    /// The side normals the 2-D hull of the points, projected onto `u, v`, suggests.
    fn side_normals(points: &[Vec3], u: Vec3, v: Vec3) -> Vec<Vec3> {
        let (u, v) = (u.as_dvec3(), v.as_dvec3());
        let flat: Vec<DVec2> = points
            .iter()
            .map(|p| DVec2::new(p.as_dvec3().dot(u), p.as_dvec3().dot(v)))
            .collect();
        let candidates: Vec<(DVec3, f64)> = edge_normals_2d(&hull_2d(&flat))
            .into_iter()
            .map(|(n, len)| (u * n.x + v * n.y, len))
            .collect();
        select_normals(&candidates, Self::MAX_SIDES, SPREAD_DEG, &[u, -u, v, -v])
    }
}

impl CutPolytope for Prism {
    /// The oriented box.
    fn base(&self) -> Option<Polytope> {
        self.frame.polytope()
    }

    fn cuts(&self) -> &[HalfSpace] {
        &self.sides
    }

    fn holds_nothing(&self) -> bool {
        self.frame.is_empty()
    }
}

impl BoundingVolume for Prism {
    const NAME: &'static str = "prism";
    type RayCache = PlaneRay;

    fn prepare_ray(ray: &Ray) -> PlaneRay {
        PlaneRay::new(ray)
    }

    fn fit<P: Primitive>(prims: &[P], indices: &[u32]) -> Self {
        if indices.is_empty() {
            return Self::EMPTY;
        }
        let points = sample_points(prims, indices);
        let axes = principal_axes(&points).map_or([Vec3::X, Vec3::Y, Vec3::Z], |p| p.axes);
        let normals = Self::side_normals(&points, axes[0], axes[1]);
        Self {
            frame: Obb::fit_with_axes(prims, indices, axes),
            sides: push_out(prims, indices, &magnitudes(prims, indices), &normals),
        }
    }

    fn union(&self, other: &Self) -> Self {
        let fallback = || Self {
            frame: self.frame.union(&other.frame),
            sides: Vec::new(),
        };
        self.union_by_vertices(other, fallback, Self::fit)
    }

    fn is_empty(&self) -> bool {
        self.frame.is_empty()
    }

    fn ray_interval(&self, ray: &Ray, cache: &PlaneRay, t_max: f32) -> Option<Interval> {
        let mut span = Span::new(ray.t_min, t_max);
        if !(self.frame.clip(&mut span, cache) && clip_half_spaces(&mut span, &self.sides, cache)) {
            return None;
        }
        span.interval()
    }

    /// Exact (up to f64 rounding): the area of the box clipped by the sides.
    fn surface_area(&self) -> f32 {
        measure_polytope(self.is_empty(), || self.polytope(), Polytope::area)
    }

    fn volume(&self) -> f32 {
        measure_polytope(self.is_empty(), || self.polytope(), Polytope::volume)
    }

    fn contains_point(&self, p: Vec3) -> bool {
        self.frame.contains_point(p) && self.sides.iter().all(|s| s.contains(p))
    }

    /// The box of the polytope's vertices, rounded outward.
    fn aabb(&self) -> Aabb {
        if self.is_empty() {
            return Aabb::EMPTY;
        }
        self.polytope().map_or(EVERYTHING, |p| p.bounding_box())
    }
}
