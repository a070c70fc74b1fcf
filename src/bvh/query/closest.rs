//! The closest point of a triangle mesh to a query point, and the surface crossings along a
//! ray: the queries behind the Python package's `closest_point`, `signed_distance`,
//! `contains`, `intersect_all` and `count_intersections` (issue #26).
//!
//! [`Bvh::closest_point`] answers exactly what [`super::brute::closest_point`] answers — the same
//! triangle (ties to the lower index), point and distance, bit for bit — because the boxes
//! only prune, with a margin that covers their f32 rounding, and every triangle the search
//! keeps is measured by the same f64 function. It is faster than [`Bvh::nearest`] for
//! triangles because it walks the tree depth-first, nearer child first, against squared f32
//! box distances (no heap, no f64 per box), and asks for the point as well as the distance.

use glam::{DVec3, Vec3};

use super::super::traverse::stack::SmallStack;
use super::super::volume::Aabb;
use super::super::Bvh;
use crate::geometry::distance::closest_on_triangle;
use crate::geometry::{Hit, Triangle};

/// The point of a mesh closest to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosestPoint {
    /// The triangle it lies on (the lowest index among equally near ones).
    pub prim: u32,
    /// The point, in f64.
    pub point: DVec3,
    /// Its Euclidean distance from the query point, in f64.
    pub distance: f64,
    /// Barycentric weight of the triangle's second vertex.
    pub u: f64,
    /// Barycentric weight of the triangle's third vertex.
    pub v: f64,
}

/// The closest point of triangle `i` to `p`, with its squared distance.
#[inline]
pub(super) fn on_triangle(tris: &[Triangle], i: u32, p: DVec3) -> (f64, ClosestPoint) {
    let [a, b, c] = tris[i as usize].v.map(|x| x.as_dvec3());
    let (q, w) = closest_on_triangle(p, a, b, c);
    let d2 = q.distance_squared(p);
    let hit = ClosestPoint {
        prim: i,
        point: q,
        distance: d2.sqrt(),
        u: w[1],
        v: w[2],
    };
    (d2, hit)
}

/// The best so far: smallest squared distance, ties to the lower index.
pub(super) struct ClosestPointSoFar {
    pub(super) d2: f64,
    pub(super) hit: Option<ClosestPoint>,
}

impl ClosestPointSoFar {
    pub(super) fn new() -> Self {
        Self {
            d2: f64::INFINITY,
            hit: None,
        }
    }

    #[inline]
    /// Keeps `hit` if it is better; returns whether it was.
    pub(super) fn offer(&mut self, d2: f64, hit: ClosestPoint) -> bool {
        let better = match &self.hit {
            None => true,
            Some(b) => d2 < self.d2 || (d2 == self.d2 && hit.prim < b.prim),
        };
        if better {
            self.d2 = d2;
            self.hit = Some(hit);
        }
        better
    }
}

/// [`Bvh::closest_point`] without a tree: every triangle, in index order (the oracle;
/// re-exported as `query::brute::closest_point`).
pub fn brute_closest_point(tris: &[Triangle], p: DVec3) -> Option<ClosestPoint> {
    if !p.is_finite() {
        return None;
    }
    let mut best = ClosestPointSoFar::new();
    for i in 0..tris.len() as u32 {
        let (d2, h) = on_triangle(tris, i, p);
        let _ = best.offer(d2, h);
    }
    best.hit
}

/// The squared distance from `p` to the box, in f32. Each gap is one correctly rounded f32
/// subtraction, so it is within a relative 2⁻²⁴ of the exact gap from `p` (as rounded to
/// f32), and the sum of squares within a relative 2⁻²¹.
#[inline(always)]
pub(super) fn box_d2(b: &Aabb, p: Vec3) -> f32 {
    let gap = (b.min - p).max(p - b.max).max(Vec3::ZERO);
    gap.dot(gap)
}

/// The squared f32 distance from `p` to triangle `t`'s box: a cheap lower bound (the box's
/// corners are the vertices' own coordinates, so only the subtraction rounds).
#[inline(always)]
pub(super) fn triangle_box_d2(t: &Triangle, p: Vec3) -> f32 {
    let min = t.v[0].min(t.v[1]).min(t.v[2]);
    let max = t.v[0].max(t.v[1]).max(t.v[2]);
    box_d2(&Aabb { min, max }, p)
}

/// The squared f32 box distance beyond which nothing can be nearer than (or as near as) a
/// best squared distance `d2`: a box is dropped only when its distance from `p` certainly
/// exceeds the best. [`box_d2`] from the f32-rounded point is within a relative 2⁻²¹ on the
/// square (1e-6 on the distance is ample), and the rounded point lies `shift` from `p`.
pub(super) fn cut_for(d2: f64, shift: f64) -> f32 {
    if d2.is_finite() {
        let r = (d2.sqrt() + shift) * (1.0 + 4e-6) + f64::from(f32::MIN_POSITIVE);
        (r * r) as f32 * (1.0 + 1e-6)
    } else {
        f32::INFINITY
    }
}

impl Bvh<Aabb> {
    /// The point of `tris` (the slice the tree was built over) closest to `p`, or `None` for
    /// an empty tree or a non-finite point. Exactly [`super::brute::closest_point`]'s answer.
    pub fn closest_point(&self, tris: &[Triangle], p: DVec3) -> Option<ClosestPoint> {
        self.closest_point_near(tris, p, None)
    }

    /// [`Bvh::closest_point`], starting from triangle `hint` (e.g. the answer for a nearby
    /// point): its distance bounds the search from the start, so far fewer boxes are
    /// opened. The answer is the same whatever the hint (an index out of range is ignored).
    pub fn closest_point_near(
        &self,
        tris: &[Triangle],
        p: DVec3,
        hint: Option<u32>,
    ) -> Option<ClosestPoint> {
        if self.nodes.is_empty() || !p.is_finite() {
            return None;
        }
        let p32 = p.as_vec3();
        let shift = (p32.as_dvec3() - p).length();
        let limit = |d2: f64| cut_for(d2, shift);
        let mut best = ClosestPointSoFar::new();
        let mut cut = f32::INFINITY;
        if let Some(h) = hint.filter(|&h| (h as usize) < tris.len()) {
            let (d2, hit) = on_triangle(tris, h, p);
            let _ = best.offer(d2, hit);
            cut = limit(best.d2);
        }
        let mut stack = SmallStack::<(u32, f32)>::new();
        stack.push((0, box_d2(&self.nodes[0].bv, p32)));
        while let Some((i, d2)) = stack.pop() {
            if d2 > cut {
                continue;
            }
            let node = &self.nodes[i as usize];
            if node.is_leaf {
                for &t in &self.prim_indices[node.range()] {
                    // The hint was measured already; a triangle whose box is beyond the cut
                    // cannot be nearer (nor tie).
                    if Some(t) == best.hit.map(|b| b.prim)
                        || triangle_box_d2(&tris[t as usize], p32) > cut
                    {
                        continue;
                    }
                    let (d2, h) = on_triangle(tris, t, p);
                    if best.offer(d2, h) {
                        cut = limit(best.d2);
                    }
                }
                continue;
            }
            if node.count == 2 {
                // Nearer child last, so it is popped first and tightens the cut soonest.
                let (a, b) = (node.first, node.first + 1);
                let da = box_d2(&self.nodes[a as usize].bv, p32);
                let db = box_d2(&self.nodes[b as usize].bv, p32);
                let (near, far) = if db < da {
                    ((b, db), (a, da))
                } else {
                    ((a, da), (b, db))
                };
                if far.1 <= cut {
                    stack.push(far);
                }
                if near.1 <= cut {
                    stack.push(near);
                }
            } else {
                // Wider nodes: the children within the cut, pushed farthest first.
                let mut near = [(0u32, 0f32); 8];
                let mut k = 0;
                for c in node.range() {
                    let d = box_d2(&self.nodes[c].bv, p32);
                    if d > cut {
                        continue;
                    }
                    if k == near.len() {
                        stack.push((c as u32, d));
                        continue;
                    }
                    let mut j = k;
                    while j > 0 && near[j - 1].1 < d {
                        near[j] = near[j - 1];
                        j -= 1;
                    }
                    near[j] = (c as u32, d);
                    k += 1;
                }
                for &e in &near[..k] {
                    stack.push(e);
                }
            }
        }
        best.hit
    }
}

/// Folds the hits of one ray, sorted by [`super::sort_hits`], into its surface contacts, and
/// returns the ray's winding number.
///
/// Hits that `same(first, other)` puts in one contact with the first hit of a run — the
/// caller's test: the very same `t`, or `t`s within rounding on triangles sharing a vertex (a
/// ray through a shared edge or vertex, which the watertight test may report on every
/// triangle meeting there) — are one contact. A contact whose triangles' facings (the sign of
/// the normal along the ray) sum to non-zero is a crossing, kept as its lowest-indexed hit,
/// and adds that sign to the winding (`+1` leaving, `−1` entering); one whose facings cancel
/// (a ray grazing an edge between a front and a back face) is a touch, kept as two hits (its
/// lowest-indexed front and back face: in and out at one point, so the count's parity holds)
/// and adds 0.
pub fn fold_crossings(hits: &mut Vec<Hit>, dir: Vec3, same: impl Fn(&Hit, &Hit) -> bool) -> i32 {
    let facing = |h: &Hit| {
        let s = h.normal.dot(dir);
        (s > 0.0) as i32 - (s < 0.0) as i32
    };
    let mut winding = 0;
    let mut kept: Vec<Hit> = Vec::with_capacity(hits.len());
    let mut i = 0;
    while i < hits.len() {
        let mut j = i + 1;
        while j < hits.len() && same(&hits[i], &hits[j]) {
            j += 1;
        }
        let group = &hits[i..j];
        let net: i32 = group.iter().map(facing).sum();
        let lowest = |want: i32| {
            group
                .iter()
                .filter(|h| want == 0 || facing(h) == want)
                .min_by_key(|h| h.prim)
                .copied()
        };
        winding += net.signum();
        match (net, lowest(1), lowest(-1)) {
            (0, Some(front), Some(back)) => {
                let (a, b) = if front.prim < back.prim {
                    (front, back)
                } else {
                    (back, front)
                };
                kept.push(a);
                kept.push(b);
            }
            _ => kept.extend(lowest(0)),
        }
        i = j;
    }
    *hits = kept;
    winding
}

/// Whether two hits of one ray (`b` not before `a`) are the same contact: the same `t`, or
/// `t`s within the test's rounding (a relative 1e-5 of the ray's reach there) on triangles
/// that share a vertex.
pub fn same_contact(
    ray: &crate::geometry::Ray,
    a: &Hit,
    ta: &Triangle,
    b: &Hit,
    tb: &Triangle,
) -> bool {
    if a.t == b.t {
        return true;
    }
    let reach = ray.origin.abs().max_element() / ray.dir.abs().max_element();
    let tol = 1e-5 * (a.t.abs().max(b.t.abs()) + reach);
    (b.t - a.t).abs() <= tol && ta.v.iter().any(|p| tb.v.contains(p))
}
