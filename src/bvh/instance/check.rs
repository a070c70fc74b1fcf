//! What loading a two-level tree checks beyond the nested files' own loaders: the instance
//! table, the placements (through the build's own [`place`](super::place)), and that the
//! TLAS's boxes contain what the traversal culls with them. Also the reference answers the
//! fuzz harness compares a loaded tree with: every instance tested, none culled.

use glam::Affine3A;

use super::{post_order, Blas, Instance, InstanceError, Placed, TwoLevelBvh};
use crate::bvh::io::LoadError;
use crate::bvh::volume::Aabb;
use crate::bvh::Bvh;
use crate::geometry::{closer, Hit, Ray};

/// Bytes of one stored instance: the `u32` BLAS index and 12 `f32`s.
pub(super) const INSTANCE_BYTES: usize = 4 + 12 * 4;

/// The instance table (its length already checked to be `INSTANCE_BYTES` per instance),
/// each BLAS index below `blas_count`. The transforms are checked when placed.
pub(super) fn parse_instances(table: &[u8], blas_count: u64) -> Result<Vec<Instance>, LoadError> {
    let word = |c: &[u8], k: usize| {
        u32::from_le_bytes([c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]])
    };
    table
        .chunks_exact(INSTANCE_BYTES)
        .enumerate()
        .map(|(i, c)| {
            let blas = word(c, 0);
            if u64::from(blas) >= blas_count {
                return Err(LoadError::BadInstance {
                    instance: i as u64,
                    reason: format!("names BLAS {blas} of {blas_count}"),
                });
            }
            let cols: [f32; 12] = std::array::from_fn(|k| f32::from_bits(word(c, k + 1)));
            Ok(Instance {
                blas,
                transform: Affine3A::from_cols_array(&cols),
            })
        })
        .collect()
}

/// A placement's failure as the loader's error, naming the instance.
pub(super) fn instance_error(e: InstanceError) -> LoadError {
    let bad = |instance: usize, reason: &str| LoadError::BadInstance {
        instance: instance as u64,
        reason: reason.into(),
    };
    match e {
        InstanceError::BlasOutOfRange {
            instance,
            blas,
            blases,
        } => bad(instance, &format!("names BLAS {blas} of {blases}")),
        InstanceError::NonFiniteTransform { instance } => bad(
            instance,
            "its transform, its inverse or its world box is not finite",
        ),
        InstanceError::SingularTransform { instance } => bad(instance, "its transform is singular"),
        InstanceError::TooManyPrimitives(n) => LoadError::BadHeader {
            field: "instances",
            reason: format!(
                "flatten to {n} primitives; ids are u32, at most {}",
                u32::MAX - 1
            ),
        },
        InstanceError::Build(e) => LoadError::InvalidTree(e.to_string()),
    }
}

/// Fails unless every TLAS node's box contains the padded world box of every instance below
/// it: the traversal skips a node whose box the ray misses, so a box that left out part of an
/// instance would cull its hits. Checked bottom-up on the union of what is below each node,
/// in one pass; on failure the first instance outside is named.
pub(super) fn check_containment(tlas: &Bvh<Aabb>, placed: &[Placed]) -> Result<(), LoadError> {
    let nodes = tlas.nodes();
    let mut below = vec![Aabb::EMPTY; nodes.len()];
    for n in post_order(tlas) {
        let node = &nodes[n];
        below[n] = if node.is_leaf {
            tlas.leaf_prims(node)
                .iter()
                .fold(Aabb::EMPTY, |b, &i| b.union(placed[i as usize].world))
        } else {
            node.range().fold(Aabb::EMPTY, |b, c| b.union(below[c]))
        };
        if !node.bv.contains_box(&below[n]) {
            // Some instance below is outside: a box contains a union of boxes only if it
            // contains each.
            let outside = instances_below(tlas, n)
                .into_iter()
                .find(|&i| !node.bv.contains_box(&placed[i as usize].world))
                .unwrap_or(0);
            let world = placed
                .get(outside as usize)
                .map_or(Aabb::EMPTY, |p| p.world);
            return Err(LoadError::BadInstance {
                instance: u64::from(outside),
                reason: format!(
                    "its world box {:?}..{:?} lies outside its top-level node {n}'s box \
                     {:?}..{:?}",
                    world.min, world.max, node.bv.min, node.bv.max
                ),
            });
        }
    }
    Ok(())
}

/// The instances in the leaves under TLAS node `n` (the loader has validated the tree).
fn instances_below(tlas: &Bvh<Aabb>, n: usize) -> Vec<u32> {
    let mut out = Vec::new();
    let mut stack = vec![n];
    while let Some(n) = stack.pop() {
        let node = &tlas.nodes()[n];
        if node.is_leaf {
            out.extend_from_slice(tlas.leaf_prims(node));
        } else {
            stack.extend(node.range());
        }
    }
    out
}

impl<B: Blas> TwoLevelBvh<B> {
    /// The closest hit with no top-level culling: every instance in order, the ray carried
    /// into it as the traversal carries it and `local` asked for the instance's closest
    /// local hit (a BLAS, or brute force over its mesh), ties to the lower flat id. For the
    /// fuzz harness: a tree whose TLAS culls correctly answers exactly this.
    #[doc(hidden)]
    pub fn closest_hit_every_instance(
        &self,
        ray: &Ray,
        local: impl Fn(usize, &Ray) -> Option<Hit>,
    ) -> Option<Hit> {
        if !ray.is_valid() {
            return None;
        }
        let mut best: Option<Hit> = None;
        for p in &self.placed {
            let (l, s) = Self::local_ray(p, ray, ray.t_max);
            let Some(h) = local(p.blas as usize, &l) else {
                continue;
            };
            let h = Self::world_hit(p, h, s);
            let better = h.t <= ray.t_max
                && match &best {
                    None => true,
                    Some(b) => closer(h.t, h.prim, b.t, b.prim),
                };
            if better {
                best = Some(h);
            }
        }
        best
    }

    /// Whether `local` reports a hit in any instance, the ray carried into each as the
    /// traversal carries it: the any-hit answer with no top-level culling.
    #[doc(hidden)]
    pub fn any_hit_every_instance(&self, ray: &Ray, local: impl Fn(usize, &Ray) -> bool) -> bool {
        ray.is_valid()
            && self.placed.iter().any(|p| {
                let (l, _) = Self::local_ray(p, ray, ray.t_max);
                local(p.blas as usize, &l)
            })
    }
}
