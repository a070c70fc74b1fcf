//! Saved wide trees (issue #16): [`WideBvh::write_to`] and [`WideBvh::read_from`], in the
//! container of `docs/bvh-format.md` (layout 2): the same magic, version, kind, builder,
//! parameters, primitive count and scene hash as a [`Bvh`](crate::bvh::Bvh) file, then the
//! node width and depth, the nodes exactly as they sit in memory, the leaf blocks, and the
//! checksum.
//!
//! The traversal reads nodes and blocks without bounds checks and sizes its stack from the
//! depth, so loading proves, before the tree exists, everything the compiler (`build.rs`)
//! guarantees: every child code names a node or blocks in range; the nodes form one tree
//! rooted at node 0 (each reached exactly once, so no cycle) whose deepest level is the stored
//! depth; every block is named by exactly one leaf and every primitive index lies in exactly
//! one block lane (padding lanes repeat lane 0 exactly); each node's per-octant orders are
//! permutations of its slots; no box holds a NaN, an empty slot holds the empty box and an
//! occupied one a box that contains what is below it (a node's boxes, a leaf's triangles), and
//! every vertex is finite. A loaded tree therefore answers every query exactly as brute force
//! over its own triangles does, which the fuzz harness checks.

use std::io::{self, Read, Write};

use super::node::{leaf_blocks, EMPTY_CHILD, LEAF_BIT, MAX_BLOCKS_PER_LEAF, WIDTH};
use super::{NodeWidth, Nodes, TriBlock, WideBvh, WideNode, WIDTH8};
use crate::bvh::io::{
    check_scene_hash, finish, read_header, scene_hash, write_header, LoadError, Provenance, Reader,
    StreamSum, LAYOUT_WIDE,
};
use crate::bvh::volume::{Aabb, BoundingVolume};
use crate::geometry::Primitive;

/// Bytes of one stored triangle block: 36 coordinates and 4 indices.
const BLOCK_BYTES: usize = 4 * (9 * WIDTH + WIDTH);

/// Bytes of one stored `W`-wide node: 6·W bounds, W codes, W orders.
const fn node_bytes(w: usize) -> usize {
    4 * 8 * w
}

/// The blocks one leaf code may name at most, in the code's own count field.
const _: () = assert!(MAX_BLOCKS_PER_LEAF == 16);

impl WideBvh {
    /// Writes the tree in the format of `docs/bvh-format.md` (layout 2), recording its
    /// primitive count but neither builder nor scene hash: a later [`WideBvh::read_for`] can
    /// then check only the count. Prefer [`WideBvh::write_with`].
    pub fn write_to(&self, w: impl Write) -> io::Result<()> {
        let p = Provenance {
            builder: None,
            params: None,
            prim_count: self.prims as u64,
            scene_hash: None,
        };
        self.write_with(w, &p)
    }

    /// Writes the tree with its provenance: builder, parameters and the hash of the
    /// primitives it was built over ([`Provenance::new`]).
    pub fn write_with(&self, w: impl Write, provenance: &Provenance) -> io::Result<()> {
        let mut out =
            Vec::with_capacity(256 + self.memory_bytes() + self.blocks.len() * BLOCK_BYTES);
        write_header(&mut out, LAYOUT_WIDE, Aabb::NAME, provenance);
        put_u32(&mut out, self.arity() as u32);
        put_u32(&mut out, self.depth as u32);
        for count in [self.node_count(), self.blocks.len(), 0, 0, 0] {
            out.extend_from_slice(&(count as u64).to_le_bytes());
        }
        match &self.nodes {
            Nodes::Four(n) => n.iter().for_each(|n| put_node(&mut out, n)),
            Nodes::Eight(n) => n.iter().for_each(|n| put_node(&mut out, n)),
        }
        for b in &self.blocks {
            for vertex in &b.v {
                for axis in vertex {
                    axis.iter().for_each(|x| put_u32(&mut out, x.to_bits()));
                }
            }
            b.prim.iter().for_each(|&p| put_u32(&mut out, p));
        }
        finish(out, w)
    }

    /// Reads a tree written by [`WideBvh::write_to`] or [`WideBvh::write_with`], checking
    /// everything the module lists except the scene: use [`WideBvh::read_for`] to also
    /// reject a tree saved over other primitives. An 8-wide tree on a CPU without AVX2 is
    /// [`LoadError::UnsupportedWidth`].
    pub fn read_from(r: impl Read) -> Result<WideBvh, LoadError> {
        Ok(Self::read_with_provenance(r)?.0)
    }

    /// [`WideBvh::read_from`], also rejecting a tree saved over other primitives than `prims`:
    /// a different count always, a different [`scene_hash`](crate::bvh::io::scene_hash) when
    /// the file recorded one.
    ///
    /// With the `parallel` feature the primitives are hashed on another thread while the file
    /// is checked.
    pub fn read_for<P: Primitive>(r: impl Read, prims: &[P]) -> Result<WideBvh, LoadError> {
        let mut hash = 0;
        #[cfg(feature = "parallel")]
        let loaded = rayon::in_place_scope(|s| {
            s.spawn(|_| hash = scene_hash(prims));
            parse(r)
        });
        #[cfg(not(feature = "parallel"))]
        let loaded = {
            hash = scene_hash(prims);
            parse(r)
        };
        let (wide, provenance) = loaded?;
        check_scene_hash(&provenance, prims.len(), || hash)?;
        Ok(wide)
    }

    /// [`WideBvh::read_from`] with what the file records about the tree's origin.
    pub fn read_with_provenance(r: impl Read) -> Result<(WideBvh, Provenance), LoadError> {
        parse(r)
    }
}

/// Runs `a` and `b`: on two threads with the `parallel` feature, one after the other without.
fn both<A: Send, B: Send>(a: impl FnOnce() -> A + Send, b: impl FnOnce() -> B + Send) -> (A, B) {
    #[cfg(feature = "parallel")]
    {
        rayon::join(a, b)
    }
    #[cfg(not(feature = "parallel"))]
    {
        (a(), b())
    }
}

/// The longest header: the common part with two names of 64 bytes, and the wide part.
const MAX_HEADER: usize = 8 + 4 + 4 + 2 * (2 + 64) + 4 + 56 + 8 + 8 + 48;

/// The input after the header: the bytes read with it, then the stream.
struct Source<'a, R> {
    prefix: &'a [u8],
    input: R,
    /// Bytes taken so far, for messages.
    taken: u64,
}

impl<R: Read> Source<'_, R> {
    /// Fills `out` from the prefix, then the stream.
    fn fill(
        &mut self,
        out: &mut [u8],
        section: &'static str,
        needed: u64,
    ) -> Result<(), LoadError> {
        let n = self.prefix.len().min(out.len());
        out[..n].copy_from_slice(&self.prefix[..n]);
        self.prefix = &self.prefix[n..];
        let mut at = n;
        while at < out.len() {
            match self.input.read(&mut out[at..]) {
                Ok(0) => {
                    return Err(LoadError::Truncated {
                        section,
                        needed,
                        available: self.taken + at as u64,
                    })
                }
                Ok(k) => at += k,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e.into()),
            }
        }
        self.taken += out.len() as u64;
        Ok(())
    }

    /// `count` records, read straight into their vector. It grows by at most the bytes
    /// already read (and 1 MiB to start), so a hostile count fails at the end of the input
    /// having allocated no more than about twice the input's size.
    fn records<T: Words>(
        &mut self,
        count: u64,
        section: &'static str,
    ) -> Result<Vec<T>, LoadError> {
        let size = std::mem::size_of::<T>();
        let needed = count.saturating_mul(size as u64);
        let mut out: Vec<T> = Vec::new();
        while (out.len() as u64) < count {
            let room = ((1 << 20) / size).max(out.len());
            let chunk = (count - out.len() as u64).min(room as u64) as usize;
            let old = out.len();
            // SAFETY: all-zero bytes are a valid `T` (`Words`).
            out.resize(old + chunk, unsafe { std::mem::zeroed() });
            self.fill(as_bytes_mut(&mut out[old..]), section, needed)?;
        }
        Ok(out)
    }

    /// What follows the last record: the stored checksum, then nothing.
    fn checksum(&mut self) -> Result<u64, LoadError> {
        let mut sum = [0u8; 8];
        self.fill(&mut sum, "checksum", 8)?;
        let mut tail = [0u8; 1];
        let extra = match self.fill(&mut tail, "end", 1) {
            Err(LoadError::Truncated { .. }) => 0,
            Err(e) => return Err(e),
            Ok(()) => 1 + io::copy(&mut self.input, &mut io::sink())?,
        };
        if extra > 0 {
            return Err(LoadError::TrailingBytes { extra });
        }
        Ok(u64::from_le_bytes(sum))
    }
}

/// The bytes of records (`Words`: no padding).
fn as_bytes<T: Words>(v: &[T]) -> &[u8] {
    // SAFETY: `T: Words` has no padding, so all `size_of_val(v)` bytes are initialised.
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<u8>(), std::mem::size_of_val(v)) }
}

/// The bytes of records, writable (`Words`: every byte pattern is a value).
fn as_bytes_mut<T: Words>(v: &mut [T]) -> &mut [u8] {
    let len = std::mem::size_of_val(v);
    // SAFETY: as in `as_bytes`, and any bytes written leave a valid `T` (`Words`).
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr().cast::<u8>(), len) }
}

/// Turns records read as little-endian words into this machine's order (a no-op on
/// little-endian machines).
fn from_le<T: Words>(v: &mut [T]) {
    if cfg!(target_endian = "big") {
        for w in as_bytes_mut(v).chunks_exact_mut(4) {
            let x = u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
            w.copy_from_slice(&x.to_ne_bytes());
        }
    }
}

/// A whole file: the header and its counts (checked before anything is allocated from them),
/// the sections read straight into the tree's vectors, then the checksum and the structure —
/// on two threads with the `parallel` feature: the checks are what makes the tree safe to
/// trace, so they need not wait for the checksum; a damaged file still reports the checksum.
fn parse(mut input: impl Read) -> Result<(WideBvh, Provenance), LoadError> {
    let mut head = Vec::with_capacity(MAX_HEADER);
    (&mut input)
        .take(MAX_HEADER as u64)
        .read_to_end(&mut head)?;
    let mut r = Reader::new(&head);
    let provenance = read_header(&mut r, LAYOUT_WIDE, Aabb::NAME)?.provenance;
    let width = r.u32("header")?;
    let depth = r.u32("header")?;
    let node_count = r.u64("header")?;
    let block_count = r.u64("header")?;
    let others = [r.u64("header")?, r.u64("header")?, r.u64("header")?];
    match width {
        4 => {}
        8 if NodeWidth::eight_available() => {}
        found => return Err(LoadError::UnsupportedWidth { found }),
    }
    for (count, field) in others.into_iter().zip(["sphere", "cone", "mixed leaf"]) {
        if count != 0 {
            return Err(LoadError::BadHeader {
                field: "block counts",
                reason: format!("{count} {field} blocks, which this build does not read"),
            });
        }
    }
    check_counts(node_count, block_count, provenance.prim_count, depth)?;
    let header_len = head.len() - r.remaining();
    let mut src = Source {
        prefix: &head[header_len..],
        input,
        taken: header_len as u64,
    };
    let prims = provenance.prim_count as usize;
    let depth = depth as usize;
    let mut nodes = if width == 8 {
        Nodes::Eight(src.records(node_count, "nodes")?)
    } else {
        Nodes::Four(src.records(node_count, "nodes")?)
    };
    let mut blocks: Vec<TriBlock> = src.records(block_count, "blocks")?;
    let stored = src.checksum()?;
    let sum = |nodes: &Nodes, blocks: &[TriBlock]| {
        let mut h = StreamSum::new();
        h.update(&head[..header_len]);
        match nodes {
            Nodes::Four(n) => h.update(as_bytes(n)),
            Nodes::Eight(n) => h.update(as_bytes(n)),
        }
        h.update(as_bytes(blocks));
        h.finish()
    };
    let check = |nodes: &Nodes, blocks: &[TriBlock]| match nodes {
        Nodes::Four(n) => check_tree(n, blocks, prims, depth),
        Nodes::Eight(n) => check_tree(n, blocks, prims, depth),
    };
    let (computed, tree) = if cfg!(target_endian = "little") {
        both(|| sum(&nodes, &blocks), || check(&nodes, &blocks))
    } else {
        let computed = sum(&nodes, &blocks);
        match &mut nodes {
            Nodes::Four(n) => from_le(n),
            Nodes::Eight(n) => from_le(n),
        }
        from_le(&mut blocks);
        (computed, check(&nodes, &blocks))
    };
    if computed != stored {
        return Err(LoadError::ChecksumMismatch { stored, computed });
    }
    tree?;
    let wide = WideBvh {
        nodes,
        blocks,
        depth,
        prims,
    };
    Ok((wide, provenance))
}

fn put_u32(out: &mut Vec<u8>, x: u32) {
    out.extend_from_slice(&x.to_le_bytes());
}

fn put_node<const W: usize>(out: &mut Vec<u8>, n: &WideNode<W>) {
    for plane in &n.bounds {
        plane.iter().for_each(|x| put_u32(out, x.to_bits()));
    }
    n.child.iter().for_each(|&c| put_u32(out, c));
    n.order.iter().for_each(|&o| put_u32(out, o));
}

/// Records made of 4-byte words only, with no padding, for which every bit pattern is a value:
/// their stored form is their in-memory form on a little-endian machine.
///
/// # Safety
/// Implement only for `repr(C)` types whose fields are all `f32`/`u32` (or arrays of them),
/// of size `4·k` with no padding.
unsafe trait Words: Copy {}

// SAFETY: `repr(C)`: `bounds` (6·W `f32`), `child` and `order` (W `u32` each), 32·W bytes in
// all — the asserts below check there is no padding for both widths.
unsafe impl<const W: usize> Words for WideNode<W> {}
// SAFETY: `repr(C)`: 36 `f32` and 4 `u32`, 160 bytes (asserted below).
unsafe impl Words for TriBlock {}

const _: () = assert!(std::mem::size_of::<WideNode<WIDTH>>() == node_bytes(WIDTH));
const _: () = assert!(std::mem::size_of::<WideNode<WIDTH8>>() == node_bytes(WIDTH8));
const _: () = assert!(std::mem::size_of::<TriBlock>() == BLOCK_BYTES);

fn bad_header(field: &'static str, reason: String) -> LoadError {
    LoadError::BadHeader { field, reason }
}

/// The counts against each other and the limits of the child codes, before anything is
/// allocated from them.
fn check_counts(nodes: u64, blocks: u64, prims: u64, depth: u32) -> Result<(), LoadError> {
    if (nodes == 0) != (prims == 0) || (nodes == 0) != (blocks == 0) {
        return Err(bad_header(
            "counts",
            format!("{nodes} nodes, {blocks} blocks and {prims} primitives: all or none must be 0"),
        ));
    }
    if nodes >= u64::from(LEAF_BIT) {
        return Err(bad_header(
            "node count",
            format!("{nodes} exceeds what a child code can name"),
        ));
    }
    if blocks > 1 << super::node::BLOCK_INDEX_BITS {
        return Err(bad_header(
            "block count",
            format!("{blocks} exceeds what a leaf code can name"),
        ));
    }
    if prims > blocks * WIDTH as u64 || blocks > prims {
        return Err(bad_header(
            "primitive count",
            format!("{prims} primitives cannot fill {blocks} blocks of 1 to {WIDTH}"),
        ));
    }
    if u64::from(depth) > nodes || (nodes > 0 && depth == 0) {
        return Err(bad_header(
            "depth",
            format!("{depth} levels for {nodes} nodes"),
        ));
    }
    Ok(())
}

fn bad_node(node: usize, reason: String) -> LoadError {
    LoadError::BadNode {
        node: node as u64,
        reason,
    }
}

/// The empty slot's box, bit for bit.
fn is_empty_slot<const W: usize>(n: &WideNode<W>, k: usize) -> bool {
    let e = &WideNode::<W>::EMPTY.bounds;
    (0..6).all(|p| n.bounds[p][k].to_bits() == e[p][k].to_bits())
}

/// Whether `inner` lies within `outer` (both NaN-free).
fn contains(outer: &Aabb, inner: &Aabb) -> bool {
    outer.min.cmple(inner.min).all() && inner.max.cmple(outer.max).all()
}

/// Everything the traversal relies on (see the module documentation), in one pass from the
/// root.
fn check_tree<const W: usize>(
    nodes: &[WideNode<W>],
    blocks: &[TriBlock],
    prims: usize,
    depth: usize,
) -> Result<(), LoadError> {
    if nodes.is_empty() {
        return Ok(());
    }
    let bits = WideNode::<W>::ORDER_BITS;
    let mut node_seen = vec![false; nodes.len()];
    let mut block_seen = vec![false; blocks.len()];
    let mut prim_seen = vec![false; prims];
    let mut lanes = 0usize;
    let mut deepest = 0;
    // (node, its level, the box of the slot naming it; none for the root)
    let mut stack: Vec<(usize, usize, Option<Aabb>)> = vec![(0, 1, None)];
    node_seen[0] = true;
    while let Some((i, level, parent_box)) = stack.pop() {
        deepest = deepest.max(level);
        let n = &nodes[i];
        for q in 0..8 {
            let mut slots = 0u32;
            for &o in &n.order {
                slots |= 1 << (o >> (q * bits) & ((1 << bits) - 1));
            }
            if slots != (1 << W) - 1 {
                return Err(bad_node(
                    i,
                    format!("the visiting order for octant {q} is no permutation of the slots"),
                ));
            }
        }
        if let Some(o) = n.order.iter().find(|&&o| o >> (8 * bits) != 0) {
            return Err(bad_node(i, format!("order word {o:#x} has unknown bits")));
        }
        let mut occupied = 0;
        for k in 0..W {
            let code = n.child[k];
            if code == EMPTY_CHILD {
                if !is_empty_slot(n, k) {
                    return Err(bad_node(i, format!("empty slot {k} holds a box")));
                }
                continue;
            }
            occupied += 1;
            let b = n.child_box(k);
            if b.min.is_nan() || b.max.is_nan() || !b.min.cmple(b.max).all() {
                return Err(bad_node(
                    i,
                    format!("slot {k} holds the invalid box {:?}..{:?}", b.min, b.max),
                ));
            }
            if let Some(p) = parent_box {
                if !contains(&p, &b) {
                    return Err(bad_node(
                        i,
                        format!("slot {k}'s box reaches outside the parent's slot"),
                    ));
                }
            }
            if code & LEAF_BIT == 0 {
                let c = code as usize;
                if c >= nodes.len() || node_seen[c] {
                    return Err(bad_node(
                        i,
                        format!(
                            "slot {k} names node {c}, which {}",
                            if c >= nodes.len() {
                                format!("is past the {} nodes", nodes.len())
                            } else {
                                "has another parent (or is the root)".into()
                            }
                        ),
                    ));
                }
                node_seen[c] = true;
                stack.push((c, level + 1, Some(b)));
                continue;
            }
            let range = leaf_blocks(code);
            if range.end > blocks.len() {
                return Err(bad_node(
                    i,
                    format!("slot {k} names blocks {range:?} of {}", blocks.len()),
                ));
            }
            for bi in range {
                if std::mem::replace(&mut block_seen[bi], true) {
                    return Err(bad_node(
                        i,
                        format!("slot {k} names block {bi}, which another leaf names"),
                    ));
                }
                lanes += check_block(&blocks[bi], bi, &b, &mut prim_seen)
                    .map_err(|reason| bad_node(i, format!("slot {k}: {reason}")))?;
            }
        }
        if occupied == 0 {
            return Err(bad_node(i, "has no children".into()));
        }
    }
    if let Some(orphan) = node_seen.iter().position(|s| !s) {
        return Err(LoadError::InvalidTree(format!(
            "node {orphan} is not reached from the root"
        )));
    }
    if let Some(b) = block_seen.iter().position(|s| !s) {
        return Err(LoadError::InvalidTree(format!("block {b} is in no leaf")));
    }
    if lanes != prims {
        return Err(LoadError::InvalidTree(format!(
            "the blocks hold {lanes} primitives, the header says {prims}"
        )));
    }
    if deepest != depth {
        return Err(LoadError::InvalidTree(format!(
            "the tree is {deepest} levels deep, the header says {depth}"
        )));
    }
    Ok(())
}

/// One leaf block under a slot of box `bv`: its distinct primitives (marked in `seen`), or
/// why it is malformed.
fn check_block(b: &TriBlock, index: usize, bv: &Aabb, seen: &mut [bool]) -> Result<usize, String> {
    // Every coordinate of every lane (padding lanes included) finite and inside the box, in
    // one branch-free sweep of the rows; NaN fails both comparisons.
    let mut inside = true;
    for vertex in &b.v {
        for (axis, row) in vertex.iter().enumerate() {
            let (lo, hi) = (bv.min[axis], bv.max[axis]);
            for &x in row {
                inside &= x.is_finite() & (x >= lo) & (x <= hi);
            }
        }
    }
    if !inside {
        return Err(format!(
            "block {index} has a vertex that is not finite or lies outside the leaf's box"
        ));
    }
    let mut distinct = 0;
    for lane in 0..WIDTH {
        let p = b.prim[lane];
        if lane > 0 && p == b.prim[0] {
            let same =
                b.v.iter()
                    .flatten()
                    .all(|row| row[lane].to_bits() == row[0].to_bits());
            if !same {
                return Err(format!(
                    "block {index} lane {lane} repeats primitive {p} with other vertices"
                ));
            }
            continue;
        }
        match seen.get_mut(p as usize) {
            None => {
                return Err(format!(
                    "block {index} lane {lane} names primitive {p} of {}",
                    seen.len()
                ))
            }
            Some(s) if *s => {
                return Err(format!(
                    "block {index} lane {lane} names primitive {p} a second time"
                ))
            }
            Some(s) => *s = true,
        }
        distinct += 1;
    }
    Ok(distinct)
}
