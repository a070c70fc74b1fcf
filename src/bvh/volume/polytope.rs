//! Convex polytopes in f64, for the geometry of the plane-bounded volumes: their vertices (to
//! refit a union, or to bound a box), surface area and volume.
//!
//! A polytope starts as a parallelepiped — three slabs, whose corners are three-plane
//! intersections — and is clipped by one half-space at a time (Sutherland–Hodgman on each face,
//! plus the new cap face). A vertex made by a clip lies on an edge of the polytope before it,
//! within a few f64 roundings of the magnitudes involved whatever the edge's angle to the
//! plane, so vertices stay within ~1e-14 relative of the exact ones; [`DERIVED`] allows for
//! that with a wide margin wherever vertices become bounds.
//!
//! [`DERIVED`]: super::planes::DERIVED

use glam::{DMat3, DVec3};

use super::planes::{padded_box, HalfSpace, Vertex, DERIVED};
use super::Aabb;

/// What the plane-bounded volumes that are a base (a box, an oriented box) cut by half-spaces
/// — [`Hull`](super::Hull) and [`Prism`](super::Prism) — share: their polytope, its area and
/// volume, and the union by refitting both polytopes' vertices.
pub(crate) trait CutPolytope: Clone {
    /// The base's polytope (before the cuts); `None` when empty or unbounded.
    fn base(&self) -> Option<Polytope>;
    /// The half-spaces that cut the base.
    fn cuts(&self) -> &[HalfSpace];
    /// True when the volume holds no point.
    fn holds_nothing(&self) -> bool;

    /// The base cut by every half-space. `None` when empty or unbounded.
    fn polytope(&self) -> Option<Polytope> {
        let mut p = self.base()?;
        for f in self.cuts() {
            let (n, d) = f.as_dplane();
            if !d.is_finite() {
                return None;
            }
            p.clip(n, d);
        }
        Some(p)
    }

    /// The union of `self` and `other`: the other when either is empty, `fallback` (their
    /// bases' union, uncut) when either has no polytope, else `refit` of both polytopes'
    /// vertices.
    fn union_by_vertices(
        &self,
        other: &Self,
        fallback: impl FnOnce() -> Self,
        refit: impl FnOnce(&[Vertex], &[u32]) -> Self,
    ) -> Self {
        if self.holds_nothing() {
            return other.clone();
        }
        if other.holds_nothing() {
            return self.clone();
        }
        let (Some(a), Some(b)) = (self.polytope(), other.polytope()) else {
            return fallback();
        };
        let (v, idx) = Vertex::of_polytopes(&[&a, &b]);
        refit(&v, &idx)
    }
}

/// `measure` of a volume's polytope: 0 when the volume is empty, ∞ when it has no polytope
/// (unbounded) — the surface area and volume of every polytope-shaped kind.
pub(crate) fn measure_polytope(
    empty: bool,
    polytope: impl FnOnce() -> Option<Polytope>,
    measure: fn(&Polytope) -> f64,
) -> f32 {
    if empty {
        return 0.0;
    }
    polytope().map_or(f32::INFINITY, |p| measure(&p) as f32)
}

/// A slab `lo ≤ n·x ≤ hi` in f64.
pub(crate) type DSlab = (DVec3, f64, f64);

/// A convex polytope as its faces, each a convex polygon of vertices in order.
#[derive(Clone, Debug, Default)]
pub(crate) struct Polytope {
    faces: Vec<Vec<DVec3>>,
}

impl Polytope {
    /// The parallelepiped of three slabs; `None` when a bound is not finite or the normals
    /// are (nearly) coplanar.
    pub fn parallelepiped(slabs: [DSlab; 3]) -> Option<Self> {
        if slabs
            .iter()
            .any(|(n, lo, hi)| !(n.is_finite() && lo.is_finite() && hi.is_finite() && lo <= hi))
        {
            return None;
        }
        let m = DMat3::from_cols(slabs[0].0, slabs[1].0, slabs[2].0).transpose();
        let det = m.determinant();
        let scale = slabs[0].0.length() * slabs[1].0.length() * slabs[2].0.length();
        if !(det.abs() > 1e-9 * scale) {
            return None;
        }
        let inv = m.inverse();
        let side = |s: [usize; 3]| {
            inv * DVec3::new(
                pick(slabs[0], s[0]),
                pick(slabs[1], s[1]),
                pick(slabs[2], s[2]),
            )
        };
        let mut faces = Vec::with_capacity(6);
        for i in 0..3 {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            for s in 0..2 {
                let corner = |sj: usize, sk: usize| {
                    let mut c = [0; 3];
                    (c[i], c[j], c[k]) = (s, sj, sk);
                    side(c)
                };
                faces.push(vec![corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)]);
            }
        }
        Some(Self { faces })
    }

    /// Keeps the part with `n·x ≤ d`.
    pub fn clip(&mut self, n: DVec3, d: f64) {
        let scale = self.scale();
        let tol = 1e-12 * (d.abs() + n.length() * scale);
        let mut cut = Vec::new();
        let mut clipped = false;
        for face in &mut self.faces {
            let dist: Vec<f64> = face.iter().map(|v| n.dot(*v) - d).collect();
            if dist.iter().all(|&x| x <= tol) {
                cut.extend(
                    face.iter()
                        .zip(&dist)
                        .filter(|(_, x)| x.abs() <= tol)
                        .map(|(v, _)| *v),
                );
                continue;
            }
            clipped = true;
            *face = clip_polygon(face, &dist, tol, &mut cut);
        }
        if !clipped {
            return;
        }
        self.faces.retain(|f| f.len() >= 3);
        if let Some(cap) = convex_polygon(cut, n, tol) {
            self.faces.push(cap);
        }
    }

    /// Every vertex (shared ones repeated once per face).
    pub fn vertices(&self) -> impl Iterator<Item = DVec3> + '_ {
        self.faces.iter().flatten().copied()
    }

    /// The largest absolute coordinate of a vertex: the scale of their rounding errors.
    pub fn scale(&self) -> f64 {
        self.vertices()
            .fold(0.0, |m, v| m.max(v.abs().max_element()))
    }

    /// A conservative f32 box of the polytope: its vertices' box, rounded outward by
    /// [`DERIVED`] of the scale.
    pub fn bounding_box(&self) -> Aabb {
        let Some(first) = self.vertices().next() else {
            return Aabb::EMPTY;
        };
        let (lo, hi) = self
            .vertices()
            .fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v)));
        padded_box(lo, hi, self.scale() * DERIVED)
    }

    /// The total area of the faces.
    pub fn area(&self) -> f64 {
        self.faces.iter().map(|f| area_vector(f).length()).sum()
    }

    /// The enclosed volume: pyramids from an interior point (the vertices' mean; the polytope
    /// is convex) over each face.
    pub fn volume(&self) -> f64 {
        let count = self.faces.iter().map(Vec::len).sum::<usize>().max(1);
        let inner = self.vertices().fold(DVec3::ZERO, |s, v| s + v) / count as f64;
        self.faces
            .iter()
            .map(|f| {
                let a = area_vector(f);
                let height = a.try_normalize().map_or(0.0, |u| u.dot(f[0] - inner).abs());
                a.length() * height / 3.0
            })
            .sum()
    }
}

fn pick((_, lo, hi): DSlab, side: usize) -> f64 {
    if side == 0 {
        lo
    } else {
        hi
    }
}

/// `face` clipped to `dist ≤ 0` (Sutherland–Hodgman); points on the plane also go to `cut`.
fn clip_polygon(face: &[DVec3], dist: &[f64], tol: f64, cut: &mut Vec<DVec3>) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(face.len() + 1);
    for i in 0..face.len() {
        let j = (i + 1) % face.len();
        let (a, b, da, db) = (face[i], face[j], dist[i], dist[j]);
        if da <= tol {
            out.push(a);
            if da.abs() <= tol {
                cut.push(a);
            }
        }
        if (da < -tol && db > tol) || (da > tol && db < -tol) {
            // The parameter is clamped: the new vertex stays on the segment whatever the
            // rounding, so it stays inside every other half-space (they are convex).
            let s = (da / (da - db)).clamp(0.0, 1.0);
            let p = a + (b - a) * s;
            out.push(p);
            cut.push(p);
        }
    }
    out
}

/// The points (all on a plane of normal `n`, forming a convex polygon) in angular order,
/// near-duplicates dropped; `None` when fewer than three remain.
fn convex_polygon(mut points: Vec<DVec3>, n: DVec3, tol: f64) -> Option<Vec<DVec3>> {
    if points.len() < 3 {
        return None;
    }
    let (e1, e2) = n.normalize_or(DVec3::Z).any_orthonormal_pair();
    let center = points.iter().fold(DVec3::ZERO, |s, p| s + *p) / points.len() as f64;
    let angle = |p: &DVec3| {
        let q = *p - center;
        q.dot(e2).atan2(q.dot(e1))
    };
    points.sort_by(|a, b| angle(a).total_cmp(&angle(b)));
    points.dedup_by(|a, b| a.distance(*b) <= tol);
    while points.len() > 1 && points[0].distance(points[points.len() - 1]) <= tol {
        points.pop();
    }
    (points.len() >= 3).then_some(points)
}

/// Twice-area-halved vector of a planar polygon: its area times its unit normal.
fn area_vector(face: &[DVec3]) -> DVec3 {
    let o = face[0];
    face.windows(2)
        .skip(1)
        .fold(DVec3::ZERO, |s, w| s + (w[0] - o).cross(w[1] - o))
        * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> Polytope {
        Polytope::parallelepiped([
            (DVec3::X, 0.0, 1.0),
            (DVec3::Y, 0.0, 1.0),
            (DVec3::Z, 0.0, 1.0),
        ])
        .unwrap()
    }

    #[test]
    fn box_area_and_volume() {
        let b = unit_box();
        assert!((b.area() - 6.0).abs() < 1e-12);
        assert!((b.volume() - 1.0).abs() < 1e-12);
        assert_eq!(b.vertices().count(), 24);
    }

    #[test]
    fn cutting_a_corner_off() {
        let mut b = unit_box();
        // x + y + z ≤ 1: the corner tetrahedron at the origin.
        b.clip(DVec3::ONE, 1.0);
        assert!((b.volume() - 1.0 / 6.0).abs() < 1e-12, "{}", b.volume());
        let area = 1.5 + 3f64.sqrt() / 2.0;
        assert!((b.area() - area).abs() < 1e-12, "{}", b.area());
        // A plane that cuts nothing changes nothing.
        let before = b.area();
        b.clip(DVec3::X, 5.0);
        assert_eq!(b.area(), before);
    }

    #[test]
    fn degenerate_input_is_refused_or_flat() {
        assert!(Polytope::parallelepiped([
            (DVec3::X, 0.0, 1.0),
            (DVec3::X, 0.0, 1.0),
            (DVec3::Z, 0.0, 1.0),
        ])
        .is_none());
        let flat = Polytope::parallelepiped([
            (DVec3::X, 0.0, 1.0),
            (DVec3::Y, 0.0, 1.0),
            (DVec3::Z, 2.0, 2.0),
        ])
        .unwrap();
        assert!((flat.area() - 2.0).abs() < 1e-12 && flat.volume().abs() < 1e-12);
    }
}
