//! The priority-queue traversal: always expand the volume the ray enters first.

use super::stack::SmallHeap;
use super::{enter, search_traversal, Counter};
use crate::bvh::volume::BoundingVolume;
use crate::bvh::Bvh;
use crate::geometry::{Hit, Primitive, Ray};

/// A min-heap keyed by the ray's entry distance into each volume: the globally nearest open
/// volume is expanded next, and the search stops as soon as the nearest entry lies beyond the
/// closest hit found — every remaining volume is farther still. This visits no more nodes than
/// any other order, at the price of heap operations per node.
#[derive(Clone, Copy, Debug, Default)]
pub struct PriorityQueue;

search_traversal!(
    PriorityQueue,
    "pqueue",
    |bvh, prims, ray, cache, query, counter| {
        // For any hit the entry check never stops it early: every
        // entry was clipped to the ray's own `t_max`.
        let mut heap = SmallHeap::new();
        let Some(root_entry) = enter(&bvh.nodes[0], ray, &cache, query.t_max(), counter) else {
            return query;
        };
        heap.push(root_entry, 0);
        while let Some((entry, i)) = heap.pop() {
            if entry > query.t_max() {
                break;
            }
            counter.node_visit();
            let node = &bvh.nodes[i as usize];
            if node.is_leaf {
                if query.leaf(bvh, node, prims, ray, counter) {
                    break;
                }
                continue;
            }
            for child in node.range() {
                if let Some(near) = enter(&bvh.nodes[child], ray, &cache, query.t_max(), counter) {
                    heap.push(near, child as u32);
                }
            }
        }
    }
);
