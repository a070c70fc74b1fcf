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
    body_reader, check_scene, checked_len, finish, read_all, read_header, write_header, LoadError,
    Provenance, Reader, LAYOUT_WIDE,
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
    pub fn read_for<P: Primitive>(r: impl Read, prims: &[P]) -> Result<WideBvh, LoadError> {
        let (wide, provenance) = Self::read_with_provenance(r)?;
        check_scene(&provenance, prims)?;
        Ok(wide)
    }

    /// [`WideBvh::read_from`] with what the file records about the tree's origin.
    pub fn read_with_provenance(r: impl Read) -> Result<(WideBvh, Provenance), LoadError> {
        let data = read_all(r)?;
        let mut r = Reader::new(&data);
        let provenance = read_header(&mut r, LAYOUT_WIDE, Aabb::NAME)?.provenance;
        let width = r.u32("header")?;
        let depth = r.u32("header")?;
        let node_count = r.u64("header")?;
        let block_count = r.u64("header")?;
        let others = [r.u64("header")?, r.u64("header")?, r.u64("header")?];
        let node_size = match width {
            4 => node_bytes(WIDTH),
            8 if NodeWidth::eight_available() => node_bytes(WIDTH8),
            found => return Err(LoadError::UnsupportedWidth { found }),
        };
        for (count, field) in others.into_iter().zip(["sphere", "cone", "mixed leaf"]) {
            if count != 0 {
                return Err(LoadError::BadHeader {
                    field: "block counts",
                    reason: format!("{count} {field} blocks, which this build does not read"),
                });
            }
        }
        let mut r = body_reader(
            &data,
            r,
            &[
                (node_count, node_size as u64),
                (block_count, BLOCK_BYTES as u64),
            ],
        )?;
        check_counts(node_count, block_count, provenance.prim_count, depth)?;
        let prims = provenance.prim_count as usize;
        let depth = depth as usize;
        let nodes_len = checked_len(&r, node_count, node_size, "nodes")?;
        let raw_nodes = r.bytes(nodes_len * node_size, "nodes")?;
        let blocks_len = checked_len(&r, block_count, BLOCK_BYTES, "blocks")?;
        let blocks: Vec<TriBlock> = r
            .bytes(blocks_len * BLOCK_BYTES, "blocks")?
            .chunks_exact(BLOCK_BYTES)
            .map(get_block)
            .collect();
        let nodes = if width == 8 {
            let nodes: Vec<WideNode<WIDTH8>> = decode_nodes(raw_nodes);
            check_tree(&nodes, &blocks, prims, depth)?;
            Nodes::Eight(nodes)
        } else {
            let nodes: Vec<WideNode<WIDTH>> = decode_nodes(raw_nodes);
            check_tree(&nodes, &blocks, prims, depth)?;
            Nodes::Four(nodes)
        };
        let wide = WideBvh {
            nodes,
            blocks,
            depth,
            prims,
        };
        Ok((wide, provenance))
    }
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

/// `N` little-endian words from the start of `b` (which holds at least `4·N` bytes).
#[inline(always)]
fn words<const N: usize>(b: &[u8]) -> [u32; N] {
    std::array::from_fn(|i| {
        u32::from_le_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]])
    })
}

fn decode_nodes<const W: usize>(raw: &[u8]) -> Vec<WideNode<W>> {
    raw.chunks_exact(node_bytes(W))
        .map(|c| {
            let mut n = WideNode::<W>::EMPTY;
            for (p, plane) in n.bounds.iter_mut().enumerate() {
                *plane = words::<W>(&c[4 * W * p..]).map(f32::from_bits);
            }
            n.child = words::<W>(&c[4 * W * 6..]);
            n.order = words::<W>(&c[4 * W * 7..]);
            n
        })
        .collect()
}

fn get_block(c: &[u8]) -> TriBlock {
    let mut b = TriBlock {
        v: [[[0.0; WIDTH]; 3]; 3],
        prim: words::<WIDTH>(&c[4 * 9 * WIDTH..]),
    };
    for (vertex, rows) in b.v.iter_mut().enumerate() {
        for (axis, row) in rows.iter_mut().enumerate() {
            *row = words::<WIDTH>(&c[4 * WIDTH * (3 * vertex + axis)..]).map(f32::from_bits);
        }
    }
    b
}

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
    let mut distinct = 0;
    for lane in 0..WIDTH {
        let p = b.prim[lane];
        if lane > 0 && p == b.prim[0] {
            let same =
                (0..3).all(|v| (0..3).all(|a| b.v[v][a][lane].to_bits() == b.v[v][a][0].to_bits()));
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
        let t = b.triangle(lane);
        if !t.v.iter().all(|v| v.is_finite()) {
            return Err(format!("block {index} lane {lane} has a non-finite vertex"));
        }
        if !contains(bv, &t.bounds()) {
            return Err(format!(
                "block {index} lane {lane}'s triangle reaches outside the leaf's box"
            ));
        }
        distinct += 1;
    }
    Ok(distinct)
}
