//! Discrete oriented polytopes (Klosowski, Held, Mitchell, Sowizral & Zikan 1998): `k/2` slabs
//! along fixed directions shared by every node, so one ray's projections serve them all.

use glam::Vec3;

use super::planes::{magnitudes, support_range, DirRay, PlaneRay, Span};
use super::polytope::{measure_polytope, Polytope};
use super::{Aabb, BoundingVolume, Interval};
use crate::geometry::{Primitive, Ray};

const AXES: [Vec3; 3] = [Vec3::X, Vec3::Y, Vec3::Z];
const CORNERS: [Vec3; 4] = [
    Vec3::new(1.0, 1.0, 1.0),
    Vec3::new(1.0, 1.0, -1.0),
    Vec3::new(1.0, -1.0, 1.0),
    Vec3::new(-1.0, 1.0, 1.0),
];
const EDGES: [Vec3; 6] = [
    Vec3::new(1.0, 1.0, 0.0),
    Vec3::new(1.0, -1.0, 0.0),
    Vec3::new(1.0, 0.0, 1.0),
    Vec3::new(1.0, 0.0, -1.0),
    Vec3::new(0.0, 1.0, 1.0),
    Vec3::new(0.0, 1.0, -1.0),
];

/// `N` directions: the axes first, then `extra` after them, then `more`.
const fn directions<const N: usize>(extra: &[Vec3], more: &[Vec3]) -> [Vec3; N] {
    let mut out = [Vec3::ZERO; N];
    let mut i = 0;
    while i < N {
        out[i] = if i < 3 {
            AXES[i]
        } else if i < 3 + extra.len() {
            extra[i - 3]
        } else {
            more[i - 3 - extra.len()]
        };
        i += 1;
    }
    out
}

const DIRS_6: [Vec3; 3] = AXES;
const DIRS_14: [Vec3; 7] = directions(&CORNERS, &[]);
const DIRS_18: [Vec3; 9] = directions(&EDGES, &[]);
const DIRS_26: [Vec3; 13] = directions(&CORNERS, &EDGES);

/// The most directions of any k-DOP here (the 26-DOP's 13).
const MAX_DIRECTIONS: usize = 13;

/// A k-DOP: for each of its `K/2` fixed directions `nᵢ` the slab `lo ≤ nᵢ·x ≤ hi`, stored as
/// `bounds = [lo₀, hi₀, lo₁, hi₁, …]`.
///
/// The direction sets of Klosowski et al.: every set starts with the three axes, so the first
/// three slabs are exactly the primitives' axis-aligned box (as [`Aabb`] fits it); after them
/// come the 4 corner diagonals `(±1, ±1, 1)` ([`Kdop14`]), the 6 edge
/// diagonals `(1, ±1, 0)…` ([`Kdop18`]), or both ([`Kdop26`]). The directions are small
/// integer vectors, not unit ones: their products with f32 coordinates are exact in f64, and
/// a bound is simply in units of the direction's length.
///
/// Every node shares the directions, so `RayCache` holds each one's `n·o` and `1/(n·d)` for
/// the ray ([`KdopRay`]) and a node test is two subtractions and two multiplications per slab.
/// The fit is the primitives' support along each direction; the union is exact (the bound-wise
/// min and max), and so a node's k-DOP is exactly what a refit would give.
///
/// ```
/// use bvhrender::bvh::volume::{BoundingVolume, Kdop14, Kdop26};
/// use bvhrender::geometry::Ray;
/// use glam::Vec3;
/// // A regular tetrahedron: the corner diagonals cut away most of its box.
/// let tet = [Vec3::new(1.0, 1.0, 1.0), Vec3::new(1.0, -1.0, -1.0), Vec3::new(-1.0, 1.0, -1.0), Vec3::new(-1.0, -1.0, 1.0)];
/// let k = Kdop14::fit_points(&tet);
/// assert!((k.volume() - 8.0 / 3.0).abs() < 1e-4); // the tetrahedron itself; its box holds 8
/// // A ray through an empty corner of the box (where x + y − z > 1) misses.
/// let ray = Ray::new(Vec3::new(-4.2, 5.8, -0.8), Vec3::new(1.0, -1.0, 0.0));
/// let cache = Kdop14::prepare_ray(&ray);
/// assert!(k.ray_interval(&ray, &cache, f32::INFINITY).is_none());
/// assert!(k.aabb().slab_interval(&ray, f32::INFINITY).is_some());
/// assert!(Kdop26::fit_points(&tet).surface_area() <= k.surface_area() + 1e-4);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kdop<const K: usize> {
    /// `[lo₀, hi₀, lo₁, hi₁, …]` along [`Kdop::DIRECTIONS`].
    pub bounds: [f32; K],
}

/// The 14-DOP: axes and corner diagonals.
pub type Kdop14 = Kdop<14>;
/// The 18-DOP: axes and edge diagonals.
pub type Kdop18 = Kdop<18>;
/// The 26-DOP: axes, corner and edge diagonals.
pub type Kdop26 = Kdop<26>;

/// A ray's projections onto every direction of a k-DOP, computed once per ray.
#[derive(Clone, Copy, Debug)]
pub struct KdopRay {
    dirs: [DirRay; MAX_DIRECTIONS],
}

impl<const K: usize> Kdop<K> {
    /// The `K/2` directions (not normalised).
    pub const DIRECTIONS: &'static [Vec3] = match K {
        6 => &DIRS_6,
        14 => &DIRS_14,
        18 => &DIRS_18,
        26 => &DIRS_26,
        _ => panic!("a k-DOP has k = 6, 14, 18 or 26"),
    };

    /// The k-DOP that contains nothing.
    pub const EMPTY: Self = Self {
        bounds: {
            let mut b = [f32::INFINITY; K];
            let mut i = 1;
            while i < K {
                b[i] = f32::NEG_INFINITY;
                i += 2;
            }
            b
        },
    };

    /// `[lo, hi]` of slab `i`.
    #[inline]
    pub fn slab(&self, i: usize) -> (f32, f32) {
        (self.bounds[2 * i], self.bounds[2 * i + 1])
    }

    /// The first three slabs: the axis-aligned box.
    #[inline]
    pub fn axis_box(&self) -> Aabb {
        let b = &self.bounds;
        Aabb::new(Vec3::new(b[0], b[2], b[4]), Vec3::new(b[1], b[3], b[5]))
    }

    /// The k-DOP as a polytope: its box clipped by the diagonal slabs. `None` when unbounded.
    fn polytope(&self) -> Option<Polytope> {
        let b = self.axis_box();
        let mut p = Polytope::parallelepiped(std::array::from_fn(|i| {
            (AXES[i].as_dvec3(), b.min[i] as f64, b.max[i] as f64)
        }))?;
        for (i, n) in Self::DIRECTIONS.iter().enumerate().skip(3) {
            let (lo, hi) = self.slab(i);
            if !(lo.is_finite() && hi.is_finite()) {
                return None;
            }
            p.clip(n.as_dvec3(), hi as f64);
            p.clip(-n.as_dvec3(), -lo as f64);
        }
        Some(p)
    }
}

impl<const K: usize> BoundingVolume for Kdop<K> {
    const NAME: &'static str = match K {
        6 => "kdop6",
        14 => "kdop14",
        18 => "kdop18",
        26 => "kdop26",
        _ => panic!("a k-DOP has k = 6, 14, 18 or 26"),
    };
    type RayCache = KdopRay;

    fn prepare_ray(ray: &Ray) -> KdopRay {
        let ray = PlaneRay::new(ray);
        let mut dirs = [DirRay::default(); MAX_DIRECTIONS];
        for (d, &n) in dirs.iter_mut().zip(Self::DIRECTIONS) {
            *d = DirRay::new(n, &ray);
        }
        KdopRay { dirs }
    }

    /// The axes from the primitives' boxes (exact), the diagonals from their supports.
    fn fit<P: Primitive>(prims: &[P], indices: &[u32]) -> Self {
        let mut out = Self::EMPTY;
        let b = indices
            .iter()
            .fold(Aabb::EMPTY, |b, &i| b.union(prims[i as usize].bounds()));
        for axis in 0..3 {
            out.bounds[2 * axis] = b.min[axis];
            out.bounds[2 * axis + 1] = b.max[axis];
        }
        let mags = magnitudes(prims, indices);
        for (i, &n) in Self::DIRECTIONS.iter().enumerate().skip(3) {
            (out.bounds[2 * i], out.bounds[2 * i + 1]) = support_range(prims, indices, &mags, n);
        }
        out
    }

    /// Exact: the bound-wise min of the lows and max of the highs.
    fn union(&self, other: &Self) -> Self {
        Self {
            bounds: std::array::from_fn(|i| {
                if i % 2 == 0 {
                    self.bounds[i].min(other.bounds[i])
                } else {
                    self.bounds[i].max(other.bounds[i])
                }
            }),
        }
    }

    fn is_empty(&self) -> bool {
        !(0..K / 2).all(|i| self.bounds[2 * i] <= self.bounds[2 * i + 1])
    }

    /// Kay–Kajiya: each slab from the cached projections, each root widened as the `planes`
    /// module documents; out as soon as the span is empty. The axis slabs are clipped like the
    /// others rather than by [`Aabb::slab_interval`], for the origin-magnitude term.
    fn ray_interval(&self, ray: &Ray, cache: &KdopRay, t_max: f32) -> Option<Interval> {
        let mut span = Span::new(ray.t_min, t_max);
        for i in 0..K / 2 {
            let (lo, hi) = self.slab(i);
            if !span.slab(lo, hi, &cache.dirs[i]) {
                return None;
            }
        }
        span.interval()
    }

    /// Exact (up to f64 rounding): the area of the box clipped by the diagonal slabs.
    fn surface_area(&self) -> f32 {
        measure_polytope(self.is_empty(), || self.polytope(), Polytope::area)
    }

    fn volume(&self) -> f32 {
        measure_polytope(self.is_empty(), || self.polytope(), Polytope::volume)
    }

    fn contains_point(&self, p: Vec3) -> bool {
        let q = p.as_dvec3();
        Self::DIRECTIONS.iter().enumerate().all(|(i, n)| {
            let (lo, hi) = self.slab(i);
            let x = n.as_dvec3().dot(q);
            lo as f64 <= x && x <= hi as f64
        })
    }

    fn aabb(&self) -> Aabb {
        if self.is_empty() {
            return Aabb::EMPTY;
        }
        // An infinite bound (an overflowed support) is an unbounded box on that side: still
        // conservative.
        self.axis_box()
    }

    fn overlaps_box(&self, region: &Aabb) -> bool {
        crate::bvh::query::bounds::kdop_overlaps(self, region)
    }

    fn distance_lower_bound(&self, p: Vec3) -> f32 {
        crate::bvh::query::bounds::kdop_distance(self, p)
    }
}
