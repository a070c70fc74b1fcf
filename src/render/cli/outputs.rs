//! The files one run writes: the image, the cost heatmap, the statistics, checked before any
//! work is done.

use std::path::{Path, PathBuf};

use super::super::output::{ImageFormat, OutputFile};
use super::{Aov, Args, CliError, DEFAULT_OUT};

/// The files one run writes, each checked before any work is done.
pub(super) struct Outputs {
    pub image: OutputFile,
    pub format: ImageFormat,
    pub cost: Option<OutputFile>,
    pub stats_json: Option<OutputFile>,
}

/// `dir/stem.cost.png` for an image `dir/stem.ext`.
pub(super) fn cost_path_beside(image: &Path) -> PathBuf {
    let stem = image.file_stem().unwrap_or_default().to_string_lossy();
    image.with_file_name(format!("{stem}.cost.png"))
}

impl Outputs {
    pub fn prepare(args: &Args) -> Result<Self, CliError> {
        let (image_path, named) = match &args.out {
            Some(p) => (p.clone(), true),
            None => (PathBuf::from(DEFAULT_OUT), false),
        };
        let format = ImageFormat::from_path(&image_path)?;
        let cost_path = args.aov.map(|Aov::Cost| match &args.aov_out {
            Some(p) => (p.clone(), true),
            None => (cost_path_beside(&image_path), false),
        });
        if let Some((p, _)) = &cost_path {
            if ImageFormat::from_path(p)? != ImageFormat::Png {
                return Err(CliError::usage(format!(
                    "--aov-out {}: the cost heatmap is a PNG; use a .png name",
                    p.display()
                )));
            }
        }
        let mut paths: Vec<&Path> = vec![&image_path];
        paths.extend(cost_path.as_ref().map(|(p, _)| p.as_path()));
        paths.extend(args.stats_json.as_deref());
        paths.extend(args.tree_file.paths());
        paths.push(&args.scene);
        if let Some(p) = duplicate(&paths) {
            return Err(CliError::usage(format!(
                "{} is named twice among the scene and the outputs",
                p.display()
            )));
        }
        Ok(Self {
            image: OutputFile::create(&image_path, named)?,
            format,
            cost: cost_path
                .map(|(p, named)| OutputFile::create(&p, named))
                .transpose()?,
            stats_json: args
                .stats_json
                .as_deref()
                .map(|p| OutputFile::create(p, true))
                .transpose()?,
        })
    }

    /// Whether the outputs need per-pixel counters (the EXR's channels, the cost heatmap).
    fn need_pixel_counts(&self) -> bool {
        self.format == ImageFormat::Exr || self.cost.is_some()
    }

    /// Whether the outputs need per-pixel or total counters.
    pub fn need_counts(&self, args: &Args) -> bool {
        self.need_pixel_counts() || args.stats || self.stats_json.is_some()
    }
}

fn duplicate<'a>(paths: &[&'a Path]) -> Option<&'a Path> {
    paths
        .iter()
        .enumerate()
        .find(|(i, p)| paths[..*i].contains(p))
        .map(|(_, p)| *p)
}
