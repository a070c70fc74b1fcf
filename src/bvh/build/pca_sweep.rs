//! PCA-axis sweep: the SAH plane sweep along each node's principal axis.

use glam::Vec3;

use super::sah::{degenerate, prefers_leaf, sweep_sorted};
use super::top_down::{bounds_of, centroid_bounds, PrimRef, Split, Splitter};
use super::BuildParams;
use crate::bvh::pca::principal_axes;

/// Primitives taken as their centroids; the axis of largest extent found by principal
/// component analysis of the node's centroids ([`principal_axes`]), not among x, y, z; the
/// centroids projected onto it and sorted; and the SAH minimum found by sweeping a plane
/// along that order, costed with box areas exactly as [`Sah`](super::Sah) does.
///
/// One sort per node instead of three, so `T(n) = T(αn) + T((1−α)n) + O(n log n)`; on a
/// diagonal structure (a staircase, a tilted plate) the principal axis separates what no
/// coordinate plane can.
///
/// ```
/// use bvhrender::bvh::build::{build_top_down, BuildParams, PcaSweep};
/// use bvhrender::bvh::{volume::Aabb, Bvh};
/// use bvhrender::geometry::SpherePrim;
/// use glam::Vec3;
///
/// // Two clusters along the diagonal.
/// let balls: Vec<SpherePrim> = (0..40)
///     .map(|i| SpherePrim::new(Vec3::splat(if i < 20 { 0.0 } else { 10.0 }) + Vec3::X * (i % 20) as f32 * 0.01, 0.1))
///     .collect();
/// let params = BuildParams::new();
/// let bvh: Bvh<Aabb> = build_top_down(&balls, &params, &PcaSweep).unwrap();
/// let root = bvh.root().unwrap();
/// let mut halves: Vec<u32> = bvh.nodes()[root.range()].iter().map(|c| c.bv.max.x.round() as u32).collect();
/// halves.sort();
/// assert_eq!(halves, [0, 10]);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PcaSweep;

impl Splitter for PcaSweep {
    fn split(&self, refs: &mut [PrimRef], _depth: usize, params: &BuildParams) -> Split {
        let n = refs.len();
        let parent_area = bounds_of(refs).surface_area();
        if !(parent_area > 0.0) || centroid_bounds(refs).extent() == Vec3::ZERO {
            return degenerate(params, n);
        }
        let centroids: Vec<Vec3> = refs.iter().map(|r| r.centroid).collect();
        let axis = principal_axes(&centroids).map_or(Vec3::X, |p| p.axes[0]);
        refs.sort_unstable_by(|a, b| {
            axis.dot(a.centroid)
                .total_cmp(&axis.dot(b.centroid))
                .then(a.index.cmp(&b.index))
        });
        let best = sweep_sorted(refs, params, parent_area, 0, &mut Vec::new());
        if prefers_leaf(params, n, best.cost) {
            return Split::Leaf;
        }
        Split::At(best.position)
    }
}
