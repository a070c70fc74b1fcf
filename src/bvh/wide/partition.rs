//! The in-place partitions of the binned builder (`binned.rs`): a branch-free block
//! partition for every node, and for the large nodes of the top levels a chunked one whose
//! chunks run in parallel (with `parallel`) and whose result does not depend on the number
//! of threads.

use std::ops::Range;

/// Items classified per block of [`in_blocks`] (offsets fit a `u8`).
const BLOCK: usize = 32;

/// Items per chunk of [`chunked`]: a fixed size, so that the order it leaves, and so the
/// tree, is the same for any number of threads. 2¹³ of the builder's 48-byte refs (384 KiB)
/// stay in a core's L2 while their chunk is partitioned.
pub(super) const CHUNK: usize = 1 << 13;

/// Moves the items `left` holds for to the front; returns how many there are.
///
/// Which side an item falls on is data the branch predictor cannot learn, and its misses
/// were a third of the partition, so the items are classified a block at a time without a
/// branch (BlockQuicksort, Edelkamp & Weiß 2016): each block notes the offsets of its
/// misplaced items, and the two blocks' lists are swapped pairwise.
pub(super) fn in_blocks<T>(items: &mut [T], left: &impl Fn(&T) -> bool) -> usize {
    // Invariant: items[..l] are left, items[r..] are right. A block's list holds the offsets
    // (from `l` upwards, from `r - 1` downwards) of its items on the wrong side, not yet
    // swapped, from index `start`.
    let (mut l, mut r) = (0usize, items.len());
    let mut wrong_l = [0u8; BLOCK];
    let mut wrong_r = [0u8; BLOCK];
    let (mut start_l, mut count_l, mut start_r, mut count_r) = (0, 0, 0, 0);
    while r - l >= 2 * BLOCK {
        if count_l == 0 {
            start_l = 0;
            // Branch-free: every offset is written, and the next overwrites it unless the
            // item was misplaced (`count <= i`, so the slot is always in the block).
            for i in 0..BLOCK {
                wrong_l[count_l] = i as u8;
                count_l += !left(&items[l + i]) as usize;
            }
        }
        if count_r == 0 {
            start_r = 0;
            for i in 0..BLOCK {
                wrong_r[count_r] = i as u8;
                count_r += left(&items[r - 1 - i]) as usize;
            }
        }
        let m = count_l.min(count_r);
        for k in 0..m {
            let a = l + wrong_l[start_l + k] as usize;
            let b = r - 1 - wrong_r[start_r + k] as usize;
            items.swap(a, b);
        }
        (start_l, count_l, start_r, count_r) = (start_l + m, count_l - m, start_r + m, count_r - m);
        // A block whose misplaced items are all swapped is wholly on its side.
        if count_l == 0 {
            l += BLOCK;
        }
        if count_r == 0 {
            r -= BLOCK;
        }
    }
    // What is left (under two blocks, and a block with unswapped items) is classified again
    // the plain way: everything in it is still between l and r.
    while l < r {
        if left(&items[l]) {
            l += 1;
        } else {
            r -= 1;
            items.swap(l, r);
        }
    }
    l
}

/// [`in_blocks`] for large slices, in two steps that each run in parallel with `parallel`:
///
/// 1. every chunk of [`CHUNK`] items is partitioned on its own, in place;
/// 2. with `k` the number of left items, the right items of the chunks below `k` and the
///    left items of the chunks from `k` on are equally many; the i-th of the first is
///    swapped with the i-th of the second.
///
/// Neither step depends on how the work is shared out, so the result is the same for any
/// number of threads (and without `parallel`). It is another order than [`in_blocks`]
/// leaves, with the same items on each side.
pub(super) fn chunked<T: Send>(items: &mut [T], left: &(impl Fn(&T) -> bool + Sync)) -> usize {
    let n = items.len();
    let mids = chunk_mids(items, left);
    let k: usize = mids.iter().sum();
    // The misplaced runs: each chunk's right part below `k`, its left part from `k` on.
    let mut low = Vec::new();
    let mut high = Vec::new();
    for (i, &m) in mids.iter().enumerate() {
        let start = i * CHUNK;
        let (mid, end) = (start + m, (start + CHUNK).min(n));
        if mid < k {
            low.push(mid..end.min(k));
        } else if mid > k {
            high.push(start.max(k) - k..mid - k);
        }
    }
    let (lo, hi) = items.split_at_mut(k);
    let pairs = pair_up(runs(lo, &low), runs(hi, &high));
    swap_pairs(pairs);
    k
}

/// Step 1 of [`chunked`]: each chunk partitioned, its count of left items.
#[cfg(feature = "parallel")]
fn chunk_mids<T: Send>(items: &mut [T], left: &(impl Fn(&T) -> bool + Sync)) -> Vec<usize> {
    use rayon::prelude::*;
    items
        .par_chunks_mut(CHUNK)
        .map(|c| in_blocks(c, left))
        .collect()
}

#[cfg(not(feature = "parallel"))]
fn chunk_mids<T>(items: &mut [T], left: &impl Fn(&T) -> bool) -> Vec<usize> {
    items
        .chunks_mut(CHUNK)
        .map(|c| in_blocks(c, left))
        .collect()
}

/// Step 2 of [`chunked`]: the pairs of equally long runs swapped.
#[cfg(feature = "parallel")]
fn swap_pairs<T: Send>(pairs: Vec<(&mut [T], &mut [T])>) {
    use rayon::prelude::*;
    pairs
        .into_par_iter()
        .for_each(|(a, b)| a.swap_with_slice(b));
}

#[cfg(not(feature = "parallel"))]
fn swap_pairs<T>(pairs: Vec<(&mut [T], &mut [T])>) {
    for (a, b) in pairs {
        a.swap_with_slice(b);
    }
}

/// The sub-slices of `items` at `ranges` (ascending, disjoint; empty ones skipped).
fn runs<'a, T>(mut items: &'a mut [T], ranges: &[Range<usize>]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(ranges.len());
    let mut pos = 0;
    for r in ranges.iter().filter(|r| !r.is_empty()) {
        let (_, tail) = std::mem::take(&mut items).split_at_mut(r.start - pos);
        let (run, tail) = tail.split_at_mut(r.len());
        out.push(run);
        items = tail;
        pos = r.end;
    }
    out
}

/// Two lists of runs of the same total length cut at each other's boundaries, so that the
/// i-th item of the first list meets the i-th of the second in pairs of equal lengths.
fn pair_up<'a, T>(a: Vec<&'a mut [T]>, b: Vec<&'a mut [T]>) -> Vec<(&'a mut [T], &'a mut [T])> {
    debug_assert_eq!(
        a.iter().map(|r| r.len()).sum::<usize>(),
        b.iter().map(|r| r.len()).sum::<usize>(),
        "the runs are equally long"
    );
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut a, mut b) = (a.into_iter(), b.into_iter());
    let (mut x, mut y) = (a.next(), b.next());
    while let (Some(p), Some(q)) = (x.take(), y.take()) {
        let m = p.len().min(q.len());
        let (p0, p1) = p.split_at_mut(m);
        let (q0, q1) = q.split_at_mut(m);
        out.push((p0, q0));
        x = if p1.is_empty() { a.next() } else { Some(p1) };
        y = if q1.is_empty() { b.next() } else { Some(q1) };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both partitions against a filter, for sizes around the block and chunk boundaries
    /// and every mix of sides.
    #[test]
    fn partitions_match_a_filter() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let sizes = [
            0,
            1,
            2,
            3,
            BLOCK - 1,
            BLOCK,
            2 * BLOCK - 1,
            2 * BLOCK,
            2 * BLOCK + 1,
            1000,
            5000,
            CHUNK - 1,
            CHUNK,
            CHUNK + 1,
            3 * CHUNK + 17,
        ];
        for n in sizes {
            for left_per_mille in [0u64, 10, 500, 990, 1000] {
                // (key, index)
                let items: Vec<(u64, u32)> = (0..n as u32).map(|i| (next() % 1000, i)).collect();
                let is_left = |r: &(u64, u32)| r.0 < left_per_mille;
                let want = items.iter().filter(|r| is_left(r)).count();
                let mut before: Vec<u32> = items.iter().map(|r| r.1).collect();
                before.sort_unstable();
                for chunks in [false, true] {
                    let mut items = items.clone();
                    let k = if chunks {
                        chunked(&mut items, &is_left)
                    } else {
                        in_blocks(&mut items, &is_left)
                    };
                    assert_eq!(k, want, "n {n}, left {left_per_mille}, chunked {chunks}");
                    assert!(items[..k].iter().all(is_left) && !items[k..].iter().any(is_left));
                    let mut after: Vec<u32> = items.iter().map(|r| r.1).collect();
                    after.sort_unstable();
                    assert_eq!(before, after, "a permutation");
                }
            }
        }
    }
}
