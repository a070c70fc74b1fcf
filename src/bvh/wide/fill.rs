//! The leaf blocks of a compile (`build.rs`), filled on all threads after the nodes are laid
//! out.
//!
//! Copying each leaf's triangles into its blocks gathers them from all over the triangle
//! array, and on a 4.8M-triangle mesh that was most of the compile, which ran on one thread.
//! The node pass numbers every leaf's blocks as it would have appended them (a leaf of `n`
//! triangles takes the next `⌈n/4⌉`), so the leaves can be filled in any order, each into its
//! own range: the blocks are those the serial compile writes, for any number of threads.
#![cfg(feature = "parallel")]

use std::mem::MaybeUninit;

use rayon::prelude::*;

use super::compile::{triangle_block, LeafPrims, Placed};
use super::node::{TriBlock, WIDTH};

/// Leaves filled per task: enough to pay for a task, few enough to share the work out.
const LEAVES_PER_TASK: usize = 512;

/// Fills `blocks` (empty) with the blocks of `leaves`, in order: leaf `i`'s blocks, four
/// triangles each, read through `tris` at `indices[leaves[i].prims]`.
pub(super) fn fill<S: LeafPrims + ?Sized>(
    blocks: &mut Vec<TriBlock>,
    leaves: &[Placed],
    indices: &[u32],
    tris: &S,
) {
    assert!(blocks.is_empty(), "the blocks are filled once");
    let count = |l: &Placed| l.prims.len().div_ceil(WIDTH);
    let total: usize = leaves.iter().map(count).sum();
    blocks.reserve_exact(total);
    // Each group of leaves gets the run of blocks it fills, in order.
    let mut rest = &mut blocks.spare_capacity_mut()[..total];
    let mut tasks: Vec<(&[Placed], &mut [MaybeUninit<TriBlock>])> =
        Vec::with_capacity(leaves.len().div_ceil(LEAVES_PER_TASK));
    for group in leaves.chunks(LEAVES_PER_TASK) {
        let (run, tail) = std::mem::take(&mut rest).split_at_mut(group.iter().map(count).sum());
        tasks.push((group, run));
        rest = tail;
    }
    tasks.into_par_iter().for_each(|(group, run)| {
        let mut slots = run.iter_mut();
        for (k, leaf) in group.iter().enumerate() {
            // The leaves' triangles are scattered in memory: the next leaf's are fetched
            // while this one is copied, as the serial compile does.
            if let Some(next) = group.get(k + 1) {
                for &i in &indices[next.prims.clone()] {
                    tris.prefetch(i as usize);
                }
            }
            for chunk in indices[leaf.prims.clone()].chunks(WIDTH) {
                let slot = slots.next().expect("a run holds its leaves' blocks");
                slot.write(triangle_block(chunk, |i| tris.triangle(i)));
            }
        }
        assert!(slots.next().is_none(), "a run is filled to its end");
    });
    // SAFETY: the runs tile `blocks`' first `total` spare slots (each is split off the rest
    // in turn, `total` being the sum of their lengths), and every run was written slot by
    // slot to its end (asserted above; a panic there stops us before this line), so the
    // first `total` elements are initialised.
    unsafe { blocks.set_len(total) };
}
