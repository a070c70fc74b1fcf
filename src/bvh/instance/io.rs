//! Saved two-level trees (issue #16): [`TwoLevelBvh::write_to`] and
//! [`TwoLevelBvh::read_from`] for the default [`WideBlas`] bottom level, in the container of
//! `docs/bvh-format.md` (layout 3): the common header (kind `aabb`, the TLAS's builder and
//! parameters, the flattened primitive count and a hash of the instanced scene), the instance
//! table, then the TLAS and each BLAS as complete, length-prefixed files of their own layouts
//! (a [`Bvh<Aabb>`] and [`WideBvh`]s, written and read by their own methods), and the
//! checksum of it all.
//!
//! Loading checks everything before the tree is used (`check.rs`): the section lengths
//! against the bytes present (before anything is allocated from them), the checksum, each
//! nested file by its own loader, every instance's BLAS index, every transform through the
//! build's own placement (finite, invertible, the flattened count within a `u32` id), the
//! TLAS's primitive count against the instances, and that every TLAS node's box contains the
//! padded world box of every instance below it, as the traversal's culling needs. The derived
//! data (inverses, normal matrices, rounding terms, world boxes, the per-node bound) is
//! recomputed exactly as a build computes it, so a loaded tree is the saved one field for
//! field and answers bit for bit as it does.
//!
//! ```
//! use bvhrender::bvh::build::{BuildParams, BuilderKind};
//! use bvhrender::bvh::instance::{Instance, TwoLevelBvh, TwoLevelProvenance, WideBlas};
//! use bvhrender::bvh::wide::WideParams;
//! use bvhrender::geometry::Triangle;
//! use glam::{Affine3A, Vec3};
//!
//! let mesh = vec![Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y)];
//! let instances: Vec<Instance> = (0..3)
//!     .map(|i| Instance { blas: 0, transform: Affine3A::from_translation(Vec3::Z * i as f32) })
//!     .collect();
//! let blases = vec![WideBlas::build(&mesh, &WideParams::fast_build().build_params).unwrap()];
//! let params = BuildParams::new();
//! let tree = TwoLevelBvh::build(blases, &instances, BuilderKind::Sah, &params).unwrap();
//! let provenance = TwoLevelProvenance::new(&[&mesh[..]], &instances);
//! let mut file = Vec::new();
//! tree.write_with(&mut file, &provenance).unwrap();
//! let back = TwoLevelBvh::read_for(&file[..], &[&mesh[..]], &instances).unwrap();
//! assert_eq!(back, tree);
//! // A moved instance is another scene.
//! let mut moved = instances.clone();
//! moved[1].transform.translation.x += 1.0;
//! assert!(TwoLevelBvh::read_for(&file[..], &[&mesh[..]], &moved).is_err());
//! ```

use std::io::{self, Read, Write};

use super::check::{check_containment, instance_error, parse_instances, INSTANCE_BYTES};
use super::{place_all, Instance, TwoLevelBvh, WideBlas};
use crate::bvh::build::{BuildParams, BuilderKind};
use crate::bvh::io::{
    check_scene_hash, check_sum, checksum, finish, read_all, read_header, scene_hash, write_header,
    LoadError, Provenance, Reader, LAYOUT_TWO_LEVEL,
};
use crate::bvh::volume::{Aabb, BoundingVolume};
use crate::bvh::wide::WideBvh;
use crate::bvh::Bvh;
use crate::geometry::Triangle;

/// What a two-level tree file records about where its tree came from, besides the tree.
#[derive(Clone, Debug, PartialEq)]
pub struct TwoLevelProvenance {
    /// The outer header's: the TLAS's builder and parameters, the flattened primitive count
    /// (always recorded) and the two-level scene hash ([`two_level_scene_hash`]).
    pub top: Provenance,
    /// Each BLAS's, in order, as its nested file records it: its builder and parameters, its
    /// mesh's primitive count and [`scene_hash`].
    pub blases: Vec<Provenance>,
}

impl TwoLevelProvenance {
    /// The provenance of a two-level tree over `instances` of `meshes` (mesh `j` the one
    /// instances with `blas: j` place): every count and hash, no builders yet.
    pub fn new<M: AsRef<[Triangle]>>(meshes: &[M], instances: &[Instance]) -> Self {
        let blases: Vec<Provenance> = meshes.iter().map(|m| Provenance::new(m.as_ref())).collect();
        let hashes: Vec<u64> = blases.iter().map(|p| p.scene_hash.unwrap_or(0)).collect();
        Self {
            top: Provenance {
                builder: None,
                params: None,
                prim_count: flat_count(meshes, instances),
                scene_hash: Some(two_level_scene_hash(&hashes, instances)),
            },
            blases,
        }
    }

    /// With the builder and parameters that made the TLAS.
    pub fn built_by(mut self, builder: BuilderKind, params: &BuildParams) -> Self {
        self.top = self.top.built_by(builder, params);
        self
    }

    /// With the builder and parameters that made every BLAS.
    pub fn blases_built_by(mut self, builder: BuilderKind, params: &BuildParams) -> Self {
        for b in &mut self.blases {
            *b = b.built_by(builder, params);
        }
        self
    }
}

/// The flattened primitive count of `instances` of `meshes` (an instance naming no mesh
/// counts none).
fn flat_count<M: AsRef<[Triangle]>>(meshes: &[M], instances: &[Instance]) -> u64 {
    instances
        .iter()
        .map(|i| {
            meshes
                .get(i.blas as usize)
                .map_or(0, |m| m.as_ref().len() as u64)
        })
        .sum()
}

/// The hash a two-level file's header records for its scene: the file checksum's word hash
/// (`docs/bvh-format.md`) of the mesh count, each mesh's [`scene_hash`], the instance count
/// and the instance table exactly as the file stores it (BLAS index and transform bits), all
/// little-endian. So another mesh, a moved, added or removed instance, or the instances in
/// another order give another hash.
pub fn two_level_scene_hash(mesh_hashes: &[u64], instances: &[Instance]) -> u64 {
    let mut bytes = Vec::with_capacity(16 + 8 * mesh_hashes.len() + 52 * instances.len());
    bytes.extend_from_slice(&(mesh_hashes.len() as u64).to_le_bytes());
    for h in mesh_hashes {
        bytes.extend_from_slice(&h.to_le_bytes());
    }
    bytes.extend_from_slice(&(instances.len() as u64).to_le_bytes());
    put_instances(&mut bytes, instances);
    checksum(&bytes)
}

/// The instance table: per instance the `u32` BLAS index and the transform's 12 `f32`s
/// (the linear part's columns, then the translation).
fn put_instances(out: &mut Vec<u8>, instances: &[Instance]) {
    for i in instances {
        out.extend_from_slice(&i.blas.to_le_bytes());
        for x in i.transform.to_cols_array() {
            out.extend_from_slice(&x.to_bits().to_le_bytes());
        }
    }
}

/// Appends `part` with its `u64` length before it.
fn put_part(out: &mut Vec<u8>, part: &[u8]) {
    out.extend_from_slice(&(part.len() as u64).to_le_bytes());
    out.extend_from_slice(part);
}

/// A length-prefixed nested file, checked against the bytes present before it is taken.
fn take_part<'a>(r: &mut Reader<'a>, section: &'static str) -> Result<&'a [u8], LoadError> {
    let len = r.u64(section)?;
    let len = usize::try_from(len).unwrap_or(usize::MAX);
    r.bytes(len, section)
}

fn invalid(message: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message)
}

impl TwoLevelBvh<WideBlas> {
    /// Writes the tree in the format of `docs/bvh-format.md` (layout 3), recording its
    /// counts but neither builders nor hashes: a later [`TwoLevelBvh::read_for`] can then
    /// check only the counts. Prefer [`TwoLevelBvh::write_with`].
    pub fn write_to(&self, w: impl Write) -> io::Result<()> {
        let counts = |n: usize| Provenance {
            builder: None,
            params: None,
            prim_count: n as u64,
            scene_hash: None,
        };
        let p = TwoLevelProvenance {
            top: counts(self.flat_len()),
            blases: self
                .blases
                .iter()
                .map(|b| counts(b.tree().prim_count()))
                .collect(),
        };
        self.write_with(w, &p)
    }

    /// Writes the tree with its provenance ([`TwoLevelProvenance::new`] over the meshes and
    /// instances it was built from). Fails with [`io::ErrorKind::InvalidInput`], writing
    /// nothing, if the provenance's counts are not the tree's.
    pub fn write_with(&self, mut w: impl Write, provenance: &TwoLevelProvenance) -> io::Result<()> {
        if provenance.top.prim_count != self.flat_len() as u64 {
            return Err(invalid(format!(
                "the provenance counts {} flattened primitives, the tree {}",
                provenance.top.prim_count,
                self.flat_len()
            )));
        }
        if provenance.blases.len() != self.blases.len() {
            return Err(invalid(format!(
                "the provenance has {} BLASes, the tree {}",
                provenance.blases.len(),
                self.blases.len()
            )));
        }
        let mut out = Vec::with_capacity(256 + INSTANCE_BYTES * self.placed.len());
        write_header(&mut out, LAYOUT_TWO_LEVEL, Aabb::NAME, &provenance.top);
        out.extend_from_slice(&(self.blases.len() as u64).to_le_bytes());
        out.extend_from_slice(&(self.placed.len() as u64).to_le_bytes());
        let instances: Vec<Instance> = self.instances().collect();
        put_instances(&mut out, &instances);
        let mut part = Vec::new();
        self.tlas.write_to(&mut part)?;
        put_part(&mut out, &part);
        for (j, (b, p)) in self.blases.iter().zip(&provenance.blases).enumerate() {
            if p.prim_count != b.tree().prim_count() as u64 {
                return Err(invalid(format!(
                    "the provenance counts {} primitives in BLAS {j}, the tree {}",
                    p.prim_count,
                    b.tree().prim_count()
                )));
            }
            part.clear();
            b.tree().write_with_provenance(&mut part, p)?;
            put_part(&mut out, &part);
        }
        finish(out, &mut w)
    }

    /// Reads a tree written by [`TwoLevelBvh::write_to`] or [`TwoLevelBvh::write_with`],
    /// checking everything layout 3 of `docs/bvh-format.md` lists (the lengths, the checksum,
    /// each nested file, every instance and every TLAS box) except the scene: use
    /// [`TwoLevelBvh::read_for`] to also reject a tree saved over other meshes or instances.
    /// Any failure is a [`LoadError`] naming the part (instance `i`, BLAS `j`, the TLAS);
    /// none is a panic.
    pub fn read_from(r: impl Read) -> Result<Self, LoadError> {
        Ok(Self::read_with_provenance(r)?.0)
    }

    /// [`TwoLevelBvh::read_from`], also rejecting a tree saved over other meshes or
    /// instances, in this order: another number of meshes ([`LoadError::WrongMeshCount`]);
    /// per BLAS, a mesh of another size or (when recorded) another [`scene_hash`]
    /// ([`LoadError::InBlas`] around [`LoadError::WrongPrimCount`] /
    /// [`LoadError::WrongScene`]); another flattened primitive count
    /// ([`LoadError::WrongPrimCount`]); and, when recorded, another
    /// [`two_level_scene_hash`] — a moved, added, removed or reordered instance
    /// ([`LoadError::WrongScene`]). Last, whether recorded hashes or not, the file's instance
    /// table itself against `instances`, BLAS index and transform bit for bit
    /// ([`LoadError::WrongInstances`]), so a tree that loads places exactly the instances
    /// given.
    pub fn read_for<M: AsRef<[Triangle]>>(
        r: impl Read,
        meshes: &[M],
        instances: &[Instance],
    ) -> Result<Self, LoadError> {
        let (tree, provenance) = Self::read_with_provenance(r)?;
        if meshes.len() != tree.blases.len() {
            return Err(LoadError::WrongMeshCount {
                file: tree.blases.len() as u64,
                given: meshes.len() as u64,
            });
        }
        let hashed = provenance.top.scene_hash.is_some();
        let mut hashes = Vec::with_capacity(meshes.len());
        for (j, (mesh, p)) in meshes.iter().zip(&provenance.blases).enumerate() {
            let mesh = mesh.as_ref();
            let h = (hashed || p.scene_hash.is_some()).then(|| scene_hash(mesh));
            check_scene_hash(p, mesh.len(), || h.unwrap_or(0)).map_err(|e| LoadError::InBlas {
                blas: j as u64,
                error: Box::new(e),
            })?;
            hashes.push(h.unwrap_or(0));
        }
        let given = flat_count(meshes, instances);
        let count = usize::try_from(given).unwrap_or(usize::MAX);
        check_scene_hash(&provenance.top, count, || {
            two_level_scene_hash(&hashes, instances)
        })?;
        let same = |a: &Instance, b: &Instance| {
            a.blas == b.blas
                && a.transform.to_cols_array().map(f32::to_bits)
                    == b.transform.to_cols_array().map(f32::to_bits)
        };
        let first = instances
            .iter()
            .zip(tree.instances())
            .position(|(a, b)| !same(a, &b))
            .or((tree.instance_count() != instances.len())
                .then(|| instances.len().min(tree.instance_count())));
        if let Some(first) = first {
            return Err(LoadError::WrongInstances {
                first: first as u64,
                file: tree.instance_count() as u64,
                given: instances.len() as u64,
            });
        }
        Ok(tree)
    }

    /// [`TwoLevelBvh::read_from`] with what the file records about the tree's origin.
    pub fn read_with_provenance(r: impl Read) -> Result<(Self, TwoLevelProvenance), LoadError> {
        let data = read_all(r)?;
        parse(&data)
    }
}

/// A whole file: the header, the sections' lengths against the bytes present, the checksum,
/// then each part and the two levels together.
fn parse(data: &[u8]) -> Result<(TwoLevelBvh<WideBlas>, TwoLevelProvenance), LoadError> {
    let mut r = Reader::new(data);
    let top = read_header(&mut r, LAYOUT_TWO_LEVEL, Aabb::NAME)?.provenance;
    let blas_count = r.u64("header")?;
    let instance_count = r.u64("header")?;
    if instance_count > u64::from(u32::MAX - 1) {
        return Err(LoadError::BadHeader {
            field: "instance count",
            reason: format!(
                "{instance_count} exceeds a top-level tree's {} primitives",
                u32::MAX - 1
            ),
        });
    }
    if blas_count > u64::from(u32::MAX) + 1 {
        return Err(LoadError::BadHeader {
            field: "BLAS count",
            reason: format!("{blas_count} exceeds what a u32 BLAS index can name"),
        });
    }
    // Sizes first: the table, then each length prefix against what is left (each prefix
    // takes 8 bytes, so a hostile count runs out of input after as many steps as it has
    // bytes, and the list of parts grows only as they are found).
    let table = r.bytes(
        usize::try_from(instance_count.saturating_mul(INSTANCE_BYTES as u64)).unwrap_or(usize::MAX),
        "instances",
    )?;
    let tlas_bytes = take_part(&mut r, "top-level tree")?;
    let mut blas_bytes: Vec<&[u8]> = Vec::new();
    for _ in 0..blas_count {
        blas_bytes.push(take_part(&mut r, "BLASes")?);
    }
    match r.remaining() {
        n if n < 8 => r.need(8, "checksum")?,
        8 => {}
        n => {
            return Err(LoadError::TrailingBytes {
                extra: n as u64 - 8,
            })
        }
    }
    check_sum(data)?;
    let instances = parse_instances(table, blas_count)?;
    let (tlas, _) = Bvh::<Aabb>::read_with_provenance(tlas_bytes)
        .map_err(|e| LoadError::InTlas(Box::new(e)))?;
    let tlas_prims = tlas.prim_indices().len() as u64;
    if tlas_prims != instance_count {
        return Err(LoadError::InTlas(Box::new(LoadError::BadHeader {
            field: "primitive count",
            reason: format!("is {tlas_prims}, but the file places {instance_count} instances"),
        })));
    }
    let mut blases = Vec::with_capacity(blas_bytes.len());
    let mut blas_provenance = Vec::with_capacity(blas_bytes.len());
    for (j, bytes) in blas_bytes.iter().enumerate() {
        let in_blas = |e| LoadError::InBlas {
            blas: j as u64,
            error: Box::new(e),
        };
        let (wide, p) = WideBvh::read_bytes_with_provenance(bytes).map_err(in_blas)?;
        let blas = WideBlas::from_wide(wide).ok_or_else(|| {
            in_blas(LoadError::InvalidTree(
                "holds spheres or cones; a BLAS holds triangles only".into(),
            ))
        })?;
        blases.push(blas);
        blas_provenance.push(p);
    }
    let (placed, flat_len) = place_all(&blases, &instances).map_err(instance_error)?;
    if top.prim_count != u64::from(flat_len) {
        return Err(LoadError::BadHeader {
            field: "primitive count",
            reason: format!(
                "is {}, but the instances flatten to {flat_len} primitives",
                top.prim_count
            ),
        });
    }
    check_containment(&tlas, &placed)?;
    let tree = TwoLevelBvh::assemble(blases, placed, tlas, flat_len);
    let provenance = TwoLevelProvenance {
        top,
        blases: blas_provenance,
    };
    Ok((tree, provenance))
}
