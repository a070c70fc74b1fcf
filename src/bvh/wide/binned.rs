//! A binned SAH builder made for speed: the same cost model and stopping rule as
//! [`crate::bvh::build::BinnedSah`], with the work per node cut to what the SAH needs.
//!
//! Where the generic framework bins each axis in its own pass, recomputes every node's box
//! and centroid box from its primitives, and refits every node's volume from the primitives
//! once more at the end, this one
//!
//! - bins all three axes in one pass over a compact array of boxes and centres;
//! - takes each child's box from the bins (a union of its primitives' boxes, so exact) and
//!   its centroid box from the partition pass, which touches every primitive anyway;
//! - writes the finished binary tree directly, no refit;
//! - with the `parallel` feature, builds the two halves of a large node (`PARALLEL_MIN`
//!   primitives or more) with `rayon::join`, each into its own node array, spliced after.
//!
//! Centroids are box centres (the generic builders use vertex means), and the degenerate
//! fallback is a split in half in the current order; otherwise the decisions are the SAH's.

use glam::Vec3A;

use super::compile::LeafPrims;
use crate::bvh::build::{BuildError, BuildParams};
use crate::bvh::volume::Aabb;
use crate::bvh::{Bvh, Node};

/// Nodes at least this large are split into parallel tasks (with `parallel`).
#[cfg(feature = "parallel")]
const PARALLEL_MIN: usize = 8192;

/// The most bins used, whatever [`BuildParams::bins`] says (a fixed array per axis).
const MAX_BINS: usize = 32;

/// A primitive's box in SIMD registers (`Vec3A`), and its index.
#[derive(Clone, Copy)]
struct Ref {
    min: Vec3A,
    max: Vec3A,
    index: u32,
}

impl Ref {
    #[inline(always)]
    fn centre(&self) -> Vec3A {
        (self.min + self.max) * 0.5
    }
}

/// A box in SIMD registers.
#[derive(Clone, Copy)]
struct Box3 {
    min: Vec3A,
    max: Vec3A,
}

impl Box3 {
    const EMPTY: Self = Self {
        min: Vec3A::INFINITY,
        max: Vec3A::NEG_INFINITY,
    };
    #[inline(always)]
    fn grow_ref(&mut self, r: &Ref) {
        self.min = self.min.min(r.min);
        self.max = self.max.max(r.max);
    }
    #[inline(always)]
    fn grow(&mut self, p: Vec3A) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }
    #[inline(always)]
    fn union(self, o: Self) -> Self {
        Self {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }
    #[inline(always)]
    fn area(&self) -> f32 {
        let e = (self.max - self.min).max(Vec3A::ZERO);
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }
    fn aabb(&self) -> Aabb {
        Aabb::new(self.min.into(), self.max.into())
    }
}

#[derive(Clone, Copy)]
struct Bin {
    bounds: Box3,
    count: u32,
}

const EMPTY_BIN: Bin = Bin {
    bounds: Box3::EMPTY,
    count: 0,
};

/// A subtree under construction: its nodes (root first) and the primitive order of its range.
struct Subtree {
    nodes: Vec<Node<Aabb>>,
}

/// Builds a binary tree over `tris` (checked as [`crate::bvh::Bvh::build`] checks them).
pub(crate) fn build<S: LeafPrims + ?Sized>(
    tris: &S,
    params: &BuildParams,
) -> Result<Bvh<Aabb>, BuildError> {
    if tris.count() >= u32::MAX as usize {
        return Err(BuildError::TooManyPrimitives(tris.count()));
    }
    let (mut refs, bounds, centres) = refs_of(tris)?;
    if refs.is_empty() {
        return Ok(Bvh::empty());
    }
    let tree = subtree(&mut refs, 0, bounds, centres, params);
    Ok(Bvh {
        nodes: tree.nodes,
        prim_indices: indices_of(&refs),
    })
}

/// The refs' primitive indices, in order (on all threads with `parallel`).
fn indices_of(refs: &[Ref]) -> Vec<u32> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        let mut out = Vec::with_capacity(refs.len());
        refs.par_iter().map(|r| r.index).collect_into_vec(&mut out);
        out
    }
    #[cfg(not(feature = "parallel"))]
    refs.iter().map(|r| r.index).collect()
}

/// Each triangle's box and index, and the boxes of all boxes and all centres: the first
/// non-finite triangle is an error.
#[cfg(not(feature = "parallel"))]
fn refs_of<S: LeafPrims + ?Sized>(tris: &S) -> Result<(Vec<Ref>, Aabb, Aabb), BuildError> {
    let n = tris.count();
    if let Some(index) = (0..n).position(|i| !tris.is_finite(i)) {
        return Err(BuildError::NonFinite { index });
    }
    let refs: Vec<Ref> = (0..n).map(|i| ref_of(i, tris.bounds(i))).collect();
    let (b, c) = side_boxes(&refs);
    Ok((refs, b, c))
}

/// [`refs_of`] on all threads: the refs in order, the boxes as unions, so the same values
/// for any number of threads (a union of boxes is exact in any order). The serial loop was
/// a tenth of the 4.8M-triangle build on one thread.
#[cfg(feature = "parallel")]
fn refs_of<S: LeafPrims + ?Sized>(tris: &S) -> Result<(Vec<Ref>, Aabb, Aabb), BuildError> {
    use rayon::prelude::*;
    let n = tris.count();
    if let Some(index) = (0..n)
        .into_par_iter()
        .position_first(|i| !tris.is_finite(i))
    {
        return Err(BuildError::NonFinite { index });
    }
    let mut refs = Vec::with_capacity(n);
    (0..n)
        .into_par_iter()
        .map(|i| ref_of(i, tris.bounds(i)))
        .collect_into_vec(&mut refs);
    let (b, c) = side_boxes(&refs);
    Ok((refs, b, c))
}

#[inline(always)]
fn ref_of(index: usize, b: Aabb) -> Ref {
    Ref {
        min: b.min.into(),
        max: b.max.into(),
        index: index as u32,
    }
}

/// The subtree over `refs` (which start at `offset` in the whole array), with their box and
/// centroid box given.
fn subtree(
    refs: &mut [Ref],
    offset: usize,
    bounds: Aabb,
    centres: Aabb,
    params: &BuildParams,
) -> Subtree {
    let mut nodes = vec![Node {
        bv: bounds,
        first: offset as u32,
        count: refs.len() as u32,
        is_leaf: true,
    }];
    // (node, range start within `refs`, end, centroid box)
    let mut work = vec![(0usize, 0usize, refs.len(), centres)];
    let mut table = Box::new([[[EMPTY_BIN; MAX_BINS]; 3]; 2]);
    while let Some((node, start, end, centres)) = work.pop() {
        let slice = &mut refs[start..end];
        let Some((k, left, right)) = split(slice, nodes[node].bv, centres, params, &mut table)
        else {
            continue;
        };
        let (lb, lc, rb, rc) = (left.0, left.1, right.0, right.1);
        let first = nodes.len();
        nodes[node].first = first as u32;
        nodes[node].count = 2;
        nodes[node].is_leaf = false;
        let leaf = |bv, s: usize, e: usize| Node {
            bv,
            first: (offset + s) as u32,
            count: (e - s) as u32,
            is_leaf: true,
        };
        nodes.push(leaf(lb, start, start + k));
        nodes.push(leaf(rb, start + k, end));
        #[cfg(feature = "parallel")]
        if end - start >= PARALLEL_MIN {
            // Both halves as parallel tasks, spliced in below their (placed) roots.
            let (l, r) = slice.split_at_mut(k);
            let (ls, rs) = rayon::join(
                || subtree(l, offset + start, lb, lc, params),
                || subtree(r, offset + start + k, rb, rc, params),
            );
            splice(&mut nodes, first, ls);
            splice(&mut nodes, first + 1, rs);
            continue;
        }
        work.push((first + 1, start + k, end, rc));
        work.push((first, start, start + k, lc));
    }
    Subtree { nodes }
}

/// Puts a subtree's root in place of node `at` and appends the rest, shifting its child
/// indices.
#[cfg(feature = "parallel")]
fn splice(nodes: &mut Vec<Node<Aabb>>, at: usize, sub: Subtree) {
    let shift = nodes.len() as u32 - 1;
    let fix = |mut n: Node<Aabb>| {
        if !n.is_leaf {
            n.first += shift;
        }
        n
    };
    // The top levels' subtrees are most of the tree, and copying them was serial: a copy
    // of the whole node array at the root, after both halves were built.
    if sub.nodes.len() >= SPLICE_PARALLEL_MIN && rayon::current_num_threads() > 1 {
        use rayon::prelude::*;
        nodes[at] = fix(sub.nodes[0].clone());
        nodes.par_extend(sub.nodes.into_par_iter().skip(1).map(fix));
        return;
    }
    // `next` then the rest (not `skip(1)`): the rest keeps its exact length, so `extend`
    // copies without a capacity check per node.
    let mut it = sub.nodes.into_iter();
    nodes[at] = fix(it.next().expect("a subtree has a root"));
    nodes.extend(it.map(fix));
}

/// Subtrees of at least this many nodes are spliced in parallel chunks.
#[cfg(feature = "parallel")]
const SPLICE_PARALLEL_MIN: usize = 1 << 15;

type Side = (Aabb, Aabb);

/// Two bin tables (three axes each), reused from node to node: primitives alternate between
/// them, so that two in a row falling into the same bin — the usual case, as neighbours in
/// the array are neighbours in space — do not wait on each other's store.
type Tables = [[[Bin; MAX_BINS]; 3]; 2];

/// Adds table `b`'s first `bins` bins of each axis into `a`'s.
#[inline(always)]
fn merge(a: &mut [[Bin; MAX_BINS]; 3], b: &[[Bin; MAX_BINS]; 3], bins: usize) {
    for (a0, a1) in a.iter_mut().zip(b.iter()) {
        for (b0, b1) in a0[..bins].iter_mut().zip(&a1[..bins]) {
            b0.bounds = b0.bounds.union(b1.bounds);
            b0.count += b1.count;
        }
    }
}

/// Nodes at least this large are binned, and their boxes taken, in parallel chunks (with
/// `parallel`): the top levels, where too few subtrees run side by side to use the threads.
#[cfg(feature = "parallel")]
const PARALLEL_SCAN_MIN: usize = 1 << 17;

/// Below this many primitives a node is binned into one table (clearing the second costs
/// more than it saves).
const TWO_TABLES_MIN: usize = 64;

/// Decides a node: `None` for a leaf, else the split point after partitioning `refs` in
/// place, with each side's box and centroid box.
fn split(
    refs: &mut [Ref],
    bounds: Aabb,
    centres: Aabb,
    params: &BuildParams,
    tables: &mut Tables,
) -> Option<(usize, Side, Side)> {
    let n = refs.len();
    if n <= 1 {
        return None;
    }
    let max_leaf = params.max_leaf_size.max(1);
    let parent_area = bounds.surface_area();
    let extent = centres.max - centres.min;
    // No more bins than a quarter of the primitives (but at least 4): a small node's plane
    // sweep over mostly empty bins was a fifth of the build. Against one bin per primitive
    // this took 5–11 % off the build and raised the trees' SAH by 0.3–0.7 %.
    let bins = params.bins.clamp(2, MAX_BINS).min((n / 4).max(4));
    let mut best: Option<(f32, usize, usize)> = None; // (weighted area, axis, plane)
    let cmin = Vec3A::from(centres.min);
    // Per axis, bins per unit of centre coordinate (0 for a flat axis: everything in bin 0).
    let scale = Vec3A::select(
        Vec3A::from(extent).cmpgt(Vec3A::ZERO),
        Vec3A::splat(bins as f32) / Vec3A::from(extent),
        Vec3A::ZERO,
    );
    let last = (bins - 1) as f32;
    // The bins of a centre on all three axes at once: the scaled offset is in [0, bins], so
    // clamped to the last bin and truncated it is the bin (see `truncate3`).
    let bin_of = |c: Vec3A| truncate3(((c - cmin) * scale).min(Vec3A::splat(last)));
    // Whether a centre's bin on `axis` is below `plane`, decided as `bin_of` decides it: for
    // an offset x ≥ 0 and a whole plane ≤ the last bin, min(x, last) truncates below the
    // plane exactly when x < plane — one compare, no conversion.
    let below =
        |c: Vec3A, axis: usize, plane: usize| (c[axis] - cmin[axis]) * scale[axis] < plane as f32;
    if parent_area > 0.0 && extent.max_element() > 0.0 {
        let two = n >= TWO_TABLES_MIN;
        for table in &mut tables[..1 + two as usize] {
            for axis in table.iter_mut() {
                axis[..bins].fill(EMPTY_BIN);
            }
        }
        #[inline(always)]
        fn add(table: &mut [[Bin; MAX_BINS]; 3], b: [usize; 3], r: &Ref) {
            for (axis, &bin) in table.iter_mut().zip(&b) {
                let bin = &mut axis[bin];
                bin.bounds.grow_ref(r);
                bin.count += 1;
            }
        }
        let [t0, t1] = &mut *tables;
        #[cfg(feature = "parallel")]
        let serial = if n >= PARALLEL_SCAN_MIN {
            use rayon::prelude::*;
            // Chunks binned on their own and merged: bins are unions and counts, so the
            // same table for any number of threads.
            let empty = || [[EMPTY_BIN; MAX_BINS]; 3];
            *t0 = refs
                .par_chunks(PARALLEL_SCAN_MIN / 4)
                .map(|chunk| {
                    let mut t = empty();
                    for r in chunk {
                        add(&mut t, bin_of(r.centre()), r);
                    }
                    t
                })
                .reduce(empty, |mut a, b| {
                    merge(&mut a, &b, bins);
                    a
                });
            false
        } else {
            true
        };
        #[cfg(not(feature = "parallel"))]
        let serial = true;
        if !serial {
        } else if two {
            let mut pairs = refs.chunks_exact(2);
            for pair in &mut pairs {
                add(t0, bin_of(pair[0].centre()), &pair[0]);
                add(t1, bin_of(pair[1].centre()), &pair[1]);
            }
            for r in pairs.remainder() {
                add(t0, bin_of(r.centre()), r);
            }
            merge(t0, t1, bins);
        } else {
            for r in refs.iter() {
                add(t0, bin_of(r.centre()), r);
            }
        }
        for (a, t) in t0.iter().enumerate() {
            if !(extent[a] > 0.0) {
                continue;
            }
            let mut right = [(0.0f32, 0u32); MAX_BINS];
            let mut acc = EMPTY_BIN;
            for i in (1..bins).rev() {
                acc.bounds = acc.bounds.union(t[i].bounds);
                acc.count += t[i].count;
                right[i] = (acc.bounds.area(), acc.count);
            }
            let mut left = EMPTY_BIN;
            for plane in 1..bins {
                left.bounds = left.bounds.union(t[plane - 1].bounds);
                left.count += t[plane - 1].count;
                let (ra, rn) = right[plane];
                if left.count == 0 || rn == 0 {
                    continue;
                }
                // The cost is monotone in `weighted`: compare that, and divide once at the
                // end (the division per plane was a tenth of the build's time).
                let weighted = left.bounds.area() * left.count as f32 + ra * rn as f32;
                if best.is_none_or(|(w, _, _)| weighted < w) {
                    best = Some((weighted, a, plane));
                }
            }
        }
    }
    let best = best.map(|(weighted, a, plane)| {
        let cost = params.traversal_cost + params.intersection_cost * weighted / parent_area;
        (cost, a, plane)
    });
    let leaf_ok = n <= max_leaf;
    match best {
        Some((cost, _, _))
            if leaf_ok
                && (!params.sah_leaf_termination
                    || params.intersection_cost * n as f32 <= cost) =>
        {
            None
        }
        None if leaf_ok => None,
        Some((_, axis, plane)) => Some(partition(refs, |r| below(r.centre(), axis, plane))),
        // No plane separates anything (coincident centres, or no area): halve in order.
        None => {
            let k = n / 2;
            let (l, r) = refs.split_at(k);
            Some((k, side_boxes(l), side_boxes(r)))
        }
    }
}

/// The lanes of `v` (whole-number-valued or not, each in `[0, 2³¹)`) truncated to integers.
/// One SSE2 conversion for the three lanes: glam's `as_uvec3` converts lane by lane with
/// saturation checks, and those were a tenth of the build.
#[inline(always)]
fn truncate3(v: Vec3A) -> [usize; 3] {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{__m128, _mm_cvtsi128_si32, _mm_cvttps_epi32, _mm_shuffle_epi32};
        // SAFETY: SSE2 is part of x86_64.
        unsafe {
            let i = _mm_cvttps_epi32(__m128::from(v));
            [
                _mm_cvtsi128_si32(i) as usize,
                _mm_cvtsi128_si32(_mm_shuffle_epi32::<0x55>(i)) as usize,
                _mm_cvtsi128_si32(_mm_shuffle_epi32::<0xAA>(i)) as usize,
            ]
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        [v.x as usize, v.y as usize, v.z as usize]
    }
}

/// Moves the refs for which `left` holds to the front; returns how many there are and each
/// side's box and centroid box.
///
/// Nodes of [`PARTITION_CHUNKED_MIN`] refs or more take the chunked partition (parallel with
/// `parallel`), the others the serial block partition (`partition.rs` has both). The choice
/// depends on the node's size alone, so the tree is the same with any number of threads and
/// without `parallel`. The boxes are then taken in one pass over each side, branch-free.
fn partition(refs: &mut [Ref], left: impl Fn(&Ref) -> bool + Sync) -> (usize, Side, Side) {
    let k = if refs.len() >= PARTITION_CHUNKED_MIN {
        super::partition::chunked(refs, &left)
    } else {
        super::partition::in_blocks(refs, &left)
    };
    (k, side_boxes(&refs[..k]), side_boxes(&refs[k..]))
}

/// Nodes at least this large are partitioned in chunks ([`super::partition::chunked`]):
/// the serial partition of the root and the top levels was, by the profile, the part of
/// the binned build that ran on one thread on a 4.8M-triangle mesh.
const PARTITION_CHUNKED_MIN: usize = 1 << 17;

/// The box and the centroid box of `refs` (in parallel chunks for the top levels' large
/// nodes, with `parallel`: unions, so the same boxes for any number of threads).
fn side_boxes(refs: &[Ref]) -> Side {
    #[cfg(feature = "parallel")]
    if refs.len() >= PARALLEL_SCAN_MIN {
        use rayon::prelude::*;
        let (b, c) = refs
            .par_chunks(PARALLEL_SCAN_MIN / 4)
            .map(side_box3)
            .reduce(
                || (Box3::EMPTY, Box3::EMPTY),
                |(b0, c0), (b1, c1)| (b0.union(b1), c0.union(c1)),
            );
        return (b.aabb(), c.aabb());
    }
    let (b, c) = side_box3(refs);
    (b.aabb(), c.aabb())
}

fn side_box3(refs: &[Ref]) -> (Box3, Box3) {
    let (mut b, mut c) = (Box3::EMPTY, Box3::EMPTY);
    for r in refs {
        b.grow_ref(r);
        c.grow(r.centre());
    }
    (b, c)
}
