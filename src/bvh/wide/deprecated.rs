//! The names [`WideBvh`] had before its constructors became [`WideBvh::new`] and
//! [`WideBvh::compile`] over one [`WideParams`], and before its queries and accessors were
//! named for what they do. Each keeps its signature and meaning for one release, so code
//! outside the repository keeps compiling (with a deprecation warning), and is the new API
//! underneath: `tests/wide_deprecated.rs` checks that each gives the same tree.

use std::io::{self, Write};

use super::{LeafTest, Node4, NodeWidth, PacketCounts, WideBuilder, WideBvh, WideParams};
use crate::bvh::build::{BuildError, BuildParams};
use crate::bvh::io::Provenance;
use crate::bvh::traverse::Counter;
use crate::bvh::volume::Aabb;
use crate::bvh::Bvh;
use crate::geometry::{Hit, Ray, Shape, Triangle};

/// The binary tree's parameters the fast path is tuned for: those of
/// [`WideParams::fast_build`].
#[deprecated(note = "use `WideParams::fast_build()` (its `build_params` are these)")]
pub const DEFAULT_PARAMS: BuildParams = WideParams::fast_build().build_params;

/// The name [`NodeWidth`] had before it was renamed: how many children a wide node holds.
/// Unrelated to `bvhrender::render::Layout`, the renderer's `--layout` choice between the
/// generic and the wide tree, whose name this one shared.
#[deprecated(note = "renamed to `NodeWidth` (and `Layout::Auto` to `NodeWidth::Widest`)")]
pub type Layout = NodeWidth;

/// The parameters an old constructor stood for.
fn old(params: &BuildParams, builder: WideBuilder, width: NodeWidth) -> WideParams {
    WideParams::fast_build()
        .with_build_params(*params)
        .with_builder(builder)
        .with_width(width)
}

impl WideBvh {
    /// Builds with [`WideBuilder::Binned`] into [`NodeWidth::Widest`] with the watertight
    /// leaf test.
    #[deprecated(
        note = "use `WideBvh::new(tris, &WideParams::fast_build().with_build_params(*params))`"
    )]
    pub fn build(tris: &[Triangle], params: &BuildParams) -> Result<Self, BuildError> {
        Self::new(tris, &old(params, WideBuilder::Binned, NodeWidth::Widest))
    }

    /// [`WideBvh::build`] with the fast leaf test ([`LeafTest::Fast`]).
    #[deprecated(
        note = "use `WideBvh::new(tris, &WideParams::fast_build().with_build_params(*params).with_leaf_test(LeafTest::Fast))`"
    )]
    pub fn build_fast(tris: &[Triangle], params: &BuildParams) -> Result<Self, BuildError> {
        let p = old(params, WideBuilder::Binned, NodeWidth::Widest);
        Self::new(tris, &p.with_leaf_test(LeafTest::Fast))
    }

    /// Builds with a chosen builder.
    #[deprecated(note = "use `WideBvh::new` with `WideParams::with_builder`")]
    pub fn build_with(
        tris: &[Triangle],
        params: &BuildParams,
        builder: WideBuilder,
    ) -> Result<Self, BuildError> {
        Self::new(tris, &old(params, builder, NodeWidth::Widest))
    }

    /// Builds with a chosen builder into a chosen node width.
    #[deprecated(note = "use `WideBvh::new` with `WideParams::with_builder` and `with_width`")]
    pub fn build_as(
        tris: &[Triangle],
        params: &BuildParams,
        builder: WideBuilder,
        width: NodeWidth,
    ) -> Result<Self, BuildError> {
        Self::new(tris, &old(params, builder, width))
    }

    /// Builds over a mix of triangles, spheres and cones with [`WideBuilder::Binned`] into
    /// [`NodeWidth::Widest`].
    #[deprecated(
        note = "use `WideBvh::new(shapes, &WideParams::fast_build().with_build_params(*params))`"
    )]
    pub fn from_shapes(shapes: &[Shape], params: &BuildParams) -> Result<WideBvh, BuildError> {
        Self::new(shapes, &old(params, WideBuilder::Binned, NodeWidth::Widest))
    }

    /// [`WideBvh::from_shapes`] with a chosen builder and node width.
    #[deprecated(
        note = "use `WideBvh::new` over shapes with `WideParams::with_builder` and `with_width`"
    )]
    pub fn from_shapes_as(
        shapes: &[Shape],
        params: &BuildParams,
        builder: WideBuilder,
        width: NodeWidth,
    ) -> Result<WideBvh, BuildError> {
        Self::new(shapes, &old(params, builder, width))
    }

    /// Compiles an existing box tree over `shapes` into a chosen node width.
    #[deprecated(
        note = "use `WideBvh::compile(bvh, shapes, &WideParams::default().with_width(width))`"
    )]
    pub fn from_shape_bvh_as(
        bvh: Bvh<Aabb>,
        shapes: &[Shape],
        width: NodeWidth,
    ) -> Result<Self, BuildError> {
        Self::compile(bvh, shapes, &WideParams::fast_build().with_width(width))
    }

    /// Compiles an existing box tree over `tris` into the widest layout this CPU runs.
    /// Panics where [`WideBvh::compile`] fails.
    #[deprecated(note = "use `WideBvh::compile(bvh, tris, &WideParams::default())`")]
    pub fn from_bvh(bvh: Bvh<Aabb>, tris: &[Triangle]) -> Self {
        #[allow(deprecated)]
        Self::from_bvh_as(bvh, tris, NodeWidth::Widest)
    }

    /// Compiles an existing box tree over `tris` into a chosen node width. Panics where
    /// [`WideBvh::compile`] fails.
    #[deprecated(
        note = "use `WideBvh::compile(bvh, tris, &WideParams::default().with_width(width))`"
    )]
    pub fn from_bvh_as(bvh: Bvh<Aabb>, tris: &[Triangle], width: NodeWidth) -> Self {
        Self::compile(bvh, tris, &WideParams::fast_build().with_width(width))
            .unwrap_or_else(|e| panic!("WideBvh::from_bvh_as: {e}"))
    }

    /// [`WideBvh::closest_hit`], counting into `counter`.
    #[deprecated(note = "renamed to `closest_hit_counted`")]
    #[inline]
    pub fn closest_hit_with<C: Counter>(&self, ray: &Ray, counter: &mut C) -> Option<Hit> {
        self.closest_hit_counted(ray, counter)
    }

    /// [`WideBvh::any_hit`], counting into `counter`.
    #[deprecated(note = "renamed to `any_hit_counted`")]
    #[inline]
    pub fn any_hit_with<C: Counter>(&self, ray: &Ray, counter: &mut C) -> bool {
        self.any_hit_counted(ray, counter)
    }

    /// [`WideBvh::closest_hits`], counting into `counter` and `packets`.
    #[deprecated(note = "renamed to `closest_hits_counted`")]
    pub fn closest_hits_with<C: Counter>(
        &self,
        rays: &[Ray],
        out: &mut [Option<Hit>],
        counter: &mut C,
        packets: &mut PacketCounts,
    ) {
        self.closest_hits_counted(rays, out, counter, packets)
    }

    /// [`WideBvh::any_hits`], counting into `counter` and `packets`.
    #[deprecated(note = "renamed to `any_hits_counted`")]
    pub fn any_hits_with<C: Counter>(
        &self,
        rays: &[Ray],
        out: &mut [bool],
        counter: &mut C,
        packets: &mut PacketCounts,
    ) {
        self.any_hits_counted(rays, out, counter, packets)
    }

    /// Writes the tree with its provenance.
    #[deprecated(note = "renamed to `write_with_provenance`")]
    pub fn write_with(&self, w: impl Write, provenance: &Provenance) -> io::Result<()> {
        self.write_with_provenance(w, provenance)
    }

    /// The primitives in the tree (triangles, spheres and cones together).
    #[deprecated(note = "renamed to `prim_count`: it counts spheres and cones too")]
    pub fn len(&self) -> usize {
        self.prim_count()
    }

    /// The inner nodes of a 4-wide tree; empty for an 8-wide tree.
    #[deprecated(note = "use `nodes4` (4-wide trees) and `nodes8` (8-wide trees), or `node_count`")]
    pub fn nodes(&self) -> &[Node4] {
        self.nodes4()
    }
}
