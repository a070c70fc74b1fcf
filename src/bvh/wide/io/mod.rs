//! Saved wide trees (issue #16): [`WideBvh::write_to`] and [`WideBvh::read_from`], in the
//! container of `docs/bvh-format.md` (layout 2): the same magic, version, kind, builder,
//! parameters, primitive count and scene hash as a [`Bvh`](crate::bvh::Bvh) file, then the
//! node width and depth, the nodes exactly as they sit in memory, the triangle blocks, the
//! sphere and cone blocks and the mixed leaves naming them (issue #19), and the checksum.
//!
//! The traversal reads nodes and blocks without bounds checks and sizes its stack from the
//! depth, so loading proves, before the tree exists, everything the compiler (`compile.rs`)
//! guarantees (`check.rs`): every child code names a node, blocks or a mixed leaf in range, and
//! a mixed leaf's ranges are ordered and in range; the nodes form one tree rooted at node 0
//! (each reached exactly once, so no cycle) whose deepest level is the stored depth; every
//! block and mixed leaf is named by exactly one leaf and every primitive index lies in exactly
//! one block lane (padding lanes repeat lane 0 exactly); each node's per-octant orders are
//! permutations of its slots; no box holds a NaN, an empty slot holds the empty box and an
//! occupied one a box that contains what is below it (a node's boxes, a leaf's primitives'
//! bounds), and every coordinate is finite and no radius negative. A loaded tree therefore
//! answers every query exactly as brute force over its own shapes does, which the fuzz
//! harness checks.
//!
//! Speed (the issue asks for a load within 0.1× the build): each section is read straight
//! into the tree's own vector a cache-sized piece at a time, and each piece is summed while
//! it is in cache. With the input's length known ([`WideBvh::read_sized`]) each vector is
//! allocated once, at its size, and the node pass runs on each piece of nodes as it arrives,
//! before the blocks do, so it can tell each block its leaf's box; the blocks are then
//! checked on two threads once they are in (with the `parallel` feature), or piece by piece
//! as they arrive (without).

use std::io::{self, Read, Write};

mod blocks;
mod check;

use super::node::{MAX_BLOCKS_PER_LEAF, WIDTH};
use super::shapes::{MixedLeaf, Shapes};
use super::{
    ConeBlock, LeafTest, NodeWidth, Nodes, SphereBlock, TriBlock, WideBvh, WideNode, WIDTH8,
};
use crate::bvh::io::{
    check_scene_hash, finish, read_header, scene_hash, write_header, LoadError, Provenance, Reader,
    StreamSum, LAYOUT_WIDE,
};
use crate::bvh::volume::{Aabb, BoundingVolume};
use crate::geometry::Cone;
use crate::geometry::Primitive;
use blocks::BlockChecks;
use check::{check_counts, Counts, NodeChecks};

/// Bytes of one stored triangle block: 36 coordinates and 4 indices.
const BLOCK_BYTES: usize = 4 * (9 * WIDTH + WIDTH);

/// Bytes of one stored `W`-wide node: 6·W bounds, W codes, W orders.
const fn node_bytes(w: usize) -> usize {
    4 * 8 * w
}

/// The blocks one leaf code may name at most, in the code's own count field.
const _: () = assert!(MAX_BLOCKS_PER_LEAF == 16);

/// The bit of the width word that records the fast leaf test ([`LeafTest::Fast`]); a file of
/// the watertight test has the width alone there, as before the fast test existed.
const FAST_LEAF_SHIFT: u32 = 16;

impl WideBvh {
    /// Writes the tree in the format of `docs/bvh-format.md` (layout 2), recording its
    /// primitive count but neither builder nor scene hash: a later [`WideBvh::read_for`] can
    /// then check only the count. Prefer [`WideBvh::write_with_provenance`].
    pub fn write_to(&self, w: impl Write) -> io::Result<()> {
        let p = Provenance {
            builder: None,
            params: None,
            prim_count: self.prims as u64,
            scene_hash: None,
        };
        self.write_with_provenance(w, &p)
    }

    /// Writes the tree with its provenance: builder, parameters and the hash of the
    /// primitives it was built over ([`Provenance::new`]).
    pub fn write_with_provenance(&self, w: impl Write, provenance: &Provenance) -> io::Result<()> {
        let mut out =
            Vec::with_capacity(256 + self.memory_bytes() + self.blocks.len() * BLOCK_BYTES);
        write_header(&mut out, LAYOUT_WIDE, Aabb::NAME, provenance);
        let fast = u32::from(self.leaf == LeafTest::Fast) << FAST_LEAF_SHIFT;
        put_u32(&mut out, self.arity() as u32 | fast);
        put_u32(&mut out, self.depth as u32);
        let sh = &self.shapes;
        let counts = [
            self.node_count(),
            self.blocks.len(),
            sh.spheres.len(),
            sh.cones.len(),
            sh.leaves.len(),
        ];
        for count in counts {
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
        sh.spheres
            .iter()
            .for_each(|b| put_sphere_block(&mut out, b));
        sh.cones.iter().for_each(|b| put_cone_block(&mut out, b));
        sh.leaves.iter().for_each(|l| put_mixed_leaf(&mut out, l));
        finish(out, w)
    }

    /// Reads a tree written by [`WideBvh::write_to`] or [`WideBvh::write_with_provenance`], checking
    /// everything the module lists except the scene: use [`WideBvh::read_for`] to also
    /// reject a tree saved over other primitives. An 8-wide tree on a CPU without AVX2 is
    /// [`LoadError::UnsupportedWidth`].
    ///
    /// The input's length is not known in advance, so each section's vector grows with the
    /// bytes that arrive (a hostile count cannot make it allocate more than about twice the
    /// input); where the length is known, [`WideBvh::read_sized`] allocates each section once
    /// and loads faster (measured in `docs/queries.md`).
    pub fn read_from(r: impl Read) -> Result<WideBvh, LoadError> {
        Ok(parse(r, None)?.0)
    }

    /// [`WideBvh::read_from`] for an input of `len` bytes — a file's `metadata().len()`, a
    /// slice's `len()`. The section sizes the header gives are checked against `len` before
    /// anything is read past the header ([`LoadError::Truncated`],
    /// [`LoadError::TrailingBytes`]), so each section's vector is allocated once at its size
    /// (at most `len` bytes in all). An input that then ends early or goes on is the same
    /// error, found while reading.
    pub fn read_sized(r: impl Read, len: u64) -> Result<WideBvh, LoadError> {
        Ok(parse(r, Some(len))?.0)
    }

    /// [`WideBvh::read_from`], also rejecting a tree saved over other primitives than `prims`:
    /// a different count always, a different [`scene_hash`] when
    /// the file recorded one.
    ///
    /// With the `parallel` feature the primitives are hashed on another thread while the file
    /// is checked; without it, only once the file has loaded and only if it records a hash.
    pub fn read_for<P: Primitive>(r: impl Read, prims: &[P]) -> Result<WideBvh, LoadError> {
        load_for(r, None, prims)
    }

    /// [`WideBvh::read_for`] for an input of `len` bytes, as [`WideBvh::read_sized`] reads it.
    /// What the renderer's `--load-bvh` calls, with the file's length.
    pub fn read_sized_for<P: Primitive>(
        r: impl Read,
        len: u64,
        prims: &[P],
    ) -> Result<WideBvh, LoadError> {
        load_for(r, Some(len), prims)
    }

    /// [`WideBvh::read_from`] with what the file records about the tree's origin.
    pub fn read_with_provenance(r: impl Read) -> Result<(WideBvh, Provenance), LoadError> {
        parse(r, None)
    }

    /// [`WideBvh::read_sized`] of a whole file in memory, checking every piece of blocks as
    /// it arrives, as a build without the `parallel` feature does (the fuzz harness compares
    /// it with the other readers).
    #[cfg(feature = "fuzzing")]
    pub(crate) fn read_bytes_in_pieces(bytes: &[u8]) -> Result<WideBvh, LoadError> {
        Ok(parse_with(bytes, Some(bytes.len() as u64), true)?.0)
    }

    /// [`WideBvh::read_with_provenance`] of a whole file in memory, read as
    /// [`WideBvh::read_sized`] reads (the two-level loader's nested files).
    pub(crate) fn read_bytes_with_provenance(
        bytes: &[u8],
    ) -> Result<(WideBvh, Provenance), LoadError> {
        parse(bytes, Some(bytes.len() as u64))
    }
}

/// [`WideBvh::read_for`] and [`WideBvh::read_sized_for`].
fn load_for<P: Primitive>(
    r: impl Read,
    len: Option<u64>,
    prims: &[P],
) -> Result<WideBvh, LoadError> {
    #[cfg(feature = "parallel")]
    {
        let mut hash = 0;
        let loaded = rayon::in_place_scope(|s| {
            s.spawn(|_| hash = scene_hash(prims));
            parse(r, len)
        });
        let (wide, provenance) = loaded?;
        check_scene_hash(&provenance, prims.len(), || hash)?;
        Ok(wide)
    }
    #[cfg(not(feature = "parallel"))]
    {
        let (wide, provenance) = parse(r, len)?;
        check_scene_hash(&provenance, prims.len(), || scene_hash(prims))?;
        Ok(wide)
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
    /// The checksum of every byte before the records still to come (the header's
    /// included): each piece is summed as soon as it is read, while it is in cache.
    sum: StreamSum,
    /// Whether the sections' sizes were checked against the input's known length, so that
    /// each may be allocated whole before it is read.
    sized: bool,
    /// Whether the triangle blocks are checked piece by piece as they arrive (only with the
    /// length known) rather than once all are in.
    blocks_in_pieces: bool,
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

    /// `count` records, read straight into their vector and summed as they arrive, each
    /// piece then handed to `each` (with the index of its first record) while it is in
    /// cache. With the input's length checked ([`Source::sized`]) the vector is allocated
    /// once; otherwise it grows by at most the bytes already read (and 1 MiB to start), so a
    /// hostile count fails at the end of the input having allocated no more than about twice
    /// the input's size. Each allocation is backed by huge pages where the platform allows
    /// ([`advise_huge_pages`]), and filled a [`PIECE`] at a time: the zeroing, the copy, the
    /// checksum and `each` all touch a piece while it is in cache.
    fn records<T: Words>(
        &mut self,
        count: u64,
        section: &'static str,
        mut each: impl FnMut(usize, &[T]),
    ) -> Result<Vec<T>, LoadError> {
        let size = std::mem::size_of::<T>();
        let needed = count.saturating_mul(size as u64);
        let per_piece = (PIECE / size).max(1);
        let mut out: Vec<T> = Vec::new();
        while (out.len() as u64) < count {
            let left = count - out.len() as u64;
            let room = if self.sized {
                left
            } else {
                left.min(((1 << 20) / size).max(out.len()) as u64)
            };
            let room = usize::try_from(room).map_err(|_| too_big(section, needed))?;
            out.try_reserve_exact(room)
                .map_err(|_| too_big(section, needed))?;
            advise_huge_pages(&out);
            let end = out.len() + room;
            while out.len() < end {
                let old = out.len();
                // SAFETY: all-zero bytes are a valid `T` (`Words`).
                out.resize(old + per_piece.min(end - old), unsafe {
                    std::mem::zeroed()
                });
                let piece = &mut out[old..];
                let bytes = as_bytes_mut(piece);
                self.fill(bytes, section, needed)?;
                self.sum.update(bytes);
                from_le(piece);
                each(old, piece);
            }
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

/// A section this machine cannot allocate (its size was checked against the input first).
fn too_big(section: &'static str, bytes: u64) -> LoadError {
    LoadError::Io {
        kind: io::ErrorKind::OutOfMemory,
        message: format!("cannot allocate the {bytes} bytes of the {section}"),
    }
}

/// The sections' sizes (in file order, the checksum last) against an input of `len` bytes
/// whose first `at` bytes were the header.
fn check_length(len: u64, mut at: u64, sections: &[(&'static str, u64)]) -> Result<(), LoadError> {
    for &(section, bytes) in sections {
        let end = at.saturating_add(bytes);
        if end > len {
            return Err(LoadError::Truncated {
                section,
                needed: bytes,
                available: len.saturating_sub(at),
            });
        }
        at = end;
    }
    if len > at {
        return Err(LoadError::TrailingBytes { extra: len - at });
    }
    Ok(())
}

/// Bytes read into a record vector at a time: small enough to stay in the L2 cache between
/// the zeroing, the copy and the checksum.
const PIECE: usize = 128 << 10;

/// Asks the kernel to back the allocation of `v` with transparent huge pages. A load's time
/// was mostly the page faults of the tree's own memory (`docs/queries.md`): one per 4 KiB,
/// against one per 2 MiB with this advice. The range is rounded out to whole pages, so that
/// the advice covers a large allocation's whole mapping: advising only part of it would split
/// the mapping, and the allocator's next growth (`mremap`, which needs one mapping) would fall
/// back to copying into fresh 4 KiB pages. Linux with the `render` feature (which brings
/// `libc`) only; elsewhere, and on a kernel that refuses, nothing changes but speed.
fn advise_huge_pages<T>(v: &Vec<T>) {
    #[cfg(all(feature = "render", target_os = "linux"))]
    {
        const PAGE: usize = 4096;
        const HUGE: usize = 2 << 20;
        let start = v.as_ptr() as usize;
        let end = start + v.capacity() * std::mem::size_of::<T>();
        let (first, last) = (start / PAGE * PAGE, end.next_multiple_of(PAGE));
        if last >= first + HUGE {
            // SAFETY: `madvise` reads and writes no memory of ours: `MADV_HUGEPAGE` changes
            // only how the kernel backs the pages of the range, never their contents, their
            // protection or whether they are mapped, so it cannot break `v` or whatever
            // shares its first and last page. A page of the range that is not mapped makes
            // the call fail (`ENOMEM`), which is ignored on purpose: the advice is optional.
            unsafe {
                libc::madvise(
                    first as *mut libc::c_void,
                    last - first,
                    libc::MADV_HUGEPAGE,
                );
            }
        }
    }
    #[cfg(not(all(feature = "render", target_os = "linux")))]
    let _ = v;
}

/// The bytes of records, writable (`Words`: every byte pattern is a value).
fn as_bytes_mut<T: Words>(v: &mut [T]) -> &mut [u8] {
    let len = std::mem::size_of_val(v);
    // SAFETY: `T: Words` has no padding, so all `len` bytes are initialised, and any bytes
    // written leave a valid `T`.
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr().cast::<u8>(), len) }
}

/// Turns records read as little-endian words into this machine's order (a no-op on
/// little-endian machines). The records reach every other function already converted.
fn from_le<T: Words>(v: &mut [T]) {
    if cfg!(target_endian = "big") {
        for w in as_bytes_mut(v).chunks_exact_mut(4) {
            let x = u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
            w.copy_from_slice(&x.to_ne_bytes());
        }
    }
}

/// A whole file of `len` bytes if known: the header and its counts (checked before anything
/// is allocated from them, and against `len`), then the sections ([`sections`]).
fn parse(input: impl Read, len: Option<u64>) -> Result<(WideBvh, Provenance), LoadError> {
    // With a second thread the blocks are checked once they are in, half on each thread:
    // measured faster than one thread checking each piece while it is in cache.
    parse_with(input, len, len.is_some() && !cfg!(feature = "parallel"))
}

/// [`parse`], checking the triangle blocks piece by piece as they arrive or not.
fn parse_with(
    mut input: impl Read,
    len: Option<u64>,
    blocks_in_pieces: bool,
) -> Result<(WideBvh, Provenance), LoadError> {
    let mut head = Vec::with_capacity(MAX_HEADER);
    (&mut input)
        .take(MAX_HEADER as u64)
        .read_to_end(&mut head)?;
    let mut r = Reader::new(&head);
    let provenance = read_header(&mut r, LAYOUT_WIDE, Aabb::NAME)?.provenance;
    let width_word = r.u32("header")?;
    let (width, leaf) = match width_word >> FAST_LEAF_SHIFT {
        0 => (width_word, LeafTest::Watertight),
        1 => (width_word & ((1 << FAST_LEAF_SHIFT) - 1), LeafTest::Fast),
        _ => return Err(LoadError::UnsupportedWidth { found: width_word }),
    };
    let counts = Counts {
        depth: r.u32("header")?,
        nodes: r.u64("header")?,
        tris: r.u64("header")?,
        spheres: r.u64("header")?,
        cones: r.u64("header")?,
        leaves: r.u64("header")?,
        prims: provenance.prim_count,
    };
    match width {
        4 => {}
        8 if NodeWidth::eight_available() => {}
        found => return Err(LoadError::UnsupportedWidth { found }),
    }
    check_counts(&counts)?;
    let header_len = head.len() - r.remaining();
    if let Some(len) = len {
        let bytes = |count: u64, size: usize| count.saturating_mul(size as u64);
        check_length(
            len,
            header_len as u64,
            &[
                ("nodes", bytes(counts.nodes, node_bytes(width as usize))),
                ("triangle blocks", bytes(counts.tris, BLOCK_BYTES)),
                ("sphere blocks", bytes(counts.spheres, 4 * SPHERE_WORDS)),
                ("cone blocks", bytes(counts.cones, 4 * CONE_WORDS)),
                ("mixed leaves", bytes(counts.leaves, 4 * 6)),
                ("checksum", 8),
            ],
        )?;
    }
    let mut sum = StreamSum::new();
    sum.update(&head[..header_len]);
    let mut src = Source {
        prefix: &head[header_len..],
        input,
        taken: header_len as u64,
        sum,
        sized: len.is_some(),
        blocks_in_pieces: blocks_in_pieces && len.is_some(),
    };
    let (nodes, blocks, shapes) = if width == 8 {
        let (n, b, s) = sections::<WIDTH8, _>(&mut src, &counts)?;
        (Nodes::Eight(n), b, s)
    } else {
        let (n, b, s) = sections::<WIDTH, _>(&mut src, &counts)?;
        (Nodes::Four(n), b, s)
    };
    let wide = WideBvh {
        nodes,
        blocks,
        shapes,
        depth: counts.depth as usize,
        prims: counts.prims as usize,
        leaf,
        #[cfg(target_arch = "x86_64")]
        arena: None,
    }
    .with_arena();
    Ok((wide, provenance))
}

/// The sections after the header, of `W`-wide nodes, each read straight into its vector and
/// summed as it arrives, then checked: the node pass ([`NodeChecks`]), which tells each
/// triangle block its leaf's box, then the blocks ([`BlockChecks`]).
///
/// The checks' state is allocated from the counts (per node, per block, per mixed leaf,
/// per primitive). With the input's length checked ([`Source::sized`]) the length vouches
/// for the counts, so the node pass runs on each piece of nodes as it arrives, and the
/// blocks are checked piece by piece too where [`Source::blocks_in_pieces`] says so.
/// Without the length only the bytes that arrived vouch for them, so every check waits
/// until every section is in. Either way the checksum is compared before any check's
/// verdict, so a damaged file reports the damage; the mixed leaves are checked last.
fn sections<const W: usize, R: Read>(
    src: &mut Source<'_, R>,
    counts: &Counts,
) -> Result<(Vec<WideNode<W>>, Vec<TriBlock>, Shapes), LoadError> {
    let mut failed: Option<LoadError> = None;
    let mut node_checks = src.sized.then(|| NodeChecks::<W>::new(counts));
    let nodes: Vec<WideNode<W>> = src.records(counts.nodes, "nodes", |first, piece| {
        if let Some(c) = &mut node_checks {
            if let Err(e) = c.nodes(first, piece) {
                failed = Some(e);
                node_checks = None;
            }
        }
    })?;
    let mut checks = None;
    if let Some(c) = node_checks {
        match c.finish() {
            Ok(plan) => checks = Some(BlockChecks::new(&nodes, plan, counts)),
            Err(e) => failed = Some(e),
        }
    }
    let blocks_in_pieces = src.blocks_in_pieces;
    let blocks: Vec<TriBlock> = src.records(counts.tris, "triangle blocks", |first, piece| {
        if let (true, Some(c)) = (blocks_in_pieces, &mut checks) {
            if let Err(e) = c.tris(first, piece) {
                failed = Some(e);
                checks = None;
            }
        }
    })?;
    let raw_spheres: Vec<[u32; SPHERE_WORDS]> =
        src.records(counts.spheres, "sphere blocks", |_, _| {})?;
    let raw_cones: Vec<[u32; CONE_WORDS]> = src.records(counts.cones, "cone blocks", |_, _| {})?;
    let raw_leaves: Vec<[u32; 6]> = src.records(counts.leaves, "mixed leaves", |_, _| {})?;
    let computed = src.sum.finish();
    let stored = src.checksum()?;
    if computed != stored {
        return Err(LoadError::ChecksumMismatch { stored, computed });
    }
    if let Some(e) = failed {
        return Err(e);
    }
    let mut checks = match checks {
        Some(c) => c,
        None => {
            let mut c = NodeChecks::<W>::new(counts);
            c.nodes(0, &nodes)?;
            BlockChecks::new(&nodes, c.finish()?, counts)
        }
    };
    if !blocks_in_pieces {
        #[cfg(feature = "parallel")]
        checks.tris_on_two_threads(&blocks)?;
        #[cfg(not(feature = "parallel"))]
        checks.tris(0, &blocks)?;
    }
    let shapes = Shapes {
        spheres: raw_spheres.iter().map(sphere_block).collect(),
        cones: raw_cones.iter().map(cone_block).collect(),
        leaves: raw_leaves.iter().map(mixed_leaf).collect(),
    };
    checks.finish(&blocks, &shapes)?;
    Ok((nodes, blocks, shapes))
}

/// Words of a stored sphere block: centres `[axis][lane]`, radii, indices.
const SPHERE_WORDS: usize = 3 * WIDTH + WIDTH + WIDTH;
/// Words of a stored cone block: per lane base, base radius, apex, apex radius; indices.
const CONE_WORDS: usize = 8 * WIDTH + WIDTH;

fn sphere_block(w: &[u32; SPHERE_WORDS]) -> SphereBlock {
    let f = |i: usize| f32::from_bits(w[i]);
    SphereBlock {
        center: std::array::from_fn(|axis| std::array::from_fn(|lane| f(WIDTH * axis + lane))),
        radius: std::array::from_fn(|lane| f(3 * WIDTH + lane)),
        prim: std::array::from_fn(|lane| w[4 * WIDTH + lane]),
    }
}

fn put_sphere_block(out: &mut Vec<u8>, b: &SphereBlock) {
    let floats = b.center.iter().flatten().chain(&b.radius);
    floats.for_each(|x| put_u32(out, x.to_bits()));
    b.prim.iter().for_each(|&p| put_u32(out, p));
}

fn cone_block(w: &[u32; CONE_WORDS]) -> ConeBlock {
    let f = |i: usize| f32::from_bits(w[i]);
    let v = |i: usize| glam::Vec3::new(f(i), f(i + 1), f(i + 2));
    ConeBlock {
        cones: std::array::from_fn(|l| Cone {
            base: v(8 * l),
            base_radius: f(8 * l + 3),
            apex: v(8 * l + 4),
            apex_radius: f(8 * l + 7),
        }),
        prim: std::array::from_fn(|lane| w[8 * WIDTH + lane]),
    }
}

/// A cone's floats in their stored order: base, base radius, apex, apex radius.
pub(super) fn cone_floats(c: &Cone) -> [f32; 8] {
    [
        c.base.x,
        c.base.y,
        c.base.z,
        c.base_radius,
        c.apex.x,
        c.apex.y,
        c.apex.z,
        c.apex_radius,
    ]
}

fn put_cone_block(out: &mut Vec<u8>, b: &ConeBlock) {
    for c in &b.cones {
        cone_floats(c)
            .iter()
            .for_each(|x| put_u32(out, x.to_bits()));
    }
    b.prim.iter().for_each(|&p| put_u32(out, p));
}

fn mixed_leaf(w: &[u32; 6]) -> MixedLeaf {
    MixedLeaf {
        tris: [w[0], w[1]],
        spheres: [w[2], w[3]],
        cones: [w[4], w[5]],
    }
}

fn put_mixed_leaf(out: &mut Vec<u8>, l: &MixedLeaf) {
    for x in [l.tris, l.spheres, l.cones].iter().flatten() {
        put_u32(out, *x);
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
// SAFETY: an array of `u32`: no padding, every bit pattern a value.
unsafe impl<const N: usize> Words for [u32; N] {}

const _: () = assert!(std::mem::size_of::<WideNode<WIDTH>>() == node_bytes(WIDTH));
const _: () = assert!(std::mem::size_of::<WideNode<WIDTH8>>() == node_bytes(WIDTH8));
const _: () = assert!(std::mem::size_of::<TriBlock>() == BLOCK_BYTES);
