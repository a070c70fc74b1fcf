//! Ordered depth-first traversal: nearer child first.

use super::stack::SmallStack;
use super::{enter, search_traversal, Counter};
use crate::bvh::volume::BoundingVolume;
use crate::bvh::{Bvh, Node};
use crate::geometry::{Hit, Primitive, Ray};

/// Depth-first, but an inner node tests all its children's volumes and descends into them
/// nearest entry first; a stacked child whose entry lies beyond the closest hit found since is
/// dropped without another test. The usual choice for closest-hit queries.
#[derive(Clone, Copy, Debug, Default)]
pub struct Ordered;

/// Pushes the children of `node` that the ray enters before `t_max`, so that the nearest is
/// on top of the stack (insertion sort of the few just pushed).
#[inline]
fn push_children_by_entry<V: BoundingVolume, C: Counter>(
    bvh: &Bvh<V>,
    node: &Node<V>,
    ray: &Ray,
    cache: &V::RayCache,
    t_max: f32,
    stack: &mut SmallStack<(f32, u32)>,
    counter: &mut C,
) {
    let base = stack.len();
    for child in node.range() {
        if let Some(near) = enter(&bvh.nodes[child], ray, cache, t_max, counter) {
            stack.push((near, child as u32));
        }
    }
    stack.sort_top_descending(base);
}

search_traversal!(
    Ordered,
    "ordered",
    |bvh, prims, ray, cache, query, counter| {
        // For any hit the entry check never drops a node: every
        // entry was clipped to the ray's own `t_max`.
        let mut stack = SmallStack::<(f32, u32)>::new();
        let Some(root_entry) = enter(&bvh.nodes[0], ray, &cache, query.t_max(), counter) else {
            return query;
        };
        stack.push((root_entry, 0));
        while let Some((entry, i)) = stack.pop() {
            if entry > query.t_max() {
                continue;
            }
            counter.node_visit();
            let node = &bvh.nodes[i as usize];
            if node.is_leaf {
                if query.leaf(bvh, node, prims, ray, counter) {
                    break;
                }
            } else {
                let t_max = query.t_max();
                push_children_by_entry(bvh, node, ray, &cache, t_max, &mut stack, counter);
            }
        }
    }
);
