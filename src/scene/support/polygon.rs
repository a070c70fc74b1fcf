//! Triangulating planar polygons: a fan for convex ones, ear clipping for concave ones.
//!
//! NFF says its polygons are planar, and most SPD polygons are convex, but not all: the faces of
//! `gears.nff` are 144-vertex outlines with teeth. A fan from vertex 0 would cover the gaps
//! between the teeth, so concave polygons are ear-clipped. Both give `n - 2` triangles in the
//! polygon's own winding, so primitive counts do not depend on the method.

use glam::{Vec2, Vec3};

/// Above this many vertices a concave polygon is fanned instead of ear-clipped: ear clipping
/// is quadratic to cubic in the vertex count, and no real scene has such polygons.
const MAX_EAR_CLIP_VERTICES: usize = 512;

/// Appends `points.len() - 2` index triples (into `points`) covering the polygon; nothing for
/// fewer than three points.
pub(crate) fn triangulate(points: &[Vec3], out: &mut Vec<[usize; 3]>) {
    let n = points.len();
    if n < 3 {
        return;
    }
    let normal = newell_normal(points);
    if n == 3 || n > MAX_EAR_CLIP_VERTICES || is_convex(points, normal) {
        fan(&(0..n).collect::<Vec<_>>(), out);
    } else {
        ear_clip(&project(points, normal), out);
    }
}

/// The polygon's area-weighted normal (zero for a degenerate polygon).
fn newell_normal(points: &[Vec3]) -> Vec3 {
    let origin = points.first().copied().unwrap_or(Vec3::ZERO);
    let mut sum = Vec3::ZERO;
    for (i, &p) in points.iter().enumerate() {
        let q = points.get(i + 1).copied().unwrap_or(origin);
        sum += (p - origin).cross(q - origin);
    }
    sum
}

/// Whether every corner turns the same way as the normal (collinear corners allowed).
fn is_convex(points: &[Vec3], normal: Vec3) -> bool {
    let n = points.len();
    if normal == Vec3::ZERO {
        // Degenerate (all collinear): any triangulation has zero area; fan it.
        return true;
    }
    (0..n).all(|i| {
        let prev = points[(i + n - 1) % n];
        let cur = points[i];
        let next = points[(i + 1) % n];
        let (e1, e2) = (cur - prev, next - cur);
        let turn = e1.cross(e2).dot(normal);
        turn >= -1e-6 * e1.length() * e2.length() * normal.length()
    })
}

/// Drops the normal's dominant axis, so the polygon keeps its shape in 2D, and orients the
/// result counter-clockwise (the 2D test below then needs no sign).
fn project(points: &[Vec3], normal: Vec3) -> Vec<Vec2> {
    let a = normal.abs();
    let (u, v, sign) = if a.x >= a.y && a.x >= a.z {
        (1, 2, normal.x)
    } else if a.y >= a.z {
        (2, 0, normal.y)
    } else {
        (0, 1, normal.z)
    };
    let flip = if sign < 0.0 { -1.0 } else { 1.0 };
    points
        .iter()
        .map(|p| Vec2::new(p[u], p[v] * flip))
        .collect()
}

fn cross2(a: Vec2, b: Vec2) -> f32 {
    a.perp_dot(b)
}

/// Whether `r` lies inside or on the counter-clockwise triangle `a b c`.
fn inside(r: Vec2, a: Vec2, b: Vec2, c: Vec2) -> bool {
    cross2(b - a, r - a) >= 0.0 && cross2(c - b, r - b) >= 0.0 && cross2(a - c, r - c) >= 0.0
}

/// Ear clipping of a counter-clockwise simple polygon. If no ear is found (a self-intersecting
/// or badly degenerate outline) the remainder is fanned, so the output always has `n - 2`
/// triangles.
fn ear_clip(p: &[Vec2], out: &mut Vec<[usize; 3]>) {
    let mut ring: Vec<usize> = (0..p.len()).collect();
    let mut at = 0;
    let mut misses = 0;
    while ring.len() > 3 {
        let m = ring.len();
        let (a, b, c) = (ring[(at + m - 1) % m], ring[at % m], ring[(at + 1) % m]);
        if is_ear(p, &ring, a, b, c) {
            out.push([a, b, c]);
            ring.remove(at % m);
            at %= m - 1;
            misses = 0;
        } else {
            at = (at + 1) % m;
            misses += 1;
            if misses > m {
                break;
            }
        }
    }
    fan(&ring, out);
}

fn is_ear(p: &[Vec2], ring: &[usize], a: usize, b: usize, c: usize) -> bool {
    let (pa, pb, pc) = (p[a], p[b], p[c]);
    if cross2(pb - pa, pc - pb) <= 0.0 {
        return false;
    }
    ring.iter().all(|&r| {
        let pr = p[r];
        // Vertices at the ear's own corners (including duplicates of them) cannot block it.
        pr == pa || pr == pb || pr == pc || !inside(pr, pa, pb, pc)
    })
}

/// A fan from the first index over the rest.
fn fan(ring: &[usize], out: &mut Vec<[usize; 3]>) {
    if let Some((&first, rest)) = ring.split_first() {
        out.extend(rest.windows(2).map(|w| [first, w[0], w[1]]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(points: &[Vec3], tris: &[[usize; 3]]) -> f32 {
        tris.iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| points[i]);
                (b - a).cross(c - a).z * 0.5
            })
            .sum()
    }

    #[test]
    fn convex_square_is_a_fan() {
        let sq = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
        let mut out = Vec::new();
        triangulate(&sq, &mut out);
        assert_eq!(out, vec![[0, 1, 2], [0, 2, 3]]);
    }

    /// An L of area 3, counter-clockwise, whose fan from vertex 0 would stick out of it.
    const L_SHAPE: [Vec3; 6] = [
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(1.0, 2.0, 0.0),
        Vec3::new(0.0, 2.0, 0.0),
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(2.0, 0.0, 0.0),
        Vec3::new(2.0, 1.0, 0.0),
    ];

    #[test]
    fn concave_l_shape_keeps_its_area_and_winding() {
        let l = L_SHAPE;
        let mut out = Vec::new();
        triangulate(&l, &mut out);
        assert_eq!(out.len(), 4);
        assert!((area(&l, &out) - 3.0).abs() < 1e-6);
        for t in &out {
            assert!(area(&l, std::slice::from_ref(t)) > 0.0, "{t:?} is flipped");
        }
    }

    #[test]
    fn clockwise_concave_polygon_stays_clockwise() {
        let mut l = L_SHAPE;
        l.reverse();
        let mut out = Vec::new();
        triangulate(&l, &mut out);
        assert!((area(&l, &out) + 3.0).abs() < 1e-6);
    }

    #[test]
    fn degenerate_polygons_give_n_minus_2_triangles() {
        let line = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0, Vec3::X * 3.0];
        let mut out = Vec::new();
        triangulate(&line, &mut out);
        assert_eq!(out.len(), 2);
        let bowtie = [
            Vec3::ZERO,
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.5, 2.0, 0.0),
        ];
        out.clear();
        triangulate(&bowtie, &mut out);
        assert_eq!(out.len(), 3);
    }
}
