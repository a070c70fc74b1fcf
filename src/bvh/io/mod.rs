//! Trees to keep (issue #16): [`Bvh::write_to`] and [`Bvh::read_from`], in the format
//! `docs/bvh-format.md` specifies — a magic number and version, little-endian throughout, the
//! volume kind, the builder and its parameters, the primitive count and a hash of the
//! primitives, the nodes, the index permutation, the volumes, and a checksum of it all.
//!
//! Loading checks everything before the tree is used: the magic, version, layout and kind;
//! every count against the bytes actually present (so a hostile count can never make it
//! allocate more than the file holds); the checksum; every volume's encoding; and the whole
//! structure through [`Bvh::validate`] (every child and leaf index in range, every primitive
//! in exactly one leaf). [`Bvh::read_for`] also rejects a tree saved over another scene.
//! Any failure is a [`LoadError`] naming what is wrong; none is a panic.
//!
//! ```
//! use bvhrender::bvh::{build::{BuildParams, BuilderKind}, io::Provenance, volume::Aabb, Bvh};
//! use bvhrender::geometry::Triangle;
//! use glam::Vec3;
//!
//! let tris: Vec<Triangle> = (0..50).map(|i| {
//!     let z = i as f32;
//!     Triangle::new(Vec3::new(0.0, 0.0, z), Vec3::new(1.0, 0.0, z), Vec3::new(0.0, 1.0, z))
//! }).collect();
//! let params = BuildParams::new();
//! let bvh = Bvh::<Aabb>::build(&tris, BuilderKind::Sah, &params).unwrap();
//! let mut file = Vec::new();
//! bvh.write_with(&mut file, &Provenance::new(&tris).built_by(BuilderKind::Sah, &params)).unwrap();
//! assert_eq!(Bvh::<Aabb>::read_for(&file[..], &tris).unwrap(), bvh);
//! // Another scene of the same size is refused, by its hash.
//! let moved: Vec<Triangle> = tris.iter().map(|t| Triangle { v: t.v.map(|p| p + Vec3::X) }).collect();
//! assert!(Bvh::<Aabb>::read_for(&file[..], &moved).is_err());
//! ```

mod error;
mod hash;
mod volumes;

pub use error::LoadError;
pub use hash::scene_hash;
pub(crate) use hash::{checksum, StreamSum};
pub use volumes::StoredVolume;

use std::io::{self, Read, Write};

use super::build::{BuildParams, BuilderKind};
use super::{Bvh, Node};
use crate::geometry::Primitive;

/// The first eight bytes of every tree file.
pub const MAGIC: [u8; 8] = *b"BVHRTREE";
/// The format version this build writes and reads.
pub const VERSION: u32 = 2;
/// The layout code of a [`Bvh`] (the generic node array).
pub const LAYOUT_BVH: u32 = 1;
/// The layout code of a [`WideBvh`](crate::bvh::wide::WideBvh) (4- or 8-wide nodes and leaf
/// blocks; `WideBvh::write_to`).
pub const LAYOUT_WIDE: u32 = 2;
/// The layout code of a [`TwoLevelBvh`](crate::bvh::instance::TwoLevelBvh) (`TwoLevelBvh::write_to`).
pub const LAYOUT_TWO_LEVEL: u32 = 3;
/// The longest kind or builder name a file may hold.
const MAX_NAME: usize = 64;
/// The bit of a stored node's count that marks a leaf.
const LEAF_BIT: u32 = 1 << 31;

/// What a tree file records about where its tree came from, besides the tree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Provenance {
    /// The builder, if recorded.
    pub builder: Option<BuilderKind>,
    /// The build parameters, if recorded.
    pub params: Option<BuildParams>,
    /// The number of primitives the tree was built over (always recorded).
    pub prim_count: u64,
    /// [`scene_hash`] of those primitives, if recorded.
    pub scene_hash: Option<u64>,
}

impl Provenance {
    /// The provenance of a tree over `prims`: their count and hash, no builder yet.
    pub fn new<P: Primitive>(prims: &[P]) -> Self {
        Self {
            builder: None,
            params: None,
            prim_count: prims.len() as u64,
            scene_hash: Some(scene_hash(prims)),
        }
    }

    /// With the builder and parameters that made the tree.
    pub fn built_by(mut self, builder: BuilderKind, params: &BuildParams) -> Self {
        self.builder = Some(builder);
        self.params = Some(*params);
        self
    }
}

/// Little-endian reads from a byte slice that fail with [`LoadError::Truncated`] rather than
/// panic; [`StoredVolume::decode`] reads through it.
#[derive(Debug)]
pub struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Self { data, pos: 0 }
    }

    /// Bytes left.
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    /// Fails unless `n` more bytes are present (for checking a count before allocating).
    pub fn need(&self, n: usize, section: &'static str) -> Result<(), LoadError> {
        if n > self.remaining() {
            return Err(LoadError::Truncated {
                section,
                needed: n as u64,
                available: self.remaining() as u64,
            });
        }
        Ok(())
    }

    /// The next `n` bytes.
    pub fn bytes(&mut self, n: usize, section: &'static str) -> Result<&'a [u8], LoadError> {
        self.need(n, section)?;
        let out = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(out)
    }

    fn array<const N: usize>(&mut self, section: &'static str) -> Result<[u8; N], LoadError> {
        let b = self.bytes(N, section)?;
        let mut out = [0u8; N];
        out.copy_from_slice(b);
        Ok(out)
    }

    /// A little-endian `u16`.
    pub fn u16(&mut self, section: &'static str) -> Result<u16, LoadError> {
        Ok(u16::from_le_bytes(self.array(section)?))
    }

    /// A little-endian `u32`.
    pub fn u32(&mut self, section: &'static str) -> Result<u32, LoadError> {
        Ok(u32::from_le_bytes(self.array(section)?))
    }

    /// A little-endian `u64`.
    pub fn u64(&mut self, section: &'static str) -> Result<u64, LoadError> {
        Ok(u64::from_le_bytes(self.array(section)?))
    }

    /// A little-endian `f32`.
    pub fn f32(&mut self, section: &'static str) -> Result<f32, LoadError> {
        Ok(f32::from_le_bytes(self.array(section)?))
    }

    /// A `u16`-length-prefixed UTF-8 name of at most 64 bytes.
    fn name(&mut self, field: &'static str) -> Result<&'a str, LoadError> {
        let n = self.u16("header")? as usize;
        if n > MAX_NAME {
            return Err(LoadError::BadHeader {
                field,
                reason: format!("is {n} bytes long, at most {MAX_NAME} allowed"),
            });
        }
        std::str::from_utf8(self.bytes(n, "header")?).map_err(|_| LoadError::BadHeader {
            field,
            reason: "is not UTF-8".into(),
        })
    }
}

fn put_name(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u16).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

/// The header's fields after the magic, version and layout, shared by every layout.
pub(crate) struct Header<'a> {
    pub kind: &'a str,
    pub provenance: Provenance,
}

/// Writes the common header: magic, version, layout, kind, builder, parameters, counts.
pub(crate) fn write_header(out: &mut Vec<u8>, layout: u32, kind: &str, p: &Provenance) {
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&layout.to_le_bytes());
    put_name(out, kind);
    put_name(out, p.builder.map_or("", |b| b.name()));
    let flags = u32::from(p.params.is_some()) | (u32::from(p.scene_hash.is_some()) << 1);
    out.extend_from_slice(&flags.to_le_bytes());
    let q = p.params.unwrap_or_default();
    for x in [q.max_leaf_size, q.bins, q.arity, q.ploc_radius] {
        out.extend_from_slice(&(x as u64).to_le_bytes());
    }
    out.extend_from_slice(&q.seed.to_le_bytes());
    out.extend_from_slice(&q.traversal_cost.to_le_bytes());
    out.extend_from_slice(&q.intersection_cost.to_le_bytes());
    out.extend_from_slice(&q.reinsertion_rounds.to_le_bytes());
    out.extend_from_slice(&u32::from(q.sah_leaf_termination).to_le_bytes());
    out.extend_from_slice(&p.prim_count.to_le_bytes());
    out.extend_from_slice(&p.scene_hash.unwrap_or(0).to_le_bytes());
}

/// Reads and checks the common header up to the counts; `r` must start at the file's start.
pub(crate) fn read_header<'a>(
    r: &mut Reader<'a>,
    layout: u32,
    kind: &'static str,
) -> Result<Header<'a>, LoadError> {
    if r.remaining() < MAGIC.len() || r.bytes(MAGIC.len(), "header")? != MAGIC {
        return Err(LoadError::BadMagic);
    }
    let version = r.u32("header")?;
    if version != VERSION {
        return Err(LoadError::UnsupportedVersion { found: version });
    }
    let found = r.u32("header")?;
    if found != layout {
        return Err(LoadError::WrongLayout {
            found,
            expected: layout,
        });
    }
    let file_kind = r.name("kind")?;
    if file_kind != kind {
        return Err(LoadError::WrongKind {
            found: file_kind.to_owned(),
            expected: kind,
        });
    }
    let builder_name = r.name("builder")?;
    let builder = if builder_name.is_empty() {
        None
    } else {
        Some(
            builder_name
                .parse::<BuilderKind>()
                .map_err(|e| LoadError::BadHeader {
                    field: "builder",
                    reason: e.to_string(),
                })?,
        )
    };
    let flags = r.u32("header")?;
    if flags & !3 != 0 {
        return Err(LoadError::BadHeader {
            field: "flags",
            reason: format!("{flags:#x} has unknown bits"),
        });
    }
    let mut sizes = [0usize; 4];
    for s in &mut sizes {
        *s = usize::try_from(r.u64("header")?).unwrap_or(usize::MAX);
    }
    let [max_leaf_size, bins, arity, ploc_radius] = sizes;
    let params = BuildParams {
        max_leaf_size,
        bins,
        arity,
        ploc_radius,
        seed: r.u64("header")?,
        traversal_cost: r.f32("header")?,
        intersection_cost: r.f32("header")?,
        reinsertion_rounds: r.u32("header")?,
        sah_leaf_termination: match r.u32("header")? {
            0 => false,
            1 => true,
            x => {
                return Err(LoadError::BadHeader {
                    field: "sah_leaf_termination",
                    reason: format!("is {x}, not 0 or 1"),
                })
            }
        },
    };
    let prim_count = r.u64("header")?;
    if prim_count > u64::from(u32::MAX - 1) {
        return Err(LoadError::BadHeader {
            field: "primitive count",
            reason: format!("{prim_count} exceeds a tree's {} primitives", u32::MAX - 1),
        });
    }
    let hash = r.u64("header")?;
    Ok(Header {
        kind: file_kind,
        provenance: Provenance {
            builder,
            params: (flags & 1 != 0).then_some(params),
            prim_count,
            scene_hash: (flags & 2 != 0).then_some(hash),
        },
    })
}

/// Reads all of `input`: the loaders parse from memory, so every count is checked against the
/// bytes really there (a stream's length is unknown in advance). `read_to_end` grows its buffer
/// only as data arrives, so a hostile header cannot make this allocate past the input's size.
pub(crate) fn read_all(mut input: impl Read) -> Result<Vec<u8>, LoadError> {
    let mut data = Vec::new();
    input.read_to_end(&mut data)?;
    Ok(data)
}

/// The file checksum of `contents` (for the fuzz harness, which re-seals mutated files).
#[doc(hidden)]
pub fn checksum_for_fuzzing(contents: &[u8]) -> u64 {
    checksum(contents)
}

/// Splits off and checks the trailing checksum; the contents before it.
pub(crate) fn check_sum(data: &[u8]) -> Result<&[u8], LoadError> {
    if data.len() < 8 {
        return Err(LoadError::Truncated {
            section: "checksum",
            needed: 8,
            available: data.len() as u64,
        });
    }
    let (body, tail) = data.split_at(data.len() - 8);
    let stored = u64::from_le_bytes(tail.try_into().unwrap_or([0; 8]));
    let computed = checksum(body);
    if stored != computed {
        return Err(LoadError::ChecksumMismatch { stored, computed });
    }
    Ok(body)
}

/// Fails unless `r` is at the end of the contents (just before the checksum).
pub(crate) fn expect_end(r: &Reader<'_>) -> Result<(), LoadError> {
    match r.remaining() {
        0 => Ok(()),
        n => Err(LoadError::TrailingBytes { extra: n as u64 }),
    }
}

/// Appends the checksum of everything in `out` and writes it.
pub(crate) fn finish(mut out: Vec<u8>, mut w: impl Write) -> io::Result<()> {
    let sum = checksum(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    w.write_all(&out)?;
    w.flush()
}

/// Checks a loaded tree's provenance against the primitives it will be used with.
pub(crate) fn check_scene<P: Primitive>(p: &Provenance, prims: &[P]) -> Result<(), LoadError> {
    check_scene_hash(p, prims.len(), || scene_hash(prims))
}

/// [`check_scene`] with the primitives' count and their hash, computed only if needed.
pub(crate) fn check_scene_hash(
    p: &Provenance,
    count: usize,
    hash: impl FnOnce() -> u64,
) -> Result<(), LoadError> {
    if p.prim_count != count as u64 {
        return Err(LoadError::WrongPrimCount {
            file: p.prim_count,
            given: count as u64,
        });
    }
    if let Some(file) = p.scene_hash {
        let given = hash();
        if file != given {
            return Err(LoadError::WrongScene { file, given });
        }
    }
    Ok(())
}

/// After the header: checks that the sections (`(count, size)` pairs) fill the rest of the file
/// exactly up to its checksum, then the checksum; a reader over the sections.
pub(crate) fn body_reader<'a>(
    data: &'a [u8],
    header: Reader<'a>,
    sections: &[(u64, u64)],
) -> Result<Reader<'a>, LoadError> {
    let r = sections_reader(data, header, sections)?;
    check_sum(data)?;
    Ok(r)
}

/// [`body_reader`] without the checksum, for a loader that verifies it alongside the
/// structure ([`check_sum`] on `data`): a reader over the sections, whose sizes are checked.
pub(crate) fn sections_reader<'a>(
    data: &'a [u8],
    header: Reader<'a>,
    sections: &[(u64, u64)],
) -> Result<Reader<'a>, LoadError> {
    let available = header.remaining() as u64;
    let needed = sections.iter().fold(8u64, |n, &(count, size)| {
        n.saturating_add(count.saturating_mul(size))
    });
    if needed > available {
        return Err(LoadError::Truncated {
            section: "body",
            needed,
            available,
        });
    }
    if needed < available {
        return Err(LoadError::TrailingBytes {
            extra: available - needed,
        });
    }
    Ok(Reader {
        data: &data[..data.len() - 8],
        pos: header.pos,
    })
}

/// `count` items of `size` bytes, checked against the bytes left before allocating.
pub(crate) fn checked_len(
    r: &Reader<'_>,
    count: u64,
    size: usize,
    section: &'static str,
) -> Result<usize, LoadError> {
    let needed = count.saturating_mul(size as u64);
    if needed > r.remaining() as u64 {
        return Err(LoadError::Truncated {
            section,
            needed,
            available: r.remaining() as u64,
        });
    }
    Ok(count as usize)
}

impl<V: StoredVolume> Bvh<V> {
    /// Writes the tree in the format of `docs/bvh-format.md`, recording its primitive count
    /// but neither builder nor scene hash (it has no primitives to hash): a later
    /// [`Bvh::read_for`] can then check only the count. Prefer [`Bvh::write_with`].
    pub fn write_to(&self, w: impl Write) -> io::Result<()> {
        let p = Provenance {
            builder: None,
            params: None,
            prim_count: self.prim_indices.len() as u64,
            scene_hash: None,
        };
        self.write_with(w, &p)
    }

    /// Writes the tree with its provenance: builder, parameters and the hash of the
    /// primitives it was built over ([`Provenance::new`]).
    pub fn write_with(&self, w: impl Write, provenance: &Provenance) -> io::Result<()> {
        let mut out = Vec::with_capacity(128 + self.memory_bytes());
        write_header(&mut out, LAYOUT_BVH, V::NAME, provenance);
        let mut volumes = Vec::new();
        for n in &self.nodes {
            n.bv.encode(&mut volumes);
        }
        out.extend_from_slice(&(self.nodes.len() as u64).to_le_bytes());
        out.extend_from_slice(&(self.prim_indices.len() as u64).to_le_bytes());
        out.extend_from_slice(&(volumes.len() as u64).to_le_bytes());
        for n in &self.nodes {
            out.extend_from_slice(&n.first.to_le_bytes());
            let count = n.count | if n.is_leaf { LEAF_BIT } else { 0 };
            out.extend_from_slice(&count.to_le_bytes());
        }
        for &i in &self.prim_indices {
            out.extend_from_slice(&i.to_le_bytes());
        }
        out.extend_from_slice(&volumes);
        finish(out, w)
    }

    /// Reads a tree written by [`Bvh::write_to`] or [`Bvh::write_with`] for this volume kind,
    /// checking everything the module lists except the scene: use [`Bvh::read_for`] to also
    /// reject a tree saved over other primitives.
    pub fn read_from(r: impl Read) -> Result<Self, LoadError> {
        Ok(Self::read_with_provenance(r)?.0)
    }

    /// [`Bvh::read_from`], also rejecting a tree saved over other primitives than `prims`: a
    /// different count always, a different [`scene_hash`] when the file recorded one.
    pub fn read_for<P: Primitive>(r: impl Read, prims: &[P]) -> Result<Self, LoadError> {
        let (bvh, provenance) = Self::read_with_provenance(r)?;
        check_scene(&provenance, prims)?;
        Ok(bvh)
    }

    /// [`Bvh::read_from`] with what the file records about the tree's origin.
    pub fn read_with_provenance(r: impl Read) -> Result<(Self, Provenance), LoadError> {
        let data = read_all(r)?;
        let mut r = Reader::new(&data);
        let header = read_header(&mut r, LAYOUT_BVH, V::NAME)?;
        debug_assert_eq!(header.kind, V::NAME);
        let provenance = header.provenance;
        let node_count = r.u64("header")?;
        let index_count = r.u64("header")?;
        let volume_bytes = r.u64("header")?;
        if index_count != provenance.prim_count {
            return Err(LoadError::BadHeader {
                field: "index count",
                reason: format!(
                    "is {index_count}, but the tree is over {} primitives",
                    provenance.prim_count
                ),
            });
        }
        let mut r = body_reader(
            &data,
            r,
            &[(node_count, 8), (index_count, 4), (volume_bytes, 1)],
        )?;
        let nodes_len = checked_len(&r, node_count, 8, "nodes")?;
        if nodes_len > u32::MAX as usize {
            return Err(LoadError::BadHeader {
                field: "node count",
                reason: format!("{nodes_len} exceeds what a u32 child index can name"),
            });
        }
        let raw = r.bytes(nodes_len * 8, "nodes")?;
        let idx = r.bytes(index_count as usize * 4, "indices")?;
        let prim_indices: Vec<u32> = idx
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let mut vr = Reader::new(r.bytes(volume_bytes as usize, "volumes")?);
        let mut nodes = Vec::with_capacity(nodes_len);
        for (i, c) in raw.chunks_exact(8).enumerate() {
            let first = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
            let tagged = u32::from_le_bytes([c[4], c[5], c[6], c[7]]);
            let (is_leaf, count) = (tagged & LEAF_BIT != 0, tagged & !LEAF_BIT);
            let end = u64::from(first) + u64::from(count);
            let limit = if is_leaf { index_count } else { node_count };
            if end > limit || (!is_leaf && count == 0) {
                return Err(LoadError::BadNode {
                    node: i as u64,
                    reason: format!(
                        "names {} {first}..{end} of {limit}",
                        if is_leaf {
                            "primitive slots"
                        } else {
                            "children"
                        }
                    ),
                });
            }
            let bv = V::decode(&mut vr)?;
            nodes.push(Node {
                bv,
                first,
                count,
                is_leaf,
            });
        }
        expect_end(&vr)?;
        if nodes.is_empty() && !prim_indices.is_empty() {
            return Err(LoadError::InvalidTree(
                "no nodes but primitive indices".into(),
            ));
        }
        let bvh = Bvh {
            nodes,
            prim_indices,
        };
        bvh.validate(provenance.prim_count as usize)
            .map_err(|e| LoadError::InvalidTree(e.0))?;
        Ok((bvh, provenance))
    }
}
