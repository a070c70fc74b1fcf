//! What loading a wide tree proves before the tree exists (see the parent module): the
//! counts against each other, then one pass from the root over nodes, leaves and blocks of
//! every kind.

use super::super::node::{
    leaf_blocks, EMPTY_CHILD, LEAF_BIT, MAX_BLOCKS, MAX_MIXED_LEAVES, MIXED_BIT, WIDTH,
};
use super::super::shapes::{MixedLeaf, Shapes};
use super::super::{ConeBlock, SphereBlock, TriBlock, WideNode};
use crate::bvh::io::LoadError;
use crate::bvh::volume::Aabb;
use crate::geometry::Primitive;

fn bad_header(field: &'static str, reason: String) -> LoadError {
    LoadError::BadHeader { field, reason }
}

/// The counts of a wide file's sections.
#[derive(Clone, Copy, Debug)]
pub(super) struct Counts {
    pub nodes: u64,
    pub tris: u64,
    pub spheres: u64,
    pub cones: u64,
    pub leaves: u64,
    pub prims: u64,
    pub depth: u32,
}

/// The counts against each other and the limits of the child codes, before anything is
/// allocated from them.
pub(super) fn check_counts(c: &Counts) -> Result<(), LoadError> {
    let blocks = c.tris.saturating_add(c.spheres).saturating_add(c.cones);
    if (c.nodes == 0) != (c.prims == 0) || (c.nodes == 0) != (blocks == 0) {
        return Err(bad_header(
            "counts",
            format!(
                "{} nodes, {blocks} blocks and {} primitives: all or none must be 0",
                c.nodes, c.prims
            ),
        ));
    }
    if c.nodes >= u64::from(LEAF_BIT) {
        return Err(bad_header(
            "node count",
            format!("{} exceeds what a child code can name", c.nodes),
        ));
    }
    if c.tris > MAX_BLOCKS as u64 {
        return Err(bad_header(
            "block count",
            format!("{} exceeds what a leaf code can name", c.tris),
        ));
    }
    if c.leaves > MAX_MIXED_LEAVES as u64 || c.leaves > c.spheres.saturating_add(c.cones) {
        return Err(bad_header(
            "mixed leaf count",
            format!(
                "{} mixed leaves for {} sphere and {} cone blocks",
                c.leaves, c.spheres, c.cones
            ),
        ));
    }
    if c.prims > blocks.saturating_mul(WIDTH as u64) || blocks > c.prims {
        return Err(bad_header(
            "primitive count",
            format!(
                "{} primitives cannot fill {blocks} blocks of 1 to {WIDTH}",
                c.prims
            ),
        ));
    }
    if u64::from(c.depth) > c.nodes || (c.nodes > 0 && c.depth == 0) {
        return Err(bad_header(
            "depth",
            format!("{} levels for {} nodes", c.depth, c.nodes),
        ));
    }
    Ok(())
}

fn bad_node(node: usize, reason: String) -> LoadError {
    LoadError::BadNode {
        node: node as u64,
        reason,
    }
}

/// The empty slot's box, bit for bit.
fn is_empty_slot<const W: usize>(n: &WideNode<W>, k: usize) -> bool {
    let e = &WideNode::<W>::EMPTY.bounds;
    (0..6).all(|p| n.bounds[p][k].to_bits() == e[p][k].to_bits())
}

/// Whether `inner` lies within `outer` (both NaN-free).
fn contains(outer: &Aabb, inner: &Aabb) -> bool {
    outer.min.cmple(inner.min).all() && inner.max.cmple(outer.max).all()
}

/// Which blocks, mixed leaves and primitives have been named so far.
struct Seen {
    tris: Vec<bool>,
    spheres: Vec<bool>,
    cones: Vec<bool>,
    leaves: Vec<bool>,
    prims: Vec<bool>,
    lanes: usize,
}

fn mark(seen: &mut [bool], i: usize, what: &str) -> Result<(), String> {
    match seen.get_mut(i) {
        None => Err(format!("names {what} {i} of {}", seen.len())),
        Some(s) if *s => Err(format!("names {what} {i}, which another leaf names")),
        Some(s) => {
            *s = true;
            Ok(())
        }
    }
}

/// A `[start, end)` range of an array of `len`, as the traversal reads it unchecked.
fn range(r: [u32; 2], len: usize, what: &str) -> Result<std::ops::Range<usize>, String> {
    let (a, b) = (r[0] as usize, r[1] as usize);
    if a > b || b > len {
        return Err(format!("names {what} {a}..{b} of {len}"));
    }
    Ok(a..b)
}

/// Everything the traversal relies on (see the module documentation), in one pass from the
/// root.
pub(super) fn check_tree<const W: usize>(
    nodes: &[WideNode<W>],
    blocks: &[TriBlock],
    shapes: &Shapes,
    prims: usize,
    depth: usize,
) -> Result<(), LoadError> {
    if nodes.is_empty() {
        return Ok(());
    }
    let bits = WideNode::<W>::ORDER_BITS;
    let mut node_seen = vec![false; nodes.len()];
    let mut seen = Seen {
        tris: vec![false; blocks.len()],
        spheres: vec![false; shapes.spheres.len()],
        cones: vec![false; shapes.cones.len()],
        leaves: vec![false; shapes.leaves.len()],
        prims: vec![false; prims],
        lanes: 0,
    };
    let mut deepest = 0;
    // (node, its level, the box of the slot naming it; none for the root)
    let mut stack: Vec<(usize, usize, Option<Aabb>)> = vec![(0, 1, None)];
    node_seen[0] = true;
    while let Some((i, level, parent_box)) = stack.pop() {
        deepest = deepest.max(level);
        let n = &nodes[i];
        for q in 0..8 {
            let mut slots = 0u32;
            for &o in &n.order {
                slots |= 1 << (o >> (q * bits) & ((1 << bits) - 1));
            }
            if slots != (1 << W) - 1 {
                return Err(bad_node(
                    i,
                    format!("the visiting order for octant {q} is no permutation of the slots"),
                ));
            }
        }
        if let Some(o) = n.order.iter().find(|&&o| o >> (8 * bits) != 0) {
            return Err(bad_node(i, format!("order word {o:#x} has unknown bits")));
        }
        // The blocks this node's leaves name were read long before (the whole section lies
        // between): ask for them all now, so that their misses overlap.
        for &code in &n.child {
            if code & (LEAF_BIT | MIXED_BIT) == LEAF_BIT {
                let r = leaf_blocks(code);
                blocks
                    .get(r)
                    .unwrap_or(&[])
                    .iter()
                    .take(4)
                    .for_each(prefetch);
            }
        }
        let mut occupied = 0;
        for k in 0..W {
            let code = n.child[k];
            if code == EMPTY_CHILD {
                if !is_empty_slot(n, k) {
                    return Err(bad_node(i, format!("empty slot {k} holds a box")));
                }
                continue;
            }
            occupied += 1;
            let b = n.child_box(k);
            if b.min.is_nan() || b.max.is_nan() || !b.min.cmple(b.max).all() {
                return Err(bad_node(
                    i,
                    format!("slot {k} holds the invalid box {:?}..{:?}", b.min, b.max),
                ));
            }
            if let Some(p) = parent_box {
                if !contains(&p, &b) {
                    return Err(bad_node(
                        i,
                        format!("slot {k}'s box reaches outside the parent's slot"),
                    ));
                }
            }
            if code & LEAF_BIT == 0 {
                let c = code as usize;
                if c >= nodes.len() || node_seen[c] {
                    return Err(bad_node(
                        i,
                        format!(
                            "slot {k} names node {c}, which {}",
                            if c >= nodes.len() {
                                format!("is past the {} nodes", nodes.len())
                            } else {
                                "has another parent (or is the root)".into()
                            }
                        ),
                    ));
                }
                // `WideBvh::refit` recomputes boxes in reverse node order, so every child
                // must come after its parent (as the compile lays nodes out); a file breaking
                // that would refit to stale boxes and lose hits.
                if c <= i {
                    return Err(bad_node(
                        i,
                        format!("slot {k} names node {c}, which comes before its parent"),
                    ));
                }
                node_seen[c] = true;
                stack.push((c, level + 1, Some(b)));
                continue;
            }
            check_leaf(code, &b, blocks, shapes, &mut seen)
                .map_err(|reason| bad_node(i, format!("slot {k} {reason}")))?;
        }
        if occupied == 0 {
            return Err(bad_node(i, "has no children".into()));
        }
    }
    let unseen = |v: &[bool]| v.iter().position(|s| !s);
    if let Some(orphan) = unseen(&node_seen) {
        return Err(LoadError::InvalidTree(format!(
            "node {orphan} is not reached from the root"
        )));
    }
    for (what, v) in [
        ("triangle block", &seen.tris),
        ("sphere block", &seen.spheres),
        ("cone block", &seen.cones),
        ("mixed leaf", &seen.leaves),
    ] {
        if let Some(b) = unseen(v) {
            return Err(LoadError::InvalidTree(format!("{what} {b} is in no leaf")));
        }
    }
    if seen.lanes != prims {
        return Err(LoadError::InvalidTree(format!(
            "the blocks hold {} primitives, the header says {prims}",
            seen.lanes
        )));
    }
    if deepest != depth {
        return Err(LoadError::InvalidTree(format!(
            "the tree is {deepest} levels deep, the header says {depth}"
        )));
    }
    Ok(())
}

/// Asks for the cache lines of a block (nothing where the platform has no hint).
#[inline(always)]
fn prefetch(b: &TriBlock) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let p = (b as *const TriBlock).cast::<i8>();
        for line in (0..std::mem::size_of::<TriBlock>()).step_by(64) {
            // SAFETY: a prefetch is a hint: it reads nothing architecturally and cannot
            // fault; `line` stays inside the live block anyway.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(line)) }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = b;
}

/// A leaf code under a slot of box `bv`: its blocks (and, for a mixed leaf, its entry of
/// the mixed leaves) in range, named by no other leaf, and sound.
fn check_leaf(
    code: u32,
    bv: &Aabb,
    blocks: &[TriBlock],
    shapes: &Shapes,
    seen: &mut Seen,
) -> Result<(), String> {
    let (tris, spheres, cones) = if code & MIXED_BIT == 0 {
        let r = leaf_blocks(code);
        let tris = range(
            [r.start as u32, r.end as u32],
            blocks.len(),
            "triangle blocks",
        )?;
        (tris, 0..0, 0..0)
    } else {
        let li = (code & (MIXED_BIT - 1)) as usize;
        mark(&mut seen.leaves, li, "mixed leaf")?;
        let leaf: &MixedLeaf = &shapes.leaves[li];
        let tris = range(leaf.tris, blocks.len(), "triangle blocks")?;
        let spheres = range(leaf.spheres, shapes.spheres.len(), "sphere blocks")?;
        let cones = range(leaf.cones, shapes.cones.len(), "cone blocks")?;
        if tris.is_empty() && spheres.is_empty() && cones.is_empty() {
            return Err(format!("names mixed leaf {li}, which holds no blocks"));
        }
        (tris, spheres, cones)
    };
    for bi in tris {
        mark(&mut seen.tris, bi, "triangle block")?;
        check_tri_block(&blocks[bi], bv).map_err(|e| format!("triangle block {bi}: {e}"))?;
        seen.lanes += lanes(
            &blocks[bi].prim,
            |l| same_tri(&blocks[bi], l),
            &mut seen.prims,
        )
        .map_err(|e| format!("triangle block {bi}: {e}"))?;
    }
    for bi in spheres {
        let b = &shapes.spheres[bi];
        mark(&mut seen.spheres, bi, "sphere block")?;
        for lane in 0..WIDTH {
            let s = b.sphere(lane);
            let sound = s.center.is_finite() && s.radius.is_finite() && s.radius >= 0.0;
            if !(sound && contains(bv, &s.bounds())) {
                return Err(format!(
                    "sphere block {bi} lane {lane} is not finite or lies outside the leaf's box"
                ));
            }
        }
        seen.lanes += lanes(&b.prim, |l| same_sphere(b, l), &mut seen.prims)
            .map_err(|e| format!("sphere block {bi}: {e}"))?;
    }
    for bi in cones {
        let b = &shapes.cones[bi];
        mark(&mut seen.cones, bi, "cone block")?;
        for (lane, c) in b.cones.iter().enumerate() {
            let finite = c.base.is_finite() && c.apex.is_finite();
            let radii = [c.base_radius, c.apex_radius];
            let sound = finite && radii.iter().all(|r| r.is_finite() && *r >= 0.0);
            if !(sound && contains(bv, &c.bounds())) {
                return Err(format!(
                    "cone block {bi} lane {lane} is not finite or lies outside the leaf's box"
                ));
            }
        }
        seen.lanes += lanes(&b.prim, |l| same_cone(b, l), &mut seen.prims)
            .map_err(|e| format!("cone block {bi}: {e}"))?;
    }
    Ok(())
}

/// A triangle block's coordinates: every one of every lane (padding lanes included) finite
/// and inside the box, in one branch-free sweep of the rows (NaN fails both comparisons).
fn check_tri_block(b: &TriBlock, bv: &Aabb) -> Result<(), String> {
    let mut inside = true;
    for vertex in &b.v {
        for (axis, row) in vertex.iter().enumerate() {
            let (lo, hi) = (bv.min[axis], bv.max[axis]);
            for &x in row {
                inside &= x.is_finite() & (x >= lo) & (x <= hi);
            }
        }
    }
    if inside {
        Ok(())
    } else {
        Err("a vertex is not finite or lies outside the leaf's box".into())
    }
}

fn same_tri(b: &TriBlock, lane: usize) -> bool {
    b.v.iter()
        .flatten()
        .all(|row| row[lane].to_bits() == row[0].to_bits())
}

fn same_sphere(b: &SphereBlock, lane: usize) -> bool {
    b.center
        .iter()
        .all(|row| row[lane].to_bits() == row[0].to_bits())
        && b.radius[lane].to_bits() == b.radius[0].to_bits()
}

fn same_cone(b: &ConeBlock, lane: usize) -> bool {
    let bits = |c: &crate::geometry::Cone| super::cone_floats(c).map(f32::to_bits);
    bits(&b.cones[lane]) == bits(&b.cones[0])
}

/// A block's primitive indices: each distinct lane's index in range and in no other lane of
/// the tree (marked in `seen`), each padding lane (lane 0's index repeated) equal to lane 0
/// (`same`). The number of distinct lanes.
fn lanes(
    prim: &[u32; WIDTH],
    same: impl Fn(usize) -> bool,
    seen: &mut [bool],
) -> Result<usize, String> {
    let mut distinct = 0;
    for (lane, &p) in prim.iter().enumerate() {
        if lane > 0 && p == prim[0] {
            if !same(lane) {
                return Err(format!(
                    "lane {lane} repeats primitive {p} with other values"
                ));
            }
            continue;
        }
        mark(seen, p as usize, "primitive").map_err(|e| format!("lane {lane} {e}"))?;
        distinct += 1;
    }
    Ok(distinct)
}
