//! An f64 reference for hit distances: the precision report's yardstick. Tracing rays
//! through a tree to measure them is one floor up, in `bvh::precision`.

use super::{Ray, Shape};

/// The distance at which `ray` meets the surface of `shape`, computed in f64 from the same
/// f32 inputs, choosing the root nearest `near_t` (the f32 hit being checked). For triangles
/// this is the supporting plane's distance, so a hit the f32 test found on an edge still has a
/// reference; `None` only when the f64 computation has no root (a ray parallel to the plane).
///
/// Spheres from the quadratic `a·t² + 2b·t + c` of `|o + t·d − c|² = r²`; cones from the
/// quadratic of their lateral surface in the base's frame (as [`super::Cone::intersect_f64`]
/// sets it up), with no height test: the root nearest the f32 hit is the one it found.
/// Both in f64, against which the f32 tests (`sphere_roots`, `cone_root`) and their f64
/// predecessors are measured (`tests/precision.rs`).
///
/// ```
/// use bvhrender::geometry::{reference::reference_distance, Ray, Shape, SpherePrim};
/// use glam::Vec3;
/// let s = Shape::Sphere(SpherePrim::new(Vec3::new(0.0, 0.0, 3.0), 1.0));
/// assert_eq!(reference_distance(&s, &Ray::new(Vec3::ZERO, Vec3::Z), 2.0), Some(2.0));
/// ```
pub fn reference_distance(shape: &Shape, ray: &Ray, near_t: f32) -> Option<f64> {
    let (o, d) = (ray.origin.as_dvec3(), ray.dir.as_dvec3());
    let nearest = |roots: [f64; 2]| {
        let t = near_t as f64;
        roots
            .into_iter()
            .filter(|r| r.is_finite())
            .min_by(|a, b| (a - t).abs().total_cmp(&(b - t).abs()))
    };
    match shape {
        Shape::Triangle(tri) => {
            let [a, b, c] = tri.v.map(|p| p.as_dvec3());
            let n = (b - a).cross(c - a);
            let t = n.dot(a - o) / n.dot(d);
            t.is_finite().then_some(t)
        }
        Shape::Sphere(s) => {
            let f = o - s.center.as_dvec3();
            let (a, b, c) = (
                d.length_squared(),
                f.dot(d),
                f.length_squared() - (s.radius as f64).powi(2),
            );
            quadratic(a, b, c).and_then(nearest)
        }
        Shape::Cone(c) => {
            let e = c.apex.as_dvec3() - c.base.as_dvec3();
            let h = e.length();
            if !(h > 0.0 && h.is_finite()) {
                return None;
            }
            let w = e / h;
            let (r0, k) = (
                c.base_radius as f64,
                (c.apex_radius as f64 - c.base_radius as f64) / h,
            );
            let f = o - c.base.as_dvec3();
            let (fs, ds) = (f.dot(w), d.dot(w));
            let (fp, dp) = (f - w * fs, d - w * ds);
            let rf = r0 + k * fs;
            let a = dp.length_squared() - k * k * ds * ds;
            let b = fp.dot(dp) - k * rf * ds;
            let c = fp.length_squared() - rf * rf;
            quadratic(a, b, c).and_then(nearest)
        }
    }
}

/// Roots of `a·t² + 2b·t + c = 0`.
fn quadratic(a: f64, b: f64, c: f64) -> Option<[f64; 2]> {
    let disc = b * b - a * c;
    if !(disc >= 0.0) {
        return None;
    }
    let q = -b - disc.sqrt().copysign(b);
    Some([c / q, q / a])
}

/// How far f32 hit distances are from the f64 reference over a set of hits.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PrecisionStats {
    /// Hits that had a reference.
    pub hits: usize,
    /// Largest `|t32 − t64| / t64`.
    pub max_relative: f64,
    /// Mean `|t32 − t64| / t64`.
    pub mean_relative: f64,
}

/// Compares each `(ray, t32, primitive)` against [`reference_distance`].
pub fn precision(
    shapes: &[Shape],
    hits: impl IntoIterator<Item = (Ray, f32, u32)>,
) -> PrecisionStats {
    let mut stats = PrecisionStats::default();
    let mut sum = 0.0;
    for (ray, t, prim) in hits {
        let Some(reference) = reference_distance(&shapes[prim as usize], &ray, t) else {
            continue;
        };
        let err = if reference == 0.0 {
            (t as f64).abs()
        } else {
            ((t as f64 - reference) / reference).abs()
        };
        stats.hits += 1;
        stats.max_relative = stats.max_relative.max(err);
        sum += err;
    }
    stats.mean_relative = if stats.hits > 0 {
        sum / stats.hits as f64
    } else {
        0.0
    };
    stats
}
