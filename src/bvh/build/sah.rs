//! Full-sweep SAH: every centroid position on every axis is a candidate plane.

use super::top_down::{bounds_of, centroid_bounds, PrimRef, Split, Splitter};
use super::BuildParams;
use crate::bvh::volume::Aabb;

/// The surface-area heuristic (Goldsmith & Salmon 1987; MacDonald & Booth 1990) evaluated
/// exactly: primitives are sorted along each axis and every split between neighbours is
/// costed as `C_trav + C_isect · (A_L·n_L + A_R·n_R) / A`. O(n log n) per node, the
/// reference the binned variant approximates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Sah;

/// The best candidate so far: cost, then distance from the middle (to keep ties balanced).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Candidate {
    pub cost: f32,
    pub imbalance: usize,
    pub axis: usize,
    pub position: usize,
}

impl Candidate {
    pub(crate) const NONE: Self = Self {
        cost: f32::INFINITY,
        imbalance: usize::MAX,
        axis: 0,
        position: 0,
    };

    pub(crate) fn better_than(&self, other: &Self) -> bool {
        self.cost < other.cost || (self.cost == other.cost && self.imbalance < other.imbalance)
    }
}

/// The SAH cost of a split, relative to the parent's area.
#[inline]
pub(crate) fn split_cost(
    params: &BuildParams,
    parent_area: f32,
    left: (f32, usize),
    right: (f32, usize),
) -> f32 {
    let weighted = left.0 * left.1 as f32 + right.0 * right.1 as f32;
    params.traversal_cost + params.intersection_cost * weighted / parent_area
}

/// Whether a node of `n` primitives whose best split costs `best_split` becomes a leaf: the
/// stopping criteria shared by the SAH builders (see [`BuildParams::sah_leaf_termination`]).
#[inline]
pub(crate) fn prefers_leaf(params: &BuildParams, n: usize, best_split: f32) -> bool {
    n <= params.max_leaf_size
        && (!params.sah_leaf_termination || params.intersection_cost * n as f32 <= best_split)
}

/// What a SAH splitter returns for a node it cannot weigh (no area, or coincident centroids,
/// so no plane separates anything): a leaf when the size allows, else the framework's median.
#[inline]
pub(crate) fn degenerate(params: &BuildParams, n: usize) -> Split {
    if n <= params.max_leaf_size {
        Split::Leaf
    } else {
        Split::At(0)
    }
}

/// The cheapest split of `refs` in its current order: every boundary between neighbours is a
/// candidate, costed with box areas swept from both ends. `axis` only labels the result.
/// `right_areas` is scratch space, reused across calls to save allocations.
pub(crate) fn sweep_sorted(
    refs: &[PrimRef],
    params: &BuildParams,
    parent_area: f32,
    axis: usize,
    right_areas: &mut Vec<f32>,
) -> Candidate {
    let n = refs.len();
    right_areas.clear();
    right_areas.resize(n, 0.0);
    let mut acc = Aabb::EMPTY;
    for i in (1..n).rev() {
        acc = acc.union(refs[i].bounds);
        right_areas[i] = acc.surface_area();
    }
    let mut best = Candidate::NONE;
    let mut left = Aabb::EMPTY;
    for i in 1..n {
        left = left.union(refs[i - 1].bounds);
        let candidate = Candidate {
            cost: split_cost(
                params,
                parent_area,
                (left.surface_area(), i),
                (right_areas[i], n - i),
            ),
            imbalance: i.abs_diff(n / 2),
            axis,
            position: i,
        };
        if candidate.better_than(&best) {
            best = candidate;
        }
    }
    best
}

impl Splitter for Sah {
    fn split(&self, refs: &mut [PrimRef], _depth: usize, params: &BuildParams) -> Split {
        let n = refs.len();
        let parent_area = bounds_of(refs).surface_area();
        if !(parent_area > 0.0) || centroid_bounds(refs).extent() == glam::Vec3::ZERO {
            // No area to weigh, or no plane between coincident centroids: sorting would be
            // wasted.
            return degenerate(params, n);
        }
        let mut best = Candidate::NONE;
        let mut scratch = Vec::new();
        for axis in 0..3 {
            refs.sort_unstable_by(|a, b| a.cmp_on(b, axis));
            let candidate = sweep_sorted(refs, params, parent_area, axis, &mut scratch);
            if candidate.better_than(&best) {
                best = candidate;
            }
        }
        if prefers_leaf(params, n, best.cost) {
            return Split::Leaf;
        }
        if best.axis != 2 {
            refs.sort_unstable_by(|a, b| a.cmp_on(b, best.axis));
        }
        Split::At(best.position)
    }
}
