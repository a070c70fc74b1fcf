//! Point distances: the exact primitive distances behind [`crate::bvh::Bvh::nearest`], and the
//! conservative lower bounds its volumes prune by.
//!
//! Every distance here is computed in f64 from the f32 inputs. The differences, dot products
//! and square roots of f64 lose a few f64 ulps (about 1e-16 relative) of the inputs'
//! magnitude, far below one f32 ulp of any distance larger than about 1e-8 of the coordinates;
//! the result is then rounded to the nearest f32. A point exactly at a vertex gets exactly 0;
//! a point on an edge or a face gets 0 or a few f64 ulps of the coordinates' magnitude.
//!
//! The lower bounds ([`aabb_lower_bound`] and the volume kinds' overrides) are the f64
//! distance to the volume minus a slack of [`LOWER_BOUND_SLACK`] of the coordinates'
//! magnitude, rounded down to an f32: never above any primitive distance computed here for a
//! point the volume encloses, so a traversal that prunes a volume only when its bound is
//! strictly above the best distance so far returns exactly what brute force returns.

use glam::{DVec3, Vec3};

use super::Aabb;

/// The relative slack (of the largest coordinate magnitude involved) that every distance lower
/// bound subtracts: about 4500 f64 ulps, far more than the f64 rounding of the exact distances.
pub const LOWER_BOUND_SLACK: f64 = 1e-12;

/// An f64 rounded to the nearest f32.
#[inline]
fn to_f32(x: f64) -> f32 {
    x as f32
}

/// An f64 rounded to an f32 that is not larger (and never below 0 for a non-negative input).
#[inline]
pub(crate) fn f64_lower(x: f64) -> f32 {
    let y = x as f32;
    if (y as f64) > x {
        y.next_down()
    } else {
        y
    }
}

/// The largest absolute coordinate of a box (0 for the empty box, whose corners are infinite
/// in the direction that never counts).
#[inline]
pub(crate) fn box_magnitude(b: &Aabb) -> f64 {
    if b.is_empty() {
        return 0.0;
    }
    b.min.abs().max(b.max.abs()).max_element() as f64
}

/// A lower bound on the distance from `d` (an f64 distance computed from coordinates of
/// magnitude up to `magnitude`), rounded down to f32 after subtracting the slack.
#[inline]
pub(crate) fn lower_bound(d: f64, magnitude: f64) -> f32 {
    if d.is_nan() {
        return 0.0;
    }
    f64_lower((d - LOWER_BOUND_SLACK * magnitude).max(0.0))
}

/// [`lower_bound`] with the slack a volume uses: twice a primitive's, so that a volume's bound
/// stays at or below the bound (or distance) of any primitive it encloses despite the f64
/// rounding of both.
#[inline]
pub(crate) fn volume_lower_bound(d: f64, magnitude: f64) -> f32 {
    lower_bound(d, 2.0 * magnitude)
}

/// The f64 distance from `p` to the closed box `b` (infinite for the empty box).
#[inline]
pub(crate) fn point_box_f64(b: &Aabb, p: DVec3) -> f64 {
    if b.is_empty() {
        return f64::INFINITY;
    }
    let (lo, hi) = (b.min.as_dvec3(), b.max.as_dvec3());
    let d = (lo - p).max(p - hi).max(DVec3::ZERO);
    d.length()
}

/// A lower bound on the distance from `p` to any point of the closed box `b`: the Euclidean
/// distance to the box, less [`LOWER_BOUND_SLACK`] of the coordinates' magnitude, rounded
/// down. `+∞` for the empty box; 0 for a point inside or on the box.
///
/// ```
/// use bvhrender::bvh::volume::Aabb;
/// use bvhrender::geometry::distance::aabb_lower_bound;
/// use glam::Vec3;
/// let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
/// assert_eq!(aabb_lower_bound(&b, Vec3::splat(0.5)), 0.0);
/// let d = aabb_lower_bound(&b, Vec3::new(4.0, 5.0, 0.5));
/// assert!(d <= 5.0 && d > 4.9999);
/// ```
pub fn aabb_lower_bound(b: &Aabb, p: Vec3) -> f32 {
    if b.is_empty() {
        return f32::INFINITY;
    }
    let magnitude = box_magnitude(b).max(p.abs().max_element() as f64);
    lower_bound(point_box_f64(b, p.as_dvec3()), magnitude)
}

/// The closest point of the triangle `a, b, c` to `p`, in f64, with its barycentric weights
/// `(wa, wb, wc)` (Ericson, *Real-Time Collision Detection*, §5.1.5): the Voronoi regions of
/// the vertices, then of the edges, then the face. Degenerate triangles (collinear or
/// coincident vertices) fall into a vertex or edge region, so the answer is the closest point
/// of the segment or point they are.
pub(crate) fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, [0.0, 1.0 - w, w]);
    }
    let denom = va + vb + vc;
    if !(denom > 0.0) || !denom.is_finite() {
        // Only reachable through rounding on a nearly degenerate triangle: fall back to the
        // closest of its three edges, which is exact for a degenerate one.
        return closest_on_edges(p, a, b, c);
    }
    let (v, w) = (vb / denom, vc / denom);
    (a + ab * v + ac * w, [1.0 - v - w, v, w])
}

/// The closest point of the three edges of `a, b, c` to `p`.
fn closest_on_edges(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let seg = |x: DVec3, y: DVec3| {
        let d = y - x;
        let len2 = d.length_squared();
        let t = if len2 > 0.0 {
            ((p - x).dot(d) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (x + d * t, t)
    };
    let (pab, tab) = seg(a, b);
    let (pbc, tbc) = seg(b, c);
    let (pca, tca) = seg(c, a);
    let candidates = [
        (pab, [1.0 - tab, tab, 0.0]),
        (pbc, [0.0, 1.0 - tbc, tbc]),
        (pca, [tca, 0.0, 1.0 - tca]),
    ];
    candidates
        .into_iter()
        .min_by(|x, y| x.0.distance_squared(p).total_cmp(&y.0.distance_squared(p)))
        .unwrap_or((a, [1.0, 0.0, 0.0]))
}

/// The distance from `p` to the triangle `v` (its closed face, edges and vertices), computed in
/// f64 by Ericson's closest-point method and rounded to the nearest f32: see the module's notes on
/// what the rounding guarantees. Exactly 0 at a vertex.
///
/// ```
/// use bvhrender::geometry::distance::point_triangle;
/// use glam::Vec3;
/// let v = [Vec3::ZERO, Vec3::X, Vec3::Y];
/// assert_eq!(point_triangle(&v, Vec3::new(0.25, 0.25, 2.0)), 2.0);
/// assert_eq!(point_triangle(&v, Vec3::new(-3.0, 0.0, 4.0)), 5.0);
/// assert_eq!(point_triangle(&v, Vec3::X), 0.0);
/// ```
pub fn point_triangle(v: &[Vec3; 3], p: Vec3) -> f32 {
    let p = p.as_dvec3();
    let [a, b, c] = v.map(|x| x.as_dvec3());
    let (q, _) = closest_on_triangle(p, a, b, c);
    to_f32(q.distance(p))
}

/// The distance from `p` to the sphere's surface, `| |p − c| − r |`, in f64 and rounded to the
/// nearest f32. A point inside is at its distance from the surface (the sphere primitive is
/// the surface a ray hits, inside or out).
///
/// ```
/// use bvhrender::geometry::distance::point_sphere;
/// use glam::Vec3;
/// assert_eq!(point_sphere(Vec3::ZERO, 1.0, Vec3::new(0.0, 3.0, 0.0)), 2.0);
/// assert_eq!(point_sphere(Vec3::ZERO, 1.0, Vec3::new(0.0, 0.25, 0.0)), 0.75);
/// assert_eq!(point_sphere(Vec3::ZERO, 1.0, Vec3::X), 0.0);
/// ```
pub fn point_sphere(center: Vec3, radius: f32, p: Vec3) -> f32 {
    to_f32((p.as_dvec3().distance(center.as_dvec3()) - radius as f64).abs())
}

/// The unit axis (in f64) and height of a cone from `base` to `apex`; `None` at zero height.
pub(crate) fn cone_axis(base: Vec3, apex: Vec3) -> Option<(DVec3, f64)> {
    let d = apex.as_dvec3() - base.as_dvec3();
    let h = d.length();
    (h > 0.0 && h.is_finite()).then(|| (d / h, h))
}

/// The distance from `p` to the lateral surface of the truncated cone from `base` (radius
/// `r0`) to `apex` (radius `r1`) — the surface the [`crate::geometry::Cone`] primitive is,
/// without end discs; its boundary circles (the rims) included. `+∞` for a cone of zero
/// height, which has no surface (its ray test never hits).
///
/// The surface is one of revolution, so the distance is the 2-D distance, in the meridian
/// half-plane through `p`, from `(s, ρ)` — `p`'s height along the axis and distance from it —
/// to the generating segment from `(0, r0)` to `(h, r1)`: for any surface point `q`,
/// `|p − q|² ≥ (s − s_q)² + (ρ − ρ_q)²`, with equality in that half-plane. In f64, rounded to
/// the nearest f32.
///
/// ```
/// use bvhrender::geometry::distance::point_cone;
/// use glam::Vec3;
/// // A unit cylinder along z from 0 to 2.
/// let (b, a) = (Vec3::ZERO, Vec3::new(0.0, 0.0, 2.0));
/// assert_eq!(point_cone(b, 1.0, a, 1.0, Vec3::new(3.0, 0.0, 1.0)), 2.0); // beside it
/// assert_eq!(point_cone(b, 1.0, a, 1.0, Vec3::new(0.0, 0.0, 1.0)), 1.0); // on the axis
/// assert_eq!(point_cone(b, 1.0, a, 1.0, Vec3::new(1.0, 0.0, 5.0)), 3.0); // past the rim
/// ```
pub fn point_cone(base: Vec3, r0: f32, apex: Vec3, r1: f32, p: Vec3) -> f32 {
    let Some((w, h)) = cone_axis(base, apex) else {
        return f32::INFINITY;
    };
    let q = p.as_dvec3() - base.as_dvec3();
    let s = q.dot(w);
    let rho = (q - w * s).length();
    let (r0, r1) = (r0.abs() as f64, r1.abs() as f64);
    // The segment (0, r0) → (h, r1) in (s, ρ) coordinates.
    let (dx, dy) = (h, r1 - r0);
    let len2 = dx * dx + dy * dy;
    let t = ((s * dx + (rho - r0) * dy) / len2).clamp(0.0, 1.0);
    let (cx, cy) = (t * dx, r0 + t * dy);
    to_f32((s - cx).hypot(rho - cy))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lower_bound_rounds_down() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let p = Vec3::new(1.0 + 1.0 / 3.0, 0.5, 0.5);
        let exact = (p.x as f64) - 1.0;
        assert!((aabb_lower_bound(&b, p) as f64) <= exact);
        assert_eq!(aabb_lower_bound(&Aabb::EMPTY, p), f32::INFINITY);
    }

    #[test]
    fn degenerate_triangles_are_their_segment_or_point() {
        let seg = [
            Vec3::ZERO,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
        ];
        assert_eq!(point_triangle(&seg, Vec3::new(1.5, 3.0, 4.0)), 5.0);
        let point = [Vec3::ONE; 3];
        assert_eq!(point_triangle(&point, Vec3::new(1.0, 4.0, 5.0)), 5.0);
    }

    #[test]
    fn pointed_cone_distance() {
        // Apex radius 0: the point beyond the apex on the axis is at the apex's distance.
        let d = point_cone(Vec3::ZERO, 1.0, Vec3::Z, 0.0, Vec3::new(0.0, 0.0, 3.0));
        assert_eq!(d, 2.0);
        assert_eq!(
            point_cone(Vec3::ZERO, 1.0, Vec3::ZERO, 1.0, Vec3::ONE),
            f32::INFINITY
        );
    }
}
