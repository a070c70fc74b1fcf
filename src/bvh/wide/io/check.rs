//! What loading a wide tree proves before the tree exists (see the parent module): the
//! counts against each other, then the node pass — one pass from the root over the nodes,
//! run as soon as they are read — which tells the block checks (`blocks.rs`) which box each
//! triangle block must lie in, so that each block is checked as it arrives, while it is in
//! cache.

use super::super::node::{
    leaf_blocks, EMPTY_CHILD, LEAF_BIT, MAX_BLOCKS, MAX_MIXED_LEAVES, MIXED_BIT, WIDTH,
};
use super::super::WideNode;
use crate::bvh::io::LoadError;
use crate::bvh::volume::Aabb;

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

pub(super) fn bad_node(node: usize, reason: String) -> LoadError {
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

/// Whether every slot's box passes the per-slot checks of [`NodeChecks`] — in an empty slot
/// the empty box bit for bit, in an occupied one no NaN, min ≤ max and (below the root)
/// within the `parent` slot's box — row by row over all slots at once, without their
/// branches: the common case, settled in a few vector compares. Only a node that fails is
/// checked slot by slot, for the message.
fn boxes_sound<const W: usize>(n: &WideNode<W>, parent: Option<&Aabb>) -> bool {
    let (inf, neg_inf) = (f32::INFINITY.to_bits(), f32::NEG_INFINITY.to_bits());
    let mut ok = [true; W];
    for axis in 0..3 {
        let (lo, hi) = (&n.bounds[2 * axis], &n.bounds[2 * axis + 1]);
        let (plo, phi) = parent.map_or((f32::NEG_INFINITY, f32::INFINITY), |p| {
            (p.min[axis], p.max[axis])
        });
        for k in 0..W {
            // A NaN fails every comparison.
            let occupied = lo[k] <= hi[k] && lo[k] >= plo && hi[k] <= phi;
            let empty = lo[k].to_bits() == inf && hi[k].to_bits() == neg_inf;
            ok[k] &= if n.child[k] == EMPTY_CHILD {
                empty
            } else {
                occupied
            };
        }
    }
    ok.iter().all(|&x| x)
}

/// No leaf code names this block or mixed leaf (yet).
pub(super) const UNNAMED: u64 = u64::MAX;

/// What the node pass proved and leaves to the block checks: per triangle block and per
/// mixed leaf, the slot (`node·W + k`) of the one leaf code naming it, or [`UNNAMED`] (a
/// triangle block a mixed leaf names, checked once the mixed leaves are read, or one that no
/// leaf names, which is an error then).
pub(super) struct Plan {
    pub tri_slot: Vec<u64>,
    pub mixed_slot: Vec<u64>,
}

/// The slot a plan names, as `(node, k)`.
pub(super) fn slot_of<const W: usize>(slot: u64) -> (usize, usize) {
    ((slot / W as u64) as usize, (slot % W as u64) as usize)
}

fn name(seen: &mut [u64], i: usize, slot: u64, what: &str) -> Result<(), String> {
    match seen.get_mut(i) {
        None => Err(format!("names {what} {i} of {}", seen.len())),
        Some(s) if *s != UNNAMED => Err(format!("names {what} {i}, which another leaf names")),
        Some(s) => {
            *s = slot;
            Ok(())
        }
    }
}

/// The node pass: everything about the nodes that the traversal relies on (see the module
/// documentation), fed the nodes in storage order — as they arrive, or all at once. Storage
/// order is a valid order to check them in because every child is stored after its parent
/// (checked here too): a node's parent has named it, with its slot's box and its level,
/// before the node itself is checked. Checked per node: the orders, the empty and occupied
/// slots' boxes, each node named exactly once and by a node before it, each leaf code's
/// blocks or mixed leaf in range and named by no other code; at the end, the depth.
pub(super) struct NodeChecks<const W: usize> {
    plan: Plan,
    /// Per node: the box of the slot naming it and its level (root 1), or level 0 while no
    /// node has named it.
    above: Vec<(Aabb, u32)>,
    deepest: u32,
    depth: u32,
}

impl<const W: usize> NodeChecks<W> {
    /// The pass over a file of these counts. Allocates per node, per triangle block and per
    /// mixed leaf: call it only once the counts are known to fit the input.
    pub fn new(counts: &Counts) -> Self {
        let mut above = vec![(Aabb::EMPTY, 0); counts.nodes as usize];
        if let Some(root) = above.first_mut() {
            root.1 = 1;
        }
        Self {
            plan: Plan {
                tri_slot: vec![UNNAMED; counts.tris as usize],
                mixed_slot: vec![UNNAMED; counts.leaves as usize],
            },
            above,
            deepest: 0,
            depth: counts.depth,
        }
    }

    /// Nodes `first..first + nodes.len()`.
    pub fn nodes(&mut self, first: usize, nodes: &[WideNode<W>]) -> Result<(), LoadError> {
        for (j, n) in nodes.iter().enumerate() {
            self.node(first + j, n)?;
        }
        Ok(())
    }

    fn node(&mut self, i: usize, n: &WideNode<W>) -> Result<(), LoadError> {
        let (parent_box, level) = self.above[i];
        if level == 0 {
            return Err(bad_node(
                i,
                "is named by no node stored before it: a node must come after its parent, \
                 and be reached from the root"
                    .into(),
            ));
        }
        self.deepest = self.deepest.max(level);
        let bits = WideNode::<W>::ORDER_BITS;
        // Per octant, the slots the order words name, all octants at once.
        let mut named = [0u32; 8];
        let mut unknown = 0;
        for &o in &n.order {
            for (q, slots) in named.iter_mut().enumerate() {
                *slots |= 1 << (o >> (q as u32 * bits) & ((1 << bits) - 1));
            }
            unknown |= o >> (8 * bits);
        }
        if let Some(q) = named.iter().position(|&slots| slots != (1 << W) - 1) {
            return Err(bad_node(
                i,
                format!("the visiting order for octant {q} is no permutation of the slots"),
            ));
        }
        if unknown != 0 {
            let o = n.order.iter().find(|&&o| o >> (8 * bits) != 0);
            let o = o.copied().unwrap_or(unknown);
            return Err(bad_node(i, format!("order word {o:#x} has unknown bits")));
        }
        let sound = boxes_sound(n, (i > 0).then_some(&parent_box));
        let mut occupied = 0;
        for k in 0..W {
            let code = n.child[k];
            if code == EMPTY_CHILD {
                if !sound && !is_empty_slot(n, k) {
                    return Err(bad_node(i, format!("empty slot {k} holds a box")));
                }
                continue;
            }
            occupied += 1;
            let b = n.child_box(k);
            if !sound && (b.min.is_nan() || b.max.is_nan() || !b.min.cmple(b.max).all()) {
                return Err(bad_node(
                    i,
                    format!("slot {k} holds the invalid box {:?}..{:?}", b.min, b.max),
                ));
            }
            if !sound && i > 0 && !parent_box.contains_box(&b) {
                return Err(bad_node(
                    i,
                    format!("slot {k}'s box reaches outside the parent's slot"),
                ));
            }
            let slot = (i * W + k) as u64;
            if code & LEAF_BIT != 0 {
                let plan = &mut self.plan;
                let named = if code & MIXED_BIT == 0 {
                    let r = leaf_blocks(code);
                    let len = plan.tri_slot.len();
                    if r.end > len {
                        Err(format!(
                            "names triangle blocks {}..{} of {len}",
                            r.start, r.end
                        ))
                    } else {
                        r.into_iter()
                            .try_for_each(|bi| name(&mut plan.tri_slot, bi, slot, "triangle block"))
                    }
                } else {
                    let li = (code & (MIXED_BIT - 1)) as usize;
                    name(&mut plan.mixed_slot, li, slot, "mixed leaf")
                };
                named.map_err(|reason| bad_node(i, format!("slot {k} {reason}")))?;
                continue;
            }
            let c = code as usize;
            let named = if c >= self.above.len() {
                Some(format!("is past the {} nodes", self.above.len()))
            } else if c <= i {
                // `WideBvh::refit` recomputes boxes in reverse node order, so every child
                // must come after its parent (as the compile lays nodes out); a file breaking
                // that would refit to stale boxes and lose hits. It also makes storage
                // order an order in which parents are checked first.
                Some("comes before its parent (or is the root)".into())
            } else if self.above[c].1 != 0 {
                Some("has another parent".into())
            } else {
                self.above[c] = (b, level + 1);
                None
            };
            if let Some(reason) = named {
                return Err(bad_node(
                    i,
                    format!("slot {k} names node {c}, which {reason}"),
                ));
            }
        }
        if occupied == 0 {
            return Err(bad_node(i, "has no children".into()));
        }
        Ok(())
    }

    /// The depth, once every node has been checked; what the blocks' checks need.
    pub fn finish(self) -> Result<Plan, LoadError> {
        if self.deepest != self.depth {
            return Err(LoadError::InvalidTree(format!(
                "the tree is {} levels deep, the header says {}",
                self.deepest, self.depth
            )));
        }
        Ok(self.plan)
    }
}
