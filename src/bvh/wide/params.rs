//! [`WideParams`]: everything a [`WideBvh`] is built from, in one value — the builder of the
//! binary tree, that tree's [`BuildParams`], the node width it is compiled to and the leaf
//! test — with presets from the fastest build to the best tree.
//!
//! The presets name an intent, not a builder, so that a better builder can take over a
//! preset's place (or a new, slower preset be added after [`WideParams::quality_build`])
//! without changing the code that asks for it.

#[cfg(doc)]
use super::WideBvh;
use super::{LeafTest, NodeWidth, WideBuilder};
use crate::bvh::build::BuildParams;
#[cfg(doc)]
use crate::bvh::build::DEFAULT_REINSERTION_ROUNDS;

/// The parameters [`WideBvh::new`] builds with and [`WideBvh::compile`] compiles with.
///
/// Start from a preset and change what differs:
///
/// ```
/// use bvhrender::bvh::wide::{LeafTest, NodeWidth, WideParams};
///
/// let params = WideParams::quality_build()
///     .with_width(NodeWidth::Four)
///     .with_leaf_test(LeafTest::Fast);
/// assert_eq!(params.width, NodeWidth::Four);
/// assert_eq!(WideParams::default(), WideParams::fast_build());
/// ```
///
/// Fields may be added (a new builder's own knobs), so the type is built with the presets
/// and the `with_` setters rather than a struct literal.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct WideParams {
    /// Which binary tree is built before it is compiled (ignored by [`WideBvh::compile`],
    /// which is given the tree).
    pub builder: WideBuilder,
    /// The binary tree's leaf size, SAH constants, bins and reinsertion rounds
    /// (`arity` is ignored: the node width decides; ignored by [`WideBvh::compile`]).
    pub build_params: BuildParams,
    /// How many children the compiled nodes hold.
    pub width: NodeWidth,
    /// Which triangle test the leaves run.
    pub leaf_test: LeafTest,
}

/// The binary tree's parameters the wide layout is tuned for: leaves of up to sixteen
/// triangles and an intersection cost well below the traversal cost. A block tests four
/// triangles in about the time one node tests its boxes (and the 8-wide layout tests two
/// blocks at once), so the unit costs of [`BuildParams::new`], made for one primitive per
/// test, would split the leaves far too finely for this layout. The measurements behind the
/// values: `docs/benchmarks.md`, "Where the defaults come from".
const TUNED: BuildParams = BuildParams {
    intersection_cost: 0.2,
    ..BuildParams::new().with_max_leaf_size(16)
};

/// The bins per axis of [`WideParams::fastest_build`]: half of [`BuildParams::new`]'s, still
/// enough planes per axis to find a split near the best one.
const FEW_BINS: usize = 8;

impl WideParams {
    /// The fastest build, for trees rebuilt every frame: [`WideParams::fast_build`] with
    /// half its bins per axis. Every node evaluates a split at each bin boundary, and the
    /// planes the extra bins add mostly refine splits already close to the best, so the
    /// tree is slightly worse for a shorter build.
    pub const fn fastest_build() -> Self {
        Self::fast_build().with_build_params(TUNED.with_bins(FEW_BINS))
    }

    /// The default: [`WideBuilder::Binned`] (all three axes binned in one pass, child
    /// boxes from the bins, halves of large nodes in parallel with the `parallel` feature)
    /// over the tuned leaf size and SAH costs, compiled to [`NodeWidth::Widest`] with the
    /// watertight leaf test: a build much faster than [`WideParams::medium_build`]'s for a
    /// tree nearly as good, the right start for most scenes.
    pub const fn fast_build() -> Self {
        Self {
            builder: WideBuilder::Binned,
            build_params: TUNED,
            width: NodeWidth::Widest,
            leaf_test: LeafTest::Watertight,
        }
    }

    /// [`WideParams::fast_build`] with the full-sweep SAH ([`WideBuilder::Sweep`]): every
    /// plane between sorted centroids on all three axes instead of bin boundaries. A lower
    /// SAH cost where the bins miss good planes, for a build several times slower.
    pub const fn medium_build() -> Self {
        Self::fast_build().with_builder(WideBuilder::Sweep)
    }

    /// [`WideParams::fast_build`] with the highest-quality builder
    /// ([`WideBuilder::Quality`]): the full-sweep tree optimised by reinsertion for
    /// [`DEFAULT_REINSERTION_ROUNDS`] rounds (or [`BuildParams::reinsertion_rounds`] when
    /// set). The lowest SAH cost and the slowest build, for static scenes traced many times.
    pub const fn quality_build() -> Self {
        Self::fast_build().with_builder(WideBuilder::Quality)
    }

    /// With another builder of the binary tree.
    pub const fn with_builder(mut self, builder: WideBuilder) -> Self {
        self.builder = builder;
        self
    }

    /// With other parameters for the binary tree.
    pub const fn with_build_params(mut self, build_params: BuildParams) -> Self {
        self.build_params = build_params;
        self
    }

    /// With another node width.
    pub const fn with_width(mut self, width: NodeWidth) -> Self {
        self.width = width;
        self
    }

    /// With another leaf test.
    pub const fn with_leaf_test(mut self, leaf_test: LeafTest) -> Self {
        self.leaf_test = leaf_test;
        self
    }
}

impl Default for WideParams {
    /// [`WideParams::fast_build`].
    fn default() -> Self {
        Self::fast_build()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_presets_differ_where_their_documentation_says() {
        let fast = WideParams::fast_build();
        assert_eq!(fast.build_params.max_leaf_size, 16);
        assert_eq!(fast.build_params.bins, BuildParams::new().bins);
        assert_eq!(WideParams::fastest_build().build_params.bins, FEW_BINS);
        assert_eq!(WideParams::medium_build().builder, WideBuilder::Sweep);
        assert_eq!(
            WideParams::quality_build(),
            fast.with_builder(WideBuilder::Quality)
        );
    }
}
