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

use crate::bvh::build::{BuildError, BuildParams};
use crate::bvh::volume::Aabb;
use crate::bvh::{Bvh, Node};
use crate::geometry::{Primitive, Triangle};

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
pub(crate) fn build(tris: &[Triangle], params: &BuildParams) -> Result<Bvh<Aabb>, BuildError> {
    if tris.len() >= u32::MAX as usize {
        return Err(BuildError::TooManyPrimitives(tris.len()));
    }
    let mut refs = Vec::with_capacity(tris.len());
    let mut bounds = Aabb::EMPTY;
    let mut centres = Aabb::EMPTY;
    for (index, t) in tris.iter().enumerate() {
        if !t.is_finite() {
            return Err(BuildError::NonFinite { index });
        }
        let b = t.bounds();
        let r = Ref {
            min: b.min.into(),
            max: b.max.into(),
            index: index as u32,
        };
        bounds = bounds.union(b);
        centres = centres.grow(r.centre().into());
        refs.push(r);
    }
    if refs.is_empty() {
        return Ok(Bvh::empty());
    }
    let tree = subtree(&mut refs, 0, bounds, centres, params);
    Ok(Bvh {
        nodes: tree.nodes,
        prim_indices: refs.iter().map(|r| r.index).collect(),
    })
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
    let mut it = sub.nodes.into_iter();
    nodes[at] = fix(it.next().expect("a subtree has a root"));
    nodes.extend(it.map(fix));
}

type Side = (Aabb, Aabb);

/// Two bin tables (three axes each), reused from node to node: primitives alternate between
/// them, so that two in a row falling into the same bin — the usual case, as neighbours in
/// the array are neighbours in space — do not wait on each other's store.
type Tables = [[[Bin; MAX_BINS]; 3]; 2];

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
    // No more bins than primitives (but at least 4): a small node's plane sweep over empty
    // bins was a fifth of the build; the SAH of the trees is unchanged to 0.05 %.
    let bins = params.bins.clamp(2, MAX_BINS).min(n.max(4));
    let mut best: Option<(f32, usize, usize)> = None; // (weighted area, axis, plane)
    let cmin = Vec3A::from(centres.min);
    // Per axis, bins per unit of centre coordinate (0 for a flat axis: everything in bin 0).
    let scale = Vec3A::select(
        Vec3A::from(extent).cmpgt(Vec3A::ZERO),
        Vec3A::splat(bins as f32) / Vec3A::from(extent),
        Vec3A::ZERO,
    );
    let last = bins - 1;
    // The bins of a centre on all three axes at once: in [0, bins] before the clamp, so the
    // truncating conversion is exact and never saturates.
    let bin_of = |c: Vec3A| {
        let b = ((c - cmin) * scale).as_uvec3();
        [
            (b.x as usize).min(last),
            (b.y as usize).min(last),
            (b.z as usize).min(last),
        ]
    };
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
        if two {
            let mut pairs = refs.chunks_exact(2);
            for pair in &mut pairs {
                add(t0, bin_of(pair[0].centre()), &pair[0]);
                add(t1, bin_of(pair[1].centre()), &pair[1]);
            }
            for r in pairs.remainder() {
                add(t0, bin_of(r.centre()), r);
            }
            for (a0, a1) in t0.iter_mut().zip(t1.iter()) {
                for (b0, b1) in a0[..bins].iter_mut().zip(&a1[..bins]) {
                    b0.bounds = b0.bounds.union(b1.bounds);
                    b0.count += b1.count;
                }
            }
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
        Some((_, axis, plane)) => Some(partition(refs, |r| bin_of(r.centre())[axis] < plane)),
        // No plane separates anything (coincident centres, or no area): halve in order.
        None => {
            let k = n / 2;
            let side = |rs: &[Ref]| {
                let (mut b, mut c) = (Box3::EMPTY, Box3::EMPTY);
                for r in rs {
                    b.grow_ref(r);
                    c.grow(r.centre());
                }
                (b.aabb(), c.aabb())
            };
            let (l, r) = refs.split_at(k);
            Some((k, side(l), side(r)))
        }
    }
}

/// Moves the refs for which `left` holds to the front (from both ends); returns how many
/// there are and each side's box and centroid box.
fn partition(refs: &mut [Ref], left: impl Fn(&Ref) -> bool) -> (usize, Side, Side) {
    let (mut lb, mut lc, mut rb, mut rc) = (Box3::EMPTY, Box3::EMPTY, Box3::EMPTY, Box3::EMPTY);
    let (mut i, mut j) = (0usize, refs.len());
    while i < j {
        let r = refs[i];
        if left(&r) {
            lb.grow_ref(&r);
            lc.grow(r.centre());
            i += 1;
        } else {
            j -= 1;
            rb.grow_ref(&r);
            rc.grow(r.centre());
            refs.swap(i, j);
        }
    }
    (i, (lb.aabb(), lc.aabb()), (rb.aabb(), rc.aabb()))
}
