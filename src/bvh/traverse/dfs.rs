//! Pure depth-first traversal in topology order.

use super::stack::SmallStack;
use super::{enter, search_traversal, Counter};
use crate::bvh::volume::BoundingVolume;
use crate::bvh::Bvh;
use crate::geometry::{Hit, Primitive, Ray};

/// Depth-first, children in the order the builder stored them, whatever the ray's direction.
///
/// Each popped node's own volume is tested against the ray clipped to the closest hit so far,
/// so a far subtree visited first makes every nearer one be searched in full: the lecture's
/// baseline for what ordering buys.
#[derive(Clone, Copy, Debug, Default)]
pub struct Dfs;

search_traversal!(Dfs, "dfs", |bvh, prims, ray, cache, query, counter| {
    let mut stack = SmallStack::<u32>::new();
    stack.push(0);
    while let Some(i) = stack.pop() {
        counter.node_visit();
        let node = &bvh.nodes[i as usize];
        if enter(node, ray, &cache, query.t_max(), counter).is_none() {
            continue;
        }
        if node.is_leaf {
            if query.leaf(bvh, node, prims, ray, counter) {
                break;
            }
        } else {
            for child in node.range().rev() {
                stack.push(child as u32);
            }
        }
    }
});
