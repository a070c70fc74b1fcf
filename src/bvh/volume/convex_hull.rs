//! Convex hulls of sample points — quickhull in 3D, a monotone chain in 2D — in f64, to
//! *choose* the face normals of the hull and prism volumes. Nothing here needs to be exact:
//! every chosen plane is afterwards pushed out to the exact support of the primitives, so a
//! wrong or missing face costs tightness, never correctness. What it must be is total — no
//! panic, no endless loop, no NaN normal — on any input, including duplicates and (nearly)
//! coplanar or collinear points.

use std::collections::{HashMap, HashSet};

use glam::{DVec2, DVec3, Vec3};

/// What the hull of a point set turned out to be.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum HullShape {
    /// No points.
    Empty,
    /// All points (nearly) coincide.
    Point,
    /// All points lie (nearly) on a line.
    Line,
    /// All points lie (nearly) on a plane of this unit normal.
    Plane(DVec3),
    /// A solid hull: each facet's outward unit normal and area.
    Solid(Vec<(DVec3, f64)>),
}

/// Above this many distinct points, the hull is taken of the points extreme along
/// [`REDUCED_DIRECTIONS`] directions only: they are vertices of the true hull and their hull
/// is close to it — plenty to choose a few dozen planes from — and big nodes stay cheap.
const REDUCE_ABOVE: usize = 512;
const REDUCED_DIRECTIONS: usize = 128;

/// The hull of `points` (see [`HullShape`]).
pub(crate) fn hull_3d(points: &[DVec3]) -> HullShape {
    let mut pts = distinct(points);
    if pts.len() > REDUCE_ABOVE {
        pts = distinct(&extreme_points(&pts, REDUCED_DIRECTIONS));
    }
    let Some(&first) = pts.first() else {
        return HullShape::Empty;
    };
    let (lo, hi) = pts
        .iter()
        .fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let extent = (hi - lo).max_element();
    let tol = 1e-10 * extent + 1e-13 * lo.abs().max(hi.abs()).max_element();
    let farthest = |f: &dyn Fn(DVec3) -> f64| {
        (0..pts.len())
            .max_by(|&a, &b| f(pts[a]).total_cmp(&f(pts[b])))
            .unwrap_or(0)
    };
    let i0 = farthest(&|p| -p.x);
    let p0 = pts[i0];
    let i1 = farthest(&|p| p.distance(p0));
    if pts[i1].distance(p0) <= tol {
        return HullShape::Point;
    }
    let axis = (pts[i1] - p0).normalize();
    let off_line = |p: DVec3| (p - p0).reject_from_normalized(axis).length();
    let i2 = farthest(&off_line);
    if off_line(pts[i2]) <= tol {
        return HullShape::Line;
    }
    let normal = (pts[i1] - p0).cross(pts[i2] - p0).normalize();
    let i3 = farthest(&|p| (p - p0).dot(normal).abs());
    if (pts[i3] - p0).dot(normal).abs() <= tol {
        return HullShape::Plane(normal);
    }
    HullShape::Solid(quickhull(&pts, [i0, i1, i2, i3], tol))
}

/// A triangle of the hull under construction.
#[derive(Clone, Debug)]
struct Facet {
    v: [usize; 3],
    normal: DVec3,
    offset: f64,
    area: f64,
    /// The points assigned to this facet that lie above it (Quickhull's conflict list).
    outside: Vec<usize>,
    alive: bool,
}

impl Facet {
    fn new(pts: &[DVec3], v: [usize; 3]) -> Self {
        let n = (pts[v[1]] - pts[v[0]]).cross(pts[v[2]] - pts[v[0]]);
        let len = n.length();
        // A sliver's normal may be garbage; a zero one never sees a point, which is harmless:
        // the facet only keeps the surface closed.
        let normal = if len > 0.0 && len.is_finite() {
            n / len
        } else {
            DVec3::ZERO
        };
        Self {
            v,
            normal,
            offset: normal.dot(pts[v[0]]),
            area: len * 0.5,
            outside: Vec::new(),
            alive: true,
        }
    }

    fn height(&self, p: DVec3) -> f64 {
        self.normal.dot(p) - self.offset
    }

    fn edges(&self) -> [(usize, usize); 3] {
        let [a, b, c] = self.v;
        [(a, b), (b, c), (c, a)]
    }
}

/// Quickhull (Barber, Dobkin & Huhdanpaa 1996): each facet keeps the points above it, and the
/// farthest of them replaces the facets it sees by a cone to their horizon; the orphaned points
/// go to the new facets they are above, or are dropped as inside.
///
/// Near-degenerate input (many coplanar or cospherical points, as spheres' axis-aligned poles
/// give) can make the visible facets, decided with a tolerance, touch themselves at a vertex;
/// a cone over such a horizon would not be a manifold, and the surface could go on to grow
/// without bound. Such a point is dropped instead, and the facet count is capped at Euler's
/// `2V − 4` besides: the hull may lose a vertex, which costs tightness, never correctness
/// (a point above a facet it was not assigned to may be lost the same way).
fn quickhull(pts: &[DVec3], start: [usize; 4], tol: f64) -> Vec<(DVec3, f64)> {
    let inside = start.iter().fold(DVec3::ZERO, |s, &i| s + pts[i]) / 4.0;
    let oriented = |mut v: [usize; 3]| {
        if Facet::new(pts, v).height(inside) > 0.0 {
            v.swap(1, 2);
        }
        Facet::new(pts, v)
    };
    let [a, b, c, d] = start;
    let mut facets: Vec<Facet> = [[a, b, c], [a, b, d], [a, c, d], [b, c, d]]
        .into_iter()
        .map(oriented)
        .collect();
    let rest: Vec<usize> = (0..pts.len()).filter(|i| !start.contains(i)).collect();
    assign(&mut facets, 0, &rest, pts, tol);
    let mut work: Vec<usize> = (0..4).collect();
    let mut live = 4usize;
    while let Some(f) = work.pop() {
        if !facets[f].alive || facets[f].outside.is_empty() {
            continue;
        }
        let apex = farthest_above(&facets[f], pts);
        match grow(&mut facets, pts, apex, tol) {
            Some(added) if live + added.len() <= 2 * pts.len() + 8 => {
                live = facets.iter().filter(|f| f.alive).count();
                work.extend(added);
            }
            Some(_) => break,
            None => {
                facets[f].outside.retain(|&q| q != apex);
                work.push(f);
            }
        }
    }
    facets
        .iter()
        .filter(|f| f.alive)
        .map(|f| (f.normal, f.area))
        .collect()
}

/// Gives each of `points` to the first facet from `from` on that it lies above.
fn assign(facets: &mut [Facet], from: usize, points: &[usize], pts: &[DVec3], tol: f64) {
    for &q in points {
        if let Some(f) = facets[from..]
            .iter_mut()
            .find(|f| f.alive && f.height(pts[q]) > tol)
        {
            f.outside.push(q);
        }
    }
}

fn farthest_above(f: &Facet, pts: &[DVec3]) -> usize {
    f.outside
        .iter()
        .copied()
        .max_by(|&a, &b| f.height(pts[a]).total_cmp(&f.height(pts[b])))
        .unwrap_or(f.outside[0])
}

/// Adds point `apex`: the facets it sees die, a cone to their horizon is born, and their points
/// move to the new facets. The new facets' indices, or `None` (nothing changed) when the
/// horizon is not a simple loop.
fn grow(facets: &mut Vec<Facet>, pts: &[DVec3], apex: usize, tol: f64) -> Option<Vec<usize>> {
    let visible: Vec<usize> = (0..facets.len())
        .filter(|&i| facets[i].alive && facets[i].height(pts[apex]) > tol)
        .collect();
    // In facet order (not the set's), so that the result is deterministic.
    let edges: Vec<(usize, usize)> = visible.iter().flat_map(|&i| facets[i].edges()).collect();
    let lookup: HashSet<(usize, usize)> = edges.iter().copied().collect();
    let horizon: Vec<(usize, usize)> = edges
        .into_iter()
        .filter(|&(u, w)| !lookup.contains(&(w, u)))
        .collect();
    let mut starts: Vec<usize> = horizon.iter().map(|e| e.0).collect();
    starts.sort_unstable();
    if starts.windows(2).any(|w| w[0] == w[1]) {
        return None;
    }
    let mut orphans = Vec::new();
    for &i in &visible {
        facets[i].alive = false;
        orphans.append(&mut facets[i].outside);
    }
    orphans.retain(|&q| q != apex);
    let first = facets.len();
    facets.extend(horizon.iter().map(|&(u, w)| Facet::new(pts, [u, w, apex])));
    assign(facets, first, &orphans, pts, tol);
    Some((first..facets.len()).collect())
}

/// The distinct points, NaN-free, in a fixed order.
fn distinct(points: &[DVec3]) -> Vec<DVec3> {
    let mut pts: Vec<DVec3> = points.iter().copied().filter(|p| p.is_finite()).collect();
    pts.sort_by(|a, b| {
        a.x.total_cmp(&b.x)
            .then(a.y.total_cmp(&b.y))
            .then(a.z.total_cmp(&b.z))
    });
    pts.dedup();
    pts
}

/// The points extreme (both ways) along `count` directions spread over the sphere.
fn extreme_points(pts: &[DVec3], count: usize) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(2 * count);
    for dir in fibonacci_sphere(count) {
        let (mut lo, mut hi) = ((f64::INFINITY, 0), (f64::NEG_INFINITY, 0));
        for (i, p) in pts.iter().enumerate() {
            let x = p.dot(dir);
            if x < lo.0 {
                lo = (x, i);
            }
            if x > hi.0 {
                hi = (x, i);
            }
        }
        out.extend([pts[lo.1], pts[hi.1]]);
    }
    out
}

/// `count` unit directions spread evenly over the sphere (the Fibonacci lattice).
pub(crate) fn fibonacci_sphere(count: usize) -> impl Iterator<Item = DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..count).map(move |i| {
        let z = 1.0 - (2.0 * i as f64 + 1.0) / count as f64;
        let r = (1.0 - z * z).sqrt();
        let phi = golden * i as f64;
        DVec3::new(r * phi.cos(), r * phi.sin(), z)
    })
}

/// The 2-D convex hull, counter-clockwise, by Andrew's monotone chain; collinear and
/// duplicate points are dropped. Fewer than three points come back as they are (deduplicated).
pub(crate) fn hull_2d(points: &[DVec2]) -> Vec<DVec2> {
    let mut pts: Vec<DVec2> = points.iter().copied().filter(|p| p.is_finite()).collect();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut hull: Vec<DVec2> = Vec::with_capacity(pts.len() + 1);
    half_hull(&mut hull, pts.iter());
    half_hull(&mut hull, pts.iter().rev());
    hull
}

/// Appends the lower (or, walked backwards, upper) chain of the sorted points, without its
/// last point (the first of the other chain).
fn half_hull<'a>(hull: &mut Vec<DVec2>, points: impl Iterator<Item = &'a DVec2>) {
    let start = hull.len();
    let turns_left = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o) > 0.0;
    for &p in points {
        while hull.len() >= start + 2 && !turns_left(hull[hull.len() - 2], hull[hull.len() - 1], p)
        {
            hull.pop();
        }
        hull.push(p);
    }
    hull.pop();
}

/// The outward unit normals of a counter-clockwise 2-D hull's edges, each with its length.
pub(crate) fn edge_normals_2d(hull: &[DVec2]) -> Vec<(DVec2, f64)> {
    if hull.len() < 2 {
        return Vec::new();
    }
    (0..hull.len())
        .filter_map(|i| {
            let e = hull[(i + 1) % hull.len()] - hull[i];
            let len = e.length();
            (len > 0.0).then(|| (DVec2::new(e.y, -e.x) / len, len))
        })
        .collect()
}

/// Up to `cap` of the candidate normals, chosen to cover the sphere of directions: heaviest
/// first (largest face), but in a first pass only those at least `spread_deg` degrees from
/// every normal already taken, then the heaviest of the rest. Equal normals (to 1e-7) are
/// merged, adding their weights; those within a hair of an `excluded` one (a direction the
/// volume bounds anyway, like a box's axes) are dropped. The result is in f32, normalised.
pub(crate) fn select_normals(
    candidates: &[(DVec3, f64)],
    cap: usize,
    spread_deg: f64,
    excluded: &[DVec3],
) -> Vec<Vec3> {
    const SAME: f64 = 1.0 - 1e-9;
    // Coplanar facets (a flat face cut into triangles) have normals equal up to rounding:
    // merged by a hash of the normal rounded to 1e-7, in linear time.
    let mut index: HashMap<[i64; 3], usize> = HashMap::new();
    let mut merged: Vec<(DVec3, f64)> = Vec::new();
    for &(n, w) in candidates {
        let Some(n) = n.try_normalize() else { continue };
        if excluded.iter().any(|e| n.dot(*e) > 1.0 - 1e-7) {
            continue;
        }
        let key = (n * 1e7).round().as_i64vec3().to_array();
        match index.get(&key) {
            Some(&k) => merged[k].1 += w,
            None => {
                index.insert(key, merged.len());
                merged.push((n, w));
            }
        }
    }
    merged.sort_by(|a, b| b.1.total_cmp(&a.1));
    let spread = spread_deg.to_radians().cos();
    let mut taken: Vec<DVec3> = Vec::with_capacity(cap);
    for threshold in [spread, SAME] {
        for &(n, _) in &merged {
            if taken.len() >= cap {
                break;
            }
            if taken.iter().all(|t| t.dot(n) < threshold) {
                taken.push(n);
            }
        }
    }
    taken
        .into_iter()
        .filter_map(|n| n.as_vec3().try_normalize())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cube_hull_has_twelve_triangles_and_six_normals() {
        let mut pts = Vec::new();
        for i in 0..8 {
            pts.push(DVec3::new(
                (i & 1) as f64,
                ((i >> 1) & 1) as f64,
                (i >> 2) as f64,
            ));
        }
        pts.push(DVec3::splat(0.5)); // interior
        pts.push(DVec3::ZERO); // duplicate
        let HullShape::Solid(facets) = hull_3d(&pts) else {
            panic!("a cube is solid")
        };
        assert_eq!(facets.len(), 12);
        let area: f64 = facets.iter().map(|f| f.1).sum();
        assert!((area - 6.0).abs() < 1e-12);
        assert_eq!(select_normals(&facets, 32, 10.0, &[]).len(), 6);
    }

    /// A lattice is as degenerate as input gets (every face holds a hundred coplanar points,
    /// every edge ten collinear ones): the hull stays bounded and finds the cube's faces.
    #[test]
    fn lattice_hull_stays_bounded() {
        let pts: Vec<DVec3> = (0..1000)
            .map(|i| DVec3::new((i % 10) as f64, ((i / 10) % 10) as f64, (i / 100) as f64))
            .collect();
        let HullShape::Solid(facets) = hull_3d(&pts) else {
            panic!("a lattice is solid")
        };
        assert!(facets.len() <= 2 * pts.len(), "{} facets", facets.len());
        let normals = select_normals(&facets, 32, 10.0, &[]);
        for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
            for n in [axis, -axis] {
                assert!(
                    normals.iter().any(|m| m.dot(n) > 0.999_999),
                    "{n}: {normals:?}"
                );
            }
        }
    }

    #[test]
    fn degenerate_sets() {
        assert_eq!(hull_3d(&[]), HullShape::Empty);
        assert_eq!(hull_3d(&[DVec3::ONE; 5]), HullShape::Point);
        let line: Vec<_> = (0..5).map(|i| DVec3::splat(i as f64)).collect();
        assert_eq!(hull_3d(&line), HullShape::Line);
        let plane: Vec<_> = (0..9)
            .map(|i| DVec3::new((i % 3) as f64, (i / 3) as f64, 2.0))
            .collect();
        match hull_3d(&plane) {
            HullShape::Plane(n) => assert!(n.z.abs() > 0.999_999),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn square_in_2d() {
        let pts = [
            DVec2::ZERO,
            DVec2::X,
            DVec2::ONE,
            DVec2::Y,
            DVec2::splat(0.5),
            DVec2::new(0.5, 0.0),
        ];
        let h = hull_2d(&pts);
        assert_eq!(h.len(), 4);
        let normals = edge_normals_2d(&h);
        assert!(normals
            .iter()
            .any(|(n, _)| n.distance(DVec2::NEG_Y) < 1e-12));
    }
}
