//! The fast path: a compiled 4- or 8-wide BVH over triangles, traced with SIMD.
//!
//! The generic [`Bvh`] answers for any volume kind and primitive through traits; this module
//! trades that generality for speed on the common case — axis-aligned boxes over triangles —
//! and is an *extra* layout compiled from an ordinary tree, not a replacement:
//!
//! - **nodes** ([`WideNode`]): the child boxes of a node in structure-of-arrays form
//!   (`min_x[W]`, `max_x[W]`, …), tested against a ray in one go. Eight children per node
//!   ([`Node8`], one AVX2 slab test) where the CPU has AVX2 (detected at run time with
//!   `is_x86_feature_detected!`), else four ([`Node4`], SSE2 — the x86_64 baseline — or
//!   plain arrays on other targets, bit-identical); [`NodeWidth`] picks;
//! - **leaves** ([`TriBlock`]): up to four triangles per block, coordinates laid out so that
//!   the watertight test's per-ray axis permutation selects whole rows, tested `W/4` blocks
//!   at a time (two in eight lanes, one in four);
//! - **traversal** (`traverse.rs`): one loop per query, written once for both widths;
//!   children visited nearest entry first, pending ones pruned by the closest hit so far, a
//!   fixed stack in place (heap only for degenerate deep trees), and a
//!   [`Counter`] as a compile-time parameter
//!   ([`WideBvh::closest_hit_counted`]) that [`NoCount`] compiles away. Its counts are the
//!   lecture's quantities for wide nodes: `n` = child boxes tested (occupied slots of each
//!   node tested), `m` = child boxes hit, primitive tests = triangle lanes tested.
//!   Measured in `docs/benchmarks.md`: the 8-wide layout traces 1.10–1.22× the 4-wide
//!   layout's primary rays per second and 1.40–1.47× its shadow rays on the shared meshes.
//!
//! # Same answers as the generic traversal
//!
//! [`WideBvh::closest_hit`] returns exactly what [`Bvh::closest_hit`] returns over the same
//! triangles — the same `t`, `u`, `v` and normal bit for bit, and the same primitive, ties to
//! the lower index — and [`WideBvh::any_hit`] what [`Bvh::any_hit`] returns:
//!
//! - the box test accepts the boxes [`Aabb::slab_interval`](crate::bvh::volume::Aabb::slab_interval)
//!   accepts — the same `2γ(3)` widening of both ends and the same treatment of zero
//!   direction components — but without branches: see `traverse.rs` for why the SIMD
//!   `min`/`max` rule on NaN gives that for free (rays with `t_min ≥ 0` are widened by two
//!   multiplications instead, as conservative);
//! - the triangle test is [`Triangle::intersect_watertight`]'s arithmetic, operation for
//!   operation in the same order (no fused multiply-add), on exact copies of the vertices; a
//!   lane that needs the test's f64 fallback (an edge function of exactly zero, or an
//!   overflow) is run through the scalar test itself, and a candidate hit is checked against
//!   the scalar test's bound on the rounding error of `t` (in f64, same formula, skipped
//!   where a cheap f32 upper bound on it already clears `t`) before it counts;
//! - a pending child is dropped only when its conservative entry lies strictly beyond the
//!   closest hit, so a tie at equal `t` still reaches the lower index.
//!
//! `tests/wide.rs` checks all of it against brute force on random soups, degenerate and
//! axis-parallel cases and the real meshes.
//!
//! # Limits
//!
//! Triangles, or (with [`WideBvh::new`] over [`Shape`]s) any mix of triangles, spheres and cones
//! (leaves holding spheres or cones are *mixed* leaves: see [`SphereBlock`], [`ConeBlock`]).
//! A leaf holds at most [`MAX_BLOCKS_PER_LEAF`] triangle blocks (larger leaves of a given
//! tree are split under an extra node) and there are at most 2²⁶ triangle blocks (2.7 × 10⁸
//! triangles). The triangles are copied into the blocks, so queries need no slice.
//!
//! ```
//! use bvhrender::bvh::{build::BuildParams, volume::Aabb, Bvh, BuilderKind};
//! use bvhrender::bvh::wide::{WideBvh, WideParams};
//! use bvhrender::geometry::{Ray, Triangle};
//! use glam::Vec3;
//!
//! let tris: Vec<Triangle> = (0..100)
//!     .map(|i| {
//!         let z = i as f32;
//!         Triangle::new(Vec3::new(-1.0, -1.0, z), Vec3::new(1.0, -1.0, z), Vec3::new(0.0, 1.0, z))
//!     })
//!     .collect();
//! let wide = WideBvh::new(&tris, &WideParams::fast_build()).unwrap();
//! let ray = Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z);
//! let generic = Bvh::<Aabb>::build(&tris, BuilderKind::BinnedSah, &BuildParams::new()).unwrap();
//! assert_eq!(wide.closest_hit(&ray), generic.closest_hit(&tris, &ray));
//! assert_eq!(wide.closest_hit(&ray).unwrap().prim, 0);
//! assert!(wide.any_hit(&ray));
//! ```

mod batch;
mod binned;
mod compile;
mod deprecated;
mod fill;
mod io;
mod kernel;
mod node;
mod order;
#[cfg(target_arch = "x86_64")]
mod packet;
mod params;
mod partition;
#[cfg(target_arch = "x86_64")]
mod ray8;
mod refit;
mod shapes;
mod simd;
mod stack;
mod traverse;

pub use batch::{PacketCounts, MIN_PACKET, PACKET};
#[allow(deprecated)]
pub use deprecated::{Layout, DEFAULT_PARAMS};
pub use node::{Node4, Node8, TriBlock, WideNode, MAX_BLOCKS_PER_LEAF, WIDTH, WIDTH8};
pub use params::WideParams;
pub use shapes::{ConeBlock, SphereBlock};

use std::fmt;
use std::str::FromStr;

use super::build::{BuildError, BuildParams, BuilderKind, DEFAULT_REINSERTION_ROUNDS};
use super::traverse::{Counter, NoCount};
use super::volume::Aabb;
use super::Bvh;
use crate::geometry::{Hit, Ray, Shape, Triangle};
use traverse::Tree;

/// Which binary tree [`WideBvh::new`] compiles ([`WideParams::builder`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum WideBuilder {
    /// Binned SAH ([`BuildParams::bins`] bins, at most 32) by this module's own builder —
    /// the cost model and stopping rule of [`BuilderKind::BinnedSah`], all three axes binned
    /// in one pass, child boxes taken from the bins, no refit, halves of large nodes built in
    /// parallel with the `parallel` feature: the fast default.
    #[default]
    Binned,
    /// Full-sweep SAH ([`BuilderKind::Sah`]): every plane between sorted centroids on all
    /// three axes, slower to build, a lower SAH cost.
    Sweep,
    /// The high-quality build: the full-sweep SAH tree optimised by
    /// [`reinsert`](crate::bvh::build::reinsert)ion for [`BuildParams::reinsertion_rounds`]
    /// rounds ([`DEFAULT_REINSERTION_ROUNDS`] when those are 0), leaves regrouped as
    /// [`BuilderKind::build`] does: the lowest SAH cost of the three and the slowest build.
    /// Figures: `docs/benchmarks.md`, "Where the defaults come from".
    Quality,
}

impl WideBuilder {
    /// All three, fastest first.
    pub const ALL: [WideBuilder; 3] = [
        WideBuilder::Binned,
        WideBuilder::Sweep,
        WideBuilder::Quality,
    ];

    /// A short name for reports.
    pub const fn name(self) -> &'static str {
        match self {
            WideBuilder::Binned => "binned",
            WideBuilder::Sweep => "sweep",
            WideBuilder::Quality => "quality",
        }
    }
}

impl WideBuilder {
    /// The wide layout's own builder for a generic [`BuilderKind`]: the binned SAH without
    /// reinsertion is [`WideBuilder::Binned`], the full sweep [`WideBuilder::Sweep`] (with
    /// reinsertion rounds [`WideBuilder::Quality`]); `None` for any other builder, whose box
    /// tree is compiled instead.
    pub fn from_kind(kind: BuilderKind, reinserting: bool) -> Option<Self> {
        match kind {
            BuilderKind::BinnedSah if !reinserting => Some(WideBuilder::Binned),
            BuilderKind::Sah if !reinserting => Some(WideBuilder::Sweep),
            BuilderKind::Sah => Some(WideBuilder::Quality),
            _ => None,
        }
    }
}

impl fmt::Display for WideBuilder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for WideBuilder {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| format!("unknown wide builder '{s}' (one of: binned, sweep, quality)"))
    }
}

/// How many children a [`WideBvh`]'s nodes hold: four (SSE2, or plain arrays off x86_64),
/// or eight (AVX2, x86_64 only).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum NodeWidth {
    /// The widest this CPU runs: [`NodeWidth::Eight`] where
    /// `is_x86_feature_detected!("avx2")`, else [`NodeWidth::Four`].
    #[default]
    Widest,
    /// [`Node4`]s, traced with SSE2 (or the portable fallback).
    Four,
    /// [`Node8`]s, traced with AVX2; falls back to [`NodeWidth::Four`] on a CPU without AVX2
    /// (or off x86_64), so it is always safe to ask for.
    Eight,
}

impl NodeWidth {
    /// Whether this CPU can trace the 8-wide layout.
    pub fn eight_available() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            // POPCNT for the child counts of the 8-wide descent (without it `count_ones` is
            // a multiply-and-shift sequence on the hot path); every AVX2 CPU has it.
            std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("popcnt")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// The width this request gives on this CPU: 4 or 8.
    pub fn width(self) -> usize {
        match self {
            NodeWidth::Four => WIDTH,
            NodeWidth::Widest | NodeWidth::Eight if Self::eight_available() => WIDTH8,
            _ => WIDTH,
        }
    }
}

/// Which triangle test a [`WideBvh`]'s leaves run, chosen when the tree is built
/// ([`WideParams::leaf_test`]): the watertight one (the default) or Möller–Trumbore. Both
/// read the same blocks of exact vertex copies, so refit, saving and loading serve both;
/// spheres and cones of mixed leaves run their own tests either way.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum LeafTest {
    /// [`Triangle::intersect_watertight`] (Woop et al. 2013) bit for bit: no ray passes
    /// between two triangles that share an edge. The hits are the generic tree's.
    #[default]
    Watertight,
    /// [`Triangle::intersect_fast`] bit for bit: Möller–Trumbore with the division only for
    /// the lanes that hit; fewer operations, and not watertight (`docs/intersect.md` counts
    /// its leaks). The hits are the generic tree's over [`crate::geometry::Fast`] triangles.
    Fast,
}

impl LeafTest {
    /// A short name for reports.
    pub const fn name(self) -> &'static str {
        match self {
            LeafTest::Watertight => "watertight",
            LeafTest::Fast => "fast",
        }
    }
}

/// The one node array of a [`WideBvh`], in the width it was compiled to.
#[derive(Clone, Debug, PartialEq)]
enum Nodes {
    Four(Vec<Node4>),
    /// Made only where AVX2 was detected ([`NodeWidth::width`]), which the 8-wide traversal
    /// relies on.
    Eight(Vec<Node8>),
}

/// A 4- or 8-wide BVH over triangles (and spheres and cones), compiled for fast SIMD
/// traversal (see the [module documentation](self)). Built by [`WideBvh::new`] or compiled
/// from a box tree by [`WideBvh::compile`], both from one [`WideParams`]. Which width is
/// chosen at build time ([`NodeWidth`]; by default the widest this CPU runs), and every query
/// dispatches on it once.
#[derive(Clone, Debug)]
pub struct WideBvh {
    nodes: Nodes,
    blocks: Vec<TriBlock>,
    /// Sphere and cone blocks and the mixed leaves (empty for a tree of triangles).
    shapes: shapes::Shapes,
    /// Deepest node level (root = 1), for sizing the traversal stack.
    depth: usize,
    prims: usize,
    /// The triangle test of the leaves.
    leaf: LeafTest,
    /// The single rays' copy of an 8-wide tree of triangles (`ray8/arena.rs`), remade by a
    /// refit; `None` for 4-wide trees and trees with spheres or cones.
    #[cfg(target_arch = "x86_64")]
    arena: Option<ray8::Arena8>,
}

/// Equal nodes, blocks, shapes and leaf test: the arena is made from those (and, compared
/// bit for bit, would tell a refitted `−0` in a box from a built `+0`).
impl PartialEq for WideBvh {
    fn eq(&self, other: &Self) -> bool {
        self.nodes == other.nodes
            && self.blocks == other.blocks
            && self.shapes == other.shapes
            && self.depth == other.depth
            && self.prims == other.prims
            && self.leaf == other.leaf
    }
}

/// The binary box tree `builder` makes over `prims`, for compiling into the wide layout.
fn binary_tree<P>(
    prims: &[P],
    params: &BuildParams,
    builder: WideBuilder,
) -> Result<Bvh<Aabb>, BuildError>
where
    P: crate::geometry::Primitive + Sync,
    [P]: compile::LeafPrims,
{
    match builder {
        WideBuilder::Binned => binned::build(prims, params),
        WideBuilder::Sweep => BuilderKind::Sah.build(prims, &params.with_arity(2)),
        WideBuilder::Quality => {
            let rounds = match params.reinsertion_rounds {
                0 => DEFAULT_REINSERTION_ROUNDS,
                n => n,
            };
            let params = params.with_arity(2).with_reinsertion_rounds(rounds);
            BuilderKind::Sah.build(prims, &params)
        }
    }
}

/// The primitives a [`WideBvh`] is built over: [`Triangle`]s, or [`Shape`]s (any mix of
/// triangles, spheres and cones). Sealed: the wide layout has leaf blocks for these alone.
pub trait WidePrimitive: sealed::Sealed {}

mod sealed {
    use super::{Aabb, BuildError, Bvh, Shape, Triangle, WideBvh, WideParams};

    /// What [`WideBvh::new`] and [`WideBvh::compile`] need of a primitive type, kept out of
    /// the public API.
    pub trait Sealed: Sized {
        fn build(prims: &[Self], params: &WideParams) -> Result<WideBvh, BuildError>;
        fn compile(
            bvh: Bvh<Aabb>,
            prims: &[Self],
            params: &WideParams,
        ) -> Result<WideBvh, BuildError>;
    }

    /// The primitive types whose slices the compile reads leaves from (`compile::LeafPrims`).
    macro_rules! sealed {
        ($($p:ty),*) => {$(
            impl Sealed for $p {
                fn build(prims: &[Self], params: &WideParams) -> Result<WideBvh, BuildError> {
                    let bvh = super::binary_tree(prims, &params.build_params, params.builder)?;
                    WideBvh::compile_as(bvh, prims, params)
                }
                fn compile(
                    bvh: Bvh<Aabb>,
                    prims: &[Self],
                    params: &WideParams,
                ) -> Result<WideBvh, BuildError> {
                    WideBvh::compile_checked(bvh, prims, params)
                }
            }
        )*};
    }
    sealed!(Triangle, Shape);
}

impl WidePrimitive for Triangle {}
impl WidePrimitive for Shape {}

impl WideBvh {
    /// Builds a tree over `prims` — [`Triangle`]s, or [`Shape`]s mixing triangles, spheres
    /// and cones — as `params` say: their builder makes a binary box tree with their
    /// [`BuildParams`], which is compiled to their node width with their leaf test
    /// ([`WideParams::fast_build`], the default, suits most scenes).
    ///
    /// Queries return what [`Bvh::closest_hit`] and [`Bvh::any_hit`] return over `prims`,
    /// bit for bit (over [`Fast`](crate::geometry::Fast) triangles with [`LeafTest::Fast`]);
    /// a hit's prim index is the position in `prims`. A leaf holding spheres or cones holds
    /// blocks of four of each kind it contains (see `shapes.rs`). Fails as [`Bvh::build`]
    /// fails (a non-finite primitive, too many of them) or when the tree needs more blocks
    /// than a leaf code can name ([`BuildError::WideLayoutFull`]); an empty slice gives a
    /// tree every ray misses.
    pub fn new<P: WidePrimitive>(prims: &[P], params: &WideParams) -> Result<Self, BuildError> {
        P::build(prims, params)
    }

    /// Compiles an existing box tree over `prims` (of any arity: nodes wider than the layout
    /// are split, narrower ones collapsed) to `params`' node width and leaf test; their
    /// builder and [`BuildParams`] play no part. Fails with
    /// [`BuildError::HierarchyPrimOutOfRange`] if the tree names a primitive outside
    /// `prims`, and with [`BuildError::WideLayoutFull`] if it needs more blocks or mixed
    /// leaves than a leaf code can name.
    pub fn compile<P: WidePrimitive>(
        bvh: Bvh<Aabb>,
        prims: &[P],
        params: &WideParams,
    ) -> Result<Self, BuildError> {
        P::compile(bvh, prims, params)
    }

    /// [`WideBvh::compile_as`] after checking that every primitive the tree names is in
    /// `prims` (the compile indexes them unchecked by the tree's word).
    fn compile_checked<P>(
        bvh: Bvh<Aabb>,
        prims: &[P],
        params: &WideParams,
    ) -> Result<Self, BuildError>
    where
        [P]: compile::LeafPrims,
    {
        for (node, n) in bvh.nodes().iter().enumerate() {
            if let Some(&prim) = bvh
                .leaf_prims(n)
                .iter()
                .find(|&&i| i as usize >= prims.len())
            {
                return Err(BuildError::HierarchyPrimOutOfRange {
                    node,
                    prim,
                    prims: prims.len(),
                });
            }
        }
        Self::compile_as(bvh, prims, params)
    }

    /// The same tree with another leaf test (the blocks serve both): for a tree already
    /// built or loaded; a new one takes it from [`WideParams::leaf_test`].
    pub fn with_leaf_test(mut self, leaf: LeafTest) -> Self {
        if leaf != self.leaf {
            self.leaf = leaf;
            // A fast tree's arena holds edges.
            self.make_arena();
        }
        self
    }

    /// The triangle test the leaves run.
    pub fn leaf_test(&self) -> LeafTest {
        self.leaf
    }

    /// Compiles `bvh` over `prims`; fails if a leaf code cannot name what the tree needs.
    fn compile_as<P: compile::LeafPrims + ?Sized>(
        bvh: Bvh<Aabb>,
        prims: &P,
        params: &WideParams,
    ) -> Result<Self, BuildError> {
        let prims_len = bvh.prim_indices().len();
        let (nodes, blocks, shapes, depth) = if params.width.width() == WIDTH8 {
            let c = compile::compile::<WIDTH8, P>(bvh, prims);
            (Nodes::Eight(c.nodes), c.blocks, c.shapes, c.depth)
        } else {
            let c = compile::compile::<WIDTH, P>(bvh, prims);
            (Nodes::Four(c.nodes), c.blocks, c.shapes, c.depth)
        };
        // Every block index a leaf code holds is below the block count, every mixed-leaf
        // index below the mixed-leaf count: checking the counts checks every code.
        if blocks.len() > node::MAX_BLOCKS {
            return Err(BuildError::WideLayoutFull {
                what: "triangle blocks",
                count: blocks.len(),
                max: node::MAX_BLOCKS,
            });
        }
        if shapes.leaves.len() > node::MAX_MIXED_LEAVES {
            return Err(BuildError::WideLayoutFull {
                what: "leaves holding spheres or cones",
                count: shapes.leaves.len(),
                max: node::MAX_MIXED_LEAVES,
            });
        }
        Ok(Self {
            nodes,
            blocks,
            shapes,
            depth,
            prims: prims_len,
            leaf: params.leaf_test,
            #[cfg(target_arch = "x86_64")]
            arena: None,
        }
        .with_arena())
    }

    /// Makes the single rays' arena of an 8-wide tree of triangles (see the field).
    fn with_arena(mut self) -> Self {
        self.make_arena();
        self
    }

    /// Remakes the arena from the nodes and blocks (after a refit).
    fn make_arena(&mut self) {
        #[cfg(target_arch = "x86_64")]
        {
            self.arena = match &self.nodes {
                Nodes::Eight(nodes) if self.shapes.leaves.is_empty() => {
                    ray8::Arena8::new(nodes, &self.blocks, self.leaf == LeafTest::Fast)
                }
                _ => None,
            };
        }
    }

    /// Children per node of this tree's layout: 4 or 8.
    pub fn arity(&self) -> usize {
        match self.nodes {
            Nodes::Four(_) => WIDTH,
            Nodes::Eight(_) => WIDTH8,
        }
    }

    /// The closest hit: the same [`Hit`] as [`Bvh::closest_hit`] gives over the same
    /// triangles (smallest `t` in the ray's range, ties to the lower index).
    #[inline]
    pub fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        self.closest_hit_counted(ray, &mut NoCount)
    }

    /// Whether any triangle is hit within the ray's range (a shadow ray's question).
    #[inline]
    pub fn any_hit(&self, ray: &Ray) -> bool {
        self.any_hit_counted(ray, &mut NoCount)
    }

    /// [`WideBvh::closest_hit`], counting the lecture's quantities for wide nodes into
    /// `counter` (see the [module documentation](self)): child boxes tested and hit,
    /// triangle lanes tested, nodes visited. With [`NoCount`] it is `closest_hit`.
    #[inline]
    pub fn closest_hit_counted<C: Counter>(&self, ray: &Ray, counter: &mut C) -> Option<Hit> {
        if self.prims == 0 || !ray.is_valid() {
            return None;
        }
        match &self.nodes {
            Nodes::Four(nodes) => traverse::closest_hit4(&self.tree(nodes), ray, counter),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: 8-wide nodes are made only where AVX2 was detected (`Nodes::Eight`).
            Nodes::Eight(nodes) => unsafe {
                let tree = self.tree(nodes);
                if ray.t_min >= 0.0 && ray8::fits(tree.depth) {
                    ray8::closest_hit(&tree, self.arena.as_ref(), ray, counter)
                } else {
                    traverse::closest_hit8(&tree, ray, counter)
                }
            },
            #[cfg(not(target_arch = "x86_64"))]
            Nodes::Eight(_) => unreachable!("8-wide nodes are made on x86_64 only"),
        }
    }

    /// [`WideBvh::any_hit`], counting into `counter` as [`WideBvh::closest_hit_counted`] does.
    #[inline]
    pub fn any_hit_counted<C: Counter>(&self, ray: &Ray, counter: &mut C) -> bool {
        if self.prims == 0 || !ray.is_valid() {
            return false;
        }
        match &self.nodes {
            Nodes::Four(nodes) => traverse::any_hit4(&self.tree(nodes), ray, counter),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as in `closest_hit_counted`.
            Nodes::Eight(nodes) => unsafe {
                let tree = self.tree(nodes);
                if ray.t_min >= 0.0 && ray8::fits(tree.depth) {
                    ray8::any_hit(&tree, self.arena.as_ref(), ray, counter)
                } else {
                    traverse::any_hit8(&tree, ray, counter)
                }
            },
            #[cfg(not(target_arch = "x86_64"))]
            Nodes::Eight(_) => unreachable!("8-wide nodes are made on x86_64 only"),
        }
    }

    /// The arrays as the traversal reads them.
    #[inline(always)]
    fn tree<'a, const W: usize>(&'a self, nodes: &'a [WideNode<W>]) -> Tree<'a, W> {
        Tree {
            nodes,
            blocks: &self.blocks,
            shapes: &self.shapes,
            depth: self.depth,
            fast: self.leaf == LeafTest::Fast,
        }
    }

    /// The inner nodes of a 4-wide tree ([`WideBvh::arity`] 4); node 0 is the root. Empty for
    /// an 8-wide tree, whose nodes are [`WideBvh::nodes8`].
    pub fn nodes4(&self) -> &[Node4] {
        match &self.nodes {
            Nodes::Four(n) => n,
            Nodes::Eight(_) => &[],
        }
    }

    /// The inner nodes of an 8-wide tree ([`WideBvh::arity`] 8); node 0 is the root. Empty for
    /// a 4-wide tree, whose nodes are [`WideBvh::nodes4`].
    pub fn nodes8(&self) -> &[Node8] {
        match &self.nodes {
            Nodes::Eight(n) => n,
            Nodes::Four(_) => &[],
        }
    }

    /// Inner nodes, whatever the width.
    pub fn node_count(&self) -> usize {
        self.nodes4().len() + self.nodes8().len()
    }

    /// The triangle blocks.
    pub fn blocks(&self) -> &[TriBlock] {
        &self.blocks
    }

    /// The sphere blocks (empty for a tree of triangles).
    pub fn sphere_blocks(&self) -> &[SphereBlock] {
        &self.shapes.spheres
    }

    /// The cone blocks (empty for a tree without cones).
    pub fn cone_blocks(&self) -> &[ConeBlock] {
        &self.shapes.cones
    }

    /// Primitives in the tree: triangles, spheres and cones together (the length of the
    /// slice it was built over).
    pub fn prim_count(&self) -> usize {
        self.prims
    }

    /// True for the tree over no primitives.
    pub fn is_empty(&self) -> bool {
        self.prims == 0
    }

    /// Deepest node level (the root alone is 1).
    pub fn depth(&self) -> usize {
        self.depth
    }

    /// Bytes of the tree itself: the nodes (the leaf codes in them name the blocks directly,
    /// so there is no index permutation). The comparable figure to another BVH's nodes plus
    /// primitive indices.
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of_val(self.nodes4()) + std::mem::size_of_val(self.nodes8())
    }

    /// Bytes of the 8-wide single rays' arena (0 when the tree has none): a second copy of
    /// the nodes and triangles, laid out for those queries (each node's leaves after it,
    /// eight triangles to a block), next to [`WideBvh::memory_bytes`] and
    /// [`WideBvh::triangle_bytes`], which the other queries, refit and saving read.
    pub fn arena_bytes(&self) -> usize {
        #[cfg(target_arch = "x86_64")]
        if let Some(a) = &self.arena {
            return a.bytes();
        }
        0
    }

    /// Bytes of the leaf blocks: the copied triangles (and spheres, cones and the mixed
    /// leaves' block ranges), padding lanes included.
    pub fn triangle_bytes(&self) -> usize {
        std::mem::size_of_val(&self.blocks[..])
            + std::mem::size_of_val(&self.shapes.spheres[..])
            + std::mem::size_of_val(&self.shapes.cones[..])
            + std::mem::size_of_val(&self.shapes.leaves[..])
    }

    /// The SAH cost of the compiled tree, as [`crate::bvh::TreeStats::sah_cost`] defines it
    /// (`Σ_inner A/A_root·C_trav·children + Σ_leaves A/A_root·C_isect·|leaf|`), with an inner
    /// node's box the union of its children's.
    pub fn sah_cost(&self, params: &BuildParams) -> f64 {
        // (children of each node as (box, code)), whichever layout holds them.
        fn slots<const W: usize>(nodes: &[WideNode<W>]) -> Vec<Vec<(Aabb, u32)>> {
            let slots = |n: &WideNode<W>| (0..W).map(|k| (n.child_box(k), n.child[k])).collect();
            nodes.iter().map(slots).collect()
        }
        let nodes = match &self.nodes {
            Nodes::Four(n) => slots(n),
            Nodes::Eight(n) => slots(n),
        };
        let Some(root) = nodes.first() else {
            return 0.0;
        };
        let node_box = |n: &[(Aabb, u32)]| n.iter().fold(Aabb::EMPTY, |b, (c, _)| b.union(*c));
        let root_area = node_box(root).surface_area() as f64;
        let rel = |a: f32| {
            if root_area > 0.0 {
                a as f64 / root_area
            } else {
                1.0
            }
        };
        let mut cost = 0.0;
        for n in &nodes {
            let mut count = 0;
            for (b, code) in n.iter().filter(|(b, _)| !b.is_empty()) {
                count += 1;
                if code & node::LEAF_BIT != 0 {
                    let prims: usize = if code & node::MIXED_BIT != 0 {
                        self.shapes.leaf_len(*code, &self.blocks)
                    } else {
                        node::leaf_blocks(*code).map(|b| self.blocks[b].len()).sum()
                    };
                    cost += rel(b.surface_area()) * params.intersection_cost as f64 * prims as f64;
                }
            }
            cost += rel(node_box(n).surface_area()) * params.traversal_cost as f64 * count as f64;
        }
        cost
    }
}
