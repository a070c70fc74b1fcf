//! Builders: turn a slice of primitives into a [`Bvh`], one file per method.
//!
//! Every builder takes the same [`BuildParams`] and yields the same tree type for any
//! [`BoundingVolume`]. The builders choose the topology from the primitives' boxes and
//! centroids, then fit each node's volume of kind `V` directly to the primitives below it (a
//! refit from the primitives is tighter than a union of the children for every kind but the
//! box, and it is what makes a sphere tree's spheres tight).
//!
//! | family | builders |
//! | --- | --- |
//! | top-down ([`Splitter`]s of [`build_top_down`]) | [`Median`], [`Sah`], [`BinnedSah`], [`PcaSweep`] |
//! | bottom-up (agglomerative) | [`build_bottom_up`] (exact greedy), [`build_ploc`] (PLOC) |
//! | insertion | [`build_insertion`] (Goldsmith–Salmon 1987, three [`InsertionOrder`]s) |
//! | given | [`build_from_hierarchy`] (a scene graph's [`Hierarchy`]) |
//!
//! The top-down and bottom-up builders make binary trees; [`BuilderKind::build`] optimises
//! them by [`reinsert`]ion when [`BuildParams::reinsertion_rounds`] asks for it, then widens
//! them to [`BuildParams::arity`] children per node with [`collapse`].

mod binned;
mod bottom_up;
mod cluster;
mod collapse;
mod draft;
mod insertion;
mod median;
mod pca_sweep;
mod ploc;
mod reinsert;
mod sah;
mod scene_graph;
mod top_down;

pub use binned::BinnedSah;
pub use bottom_up::{build_bottom_up, BOTTOM_UP_GROUP, BOTTOM_UP_MAX_PRIMS};
pub use collapse::collapse;
pub use insertion::{build_insertion, InsertionOrder};
pub use median::{AxisChoice, Median};
pub use pca_sweep::PcaSweep;
pub use ploc::build_ploc;
pub use reinsert::{reinsert, DEFAULT_REINSERTION_ROUNDS};
pub use sah::Sah;
/// The old name of [`Sah`] (the full-sweep SAH that [`BuilderKind::Sah`] builds with).
#[doc(hidden)]
pub use sah::Sah as SweepSah;
pub use scene_graph::{build_from_hierarchy, Hierarchy, HierarchyNode};
pub use top_down::{build_top_down, PrimRef, Split, Splitter};

use std::fmt;

use super::names::named_choice;
use super::volume::{Aabb, BoundingVolume};
use super::Bvh;
use crate::geometry::Primitive;

/// The SAH's relative cost of one traversal step (a node's BV tests). With
/// [`DEFAULT_INTERSECTION_COST`] it is the lecture's cost model in units of one primitive test.
pub const DEFAULT_TRAVERSAL_COST: f32 = 1.0;
/// The SAH's relative cost of one primitive test.
pub const DEFAULT_INTERSECTION_COST: f32 = 1.0;
/// PLOC's default search radius: each cluster looks this many places either side of itself in
/// Morton order for its nearest neighbour.
pub const DEFAULT_PLOC_RADIUS: usize = 16;

/// The parameters every builder takes.
///
/// ```
/// use bvhrender::bvh::build::BuildParams;
/// const FINE: BuildParams = BuildParams::new().with_max_leaf_size(1).with_bins(32).with_arity(4);
/// assert_eq!((FINE.max_leaf_size, FINE.arity), (1, 4));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildParams {
    /// The stopping criterion: no leaf holds more primitives (at least 1).
    pub max_leaf_size: usize,
    /// SAH cost of a traversal step, relative to one primitive test.
    pub traversal_cost: f32,
    /// SAH cost of one primitive test.
    pub intersection_cost: f32,
    /// Bins per axis of the binned SAH (at least 2).
    pub bins: usize,
    /// The widest inner node wanted (at least 2; 2, 4 and 8 are the usual). [`BuilderKind::build`]
    /// collapses the binary trees of the splitting, clustering and scene-graph builders to at
    /// most this many children per node ([`collapse`]; a scene graph's own nodes keep their
    /// width). The insertion builders grow n-ary nodes by themselves and take `arity` as a cap
    /// on them when it is above 2; at 2 — every builder's default — they keep the unbounded
    /// nodes of Goldsmith and Salmon's method, whose cost function decides each node's width.
    pub arity: usize,
    /// Seed for builders that shuffle.
    pub seed: u64,
    /// The SAH as a stopping criterion. When true (the default), a node of at most
    /// `max_leaf_size` primitives becomes a leaf only if the SAH prices a leaf no higher than
    /// its best split — the top-down SAH builders (sweep, binned, PCA sweep) keep splitting
    /// otherwise, and the clustering builders keep such a subtree rather than flatten it. When
    /// false, the leaf size alone decides: every node of at most `max_leaf_size` primitives is
    /// a leaf. The median builders always use the leaf size alone.
    pub sah_leaf_termination: bool,
    /// PLOC's search radius in Morton order (at least 1).
    pub ploc_radius: usize,
    /// Rounds of reinsertion after the build (0, the default: none; see [`reinsert`]). Each
    /// round tries to move the largest 5 % of the nodes not yet found unmovable to where
    /// they lower the SAH most; [`BuilderKind::build`] runs the rounds twice, first on leaves
    /// of single primitives, then again after gathering the leaves anew by the builder's own
    /// leaf rule, so leaves may be regrouped. [`DEFAULT_REINSERTION_ROUNDS`] takes most of the
    /// gain. It buys a lower SAH cost — most on scenes top-down splits serve badly, such as
    /// architecture with long thin triangles, least on scanned meshes — for extra build time,
    /// several full-sweep SAH builds' worth at the default (figures:
    /// `docs/benchmarks-history.md`, issue #8's third round). Applied to the binary trees of the
    /// top-down and clustering builders before they are collapsed to `arity`
    /// ([`BuilderKind::takes_reinsertion`]); the insertion builders (n-ary by construction)
    /// and [`BuilderKind::SceneGraph`] (whose nodes are the scene's own) ignore it.
    pub reinsertion_rounds: u32,
}

impl BuildParams {
    /// Leaves of at most 4 primitives, unit SAH costs, 16 bins, binary tree, seed 0, SAH leaf
    /// termination on, PLOC radius [`DEFAULT_PLOC_RADIUS`], no reinsertion.
    pub const fn new() -> Self {
        Self {
            max_leaf_size: 4,
            traversal_cost: DEFAULT_TRAVERSAL_COST,
            intersection_cost: DEFAULT_INTERSECTION_COST,
            bins: 16,
            arity: 2,
            seed: 0,
            sah_leaf_termination: true,
            ploc_radius: DEFAULT_PLOC_RADIUS,
            reinsertion_rounds: 0,
        }
    }

    /// With another maximum leaf size (clamped to at least 1).
    pub const fn with_max_leaf_size(mut self, n: usize) -> Self {
        self.max_leaf_size = if n == 0 { 1 } else { n };
        self
    }

    /// With another bin count (clamped to at least 2).
    pub const fn with_bins(mut self, n: usize) -> Self {
        self.bins = if n < 2 { 2 } else { n };
        self
    }

    /// With another seed.
    pub const fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// With another arity (clamped to at least 2).
    pub const fn with_arity(mut self, n: usize) -> Self {
        self.arity = if n < 2 { 2 } else { n };
        self
    }

    /// With SAH leaf termination on or off.
    pub const fn with_sah_leaf_termination(mut self, on: bool) -> Self {
        self.sah_leaf_termination = on;
        self
    }

    /// With another PLOC search radius (clamped to at least 1).
    pub const fn with_ploc_radius(mut self, r: usize) -> Self {
        self.ploc_radius = if r == 0 { 1 } else { r };
        self
    }

    /// With `n` rounds of reinsertion after the build (0: none).
    ///
    /// ```
    /// use bvhrender::bvh::build::{BuildParams, DEFAULT_REINSERTION_ROUNDS};
    /// const QUALITY: BuildParams = BuildParams::new().with_reinsertion_rounds(DEFAULT_REINSERTION_ROUNDS);
    /// assert_eq!(QUALITY.reinsertion_rounds, DEFAULT_REINSERTION_ROUNDS);
    /// ```
    pub const fn with_reinsertion_rounds(mut self, n: u32) -> Self {
        self.reinsertion_rounds = n;
        self
    }
}

impl Default for BuildParams {
    fn default() -> Self {
        Self::new()
    }
}

/// Why a tree could not be built.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BuildError {
    /// Primitive `index` has a NaN or infinite coordinate.
    NonFinite {
        /// The caller's index of the primitive.
        index: usize,
    },
    /// More primitives than a `u32` index can name.
    TooManyPrimitives(usize),
    /// The tree needs more of something than the wide layout's leaf codes can name.
    WideLayoutFull {
        /// What: triangle blocks, or mixed leaves.
        what: &'static str,
        /// How many the tree needs.
        count: usize,
        /// How many the layout can name.
        max: usize,
    },
    /// A hierarchy node names a child node that does not exist.
    HierarchyChildOutOfRange {
        /// The naming node.
        node: usize,
        /// The child index it names.
        child: u32,
        /// Nodes in the hierarchy.
        nodes: usize,
    },
    /// A hierarchy node names a primitive that does not exist.
    HierarchyPrimOutOfRange {
        /// The naming node.
        node: usize,
        /// The primitive index it names.
        prim: u32,
        /// Primitives given.
        prims: usize,
    },
    /// A hierarchy node is named as a child more than once (two parents, or twice by one).
    HierarchySharedNode {
        /// The node named twice.
        node: usize,
    },
    /// A hierarchy node is its own ancestor, so no root leads to it.
    HierarchyCycle {
        /// The lowest-numbered node on or below the cycle.
        node: usize,
    },
    /// A primitive is held by no hierarchy node.
    PrimitiveInNoNode {
        /// The primitive.
        prim: usize,
    },
    /// A primitive is held by two hierarchy nodes (or twice by one).
    PrimitiveInTwoNodes {
        /// The primitive.
        prim: usize,
        /// The first node holding it.
        first: usize,
        /// The second.
        second: usize,
    },
}

impl fmt::Display for BuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BuildError::NonFinite { index } => {
                write!(f, "primitive {index} has a NaN or infinite coordinate")
            }
            BuildError::TooManyPrimitives(n) => {
                write!(f, "{n} primitives: a BVH holds at most {}", u32::MAX - 1)
            }
            BuildError::WideLayoutFull { what, count, max } => write!(
                f,
                "the wide layout names at most {max} {what}, and this tree needs {count}: \
                 the generic tree has no such limit"
            ),
            BuildError::HierarchyChildOutOfRange { node, child, nodes } => write!(
                f,
                "hierarchy node {node} names child {child}, but the last node is {}",
                nodes - 1
            ),
            BuildError::HierarchyPrimOutOfRange {
                node,
                prim,
                prims: 0,
            } => write!(
                f,
                "hierarchy node {node} names primitive {prim}, but there are no primitives"
            ),
            BuildError::HierarchyPrimOutOfRange { node, prim, prims } => write!(
                f,
                "hierarchy node {node} names primitive {prim}, but the last primitive is {}",
                prims - 1
            ),
            BuildError::HierarchySharedNode { node } => write!(
                f,
                "hierarchy node {node} is named as a child twice: a hierarchy must be a tree"
            ),
            BuildError::HierarchyCycle { node } => write!(
                f,
                "hierarchy node {node} lies on or below a cycle: no root leads to it"
            ),
            BuildError::PrimitiveInNoNode { prim } => {
                write!(f, "primitive {prim} is held by no hierarchy node")
            }
            BuildError::PrimitiveInTwoNodes {
                prim,
                first,
                second,
            } => write!(
                f,
                "primitive {prim} is held by hierarchy nodes {first} and {second}: each \
                 primitive belongs to exactly one"
            ),
        }
    }
}

impl std::error::Error for BuildError {}

named_choice! {
    /// The builders, by the names `--builder` uses.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    pub enum BuilderKind: "builder" {
        /// Object median along the longest axis of the centroids' box.
        MedianLongest = "median";
        /// Object median along x, y, z in turn by depth.
        MedianCyclic = "median-cyclic";
        /// Full-sweep SAH over all three axes.
        Sah = "sah";
        /// Binned SAH ([`BuildParams::bins`] bins per axis).
        BinnedSah = "binned";
        /// Full-sweep SAH along each node's principal axis ([`PcaSweep`]).
        PcaSweep = "pca";
        /// Exact greedy agglomerative clustering ([`build_bottom_up`]).
        BottomUp = "bottom-up";
        /// Parallel locally-ordered clustering ([`build_ploc`]).
        Ploc = "ploc";
        /// Goldsmith–Salmon insertion in the order given ([`InsertionOrder::AsGiven`]).
        Insertion = "insertion";
        /// Goldsmith–Salmon insertion sorted along the scene's longest axis
        /// ([`InsertionOrder::Sorted`]).
        InsertionSorted = "insertion-sorted";
        /// Goldsmith–Salmon insertion in an order shuffled with [`BuildParams::seed`]
        /// ([`InsertionOrder::Shuffled`]).
        InsertionShuffled = "insertion-shuffled";
        /// From a scene graph: [`build_from_hierarchy`], which a caller with a grouping calls
        /// itself (the renderer does, for glTF nodes and OBJ groups). [`BuilderKind::build`]
        /// has no grouping to give it, so here it is the flat hierarchy — one group holding
        /// every primitive — whose tree is exactly the binned SAH's ([`BuilderKind::BinnedSah`]):
        /// ask for that by name when no grouping is meant.
        SceneGraph = "scene-graph";
    }
}

impl BuilderKind {
    /// Builds a tree over `prims` with this builder, with at most [`BuildParams::arity`]
    /// children per inner node (see there for the insertion builders and scene graphs),
    /// optimised by reinsertion when [`BuildParams::reinsertion_rounds`] asks for it and the
    /// builder [`takes_reinsertion`](BuilderKind::takes_reinsertion) — never to a higher box
    /// SAH than the builder's own tree.
    ///
    /// ```
    /// use bvhrender::bvh::build::{BuildParams, BuilderKind};
    /// use bvhrender::bvh::volume::Sphere;
    /// use bvhrender::bvh::Bvh;
    /// use bvhrender::geometry::SpherePrim;
    /// use glam::Vec3;
    ///
    /// let balls: Vec<SpherePrim> =
    ///     (0..50).map(|i| SpherePrim::new(Vec3::new(i as f32, 0.0, 0.0), 0.4)).collect();
    /// let params = BuildParams::new().with_arity(4);
    /// for builder in BuilderKind::ALL {
    ///     let bvh: Bvh<Sphere> = builder.build(&balls, &params).unwrap();
    ///     assert!(bvh.stats(&params).max_arity <= 4, "{builder}");
    /// }
    /// ```
    pub fn build<V: BoundingVolume, P: Primitive>(
        self,
        prims: &[P],
        params: &BuildParams,
    ) -> Result<Bvh<V>, BuildError> {
        if self.reinserts(params) {
            // Optimised on boxes (cheap to fit), fitted once to `V` at the end.
            let own: Bvh<Aabb> = self.build_own(prims, params)?;
            return Ok(reinsert::reinsert_regrouping(
                own,
                prims,
                &self.leaf_rule(params),
            ));
        }
        let tree = self.build_own(prims, params)?;
        Ok(if self.is_insertion() {
            // n-ary by construction, with `arity` as their cap: nothing to collapse.
            tree
        } else {
            collapse(tree, params.arity)
        })
    }

    /// Whether [`BuilderKind::build`] applies [`BuildParams::reinsertion_rounds`] to this
    /// builder's tree: when they are above 0 and the builder makes binary trees of its own
    /// choosing ([`BuilderKind::takes_reinsertion`]).
    pub const fn reinserts(self, params: &BuildParams) -> bool {
        params.reinsertion_rounds > 0 && self.takes_reinsertion()
    }

    /// Whether reinsertion applies to this builder at all: to the top-down and clustering
    /// builders, not to the insertion builders (n-ary trees) nor to a scene graph (whose
    /// nodes are the scene's own and meant to stay).
    pub const fn takes_reinsertion(self) -> bool {
        !self.is_insertion() && !matches!(self, BuilderKind::SceneGraph)
    }

    /// `params` with the leaf rule this builder follows: the median builders use the leaf
    /// size alone.
    const fn leaf_rule(self, params: &BuildParams) -> BuildParams {
        match self {
            BuilderKind::MedianLongest | BuilderKind::MedianCyclic => {
                params.with_sah_leaf_termination(false)
            }
            _ => *params,
        }
    }

    const fn is_insertion(self) -> bool {
        matches!(
            self,
            BuilderKind::Insertion | BuilderKind::InsertionSorted | BuilderKind::InsertionShuffled
        )
    }

    /// The builder's own tree: binary but for the insertion builders, not yet collapsed.
    fn build_own<V: BoundingVolume, P: Primitive>(
        self,
        prims: &[P],
        params: &BuildParams,
    ) -> Result<Bvh<V>, BuildError> {
        match self {
            BuilderKind::MedianLongest => {
                build_top_down(prims, params, &Median(AxisChoice::Longest))
            }
            BuilderKind::MedianCyclic => build_top_down(prims, params, &Median(AxisChoice::Cyclic)),
            BuilderKind::Sah => build_top_down(prims, params, &Sah),
            BuilderKind::BinnedSah => build_top_down(prims, params, &BinnedSah),
            BuilderKind::PcaSweep => build_top_down(prims, params, &PcaSweep),
            BuilderKind::BottomUp => build_bottom_up(prims, params),
            BuilderKind::Ploc => build_ploc(prims, params),
            BuilderKind::SceneGraph => {
                build_from_hierarchy(prims, &Hierarchy::flat(prims.len()), params)
            }
            BuilderKind::Insertion => build_insertion(prims, params, InsertionOrder::AsGiven),
            BuilderKind::InsertionSorted => build_insertion(prims, params, InsertionOrder::Sorted),
            BuilderKind::InsertionShuffled => {
                build_insertion(prims, params, InsertionOrder::Shuffled(params.seed))
            }
        }
    }
}
