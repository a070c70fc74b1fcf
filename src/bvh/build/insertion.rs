//! Goldsmith & Salmon (1987): insert the primitives one at a time where they cost least.

use super::draft::{Draft, DraftNode};
use super::top_down::{bounds_of, prim_refs, PrimRef};
use super::{BuildError, BuildParams};
use crate::bvh::volume::{Aabb, BoundingVolume};
use crate::bvh::Bvh;
use crate::geometry::Primitive;

/// The order in which [`build_insertion`] inserts the primitives: the tree depends on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum InsertionOrder {
    /// As the caller gives them (for a scene file, as loaded: "user supplied").
    AsGiven,
    /// By centroid along the longest axis of the scene's box (ties by index).
    Sorted,
    /// A Fisher–Yates shuffle driven by SplitMix64 from this seed: the same seed, the same
    /// tree, on every platform.
    Shuffled(u64),
}

impl InsertionOrder {
    /// The insertion sequence over `refs` (in the caller's order).
    fn apply(self, refs: &mut [PrimRef]) {
        match self {
            InsertionOrder::AsGiven => {}
            InsertionOrder::Sorted => {
                let axis = bounds_of(refs).longest_axis();
                refs.sort_unstable_by(|a, b| a.cmp_on(b, axis));
            }
            InsertionOrder::Shuffled(seed) => {
                let mut rng = SplitMix64(seed);
                for i in (1..refs.len()).rev() {
                    refs.swap(i, rng.below(i as u64 + 1) as usize);
                }
            }
        }
    }
}

/// SplitMix64 (Steele, Lea & Flood 2014): a tiny, well-mixed generator, so the core needs no
/// RNG crate and a seed means the same on every platform.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (Lemire's multiply-shift; the bias is below 2⁻³² for any n here).
    fn below(&mut self, n: u64) -> u64 {
        ((self.next() as u128 * n as u128) >> 64) as u64
    }
}

/// Builds an n-ary tree by Goldsmith & Salmon's automatic hierarchy construction: start from
/// nothing and insert the primitives one by one in `order`, each where it adds the least to
/// the tree's cost along one path down from the root.
///
/// The cost is the paper's estimate of intersection computations per ray: a ray that hits a
/// node's volume tests all its `k` children, with probability `A(node)/A(root)` (box surface
/// areas, the final volumes of kind `V` being fitted afterwards), so a tree costs
/// `Σ k·A(node)` over its inner nodes. Inserting a primitive `O` below an inner node `N`
/// enlarges it, which costs its `k` children's tests on the extra area: the inheritance cost
/// `k·(A(N ∪ O) − A(N))`, summed over the ancestors of wherever `O` goes. At each node of the
/// path the placements and what they add on top of that are
///
/// - **become a child of `N`**: `A(N ∪ O)`, one more test for every ray that hits `N`;
/// - **pair with a child `C` of `N`** under a new node: `2·A(C ∪ O)`. For a leaf `C` this is
///   the paper's only option at a leaf; for an inner `C` it is Haines's refinement (apply
///   both methods to every alternative), which spares a small child a large sibling's cost.
///
/// The path goes on into the inner child whose enlargement costs least — the paper's "smallest
/// increase", weighted by the child's own children as the inheritance cost is; among children
/// that hold `O` already (no increase), the smallest — until no inner child is left or the
/// inheritance alone exceeds the best total found. `O` goes to the cheapest placement seen on
/// the way, and the volumes on the path down to it grow to hold it. Ties — the rule, not the
/// exception, for coincident primitives — go to the placement whose new node wraps fewer
/// primitives, then to the shallower, then to the earlier child, and the path takes the
/// child with fewer primitives: without that, primitives that all cost the same would wrap
/// whole subtrees, level upon level, into a chain. Unbounded, the cost function itself puts
/// coincident primitives side by side under one node (a ray through one goes through all).
///
/// (Weighing children by the cost of adopting `O` instead, `k·ΔA + A(C ∪ O)`, sends
/// primitives into small children they enlarge a lot, and on the SPD scenes shuffled orders
/// then cost many more intersection tests per ray: `docs/insertion-order.md`, "Which child
/// the insertion path follows".)
///
/// Leaves hold one primitive each, as in the paper (so any [`BuildParams::max_leaf_size`] is
/// respected). Nodes have as many children as the cost gives them; [`BuildParams::arity`]
/// above 2 caps them (a full node can only pair or pass the primitive down). The order
/// matters, which is the point of the three [`InsertionOrder`]s.
///
/// ```
/// use bvhrender::bvh::build::{build_insertion, BuildParams, InsertionOrder};
/// use bvhrender::bvh::{volume::Aabb, Bvh};
/// use bvhrender::geometry::SpherePrim;
/// use glam::Vec3;
///
/// let balls: Vec<SpherePrim> =
///     (0..200).map(|i| SpherePrim::new(Vec3::new((i % 20) as f32, (i / 20) as f32, 0.0), 0.3)).collect();
/// let params = BuildParams::new();
/// let a: Bvh<Aabb> = build_insertion(&balls, &params, InsertionOrder::Shuffled(1)).unwrap();
/// let b: Bvh<Aabb> = build_insertion(&balls, &params, InsertionOrder::Shuffled(1)).unwrap();
/// assert_eq!(a, b);
/// let stats = a.stats(&params);
/// assert!(stats.max_arity > 2 && stats.max_leaf_size == 1);
/// ```
pub fn build_insertion<V: BoundingVolume, P: Primitive>(
    prims: &[P],
    params: &BuildParams,
    order: InsertionOrder,
) -> Result<Bvh<V>, BuildError> {
    let mut refs = prim_refs(prims)?;
    if refs.is_empty() {
        return Ok(Bvh::empty());
    }
    order.apply(&mut refs);
    let cap = if params.arity <= 2 {
        usize::MAX
    } else {
        params.arity
    };
    let mut tree = Insertion::new(refs.len(), cap);
    for r in &refs {
        tree.insert(r);
    }
    Ok(tree.draft.into_bvh(prims, tree.root))
}

/// The tree being grown: the draft, with each node's box and primitive count beside it.
struct Insertion {
    draft: Draft,
    bounds: Vec<Aabb>,
    counts: Vec<u32>,
    root: u32,
    cap: usize,
}

/// How a placement ranks: what it adds to the cost; then, for ties, how many primitives the
/// new node it makes would wrap (none for adopting; fewer keeps coincident primitives from
/// stacking up in levels above everything), and its depth (shallower first).
type Rank = (f32, u32, usize);

/// `best` becomes the placement if it ranks before it.
fn keep(best: &mut (Rank, Place), rank: Rank, place: Place) {
    if rank < best.0 {
        *best = (rank, place);
    }
}

/// What a placement does at its node.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Place {
    /// The primitive becomes a new child.
    Child,
    /// The primitive and child `k` get a new node in the place of child `k`.
    Pair(usize),
}

impl Insertion {
    fn new(n: usize, cap: usize) -> Self {
        Self {
            draft: Draft::with_capacity(2 * n),
            bounds: Vec::with_capacity(2 * n),
            counts: Vec::with_capacity(2 * n),
            root: u32::MAX,
            cap,
        }
    }

    fn push(&mut self, node: DraftNode, bounds: Aabb, count: u32) -> u32 {
        self.bounds.push(bounds);
        self.counts.push(count);
        self.draft.push(node)
    }

    fn insert(&mut self, r: &PrimRef) {
        let leaf = self.push(DraftNode::Leaf(vec![r.index]), r.bounds, 1);
        if self.root == u32::MAX {
            self.root = leaf;
            return;
        }
        if self.draft.children(self.root).is_empty() {
            self.root = self.pair(self.root, leaf);
            return;
        }
        let (path, place) = self.search(r.bounds);
        for &n in &path {
            self.bounds[n as usize] = self.bounds[n as usize].union(r.bounds);
            self.counts[n as usize] += 1;
        }
        let node = path[path.len() - 1];
        match place {
            Place::Child => self.set_children(node, |c| c.push(leaf)),
            Place::Pair(k) => {
                let paired = self.pair(self.draft.children(node)[k], leaf);
                self.set_children(node, |c| c[k] = paired);
            }
        }
    }

    /// Follows the path for a primitive with box `b` from the root (an inner node); returns
    /// the path down to the node of the best placement, and the placement.
    fn search(&self, b: Aabb) -> (Vec<u32>, Place) {
        let mut path = Vec::new();
        let mut best: (Rank, Place) = ((f32::INFINITY, u32::MAX, 0), Place::Child);
        let (mut node, mut inherited) = (self.root, 0.0f32);
        loop {
            let depth = path.len();
            path.push(node);
            let children = self.draft.children(node);
            let own = self.bounds[node as usize];
            let grown = own.union(b).surface_area();
            let base = inherited + children.len() as f32 * (grown - own.surface_area());
            if children.len() < self.cap {
                keep(&mut best, (base + grown, 0, depth), Place::Child);
            }
            for (k, &c) in children.iter().enumerate() {
                let paired = 2.0 * self.bounds[c as usize].union(b).surface_area();
                let rank = (base + paired, self.counts[c as usize], depth);
                keep(&mut best, rank, Place::Pair(k));
            }
            // Deeper placements cost at least `base`: past the best, the path can stop.
            match self.next_on_path(children, b) {
                Some(c) if base <= best.0 .0 => (node, inherited) = (c, base),
                _ => break,
            }
        }
        path.truncate(best.0 .2 + 1);
        (path, best.1)
    }

    /// The inner child whose enlargement by a primitive with box `b` costs least — its
    /// inheritance cost `k·(A(C ∪ O) − A(C))` — ties (a primitive inside several children)
    /// to the smaller union, then to fewer primitives, then to the earlier child.
    fn next_on_path(&self, children: &[u32], b: Aabb) -> Option<u32> {
        let mut next: Option<((f32, f32, u32), u32)> = None;
        for &c in children {
            let kids = self.draft.children(c).len();
            if kids == 0 {
                continue;
            }
            let own = self.bounds[c as usize];
            let grown = own.union(b).surface_area();
            let inheritance = kids as f32 * (grown - own.surface_area());
            let rank = (inheritance, grown, self.counts[c as usize]);
            if next.is_none_or(|(r, _)| rank < r) {
                next = Some((rank, c));
            }
        }
        next.map(|(_, c)| c)
    }

    /// A new inner node over `a` and `b`.
    fn pair(&mut self, a: u32, b: u32) -> u32 {
        let (ia, ib) = (a as usize, b as usize);
        let bounds = self.bounds[ia].union(self.bounds[ib]);
        let count = self.counts[ia] + self.counts[ib];
        self.push(DraftNode::Inner(vec![a, b]), bounds, count)
    }

    fn set_children(&mut self, node: u32, edit: impl FnOnce(&mut Vec<u32>)) {
        if let DraftNode::Inner(children) = &mut self.draft.nodes[node as usize] {
            edit(children);
        }
    }
}
