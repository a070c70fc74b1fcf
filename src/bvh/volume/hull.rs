//! The convex hull, capped at a fixed number of planes: the tightest convex volume there is,
//! less what the cap costs.

use glam::{DVec2, DVec3, Vec3};

use super::convex_hull::{edge_normals_2d, hull_2d, hull_3d, select_normals, HullShape};
use super::planes::{
    clip_half_spaces, magnitudes, push_out, sample_points, DirRay, HalfSpace, PlaneRay, Span,
};
use super::polytope::{measure_polytope, CutPolytope, Polytope};
use super::{Aabb, BoundingVolume, Interval, Kdop26};
use crate::geometry::{Primitive, Ray};

/// A convex polytope: the primitives' axis-aligned box cut by up to [`Hull::MAX_FACES`] face
/// planes of their convex hull, so at most 32 planes in all.
///
/// **Fit.** The 3-D hull of the sample points (Quickhull in f64, see the `convex` module; for
/// nodes of more than 512 distinct points, the hull of those extreme along 128 directions)
/// chooses the planes: coplanar facets are merged, then the faces are taken largest first, in
/// a first pass only those at least 15° from every face already taken (so that the cap spends
/// planes on covering all directions rather than on many small faces of one curved side), then
/// by area alone. Each plane is then pushed out to the exact support of the primitives along
/// its normal, which is what makes the volume conservative: the hull only picks directions.
/// Degenerate input falls back gracefully — coplanar points give the two sides of their plane
/// and the edges of their 2-D hull (a flat polygon, exact for a single triangle); collinear
/// points give the 26-DOP's diagonals; coincident points give the box.
///
/// **Union.** No closed form: the hull of both polytopes' vertices (computed in f64), with
/// planes pushed out to those vertices (see `planes::DERIVED` for their error).
///
/// **Ray test.** The box's three slabs (from the ray's projections onto the axes, computed once
/// per ray), then the Cyrus–Beck clip against each face plane; every root widened as the
/// `planes` module documents.
///
/// ```
/// use bvhrender::bvh::volume::{BoundingVolume, Hull};
/// use bvhrender::geometry::{Ray, Triangle};
/// use glam::Vec3;
/// // One triangle: its hull is the triangle itself, flat, not its box.
/// let tri = [Triangle::new(Vec3::ZERO, Vec3::new(2.0, 0.0, 1.0), Vec3::new(0.0, 2.0, 1.0))];
/// let h = Hull::fit(&tri, &[0]);
/// assert!(h.volume() < 1e-5 && (h.surface_area() - 2.0 * 2.449_49).abs() < 1e-3);
/// // A ray through the box's empty half misses, one through the triangle hits.
/// let miss = Ray::new(Vec3::new(1.8, 1.8, -1.0), Vec3::Z);
/// assert!(h.ray_interval(&miss, &Hull::prepare_ray(&miss), f32::INFINITY).is_none());
/// let hit = Ray::new(Vec3::new(0.5, 0.5, -1.0), Vec3::Z);
/// assert!(h.ray_interval(&hit, &Hull::prepare_ray(&hit), f32::INFINITY).is_some());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Hull {
    /// The primitives' axis-aligned box (the hull's six axis planes).
    pub bounds: Aabb,
    /// The face planes beyond the box.
    pub faces: Vec<HalfSpace>,
}

/// A ray in f64 and its projections onto the axes, for the [`Hull`]: computed once per ray.
#[derive(Clone, Copy, Debug)]
pub struct BoxRay {
    axes: [DirRay; 3],
    ray: PlaneRay,
}

/// Spread of the first pass of the face choice, in degrees.
const SPREAD_DEG: f64 = 15.0;

impl Hull {
    /// The most face planes kept besides the box's six.
    pub const MAX_FACES: usize = 26;

    /// The hull that contains nothing.
    pub const EMPTY: Self = Self {
        bounds: Aabb::EMPTY,
        faces: Vec::new(),
    };

    /// The face normals the hull of `points` suggests (see the type's documentation).
    fn normals_of(points: &[DVec3]) -> Vec<Vec3> {
        let candidates = match hull_3d(points) {
            HullShape::Empty | HullShape::Point => Vec::new(),
            HullShape::Line => Kdop26::DIRECTIONS[3..]
                .iter()
                .flat_map(|d| [d.as_dvec3(), -d.as_dvec3()])
                .map(|d| (d, 1.0))
                .collect(),
            HullShape::Plane(n) => planar_candidates(points, n),
            HullShape::Solid(facets) => facets,
        };
        let axes = [DVec3::X, DVec3::Y, DVec3::Z];
        let excluded: Vec<DVec3> = axes.iter().flat_map(|&a| [a, -a]).collect();
        select_normals(&candidates, Self::MAX_FACES, SPREAD_DEG, &excluded)
    }

    /// The hull fitted to `prims[i]`, `i ∈ indices`, with face planes chosen by `points`.
    fn fit_to<P: Primitive>(prims: &[P], indices: &[u32], points: &[DVec3]) -> Self {
        let normals = Self::normals_of(points);
        let mags = magnitudes(prims, indices);
        Self {
            bounds: indices
                .iter()
                .fold(Aabb::EMPTY, |b, &i| b.union(prims[i as usize].bounds())),
            faces: push_out(prims, indices, &mags, &normals),
        }
    }
}

impl CutPolytope for Hull {
    /// The box.
    fn base(&self) -> Option<Polytope> {
        let b = self.bounds;
        Polytope::parallelepiped(std::array::from_fn(|i| {
            (DVec3::AXES[i], b.min[i] as f64, b.max[i] as f64)
        }))
    }

    fn cuts(&self) -> &[HalfSpace] {
        &self.faces
    }

    fn holds_nothing(&self) -> bool {
        self.bounds.is_empty()
    }
}

/// The two sides of a plane and the edges of the points' 2-D hull in it.
fn planar_candidates(points: &[DVec3], n: DVec3) -> Vec<(DVec3, f64)> {
    let (e1, e2) = n.any_orthonormal_pair();
    let flat: Vec<DVec2> = points
        .iter()
        .map(|p| DVec2::new(p.dot(e1), p.dot(e2)))
        .collect();
    let edges = edge_normals_2d(&hull_2d(&flat));
    [(n, f64::INFINITY), (-n, f64::INFINITY)]
        .into_iter()
        .chain(edges.into_iter().map(|(m, len)| (e1 * m.x + e2 * m.y, len)))
        .collect()
}

impl BoundingVolume for Hull {
    const NAME: &'static str = "hull";
    type RayCache = BoxRay;

    fn prepare_ray(ray: &Ray) -> BoxRay {
        let ray = PlaneRay::new(ray);
        BoxRay {
            axes: Vec3::AXES.map(|a| DirRay::new(a, &ray)),
            ray,
        }
    }

    fn fit<P: Primitive>(prims: &[P], indices: &[u32]) -> Self {
        if indices.is_empty() {
            return Self::EMPTY;
        }
        let points: Vec<DVec3> = sample_points(prims, indices)
            .iter()
            .map(|p| p.as_dvec3())
            .collect();
        Self::fit_to(prims, indices, &points)
    }

    fn union(&self, other: &Self) -> Self {
        let both = self.bounds.union(other.bounds);
        let fallback = || Self {
            bounds: both,
            faces: Vec::new(),
        };
        self.union_by_vertices(other, fallback, |v, idx| {
            let points: Vec<DVec3> = v.iter().map(|x| x.p).collect();
            let mut out = Self::fit_to(v, idx, &points);
            // The vertices' box is within DERIVED of the exact one; the operands' own boxes
            // are exact, so the tighter of both is kept.
            out.bounds = out.bounds.intersection(both);
            out
        })
    }

    fn is_empty(&self) -> bool {
        self.bounds.is_empty()
    }

    fn ray_interval(&self, ray: &Ray, cache: &BoxRay, t_max: f32) -> Option<Interval> {
        let mut span = Span::new(ray.t_min, t_max);
        let b = &self.bounds;
        let in_box = (0..3).all(|i| span.slab(b.min[i], b.max[i], &cache.axes[i]));
        if !(in_box && clip_half_spaces(&mut span, &self.faces, &cache.ray)) {
            return None;
        }
        span.interval()
    }

    /// Exact (up to f64 rounding): the area of the box clipped by the faces.
    fn surface_area(&self) -> f32 {
        measure_polytope(self.is_empty(), || self.polytope(), Polytope::area)
    }

    fn volume(&self) -> f32 {
        measure_polytope(self.is_empty(), || self.polytope(), Polytope::volume)
    }

    fn contains_point(&self, p: Vec3) -> bool {
        self.bounds.contains_point(p) && self.faces.iter().all(|f| f.contains(p))
    }

    fn aabb(&self) -> Aabb {
        self.bounds
    }
}
