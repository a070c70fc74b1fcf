//! The volumes' conservative box-overlap tests and distance lower bounds, one function per
//! kind that overrides [`BoundingVolume`]'s defaults (the volume files only delegate here).
//!
//! Every test is conservative in the sense of [`crate::geometry::overlap`] and
//! [`crate::geometry::distance`]: evaluated in f64, an overlap is rejected only when the gap
//! exceeds four times the primitives' touch slack, and a lower bound subtracts twice the
//! primitives' slack before it is rounded down.

use glam::{DVec3, Vec3};

use super::super::volume::{Aabb, BoundingVolume, Kdop, Obb, Sphere};
use crate::geometry::distance::{box_magnitude, point_box_f64, volume_lower_bound};
use crate::geometry::overlap::{boxes_meet, DBox, VOLUME_SLACK};

/// The default overlap test: the volume's box against the region.
#[inline]
pub(crate) fn box_overlaps(b: &Aabb, region: &Aabb) -> bool {
    boxes_meet(b, region, VOLUME_SLACK)
}

/// The default lower bound: the distance to the volume's box.
#[inline]
pub(crate) fn box_distance(b: &Aabb, p: Vec3) -> f32 {
    if b.is_empty() {
        return f32::INFINITY;
    }
    let magnitude = box_magnitude(b).max(p.abs().max_element() as f64);
    volume_lower_bound(point_box_f64(b, p.as_dvec3()), magnitude)
}

/// The sphere's reach: the largest coordinate magnitude of a point inside.
#[inline]
fn sphere_magnitude(s: &Sphere) -> f64 {
    s.center.abs().max_element() as f64 + s.radius as f64
}

/// A ball against the box: its nearest point no farther than the radius.
pub(crate) fn sphere_overlaps(s: &Sphere, region: &Aabb) -> bool {
    if s.is_empty() || region.is_empty() {
        return false;
    }
    let tol = VOLUME_SLACK * sphere_magnitude(s).max(box_magnitude(region));
    point_box_f64(region, s.center.as_dvec3()) <= s.radius as f64 + tol
}

/// `|p − c| − r`, at least 0.
pub(crate) fn sphere_distance(s: &Sphere, p: Vec3) -> f32 {
    if s.is_empty() {
        return f32::INFINITY;
    }
    let d = p.as_dvec3().distance(s.center.as_dvec3()) - s.radius as f64;
    volume_lower_bound(
        d.max(0.0),
        sphere_magnitude(s).max(p.abs().max_element() as f64),
    )
}

/// True when the region's projection on `n` lies beyond `[lo, hi]` by more than `tol` (in units
/// of `|n|₁`, the largest stretch `n` gives a coordinate error).
#[inline]
fn slab_separates(bx: &DBox, n: DVec3, lo: f32, hi: f32, tol: f64) -> bool {
    let c = bx.center.dot(n);
    let r = bx.radius_along(n);
    let t = tol * (n.x.abs() + n.y.abs() + n.z.abs());
    c - r > hi as f64 + t || c + r < lo as f64 - t
}

/// The gap from `x = n·p` to `[lo, hi]`, in units of `|n|`.
#[inline]
fn slab_gap(n: DVec3, lo: f32, hi: f32, p: DVec3) -> f64 {
    let x = n.dot(p);
    let gap = (lo as f64 - x).max(x - hi as f64).max(0.0);
    // A NaN bound (an unbounded volume's ∞ − ∞) gives no information.
    if gap.is_nan() {
        0.0
    } else {
        gap / n.length()
    }
}

/// An upper bound on the largest coordinate of a point in the box: with nearly orthonormal
/// axes, `|x|∞ ≤ |x|₂ ≤ √Σ max(|loᵢ|, |hiᵢ|)²` (padded for the axes' f32 rounding).
fn obb_magnitude(b: &Obb) -> f64 {
    let s: f64 = (0..3)
        .map(|i| {
            let m = (b.lo[i].abs().max(b.hi[i].abs()) as f64) / b.axes[i].as_dvec3().length();
            m * m
        })
        .sum();
    s.sqrt() * (1.0 + 1e-5)
}

/// The region against the box's three slabs and the world axes of its corners' box.
pub(crate) fn obb_overlaps(b: &Obb, region: &Aabb) -> bool {
    if b.is_empty() || region.is_empty() {
        return false;
    }
    let bx = DBox::new(region);
    let tol = VOLUME_SLACK * obb_magnitude(b).max(box_magnitude(region));
    if (0..3).any(|i| slab_separates(&bx, b.axes[i].as_dvec3(), b.lo[i], b.hi[i], tol)) {
        return false;
    }
    // The world axes: the farthest reach of the box along each, from its slabs.
    (0..3).all(|k| {
        let e = DVec3::AXES[k];
        let (lo, hi) = obb_range(b, e);
        !(bx.center[k] - bx.half[k] > hi + tol || bx.center[k] + bx.half[k] < lo - tol)
    })
}

/// The range of `e·x` over the box, for nearly orthonormal axes: `x = Σ (aᵢ·x) aᵢ / |aᵢ|²`
/// up to the axes' rounding, which the caller's slack is far too small to cover — so the range
/// is widened by `1e-5` of the box's magnitude.
fn obb_range(b: &Obb, e: DVec3) -> (f64, f64) {
    let (mut lo, mut hi) = (0.0, 0.0);
    for i in 0..3 {
        let a = b.axes[i].as_dvec3();
        let w = a.dot(e) / a.length_squared();
        let (x, y) = (w * b.lo[i] as f64, w * b.hi[i] as f64);
        lo += x.min(y);
        hi += x.max(y);
    }
    let pad = 1e-5 * obb_magnitude(b);
    (lo - pad, hi + pad)
}

/// `√Σ gapᵢ² / σ`, with `σ² ≥ ‖AAᵀ‖` bounded by Gershgorin's row sums: for axes `aᵢ` that are
/// not quite orthonormal, `|p − y| ≥ |A(p − y)| / σ_max(A)` for every point `y` of the box.
pub(crate) fn obb_distance(b: &Obb, p: Vec3) -> f32 {
    if b.is_empty() {
        return f32::INFINITY;
    }
    let q = p.as_dvec3();
    let a = b.axes.map(|x| x.as_dvec3());
    let mut sum = 0.0;
    for (i, axis) in a.iter().enumerate() {
        let x = axis.dot(q);
        let gap = (b.lo[i] as f64 - x).max(x - b.hi[i] as f64).max(0.0);
        if !gap.is_nan() {
            sum += gap * gap;
        }
    }
    let sigma2 = (0..3)
        .map(|i| (0..3).map(|j| a[i].dot(a[j]).abs()).sum::<f64>())
        .fold(0.0f64, f64::max);
    let d = (sum / sigma2).sqrt();
    volume_lower_bound(d, obb_magnitude(b).max(p.abs().max_element() as f64))
}

/// The region against every slab of the k-DOP (the first three are its axis box).
pub(crate) fn kdop_overlaps<const K: usize>(k: &Kdop<K>, region: &Aabb) -> bool {
    let ab = k.axis_box();
    if k.is_empty() || !boxes_meet(&ab, region, VOLUME_SLACK) {
        return false;
    }
    let bx = DBox::new(region);
    let tol = VOLUME_SLACK * box_magnitude(&ab).max(box_magnitude(region));
    !Kdop::<K>::DIRECTIONS
        .iter()
        .enumerate()
        .skip(3)
        .any(|(i, n)| {
            let (lo, hi) = k.slab(i);
            slab_separates(&bx, n.as_dvec3(), lo, hi, tol)
        })
}

/// The larger of the distance to the axis box and every diagonal slab's gap.
pub(crate) fn kdop_distance<const K: usize>(k: &Kdop<K>, p: Vec3) -> f32 {
    if k.is_empty() {
        return f32::INFINITY;
    }
    let ab = k.axis_box();
    let q = p.as_dvec3();
    let mut d = point_box_f64(&ab, q);
    for (i, n) in Kdop::<K>::DIRECTIONS.iter().enumerate().skip(3) {
        let (lo, hi) = k.slab(i);
        d = d.max(slab_gap(n.as_dvec3(), lo, hi, q));
    }
    volume_lower_bound(d, box_magnitude(&ab).max(p.abs().max_element() as f64))
}
