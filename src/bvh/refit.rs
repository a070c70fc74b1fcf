//! Refit: new volumes for a tree whose primitives moved, keeping its topology.
//!
//! A refit recomputes every node's volume bottom-up — a leaf's by
//! [`BoundingVolume::fit`] over its primitives, an inner node's as the
//! [`BoundingVolume::union`] of its children's — in one pass over the nodes: O(n). The tree
//! stays valid for any motion (every volume encloses what is below it, so every answer is a
//! fresh build's answer), but its quality decays as the primitives move away from the
//! positions the topology was chosen for; [`sah_growth`] measures by how much, and the
//! README says when to rebuild instead.
//!
//! For the box the union is exact, so a refitted box tree of unmoved primitives is the built
//! tree. For the other kinds a builder fits inner nodes to every primitive below them, which
//! is tighter than a union of children but O(n log n) over the tree; a refit does not.

use std::fmt;

use super::build::{BuildError, BuildParams, BuilderKind};
use super::volume::BoundingVolume;
use super::Bvh;
use crate::geometry::Primitive;

/// Why a refit was refused. The tree is left as it was.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RefitError {
    /// The slice does not hold as many primitives as the tree was built over.
    CountMismatch {
        /// Primitives in the tree.
        expected: usize,
        /// Primitives given.
        got: usize,
    },
    /// Primitive `index` has a NaN or infinite coordinate (as [`BuildError::NonFinite`]).
    NonFinite {
        /// The caller's index of the primitive.
        index: usize,
    },
    /// The tree holds primitives that the refit cannot take from the slice given (a wide
    /// tree over spheres or cones, refitted from triangles).
    UnsupportedPrimitive {
        /// What the tree holds that the refit cannot recompute.
        what: &'static str,
    },
}

impl fmt::Display for RefitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RefitError::CountMismatch { expected, got } => write!(
                f,
                "refit: the tree holds {expected} primitives but {got} were given \
                 (count and order must stay the same; rebuild instead)"
            ),
            RefitError::NonFinite { index } => {
                write!(
                    f,
                    "refit: primitive {index} has a NaN or infinite coordinate"
                )
            }
            RefitError::UnsupportedPrimitive { what } => {
                write!(
                    f,
                    "refit: the tree holds {what}, which a triangle refit cannot recompute"
                )
            }
        }
    }
}

impl std::error::Error for RefitError {}

/// The first primitive with a NaN or infinite coordinate, as a refit error.
pub(crate) fn check_finite<P: Primitive>(prims: &[P]) -> Result<(), RefitError> {
    match prims.iter().position(|p| !p.is_finite()) {
        Some(index) => Err(RefitError::NonFinite { index }),
        None => Ok(()),
    }
}

impl<V: BoundingVolume> Bvh<V> {
    /// Recomputes every volume bottom-up after the primitives moved: `prims` must be the
    /// primitives the tree was built over, same count and same order, at their new places.
    /// O(n) in the nodes and primitives. Answers after a refit equal a fresh build's over
    /// the moved primitives (every volume still encloses what is below it); only the
    /// traversal cost grows as the motion makes the old topology a poor fit
    /// ([`sah_growth`]).
    ///
    /// Fails, leaving the tree untouched, on a count mismatch or a non-finite primitive.
    ///
    /// ```
    /// use bvhrender::bvh::{build::{BuildParams, BuilderKind}, volume::Aabb, Bvh};
    /// use bvhrender::geometry::{Ray, Triangle};
    /// use glam::Vec3;
    /// let tri = |z: f32| Triangle::new(Vec3::new(-1.0, -1.0, z), Vec3::new(1.0, -1.0, z), Vec3::new(0.0, 1.0, z));
    /// let mut tris: Vec<Triangle> = (0..50).map(|i| tri(i as f32)).collect();
    /// let mut bvh = Bvh::<Aabb>::build(&tris, BuilderKind::Sah, &BuildParams::new()).unwrap();
    /// tris[0] = tri(100.0); // the first triangle moves behind the others
    /// bvh.refit(&tris).unwrap();
    /// let hit = bvh.closest_hit(&tris, &Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z)).unwrap();
    /// assert_eq!(hit.prim, 1);
    /// assert!(bvh.refit(&tris[1..]).is_err());
    /// ```
    pub fn refit<P: Primitive>(&mut self, prims: &[P]) -> Result<(), RefitError> {
        if prims.len() != self.prim_indices.len() {
            return Err(RefitError::CountMismatch {
                expected: self.prim_indices.len(),
                got: prims.len(),
            });
        }
        check_finite(prims)?;
        if self.nodes.is_empty() {
            return Ok(());
        }
        // Pre-order from the root (the node array's order is the builder's, so children need
        // not follow their parent); its reverse has every child before its parent.
        let mut order = Vec::with_capacity(self.nodes.len());
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            order.push(i);
            let node = &self.nodes[i as usize];
            if !node.is_leaf {
                stack.extend(node.first..node.first + node.count);
            }
        }
        for &i in order.iter().rev() {
            let node = &self.nodes[i as usize];
            let bv = if node.is_leaf {
                V::fit(prims, &self.prim_indices[node.range()])
            } else {
                let mut children = node.range().map(|c| &self.nodes[c].bv);
                let first = children.next().expect("inner nodes have children").clone();
                children.fold(first, |acc, c| acc.union(c))
            };
            self.nodes[i as usize].bv = bv;
        }
        Ok(())
    }
}

/// A refitted tree's SAH cost against a fresh build's over the same primitives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SahGrowth {
    /// The refitted tree's SAH cost ([`crate::bvh::TreeStats::sah_cost`]).
    pub refitted: f64,
    /// The SAH cost of a tree built afresh over the moved primitives.
    pub fresh: f64,
}

impl SahGrowth {
    /// `refitted / fresh`: 1 for a tree as good as a rebuild, growing as it decays.
    pub fn ratio(&self) -> f64 {
        if self.fresh > 0.0 {
            self.refitted / self.fresh
        } else {
            1.0
        }
    }
}

/// The SAH growth of a refitted tree: its cost against that of a tree built over `prims`
/// (the moved primitives) by `builder` with `params` (which also supply the SAH constants).
pub fn sah_growth<V: BoundingVolume, P: Primitive>(
    refitted: &Bvh<V>,
    prims: &[P],
    builder: BuilderKind,
    params: &BuildParams,
) -> Result<SahGrowth, BuildError> {
    let fresh = Bvh::<V>::build(prims, builder, params)?;
    Ok(SahGrowth {
        refitted: refitted.stats(params).sah_cost,
        fresh: fresh.stats(params).sah_cost,
    })
}
