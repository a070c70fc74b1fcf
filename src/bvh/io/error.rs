//! [`LoadError`]: why a tree file was rejected.

use std::fmt;
use std::io;

use super::VERSION;

/// Why a tree file was rejected.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LoadError {
    /// Reading the input failed.
    Io {
        /// The error's kind.
        kind: io::ErrorKind,
        /// Its message.
        message: String,
    },
    /// The file does not start with [`MAGIC`](super::MAGIC): not a tree file.
    BadMagic,
    /// The file is of a format version this build does not read.
    UnsupportedVersion {
        /// The file's version.
        found: u32,
    },
    /// The file holds another tree layout (e.g. a wide tree where a [`Bvh`](crate::bvh::Bvh) was asked for).
    WrongLayout {
        /// The file's layout code.
        found: u32,
        /// The layout asked for.
        expected: u32,
    },
    /// The file holds a wide tree of a node width this CPU cannot trace (8-wide nodes need
    /// AVX2), or of no width the format knows.
    UnsupportedWidth {
        /// The file's node width.
        found: u32,
    },
    /// The file holds another bounding-volume kind.
    WrongKind {
        /// The file's kind name.
        found: String,
        /// The kind asked for.
        expected: &'static str,
    },
    /// A header field is out of its range.
    BadHeader {
        /// The field.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The file ends before a section does.
    Truncated {
        /// The section being read.
        section: &'static str,
        /// Bytes the section needs from where it starts.
        needed: u64,
        /// Bytes left in the file there.
        available: u64,
    },
    /// The file goes on after its checksum.
    TrailingBytes {
        /// How many bytes follow it.
        extra: u64,
    },
    /// The checksum does not match the contents: the file is damaged.
    ChecksumMismatch {
        /// The checksum stored in the file.
        stored: u64,
        /// The checksum of the contents.
        computed: u64,
    },
    /// A node names children or primitive slots out of range.
    BadNode {
        /// The node's index.
        node: u64,
        /// What is wrong.
        reason: String,
    },
    /// A stored volume is malformed.
    BadVolume {
        /// The volume kind.
        kind: &'static str,
        /// What is wrong.
        reason: &'static str,
    },
    /// The nodes do not form a tree over the primitives ([`Bvh::validate`](crate::bvh::Bvh::validate)'s message).
    InvalidTree(String),
    /// The tree was built over another number of primitives than those given.
    WrongPrimCount {
        /// The file's count.
        file: u64,
        /// The count given.
        given: u64,
    },
    /// The tree was built over other primitives than those given (same count, other hash).
    WrongScene {
        /// The file's scene hash.
        file: u64,
        /// The given primitives' hash.
        given: u64,
    },
    /// A two-level tree file's top-level tree (its nested [`Bvh`](crate::bvh::Bvh) file) is
    /// rejected, for the reason inside.
    InTlas(Box<LoadError>),
    /// A two-level tree file's BLAS `blas` (its nested wide tree file) is rejected, for the
    /// reason inside.
    InBlas {
        /// The BLAS's index.
        blas: u64,
        /// Why it was rejected.
        error: Box<LoadError>,
    },
    /// An instance of a two-level tree file cannot be placed, or lies outside the top-level
    /// boxes that must contain it.
    BadInstance {
        /// The instance's index.
        instance: u64,
        /// What is wrong.
        reason: String,
    },
    /// A two-level tree file places other instances than those given (another count, or
    /// another mesh or transform from instance `first` on).
    WrongInstances {
        /// The first instance that differs (the shorter list's length if one is a prefix of
        /// the other).
        first: u64,
        /// The file's instance count.
        file: u64,
        /// The given instance count.
        given: u64,
    },
    /// A two-level tree file was built over another number of meshes than those given.
    WrongMeshCount {
        /// The file's count of meshes (BLASes).
        file: u64,
        /// The count given.
        given: u64,
    },
}

impl LoadError {
    /// The error inside any [`LoadError::InTlas`] / [`LoadError::InBlas`] wrapping: what is
    /// wrong, without where.
    pub fn innermost(&self) -> &LoadError {
        match self {
            LoadError::InTlas(e) | LoadError::InBlas { error: e, .. } => e.innermost(),
            e => e,
        }
    }
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LoadError::Io { message, .. } => write!(f, "reading the tree file failed: {message}"),
            LoadError::BadMagic => write!(f, "not a bvhrender tree file (bad magic number)"),
            LoadError::UnsupportedVersion { found } => write!(
                f,
                "tree file format version {found}; this build reads version {VERSION} \
                 (save the tree again with this build)"
            ),
            LoadError::WrongLayout { found, expected } => write!(
                f,
                "tree file holds {} (layout {found}), but {} (layout {expected}) was asked for",
                layout_name(*found),
                layout_name(*expected)
            ),
            LoadError::UnsupportedWidth { found: w @ (4 | 8) } => write!(
                f,
                "tree file holds {w}-wide nodes, which this CPU cannot trace (8-wide needs AVX2); \
                 save it from a 4-wide build"
            ),
            LoadError::UnsupportedWidth { found } => {
                write!(f, "tree file holds nodes {found} wide; only 4 and 8 exist")
            }
            LoadError::WrongKind { found, expected } => write!(
                f,
                "tree file holds bounding volumes '{found}', but '{expected}' was asked for"
            ),
            LoadError::BadHeader { field, reason } => {
                write!(f, "tree file header: {field} {reason}")
            }
            LoadError::Truncated {
                section,
                needed,
                available,
            } => write!(
                f,
                "tree file truncated in the {section}: needs {needed} bytes, {available} left"
            ),
            LoadError::TrailingBytes { extra } => {
                write!(f, "tree file has {extra} bytes after its checksum")
            }
            LoadError::ChecksumMismatch { stored, computed } => write!(
                f,
                "tree file damaged: checksum {computed:016x} of its contents, {stored:016x} stored"
            ),
            LoadError::BadNode { node, reason } => write!(f, "tree file node {node}: {reason}"),
            LoadError::BadVolume { kind, reason } => {
                write!(f, "tree file holds a malformed {kind} volume: {reason}")
            }
            LoadError::InvalidTree(m) => write!(f, "tree file holds no valid tree: {m}"),
            LoadError::WrongPrimCount { file, given } => write!(
                f,
                "tree file was built over {file} primitives, but the scene has {given}"
            ),
            LoadError::WrongScene { file, given } => write!(
                f,
                "tree file was built over another scene (scene hash {file:016x}, this scene's \
                 {given:016x})"
            ),
            LoadError::InTlas(e) => write!(f, "two-level tree file, its top-level tree: {e}"),
            LoadError::InBlas { blas, error } => {
                write!(f, "two-level tree file, its BLAS {blas}: {error}")
            }
            LoadError::BadInstance { instance, reason } => {
                write!(f, "two-level tree file, instance {instance}: {reason}")
            }
            LoadError::WrongInstances { first, file, given } => write!(
                f,
                "two-level tree file places {file} instances, the scene {given}; they differ \
                 from instance {first} on"
            ),
            LoadError::WrongMeshCount { file, given } => write!(
                f,
                "two-level tree file was built over {file} meshes, but the scene has {given}"
            ),
        }
    }
}

impl std::error::Error for LoadError {}

impl From<io::Error> for LoadError {
    fn from(e: io::Error) -> Self {
        LoadError::Io {
            kind: e.kind(),
            message: e.to_string(),
        }
    }
}

/// A layout code's name in messages.
fn layout_name(code: u32) -> &'static str {
    match code {
        super::LAYOUT_BVH => "a generic tree",
        super::LAYOUT_WIDE => "a wide tree",
        super::LAYOUT_TWO_LEVEL => "a two-level tree",
        _ => "an unknown layout",
    }
}
