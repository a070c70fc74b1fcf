//! Reinsertion: a post-pass that improves a binary tree's topology by moving whole subtrees
//! (Bittner, Hapala & Havran 2013, "Fast insertion-based optimization of bounding volume
//! hierarchies"; batched as in Meister & Bittner 2018, "Parallel reinsertion for bounding
//! volume hierarchy optimization").
//!
//! One *move* takes a node `n` (a leaf or a whole subtree) out of the tree — its parent
//! disappears and its sibling takes the parent's place — and puts it back as the sibling of
//! another node `x`, under a new parent that takes `x`'s place. Leaves move whole, so the
//! leaves' own SAH terms never change and the SAH falls exactly when the summed surface
//! area of the inner nodes does. The best `x` for `n` is found by branch and bound from
//! `n`'s old neighbourhood upwards: what inserting below a node costs at least — the
//! *induced cost*, the growth of the boxes above it plus the new parent's area, never less
//! than `n`'s own area — prunes whole subtrees (Bittner 2013, §4).
//!
//! Each *round* takes a batch of the largest nodes not yet found unmovable, searches every
//! one's best move (in parallel with the `parallel` feature: the search only reads), then
//! applies the moves best first, each only if, re-priced on the tree as the earlier moves of
//! the round left it, it still lowers the area. So every applied move strictly lowers the
//! SAH, and the tree's SAH never rises.
//!
//! Everything runs on the primitives' boxes; [`reinsert`] lays the result out and fits the
//! volume kind wanted, so every kind benefits. All walks are iterative.
//!
//! [`reinsert`] keeps the leaves it is given. [`BuilderKind::build`](super::BuilderKind::build)
//! goes further, as obvhs does after its PLOC: it splits the builder's leaves into single
//! primitives, reinserts, gathers the leaves again by the builder's own leaf rule and
//! reinserts once more, so that a sliver can leave the leaf a top-down split put it in
//! (moving the builder's leaves only as wholes falls short of that: `docs/benchmarks-history.md`,
//! issue #8's third round).

use super::collapse::collapse;
use super::draft::{Draft, DraftNode};
use super::BuildParams;
use crate::bvh::volume::{Aabb, BoundingVolume};
use crate::bvh::Bvh;
use crate::geometry::Primitive;

/// The round count [`BuildParams::reinsertion_rounds`] suggests for "on": on the shared
/// meshes the SAH gain flattens out past it, so more rounds buy build time and little else
/// (the sweep of round counts: `docs/benchmarks-history.md`, issue #8's third round).
pub const DEFAULT_REINSERTION_ROUNDS: u32 = 32;

/// The share of the tree's nodes one round tries to move (of the tree of single-primitive
/// leaves, when the leaves are regrouped). Meister & Bittner find a few percent per batch the
/// best trade between the moves' interference and the rounds needed.
const BATCH_FRACTION: f64 = 0.05;

/// Gains below this share of the root's area are not worth a move: they are at the level of
/// the rounding of the areas themselves, and taking them would only churn.
const MIN_RELATIVE_GAIN: f64 = 1e-9;

/// No node: the root's parent, a leaf's children.
const NONE: u32 = u32::MAX;

/// Optimises the topology of a binary tree over `prims` by reinsertion, for `rounds` rounds
/// (0 returns the tree as it is, refitted to `V`), and fits the volume kind `V` to the
/// result. The SAH of the boxes (with the costs of `params`) never rises; leaves keep their
/// primitives. A tree with an inner node of more or fewer than two children, or a zero
/// traversal cost (no move can then lower the SAH), is only refitted.
///
/// ```
/// use bvhrender::bvh::build::{reinsert, BuildParams, BuilderKind};
/// use bvhrender::bvh::{volume::Aabb, Bvh};
/// use bvhrender::geometry::Triangle;
/// use glam::Vec3;
///
/// let tris: Vec<Triangle> = (0..200)
///     .map(|i| {
///         let (x, y) = ((i * 37 % 200) as f32, (i * 11 % 7) as f32);
///         Triangle::new(Vec3::new(x, y, 0.0), Vec3::new(x + 0.5, y, 0.0), Vec3::new(x, y + 0.5, 0.0))
///     })
///     .collect();
/// let params = BuildParams::new();
/// let median = Bvh::<Aabb>::build(&tris, BuilderKind::MedianCyclic, &params).unwrap();
/// let better: Bvh<Aabb> = reinsert(&median, &tris, &params, 8);
/// assert!(better.stats(&params).sah_cost <= median.stats(&params).sah_cost);
/// better.validate(tris.len()).unwrap();
/// ```
pub fn reinsert<V, W, P>(bvh: &Bvh<W>, prims: &[P], params: &BuildParams, rounds: u32) -> Bvh<V>
where
    V: BoundingVolume,
    W: BoundingVolume,
    P: Primitive,
{
    let Some(mut topology) = Topology::of(bvh, prims, false) else {
        return Bvh::empty();
    };
    if !topology.movable(params) || rounds == 0 {
        return refitted(bvh, prims);
    }
    let batch = topology.batch();
    topology.optimise(rounds, batch);
    lower_of(
        topology.into_bvh(prims),
        refitted(bvh, prims),
        prims,
        params,
    )
}

/// `bvh` as it is, laid out again and fitted to `V`.
fn refitted<V, W, P>(bvh: &Bvh<W>, prims: &[P]) -> Bvh<V>
where
    V: BoundingVolume,
    W: BoundingVolume,
    P: Primitive,
{
    if bvh.nodes().is_empty() {
        return Bvh::empty();
    }
    draft_of(bvh).into_bvh(prims, 0)
}

/// A tree's nodes as a draft, node ids kept.
fn draft_of<W: BoundingVolume>(bvh: &Bvh<W>) -> Draft {
    let mut draft = Draft::with_capacity(bvh.nodes().len());
    for node in bvh.nodes() {
        draft.push(if node.is_leaf {
            DraftNode::Leaf(bvh.leaf_prims(node).to_vec())
        } else {
            DraftNode::Inner(node.range().map(|c| c as u32).collect())
        });
    }
    draft
}

/// What [`BuilderKind::build`](super::BuilderKind::build) does with
/// [`BuildParams::reinsertion_rounds`]: reinsertion that may also regroup the leaves, then
/// the collapse to `params.arity`. The builder's leaves are first split into leaves of one
/// primitive each, so that single primitives can move; after `rounds` rounds the leaves are
/// gathered again by the builders' own rule ([`BuildParams::max_leaf_size`] and
/// [`BuildParams::sah_leaf_termination`]), and `rounds` more rounds move the new leaves.
/// Should the collapsed result's SAH not be below the collapsed given tree's (it has always
/// been on the shared meshes; a regrouping is not a move, and collapsing is a greedy), the
/// given tree is kept: the SAH never rises.
pub(crate) fn reinsert_regrouping<V, P>(own: Bvh<Aabb>, prims: &[P], params: &BuildParams) -> Bvh<V>
where
    V: BoundingVolume,
    P: Primitive,
{
    let rounds = params.reinsertion_rounds;
    let Some(mut fine) = Topology::of(&own, prims, true) else {
        return Bvh::empty();
    };
    if !fine.movable(params) || rounds == 0 {
        return refitted(&collapse(own, params.arity), prims);
    }
    // The regrouped tree has fewer nodes (up to `max_leaf_size` times fewer leaves); the
    // same number of candidates per round serves it better than its own 5 %, at no extra
    // time (`docs/benchmarks.md`, "Where the defaults come from").
    let batch = fine.batch();
    fine.optimise(rounds, batch);
    let mut coarse = fine.regrouped(prims, params);
    coarse.optimise(rounds, batch);
    let optimised = collapse(coarse.into_bvh::<Aabb, P>(prims), params.arity);
    lower_of(optimised, collapse(own, params.arity), prims, params)
}

/// Of two box trees over `prims`, the one of lower SAH (the second on a tie), fitted to
/// `V`. Every move lowers the exact area, but [`TreeStats`](crate::bvh::TreeStats) rounds
/// each node's area to f32, so the optimised tree is checked as the caller will measure it.
fn lower_of<V: BoundingVolume, P: Primitive>(
    optimised: Bvh<Aabb>,
    given: Bvh<Aabb>,
    prims: &[P],
    params: &BuildParams,
) -> Bvh<V> {
    let sah = |t: &Bvh<Aabb>| t.stats(params).sah_cost;
    if sah(&optimised) < sah(&given) {
        refitted(&optimised, prims)
    } else {
        refitted(&given, prims)
    }
}

/// Half the surface area of a box, in f64 so that gains are summed without f32 rounding.
/// (Half or whole: every comparison is between areas, so the factor does not matter.)
#[inline]
fn half_area(b: &Aabb) -> f64 {
    if b.is_empty() {
        return 0.0;
    }
    let d = (b.max - b.min).as_dvec3();
    d.x * d.y + d.y * d.z + d.z * d.x
}

/// A candidate move: `node` to become the sibling of `to`, lowering the inner area by `gain`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Move {
    node: u32,
    to: u32,
    gain: f64,
}

/// The tree being optimised: nodes with parent links and boxes.
struct Topology {
    boxes: Vec<Aabb>,
    /// A leaf's primitives (the caller's indices); empty for an inner node.
    leaf_prims: Vec<Vec<u32>>,
    parent: Vec<u32>,
    /// `[NONE, NONE]` for a leaf.
    children: Vec<[u32; 2]>,
    root: u32,
    /// Nodes whose search found no move since they last moved (skipped as candidates).
    settled: Vec<bool>,
    /// Nodes the root reaches (a draft may hold others, left over from its leaf gathering).
    in_tree: Vec<bool>,
    /// Gains smaller than this are ignored.
    min_gain: f64,
    /// Whether every inner node of the input has exactly two children.
    binary: bool,
}

impl Topology {
    /// The input's structure with every node's box the union of its primitives' boxes (the
    /// input's own volumes may be of another kind), its leaves split into leaves of one
    /// primitive each if `split_leaves`; `None` for an empty tree.
    fn of<W: BoundingVolume, P: Primitive>(
        bvh: &Bvh<W>,
        prims: &[P],
        split_leaves: bool,
    ) -> Option<Self> {
        if bvh.nodes().is_empty() {
            return None;
        }
        let mut draft = draft_of(bvh);
        if split_leaves {
            split_into_singles(&mut draft, prims);
        }
        Some(Self::of_draft(draft, 0, prims))
    }

    /// A draft's nodes below `root` as a topology (node ids kept), boxes fitted.
    fn of_draft<P: Primitive>(draft: Draft, root: u32, prims: &[P]) -> Self {
        let n = draft.nodes.len();
        let mut t = Topology {
            boxes: vec![Aabb::EMPTY; n],
            leaf_prims: vec![Vec::new(); n],
            parent: vec![NONE; n],
            children: vec![[NONE; 2]; n],
            root,
            settled: vec![false; n],
            in_tree: vec![false; n],
            min_gain: 0.0,
            binary: true,
        };
        for (i, node) in draft.nodes.into_iter().enumerate() {
            match node {
                DraftNode::Leaf(p) => {
                    t.boxes[i] = p
                        .iter()
                        .fold(Aabb::EMPTY, |b, &p| b.union(prims[p as usize].bounds()));
                    t.leaf_prims[i] = p;
                }
                DraftNode::Inner(c) if c.len() == 2 => {
                    t.children[i] = [c[0], c[1]];
                    t.parent[c[0] as usize] = i as u32;
                    t.parent[c[1] as usize] = i as u32;
                }
                DraftNode::Inner(_) => t.binary = false,
            }
        }
        if t.binary {
            for id in bottom_up_order(&t.children, t.root) {
                t.refit(id);
                t.in_tree[id as usize] = true;
            }
        }
        t.min_gain = MIN_RELATIVE_GAIN * half_area(&t.boxes[t.root as usize]);
        t
    }

    /// Whether moves can lower the SAH: the tree is binary and traversal costs something.
    fn movable(&self, params: &BuildParams) -> bool {
        self.binary && params.traversal_cost > 0.0
    }

    /// The same tree with the leaves gathered again by the builders' rule.
    fn regrouped<P: Primitive>(self, prims: &[P], params: &BuildParams) -> Self {
        let root = self.root;
        let mut draft = self.into_draft();
        let bounds: Vec<Aabb> = prims.iter().map(|p| p.bounds()).collect();
        draft.collapse_leaves(root, &bounds, params);
        Self::of_draft(draft, root, prims)
    }

    /// Laid out flat, each node's volume of kind `V` fitted to its primitives.
    fn into_bvh<V: BoundingVolume, P: Primitive>(self, prims: &[P]) -> Bvh<V> {
        let root = self.root;
        self.into_draft().into_bvh(prims, root)
    }

    fn is_leaf(&self, id: u32) -> bool {
        self.children[id as usize][0] == NONE
    }

    /// The other child of `id`'s parent (`id` is not the root).
    fn sibling(&self, id: u32) -> u32 {
        let [a, b] = self.children[self.parent[id as usize] as usize];
        if a == id {
            b
        } else {
            a
        }
    }

    /// Recomputes an inner node's box from its children's (a leaf's stays).
    fn refit(&mut self, id: u32) {
        let [a, b] = self.children[id as usize];
        if a != NONE {
            self.boxes[id as usize] = self.boxes[a as usize].union(self.boxes[b as usize]);
        }
    }

    /// Refits `id` and all its ancestors.
    fn refit_upwards(&mut self, mut id: u32) {
        while id != NONE {
            self.refit(id);
            id = self.parent[id as usize];
        }
    }

    /// The summed half area of the inner nodes: the part of the SAH moves change.
    #[cfg(test)]
    fn inner_area(&self) -> f64 {
        (0..self.boxes.len() as u32)
            .filter(|&i| !self.is_leaf(i))
            .map(|i| half_area(&self.boxes[i as usize]))
            .sum()
    }

    /// Runs up to `rounds` rounds. Once every node is settled, the next round starts a new
    /// sweep over all of them (the moves since may have opened new places), unless the sweep
    /// just finished moved nothing. A round tries up to `batch` nodes.
    fn optimise(&mut self, rounds: u32, batch: usize) {
        let mut moved_this_sweep = false;
        for _ in 0..rounds {
            let mut candidates = self.candidates(batch);
            if candidates.is_empty() {
                if !moved_this_sweep {
                    break;
                }
                moved_this_sweep = false;
                self.settled.fill(false);
                candidates = self.candidates(batch);
            }
            let moves = self.best_moves(&candidates);
            moved_this_sweep |= self.apply(moves) > 0;
        }
    }

    /// The batch of one round: [`BATCH_FRACTION`] of the nodes.
    fn batch(&self) -> usize {
        let nodes = self.in_tree.iter().filter(|&&t| t).count();
        ((nodes as f64 * BATCH_FRACTION).ceil() as usize).max(1)
    }

    /// Up to `batch` unsettled nodes other than the root, largest box first (ties by id).
    fn candidates(&self, batch: usize) -> Vec<u32> {
        let mut keyed: Vec<(f64, u32)> = (0..self.boxes.len() as u32)
            .filter(|&i| i != self.root && self.in_tree[i as usize] && !self.settled[i as usize])
            .map(|i| (half_area(&self.boxes[i as usize]), i))
            .collect();
        let by_area_desc = |a: &(f64, u32), b: &(f64, u32)| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1));
        if keyed.len() > batch {
            keyed.select_nth_unstable_by(batch, by_area_desc);
            keyed.truncate(batch);
        }
        keyed.sort_unstable_by(by_area_desc);
        keyed.into_iter().map(|(_, i)| i).collect()
    }

    /// Every candidate's best move, or `None` where it has none; the search only reads.
    fn best_moves(&self, candidates: &[u32]) -> Vec<(u32, Option<Move>)> {
        let search = |&node: &u32| (node, self.best_move(node));
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            candidates.par_iter().map(search).collect()
        }
        #[cfg(not(feature = "parallel"))]
        {
            candidates.iter().map(search).collect()
        }
    }

    /// Applies the found moves, best first, each re-priced on the current tree and taken only
    /// if it still gains; candidates without a move are settled. Returns the moves made.
    fn apply(&mut self, found: Vec<(u32, Option<Move>)>) -> usize {
        let mut moves = Vec::with_capacity(found.len());
        for (node, m) in found {
            match m {
                Some(m) => moves.push(m),
                None => self.settled[node as usize] = true,
            }
        }
        moves.sort_unstable_by(|a, b| b.gain.total_cmp(&a.gain).then(a.node.cmp(&b.node)));
        let mut made = 0;
        for m in moves {
            if self
                .gain_of(m.node, m.to)
                .is_some_and(|g| g > self.min_gain)
            {
                self.move_node(m.node, m.to);
                made += 1;
            }
        }
        made
    }

    /// The best place for `node` (not the root), by branch and bound over the induced cost:
    /// a walk up `node`'s ancestors, searching at each level the subtree of the ancestor's
    /// other child, where `node` re-enters without changing the ancestors above.
    fn best_move(&self, node: u32) -> Option<Move> {
        let node_box = self.boxes[node as usize];
        let node_area = half_area(&node_box);
        let mut best = Move {
            node,
            to: NONE,
            gain: self.min_gain,
        };
        let parent = self.parent[node as usize];
        // What leaving saves, counted below the level's common ancestor: the parent's area,
        // plus what the ancestors passed on the way up shrink by without `node`.
        let mut leave_gain = half_area(&self.boxes[parent as usize]);
        // `node`'s old ancestor at this level, its other child, and the ancestor's box
        // without `node`.
        let (mut ancestor, mut other) = (parent, self.sibling(node));
        let mut without = self.boxes[other as usize];
        let mut stack: Vec<(f64, u32)> = Vec::new();
        loop {
            stack.push((leave_gain, other));
            while let Some((gain_above, x)) = stack.pop() {
                // Inserting at `x` or below costs at least the new parent's area.
                if gain_above - node_area <= best.gain {
                    continue;
                }
                let merged = half_area(&self.boxes[x as usize].union(node_box));
                let gain = gain_above - merged;
                if gain > best.gain {
                    best = Move { node, to: x, gain };
                }
                if !self.is_leaf(x) {
                    // Below `x`, `x` itself grows to `merged`.
                    let induced = gain + half_area(&self.boxes[x as usize]);
                    let [a, b] = self.children[x as usize];
                    stack.push((induced, a));
                    stack.push((induced, b));
                }
            }
            if ancestor == self.root {
                break;
            }
            // One level up: `ancestor` is now below the common ancestor, so its shrinking
            // counts; the new level searches the subtree of its sibling.
            if ancestor != parent {
                without = without.union(self.boxes[other as usize]);
                leave_gain += half_area(&self.boxes[ancestor as usize]) - half_area(&without);
            }
            other = self.sibling(ancestor);
            ancestor = self.parent[ancestor as usize];
        }
        // Next to its own sibling is where it is already.
        (best.to != NONE && best.to != self.sibling(node)).then_some(best)
    }

    /// The exact gain of moving `node` next to `to` in the current tree, or `None` if the
    /// move is impossible (`node` is the root, `to` is `node`, its parent or sibling, or lies
    /// in `node`'s subtree).
    fn gain_of(&self, node: u32, to: u32) -> Option<f64> {
        let parent = self.parent[node as usize];
        if parent == NONE || to == node || to == parent || to == self.sibling(node) {
            return None;
        }
        let node_box = self.boxes[node as usize];
        // Walk up from `to` to the first of `node`'s ancestors, adding what the boxes on the
        // way grow by.
        let ancestors = self.ancestors(node);
        let level: std::collections::HashMap<u32, usize> =
            ancestors.iter().enumerate().map(|(k, &a)| (a, k)).collect();
        let mut grow = half_area(&self.boxes[to as usize].union(node_box));
        let mut x = to;
        let meet = loop {
            if x == node {
                return None;
            }
            let up = self.parent[x as usize];
            if let Some(&k) = level.get(&up) {
                break k;
            }
            let b = self.boxes[up as usize];
            grow += half_area(&b.union(node_box)) - half_area(&b);
            x = up;
        };
        // What leaving saves below the common ancestor `ancestors[meet]`.
        let mut leave = half_area(&self.boxes[parent as usize]);
        let mut without = self.boxes[self.sibling(node) as usize];
        for pair in ancestors[..meet].windows(2) {
            let (below, at) = (pair[0], pair[1]);
            without = without.union(self.boxes[self.sibling(below) as usize]);
            leave += half_area(&self.boxes[at as usize]) - half_area(&without);
        }
        Some(leave - grow)
    }

    /// `node`'s ancestors, parent first.
    fn ancestors(&self, node: u32) -> Vec<u32> {
        let mut out = Vec::new();
        let mut x = self.parent[node as usize];
        while x != NONE {
            out.push(x);
            x = self.parent[x as usize];
        }
        out
    }

    /// Moves `node` next to `to` (a move [`Topology::gain_of`] allows): the old parent is
    /// reused as the new one, so no node is created or lost.
    fn move_node(&mut self, node: u32, to: u32) {
        let parent = self.parent[node as usize];
        let sibling = self.sibling(node);
        let grand = self.parent[parent as usize];
        self.replace_child(grand, parent, sibling);
        let to_parent = self.parent[to as usize];
        self.replace_child(to_parent, to, parent);
        self.children[parent as usize] = [to, node];
        self.parent[to as usize] = parent;
        self.refit_upwards(grand);
        self.refit_upwards(parent);
        self.settled[node as usize] = false;
    }

    /// Puts `new` where `old` was under `at` (or at the root when `at` is `NONE`).
    fn replace_child(&mut self, at: u32, old: u32, new: u32) {
        if at == NONE {
            self.root = new;
        } else {
            for c in &mut self.children[at as usize] {
                if *c == old {
                    *c = new;
                }
            }
        }
        self.parent[new as usize] = at;
    }

    /// The tree as a draft, node ids kept.
    fn into_draft(self) -> Draft {
        let mut draft = Draft::with_capacity(self.boxes.len());
        for (children, prims) in self.children.into_iter().zip(self.leaf_prims) {
            draft.push(match children {
                [NONE, _] => DraftNode::Leaf(prims),
                [a, b] => DraftNode::Inner(vec![a, b]),
            });
        }
        draft
    }
}

/// Replaces every leaf of more than one primitive by a balanced binary subtree of leaves of
/// one, its primitives sorted by centroid along the longest axis of their box (reinsertion
/// sorts out the rest).
fn split_into_singles<P: Primitive>(draft: &mut Draft, prims: &[P]) {
    for id in 0..draft.nodes.len() {
        let DraftNode::Leaf(p) = &draft.nodes[id] else {
            continue;
        };
        if p.len() < 2 {
            continue;
        }
        let mut order = p.clone();
        let axis = order
            .iter()
            .fold(Aabb::EMPTY, |b, &i| b.union(prims[i as usize].bounds()))
            .longest_axis();
        order.sort_by(|&a, &b| {
            let key = |i: u32| prims[i as usize].centroid()[axis];
            key(a).total_cmp(&key(b)).then(a.cmp(&b))
        });
        draft.nodes[id] = balanced(draft, &order);
    }
}

/// A balanced binary subtree over `order` (at least two primitives), whose root node is
/// returned for the caller to place; the other nodes are pushed.
fn balanced(draft: &mut Draft, order: &[u32]) -> DraftNode {
    // Each half becomes a leaf or, recursively, a subtree; iteratively via a work list of
    // (slot to fill, range).
    let mid = order.len() / 2;
    let mut root_children = Vec::with_capacity(2);
    let mut work = Vec::new();
    for half in [0..mid, mid..order.len()] {
        let slot = draft.push(DraftNode::Leaf(Vec::new()));
        root_children.push(slot);
        work.push((slot, half));
    }
    while let Some((slot, range)) = work.pop() {
        if range.len() == 1 {
            draft.nodes[slot as usize] = DraftNode::Leaf(vec![order[range.start]]);
            continue;
        }
        let mid = range.start + range.len() / 2;
        let mut children = Vec::with_capacity(2);
        for half in [range.start..mid, mid..range.end] {
            let child = draft.push(DraftNode::Leaf(Vec::new()));
            children.push(child);
            work.push((child, half));
        }
        draft.nodes[slot as usize] = DraftNode::Inner(children);
    }
    DraftNode::Inner(root_children)
}

/// The nodes below `root`, every child before its parent.
fn bottom_up_order(children: &[[u32; 2]], root: u32) -> Vec<u32> {
    let mut order = Vec::with_capacity(children.len());
    let mut stack = vec![root];
    while let Some(id) = stack.pop() {
        order.push(id);
        stack.extend(children[id as usize].iter().filter(|&&c| c != NONE));
    }
    order.reverse();
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Triangle;
    use glam::Vec3;

    fn tri_at(x: f32) -> Triangle {
        Triangle::new(
            Vec3::new(x, 0.0, 0.0),
            Vec3::new(x + 1.0, 0.0, 0.0),
            Vec3::new(x, 1.0, 0.0),
        )
    }

    /// A tree that pairs far-apart triangles: ((0, 100), (1, 101)); reinsertion must pair
    /// the neighbours instead, and the searched gain must equal the measured one.
    #[test]
    fn pairs_neighbours_and_prices_moves_exactly() {
        let tris = [tri_at(0.0), tri_at(100.0), tri_at(2.0), tri_at(102.0)];
        let leaf = |p: u32| crate::bvh::Node {
            bv: Aabb::EMPTY,
            first: p,
            count: 1,
            is_leaf: true,
        };
        let inner = |first: u32| crate::bvh::Node {
            bv: Aabb::EMPTY,
            first,
            count: 2,
            is_leaf: false,
        };
        let nodes = vec![
            inner(1),
            inner(3),
            inner(5),
            leaf(0),
            leaf(1),
            leaf(2),
            leaf(3),
        ];
        let bad = Bvh::from_parts(nodes, vec![0, 1, 2, 3], 4).unwrap();
        let mut t = Topology::of(&bad, &tris, false).unwrap();
        let before = t.inner_area();
        let m = t.best_move(4).expect("triangle 1 has a better place");
        assert_eq!(t.gain_of(m.node, m.to), Some(m.gain));
        t.move_node(m.node, m.to);
        assert!((before - t.inner_area() - m.gain).abs() < 1e-9 * before);

        // One candidate per round in a tree this small.
        let good: Bvh<Aabb> = reinsert(&bad, &tris, &BuildParams::new(), 20);
        good.validate(4).unwrap();
        for child in good.nodes()[0].range() {
            let leaves = good.nodes()[child].range().map(|l| &good.nodes()[l]);
            let prims = leaves.flat_map(|l| good.leaf_prims(l).iter());
            let xs: Vec<f32> = prims.map(|&p| tris[p as usize].bounds().min.x).collect();
            assert!((xs[0] - xs[1]).abs() < 10.0, "{xs:?} are not neighbours");
        }
    }
}
