//! `--save-bvh` and `--load-bvh`: the flags of a tree kept between runs
//! ([`crate::render::TreeFile`]).

use std::path::{Path, PathBuf};

use super::super::output::OutputFile;
use super::super::{BuilderChoice, TreeFile};
use super::CliError;

/// The tree-file flags of `bvhrender`.
#[derive(Clone, Debug, Default, PartialEq, Eq, clap::Args)]
pub struct TreeFileArgs {
    /// Also write the tree the render traced to FILE (replaced if it exists; written to a
    /// temporary file beside it and moved into place): the two-level tree when the scene is
    /// instanced, the wide tree when the render traces the wide layout, else the generic tree
    /// of the --bv kind. It records the scene's hash, the builder and its parameters
    /// (docs/bvh-format.md).
    #[arg(long, value_name = "FILE", conflicts_with = "load_bvh")]
    pub save_bvh: Option<PathBuf>,

    /// Trace the tree saved in FILE by --save-bvh instead of building one: the image is the
    /// built tree's, bit for bit, and build_seconds is the load's time. A file saved for
    /// another scene, another --bv kind or another layout (a flat tree for an instanced
    /// scene, or the reverse) is refused, naming what differs.
    /// The builder flags then only label the statistics.
    #[arg(long, value_name = "FILE")]
    pub load_bvh: Option<PathBuf>,
}

impl TreeFileArgs {
    /// The render setting these flags give.
    pub fn setting(&self) -> TreeFile {
        match (&self.save_bvh, &self.load_bvh) {
            (_, Some(p)) => TreeFile::Load(p.clone()),
            (Some(p), None) => TreeFile::Save(p.clone()),
            (None, None) => TreeFile::Build,
        }
    }

    /// The files named, for the check that no file is named twice.
    pub fn paths(&self) -> impl Iterator<Item = &Path> {
        self.save_bvh
            .iter()
            .chain(&self.load_bvh)
            .map(PathBuf::as_path)
    }

    /// Refuses the flags with brute force, which has no tree to save or load, and a
    /// --save-bvh destination that cannot be written (before any work is done).
    pub(super) fn check(&self, builder: BuilderChoice) -> Result<(), CliError> {
        if let Some(p) = &self.save_bvh {
            OutputFile::create(p, true)
                .map_err(|e| CliError::failure(format!("--save-bvh: {e}")))?;
        }
        let flag = match (&self.save_bvh, &self.load_bvh) {
            (Some(_), _) => "--save-bvh",
            (_, Some(_)) => "--load-bvh",
            _ => return Ok(()),
        };
        if builder == BuilderChoice::BruteForce {
            return Err(CliError::usage(format!(
                "{flag}: --builder {} uses no tree to save or load",
                BuilderChoice::BRUTE_NAME
            )));
        }
        Ok(())
    }
}
