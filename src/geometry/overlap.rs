//! Box overlap: the exact primitive tests behind [`crate::bvh::Bvh::overlapping`], and the
//! conservative volume tests its traversal prunes by.
//!
//! Every test takes a **closed** box: a primitive that only touches it — at a point, along an
//! edge, on a face — overlaps it. Every test is evaluated in f64 from the f32 inputs and
//! reports an overlap whenever the primitive comes within [`TOUCH_SLACK`] of the coordinates'
//! magnitude of the box: exact up to that sliver, biased towards reporting a touch (rounding
//! can never turn a touch into a miss). The volume tests use four times the primitives' slack
//! (relative to a magnitude at least as large, since a volume encloses its primitives), so a
//! volume never rejects a box that one of its primitives' tests accepts.

use glam::{DVec3, Vec3};

use super::distance::{box_magnitude, closest_on_triangle, cone_axis};
use super::Aabb;

/// The relative slack (of the largest coordinate magnitude involved) within which a primitive
/// counts as touching a box: about 4500 f64 ulps, far more than the tests' f64 rounding and
/// far less than one f32 ulp.
pub const TOUCH_SLACK: f64 = 1e-12;

/// The slack the volume tests use: a multiple of the primitives' so that they stay
/// conservative with respect to them.
pub(crate) const VOLUME_SLACK: f64 = 4.0 * TOUCH_SLACK;

/// A box in f64: centre and half extents.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DBox {
    pub center: DVec3,
    pub half: DVec3,
}

impl DBox {
    /// The closed box `b` (which must not be empty).
    #[inline]
    pub fn new(b: &Aabb) -> Self {
        let (lo, hi) = (b.min.as_dvec3(), b.max.as_dvec3());
        Self {
            center: (lo + hi) * 0.5,
            half: (hi - lo) * 0.5,
        }
    }

    /// The box's extent along `n` (not normalised): its centre's projection ± this.
    #[inline]
    pub fn radius_along(&self, n: DVec3) -> f64 {
        self.half.dot(n.abs())
    }

    /// The corner farthest along `d`.
    #[inline]
    fn support(&self, d: DVec3) -> DVec3 {
        let s = DVec3::new(
            if d.x >= 0.0 { 1.0 } else { -1.0 },
            if d.y >= 0.0 { 1.0 } else { -1.0 },
            if d.z >= 0.0 { 1.0 } else { -1.0 },
        );
        self.center + self.half * s
    }

    /// The eight corners.
    fn corners(&self) -> [DVec3; 8] {
        std::array::from_fn(|i| {
            let s = DVec3::new(
                if i & 1 != 0 { 1.0 } else { -1.0 },
                if i & 2 != 0 { 1.0 } else { -1.0 },
                if i & 4 != 0 { 1.0 } else { -1.0 },
            );
            self.center + self.half * s
        })
    }
}

/// True when the query box is usable: finite corners with `min ≤ max` on every axis (a point
/// or a flat box is fine). Queries with any other box find nothing.
#[inline]
pub fn valid_region(region: &Aabb) -> bool {
    region.is_finite() && region.min.cmple(region.max).all()
}

/// True when the closed boxes `a` and `b` meet, up to `slack` of their largest coordinate.
#[inline]
pub(crate) fn boxes_meet(a: &Aabb, b: &Aabb, slack: f64) -> bool {
    if a.is_empty() || b.is_empty() {
        return false;
    }
    let s = slack * box_magnitude(a).max(box_magnitude(b));
    (0..3).all(|k| a.min[k] as f64 <= b.max[k] as f64 + s && b.min[k] as f64 <= a.max[k] as f64 + s)
}

/// True when the closed boxes `a` and `b` meet (touching counts), up to [`TOUCH_SLACK`].
///
/// ```
/// use bvhrender::bvh::volume::Aabb;
/// use bvhrender::geometry::overlap::box_box;
/// use glam::Vec3;
/// let a = Aabb::new(Vec3::ZERO, Vec3::ONE);
/// assert!(box_box(&a, &Aabb::new(Vec3::ONE, Vec3::splat(2.0)))); // a corner touches
/// assert!(!box_box(&a, &Aabb::new(Vec3::splat(1.001), Vec3::splat(2.0))));
/// ```
pub fn box_box(a: &Aabb, b: &Aabb) -> bool {
    boxes_meet(a, b, TOUCH_SLACK)
}

/// True when the triangle `v` (its closed face; a degenerate triangle is its segment or point)
/// meets the closed box, by the separating-axis test of Akenine-Möller (2001): the box's three
/// axes, the triangle's normal and the nine cross products of box and triangle edges. Every
/// projection is compared with the slack of the module's notes, so a triangle touching the box
/// at a point or along an edge overlaps it.
///
/// ```
/// use bvhrender::bvh::volume::Aabb;
/// use bvhrender::geometry::overlap::triangle_box;
/// use glam::Vec3;
/// let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
/// // Its box meets the unit box, but the triangle passes beside the corner (x + y + z = 3.2).
/// let beside = [Vec3::new(3.2, 0.0, 0.0), Vec3::new(0.0, 3.2, 0.0), Vec3::new(0.0, 0.0, 3.2)];
/// assert!(!triangle_box(&beside, &b));
/// // Through the corner (x + y + z = 3): touching counts.
/// let touch = [Vec3::new(3.0, 0.0, 0.0), Vec3::new(0.0, 3.0, 0.0), Vec3::new(0.0, 0.0, 3.0)];
/// assert!(triangle_box(&touch, &b));
/// ```
pub fn triangle_box(v: &[Vec3; 3], region: &Aabb) -> bool {
    if !valid_region(region) {
        return false;
    }
    let bx = DBox::new(region);
    let magnitude = box_magnitude(region).max(
        v.iter()
            .map(|p| p.abs().max_element())
            .fold(0.0f32, f32::max) as f64,
    );
    let s = TOUCH_SLACK * magnitude;
    let p = v.map(|x| x.as_dvec3() - bx.center);
    // Separated along `n` when the triangle's projection lies wholly beyond the box's.
    let separated = |n: DVec3| {
        let (a, b, c) = (n.dot(p[0]), n.dot(p[1]), n.dot(p[2]));
        let r = bx.radius_along(n) + s * (n.x.abs() + n.y.abs() + n.z.abs());
        a.min(b).min(c) > r || a.max(b).max(c) < -r
    };
    for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
        if separated(axis) {
            return false;
        }
    }
    let edges = [p[1] - p[0], p[2] - p[1], p[0] - p[2]];
    if separated(edges[0].cross(edges[1])) {
        return false;
    }
    for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
        for e in edges {
            if separated(axis.cross(e)) {
                return false;
            }
        }
    }
    true
}

/// True when the sphere's surface meets the closed box: the box's nearest point is no farther
/// than `radius` from the centre and its farthest corner no nearer (a box wholly inside the
/// ball does not meet the surface). In f64, with the module's slack.
///
/// ```
/// use bvhrender::bvh::volume::Aabb;
/// use bvhrender::geometry::overlap::sphere_box;
/// use glam::Vec3;
/// let b = Aabb::new(Vec3::new(1.0, -0.5, -0.5), Vec3::new(2.0, 0.5, 0.5));
/// assert!(sphere_box(Vec3::ZERO, 1.0, &b)); // touches the face x = 1
/// assert!(!sphere_box(Vec3::ZERO, 0.99, &b));
/// assert!(!sphere_box(Vec3::ZERO, 10.0, &b)); // the box is inside the ball
/// ```
pub fn sphere_box(center: Vec3, radius: f32, region: &Aabb) -> bool {
    if !valid_region(region) {
        return false;
    }
    let c = center.as_dvec3();
    let r = radius.abs() as f64;
    let magnitude = box_magnitude(region).max(center.abs().max_element() as f64 + r);
    let s = TOUCH_SLACK * magnitude;
    let (lo, hi) = (region.min.as_dvec3(), region.max.as_dvec3());
    let near = (lo - c).max(c - hi).max(DVec3::ZERO).length();
    let far = (c - lo).abs().max((hi - c).abs()).length();
    near <= r + s && far >= r - s
}

/// The solid frustum of a cone, for the support-function test.
struct Frustum {
    base: DVec3,
    apex: DVec3,
    axis: DVec3,
    r0: f64,
    r1: f64,
}

impl Frustum {
    /// The point farthest along `d`: the farther of both end discs' own farthest points.
    fn support(&self, d: DVec3) -> DVec3 {
        let across = d - self.axis * d.dot(self.axis);
        let len = across.length();
        let out = if len > 0.0 { across / len } else { DVec3::ZERO };
        let (p, q) = (self.base + out * self.r0, self.apex + out * self.r1);
        if p.dot(d) >= q.dot(d) {
            p
        } else {
            q
        }
    }

    /// `|x⊥| − r(s)`: negative inside the infinite cone, zero on its surface.
    fn radial(&self, x: DVec3, height: f64) -> f64 {
        let q = x - self.base;
        let s = q.dot(self.axis);
        let k = (self.r1 - self.r0) / height;
        (q - self.axis * s).length() - (self.r0 + k * s)
    }
}

/// True when the lateral surface of the truncated cone from `base` (radius `r0`) to `apex`
/// (radius `r1`) — the [`crate::geometry::Cone`] primitive, without end discs — meets the
/// closed box. Never for a cone of zero height (it has no surface).
///
/// Exact in real arithmetic, by convexity: with `B'` the box cut to the cone's height range and
/// `f(x) = |x⊥| − r(s)` (convex: a norm less a linear function), the surface `f = 0` meets the
/// connected `B'` iff `min f ≤ 0 ≤ max f` there. The maximum of a convex function on a
/// polytope is at a vertex — a box corner within the height range or a box edge crossing an
/// end plane, all enumerated. The minimum is `≤ 0` iff the box meets the solid frustum, which
/// a GJK distance iteration (Gilbert, Johnson & Keerthi 1988) on the box and the frustum's
/// support function decides. In f64 with the module's slack; the GJK loop stops after 64
/// iterations and then reports an overlap (conservative: only a pathological tangency can fail
/// to converge that fast).
///
/// ```
/// use bvhrender::bvh::volume::Aabb;
/// use bvhrender::geometry::overlap::cone_box;
/// use glam::Vec3;
/// let (b, a) = (Vec3::ZERO, Vec3::new(0.0, 0.0, 2.0));
/// let inside = Aabb::new(Vec3::splat(-0.1), Vec3::splat(0.1) + Vec3::Z);
/// assert!(!cone_box(b, 1.0, a, 1.0, &inside)); // in the tube's hollow
/// let across = Aabb::new(Vec3::new(0.5, -0.1, 0.5), Vec3::new(1.5, 0.1, 0.6));
/// assert!(cone_box(b, 1.0, a, 1.0, &across));
/// let touching = Aabb::new(Vec3::new(1.0, -0.1, 0.5), Vec3::new(1.5, 0.1, 0.6));
/// assert!(cone_box(b, 1.0, a, 1.0, &touching));
/// ```
pub fn cone_box(base: Vec3, r0: f32, apex: Vec3, r1: f32, region: &Aabb) -> bool {
    if !valid_region(region) {
        return false;
    }
    let Some((axis, height)) = cone_axis(base, apex) else {
        return false;
    };
    let f = Frustum {
        base: base.as_dvec3(),
        apex: apex.as_dvec3(),
        axis,
        r0: r0.abs() as f64,
        r1: r1.abs() as f64,
    };
    let magnitude = box_magnitude(region)
        .max(base.abs().max_element().max(apex.abs().max_element()) as f64 + f.r0.max(f.r1));
    let s = TOUCH_SLACK * magnitude;
    let bx = DBox::new(region);
    // The vertices of B': corners within the height range, and edge crossings of both planes.
    let corners = bx.corners();
    let heights = corners.map(|c| (c - f.base).dot(axis));
    let mut any_vertex = false;
    let mut max_f = f64::NEG_INFINITY;
    let mut consider = |x: DVec3| {
        any_vertex = true;
        max_f = max_f.max(f.radial(x, height));
    };
    for (c, &h) in corners.iter().zip(&heights) {
        if h >= -s && h <= height + s {
            consider(*c);
        }
    }
    for i in 0..8 {
        for bit in [1, 2, 4] {
            let j = i | bit;
            if j == i {
                continue;
            }
            for plane in [0.0, height] {
                let (hi, hj) = (heights[i] - plane, heights[j] - plane);
                if (hi < 0.0 && hj > 0.0) || (hi > 0.0 && hj < 0.0) {
                    let t = hi / (hi - hj);
                    consider(corners[i] + (corners[j] - corners[i]) * t);
                }
            }
        }
    }
    if !any_vertex || max_f < -s {
        return false;
    }
    gjk_within(&bx, &f, s)
}

/// True unless GJK proves the box and the frustum more than `tol` apart.
fn gjk_within(bx: &DBox, f: &Frustum, tol: f64) -> bool {
    // The Minkowski difference box − frustum; it holds the origin iff they meet.
    let support = |d: DVec3| bx.support(d) - f.support(-d);
    let mut simplex: Vec<DVec3> = Vec::with_capacity(4);
    let mut v = support(DVec3::X);
    simplex.push(v);
    for _ in 0..64 {
        let dist2 = v.length_squared();
        if dist2 <= tol * tol {
            return true;
        }
        let w = support(-v);
        // Every point x of the difference has x·v ≥ w·v, so its distance is at least w·v/|v|.
        if w.dot(v) > tol * dist2.sqrt() {
            return false;
        }
        if dist2 - v.dot(w) <= 1e-14 * dist2 {
            // No progress: |v| is the distance up to rounding, and it exceeds `tol`.
            return false;
        }
        simplex.push(w);
        match closest_on_simplex(&mut simplex) {
            Some(next) => v = next,
            None => return true,
        }
    }
    true
}

/// The point of the simplex's hull closest to the origin, keeping in `simplex` only the
/// vertices that point needs; `None` when the origin is inside a tetrahedron.
fn closest_on_simplex(simplex: &mut Vec<DVec3>) -> Option<DVec3> {
    match simplex.len() {
        1 => Some(simplex[0]),
        2 => {
            let (a, b) = (simplex[0], simplex[1]);
            let d = b - a;
            let len2 = d.length_squared();
            let t = if len2 > 0.0 {
                (-a.dot(d) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            keep(simplex, &[1.0 - t, t]);
            Some(a + d * t)
        }
        3 => {
            let (q, w) = closest_on_triangle(DVec3::ZERO, simplex[0], simplex[1], simplex[2]);
            keep(simplex, &w);
            Some(q)
        }
        _ => {
            let [a, b, c, d] = [simplex[0], simplex[1], simplex[2], simplex[3]];
            let faces = [[a, b, c, d], [a, c, d, b], [a, d, b, c], [b, d, c, a]];
            // The origin is inside when it is on the same side of every face as the opposite
            // vertex.
            let inside = faces.iter().all(|&[p, q, r, opposite]| {
                let n = (q - p).cross(r - p);
                let o = -p.dot(n);
                let x = (opposite - p).dot(n);
                o * x >= 0.0 && x != 0.0
            });
            if inside {
                return None;
            }
            let mut best: Option<(f64, DVec3, [DVec3; 3], [f64; 3])> = None;
            for &[p, q, r, _] in &faces {
                let (pt, w) = closest_on_triangle(DVec3::ZERO, p, q, r);
                let d2 = pt.length_squared();
                if best.is_none_or(|b| d2 < b.0) {
                    best = Some((d2, pt, [p, q, r], w));
                }
            }
            let (_, pt, tri, w) = best?;
            simplex.clear();
            simplex.extend_from_slice(&tri);
            keep(simplex, &w);
            Some(pt)
        }
    }
}

/// Drops the simplex vertices whose weight is zero (keeping at least one).
fn keep(simplex: &mut Vec<DVec3>, weights: &[f64]) {
    let kept: Vec<DVec3> = simplex
        .iter()
        .zip(weights)
        .filter(|(_, &w)| w > 0.0)
        .map(|(&p, _)| p)
        .collect();
    if !kept.is_empty() {
        *simplex = kept;
    } else {
        simplex.truncate(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_touching_box_at_an_edge_overlaps() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        // Lies in the plane x = 1, the box's face.
        let t = [
            Vec3::new(1.0, 0.5, 0.5),
            Vec3::new(1.0, 3.0, 0.5),
            Vec3::new(1.0, 0.5, 3.0),
        ];
        assert!(triangle_box(&t, &b));
        let t = [
            Vec3::new(1.0 + 1e-3, 0.5, 0.5),
            Vec3::new(1.0 + 1e-3, 3.0, 0.5),
            Vec3::new(1.0 + 1e-3, 0.5, 3.0),
        ];
        assert!(!triangle_box(&t, &b));
    }

    #[test]
    fn cone_tip_inside_box_overlaps() {
        let b = Aabb::new(Vec3::splat(-0.1), Vec3::splat(0.1));
        assert!(cone_box(
            Vec3::new(0.0, 0.0, -2.0),
            1.0,
            Vec3::ZERO,
            0.0,
            &b
        ));
        assert!(!cone_box(
            Vec3::new(0.0, 0.0, -2.0),
            1.0,
            Vec3::new(0.0, 0.0, -0.5),
            0.0,
            &b
        ));
    }

    #[test]
    fn gjk_separates_far_boxes() {
        let b = Aabb::new(Vec3::new(5.0, 5.0, 5.0), Vec3::new(6.0, 6.0, 6.0));
        assert!(!cone_box(
            Vec3::ZERO,
            1.0,
            Vec3::new(0.0, 0.0, 10.0),
            1.0,
            &b
        ));
        let b = Aabb::new(Vec3::new(0.9, -0.1, 9.9), Vec3::new(1.1, 0.1, 10.1));
        assert!(cone_box(
            Vec3::ZERO,
            1.0,
            Vec3::new(0.0, 0.0, 10.0),
            1.0,
            &b
        ));
    }
}
