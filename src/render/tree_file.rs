//! `--save-bvh` and `--load-bvh`: saving the tree a render traced and loading it back
//! ([`TreeFile`] says what is kept and how).

use std::fs::File;
use std::path::{Path, PathBuf};

use super::output::OutputFile;
use super::RenderError;
use crate::bvh::build::{BuildParams, BuilderKind};
use crate::bvh::instance::{Instance, TwoLevelBvh, TwoLevelProvenance, WideBlas};
use crate::bvh::io::{LoadError, Provenance, StoredVolume, LAYOUT_TWO_LEVEL};
use crate::bvh::wide::WideBvh;
use crate::bvh::Bvh;
use crate::geometry::{Shape, Triangle};

/// Whether a render builds its tree, builds and saves it, or loads it.
///
/// Trees kept between runs: `--save-bvh FILE` writes the tree a render traced, `--load-bvh
/// FILE` traces a saved one instead of building (issue #16).
///
/// The file is the tree's own format (`docs/bvh-format.md`): a [`WideBvh`] when the render
/// traces the wide layout, the generic [`Bvh`] of the render's volume kind for the generic
/// layout, and a [`TwoLevelBvh`] (layout 3) when it traces an instanced scene. It records
/// the scene's [`scene_hash`](crate::bvh::io::scene_hash) (over the scene's shapes; for a
/// two-level tree over each mesh and the placements), so a load refuses a file saved for
/// another scene, another volume kind or another layout — a flat tree for an instanced render
/// or the reverse included — with the loader's [`LoadError`] naming what differs. A loaded tree is bit for bit the saved one, so
/// the image is the built tree's; `build_seconds` is then the load's time (reading the file
/// included).
///
/// Saving goes through [`OutputFile`]: a temporary file beside the destination, moved into
/// place once complete, so an error never leaves a half-written tree under the name.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum TreeFile {
    /// Build the tree and keep it only for this render.
    #[default]
    Build,
    /// Build the tree, then write it to this file (replacing one there).
    Save(PathBuf),
    /// Load the tree from this file instead of building it.
    Load(PathBuf),
}

/// The flag that names a tree file, for messages.
pub(crate) const SAVE_FLAG: &str = "--save-bvh";
/// The flag that names a tree file to load, for messages.
pub(crate) const LOAD_FLAG: &str = "--load-bvh";

impl TreeFile {
    /// The file to load from, if any.
    pub fn load_path(&self) -> Option<&Path> {
        match self {
            TreeFile::Load(p) => Some(p),
            _ => None,
        }
    }

    /// The file to save to, if any.
    pub fn save_path(&self) -> Option<&Path> {
        match self {
            TreeFile::Save(p) => Some(p),
            _ => None,
        }
    }
}

fn failed(flag: &'static str, path: &Path, message: impl std::fmt::Display) -> RenderError {
    RenderError::TreeFile {
        flag,
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

fn open(path: &Path) -> Result<File, RenderError> {
    File::open(path).map_err(|e| failed(LOAD_FLAG, path, e))
}

fn loaded<T>(path: &Path, r: Result<T, LoadError>) -> Result<T, RenderError> {
    r.map_err(|e| {
        let hint = match e {
            LoadError::WrongLayout {
                found: LAYOUT_TWO_LEVEL,
                ..
            } => "; it was saved by an instanced render (load the scene with --instancing on)",
            LoadError::WrongLayout {
                expected: LAYOUT_TWO_LEVEL,
                ..
            } => "; the scene is instanced (load it flattened, --instancing off, to trace a flat tree)",
            _ => "",
        };
        failed(LOAD_FLAG, path, format!("{e}{hint}"))
    })
}

/// The generic tree saved in `path` for `shapes`.
pub(crate) fn load_bvh<V: StoredVolume>(
    path: &Path,
    shapes: &[Shape],
) -> Result<Bvh<V>, RenderError> {
    loaded(path, Bvh::<V>::read_for(open(path)?, shapes))
}

/// The wide tree saved in `path` for `shapes`.
///
/// Read with the file's length known ([`WideBvh::read_sized_for`]): each section is allocated
/// once at its size and checked piece by piece as it arrives (`docs/queries.md` has the
/// figures against [`WideBvh::read_for`]).
pub(crate) fn load_wide(path: &Path, shapes: &[Shape]) -> Result<WideBvh, RenderError> {
    let file = open(path)?;
    let meta = file.metadata().map_err(|e| failed(LOAD_FLAG, path, e))?;
    // A pipe or device has no length to trust: read it as a stream.
    if meta.is_file() {
        loaded(path, WideBvh::read_sized_for(file, meta.len(), shapes))
    } else {
        loaded(path, WideBvh::read_for(file, shapes))
    }
}

/// The two-level tree saved in `path` for `instances` of `meshes`.
pub(crate) fn load_two_level(
    path: &Path,
    meshes: &[&[Triangle]],
    instances: &[Instance],
) -> Result<TwoLevelBvh<WideBlas>, RenderError> {
    loaded(path, TwoLevelBvh::read_for(open(path)?, meshes, instances))
}

/// What a saved tree records: the scene's hash, the builder and its parameters.
fn provenance(shapes: &[Shape], builder: BuilderKind, params: &BuildParams) -> Provenance {
    Provenance::new(shapes).built_by(builder, params)
}

/// Writes `write`'s bytes to `path` through a temporary file beside it.
fn save(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), RenderError> {
    let out = OutputFile::create(path, true).map_err(|e| failed(SAVE_FLAG, path, e))?;
    out.write(|w| write(w).map_err(|e| e.to_string()))
        .map_err(|e| failed(SAVE_FLAG, path, e))
}

/// Saves a generic tree built over `shapes`.
pub(crate) fn save_bvh<V: StoredVolume>(
    path: &Path,
    bvh: &Bvh<V>,
    shapes: &[Shape],
    builder: BuilderKind,
    params: &BuildParams,
) -> Result<(), RenderError> {
    let p = provenance(shapes, builder, params);
    save(path, |w| bvh.write_with(w, &p))
}

/// Saves a wide tree built over `shapes`.
pub(crate) fn save_wide(
    path: &Path,
    wide: &WideBvh,
    shapes: &[Shape],
    builder: BuilderKind,
    params: &BuildParams,
) -> Result<(), RenderError> {
    let p = provenance(shapes, builder, params);
    save(path, |w| wide.write_with_provenance(w, &p))
}

/// Saves a two-level tree with its provenance (the meshes', the placements', the builders').
pub(crate) fn save_two_level(
    path: &Path,
    tree: &TwoLevelBvh<WideBlas>,
    provenance: &TwoLevelProvenance,
) -> Result<(), RenderError> {
    save(path, |w| tree.write_with(w, provenance))
}
