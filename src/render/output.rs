//! Writing frames: PNG (8-bit sRGB), OpenEXR (linear colour and data channels), and the
//! traversal-cost heatmap, each through [`OutputFile`] so that no file is ever half-written
//! or silently replaced.
//!
//! # EXR channels
//!
//! | channel | type | content |
//! | --- | --- | --- |
//! | `R`, `G`, `B` | f32 | linear colour, unclamped |
//! | `Z` | f32 | hit distance along the unit primary ray, `+inf` on a miss |
//! | `id` | u32 | index of the primitive hit (file order), 4294967295 on a miss |
//! | `N.X`, `N.Y`, `N.Z` | f32 | geometric normal as the primitive reports it (not flipped towards the viewer), 0 on a miss |
//! | `bv_tests`, `prim_tests` | u32 | BV and primitive tests of the primary ray |
//!
//! # Cost heatmap
//!
//! The cost of a pixel is `bv_tests + prim_tests` of its primary ray: what the lecture's
//! `T = n·B + m·l` counts. It is mapped linearly from `0` (dark blue) to `scale` and above
//! (yellow) through the viridis colour map, which is perceptually uniform, so equal steps in
//! cost look like equal steps in colour. The scale is the frame's largest cost unless given
//! (`--cost-max`), so that two renders can be compared on one scale.

use std::fmt;
use std::fs::File;
use std::io::{self, BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use glam::Vec3;
use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder};
use tempfile::NamedTempFile;

use super::{Frame, Pixel};

/// The image formats `--out` accepts, by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    /// `.png`: 8-bit sRGB.
    Png,
    /// `.exr`: linear f32 colour plus data channels.
    Exr,
}

impl ImageFormat {
    /// The format named by `path`'s extension (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Self, OutputError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("png") => Ok(ImageFormat::Png),
            Some("exr") => Ok(ImageFormat::Exr),
            _ => Err(OutputError::UnsupportedExtension(path.to_path_buf())),
        }
    }
}

/// An output that could not be written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum OutputError {
    /// The path ends neither in `.png` nor in `.exr`.
    UnsupportedExtension(PathBuf),
    /// The path exists, and the caller did not allow replacing it.
    Exists(PathBuf),
    /// The file system or the encoder refused.
    Io {
        /// The output path.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OutputError::UnsupportedExtension(p) => write!(
                f,
                "output file {}: unsupported extension (expected .png or .exr)",
                p.display()
            ),
            OutputError::Exists(p) => {
                write!(f, "{} already exists; not overwriting it", p.display())
            }
            OutputError::Io { path, message } => {
                write!(f, "cannot write {}: {message}", path.display())
            }
        }
    }
}

impl std::error::Error for OutputError {}

/// A file written in full or not at all, and never over a file the user did not name.
///
/// [`OutputFile::create`] checks the destination at once — that its directory takes a new
/// file, and, unless replacing is allowed, that nothing is there — so a bad output path is
/// reported before any rendering. [`OutputFile::write`] then fills a temporary file beside the
/// destination (`tempfile`), syncs it to disk and moves it into place in one step: readers
/// never see a half-written file, and an interrupted run leaves the destination as it was.
/// Without `replace`, the move is [`tempfile::TempPath::persist_noclobber`], which fails if a file
/// appeared there meanwhile.
#[derive(Debug)]
pub struct OutputFile {
    path: PathBuf,
    replace: bool,
}

impl OutputFile {
    /// Checks that `path` can be written. With `replace`, an existing file there will be
    /// replaced; without it, an existing file is an [`OutputError::Exists`].
    pub fn create(path: &Path, replace: bool) -> Result<Self, OutputError> {
        let out = Self {
            path: path.to_path_buf(),
            replace,
        };
        if path.is_dir() {
            return Err(out.io_error("it is a directory"));
        }
        if !replace && path.symlink_metadata().is_ok() {
            return Err(OutputError::Exists(out.path));
        }
        // Probe the directory with the same kind of file `write` will create (removed when
        // dropped).
        drop(temp_beside(path).map_err(|e| out.io_error(e))?);
        Ok(out)
    }

    /// The destination.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn io_error(&self, message: impl fmt::Display) -> OutputError {
        OutputError::Io {
            path: self.path.clone(),
            message: message.to_string(),
        }
    }

    /// Writes the contents with `encode`, then moves them to the destination.
    pub fn write(
        self,
        encode: impl FnOnce(&mut BufWriter<File>) -> Result<(), String>,
    ) -> Result<(), OutputError> {
        // The temporary path removes the file when dropped, on every early return below.
        let (file, temp) = temp_beside(&self.path)
            .map_err(|e| self.io_error(e))?
            .into_parts();
        let mut out = BufWriter::new(file);
        encode(&mut out).map_err(|e| self.io_error(e))?;
        out.into_inner()
            .map_err(|e| self.io_error(e.error()))?
            .sync_all()
            .map_err(|e| self.io_error(e))?;
        let persisted = if self.replace {
            temp.persist(&self.path)
        } else {
            temp.persist_noclobber(&self.path)
        };
        match persisted {
            Ok(()) => Ok(()),
            Err(e) if !self.replace && e.error.kind() == io::ErrorKind::AlreadyExists => {
                Err(OutputError::Exists(self.path.clone()))
            }
            Err(e) => Err(self.io_error(e.error)),
        }
    }
}

/// An exclusively created `.<name>.<random>.tmp` next to `path`, removed when dropped.
fn temp_beside(path: &Path) -> io::Result<NamedTempFile> {
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::other("not a file name"))?
        .to_string_lossy();
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let prefix = format!(".{name}.");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    // An output is a file like any other the user creates: `tempfile`'s owner-only default
    // would carry over to the destination, so ask for what `File::create` gives (the umask
    // still applies).
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
    builder.tempfile_in(dir)
}

/// Linear `[0, 1]` to an 8-bit sRGB code (IEC 61966-2-1 transfer function), clamping
/// out-of-range values and mapping NaN to 0.
pub(crate) fn linear_to_srgb8(x: f32) -> u8 {
    let x = if x > 0.0 { x.min(1.0) } else { 0.0 };
    let s = if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

fn encode_png(out: &mut impl Write, width: u32, height: u32, rgb: &[u8]) -> Result<(), String> {
    PngEncoder::new(out)
        .write_image(rgb, width, height, ExtendedColorType::Rgb8)
        .map_err(|e| e.to_string())
}

/// Writes the frame's colour as an 8-bit sRGB PNG.
pub fn write_png(frame: &Frame, out: &mut impl Write) -> Result<(), String> {
    let rgb: Vec<u8> = frame
        .pixels
        .iter()
        .flat_map(|p| p.color.to_array().map(linear_to_srgb8))
        .collect();
    encode_png(out, frame.width, frame.height, &rgb)
}

/// Writes the frame as OpenEXR with the channels listed in the module documentation.
/// Fails if the frame was rendered without counters.
pub fn write_exr(frame: &Frame, out: &mut (impl Write + Seek)) -> Result<(), String> {
    use exr::prelude::*;
    if !frame.has_counts() {
        return Err("the frame was rendered without counters (RenderSettings::count)".into());
    }
    let px = &frame.pixels;
    let f32s = |f: fn(&Pixel) -> f32| FlatSamples::F32(px.iter().map(f).collect());
    let u32s = |f: fn(&Pixel) -> u32| FlatSamples::U32(px.iter().map(f).collect());
    let channels = vec![
        AnyChannel::new("R", f32s(|p| p.color.x)),
        AnyChannel::new("G", f32s(|p| p.color.y)),
        AnyChannel::new("B", f32s(|p| p.color.z)),
        AnyChannel::new("Z", f32s(|p| p.depth)),
        AnyChannel::new("id", u32s(|p| p.prim)),
        AnyChannel::new("N.X", f32s(|p| p.normal.x)),
        AnyChannel::new("N.Y", f32s(|p| p.normal.y)),
        AnyChannel::new("N.Z", f32s(|p| p.normal.z)),
        AnyChannel::new("bv_tests", u32s(|p| p.bv_tests)),
        AnyChannel::new("prim_tests", u32s(|p| p.prim_tests)),
    ];
    // The tiles are compressed on several threads; `Increasing` has the encoder write them in
    // file order whichever finishes first (FAST_LOSSLESS's `Unspecified` writes them as they
    // finish), so the same frame is the same bytes on any thread count.
    let encoding = Encoding {
        line_order: LineOrder::Increasing,
        ..Encoding::FAST_LOSSLESS
    };
    let layer = Layer::new(
        (frame.width as usize, frame.height as usize),
        LayerAttributes::default(),
        encoding,
        AnyChannels::sort(SmallVec::from_vec(channels)),
    );
    Image::from_layer(layer)
        .write()
        .to_buffered(out)
        .map_err(|e| e.to_string())
}

/// The cost that maps to the top of the colour map: `fixed` if given, else the frame's
/// largest primary-ray cost (at least 1).
pub fn cost_scale(frame: &Frame, fixed: Option<u64>) -> u64 {
    fixed
        .unwrap_or_else(|| frame.pixels.iter().map(Pixel::cost).max().unwrap_or(0))
        .max(1)
}

/// The viridis colour map at `t ∈ [0, 1]` as display (sRGB) values, by the degree-6
/// polynomial fit of Matt Zucker (public domain), within about 1% of the tabulated map.
pub(crate) fn viridis(t: f32) -> Vec3 {
    const C: [Vec3; 7] = [
        Vec3::new(0.277_727_33, 0.005_407_344_5, 0.334_099_8),
        Vec3::new(0.105_093_04, 1.404_613_5, 1.384_590_2),
        Vec3::new(-0.330_861_83, 0.214_847_56, 0.095_095_165),
        Vec3::new(-4.634_230_5, -5.799_101, -19.332_441),
        Vec3::new(6.228_27, 14.179_933, 56.690_55),
        Vec3::new(4.776_385, -13.745_145, -65.353_03),
        Vec3::new(-5.435_456, 4.645_852_6, 26.312_435),
    ];
    let t = t.clamp(0.0, 1.0);
    C.iter().rev().fold(Vec3::ZERO, |acc, &c| acc * t + c)
}

/// Writes the cost heatmap (see the module documentation) with `scale` at the top.
/// Fails if the frame was rendered without counters.
pub fn write_cost_png(frame: &Frame, scale: u64, out: &mut impl Write) -> Result<(), String> {
    if !frame.has_counts() {
        return Err("the frame was rendered without counters (RenderSettings::count)".into());
    }
    let scale = scale.max(1) as f32;
    let rgb: Vec<u8> = frame
        .pixels
        .iter()
        .flat_map(|p| {
            let c = viridis(p.cost() as f32 / scale).clamp(Vec3::ZERO, Vec3::ONE);
            (c * 255.0 + 0.5).to_array().map(|x| x as u8)
        })
        .collect();
    encode_png(out, frame.width, frame.height, &rgb)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_matches_the_standard_curve() {
        assert_eq!((linear_to_srgb8(0.0), linear_to_srgb8(1.0)), (0, 255));
        assert_eq!(linear_to_srgb8(0.5), 188); // not 128: sRGB is not linear
                                               // The linear toe: 12.92 · 0.001 · 255 = 3.3.
        assert_eq!(linear_to_srgb8(0.001), 3);
        // The power segment: (1.055 · 0.1^(1/2.4) − 0.055) · 255 = 89.04.
        assert_eq!(linear_to_srgb8(0.1), 89);
        assert_eq!(linear_to_srgb8(2.0), 255);
        assert_eq!(linear_to_srgb8(-1.0), 0);
        assert_eq!(linear_to_srgb8(f32::NAN), 0);
    }

    #[test]
    fn viridis_runs_from_dark_blue_to_yellow() {
        let (lo, hi) = (viridis(0.0), viridis(1.0));
        assert!((lo - Vec3::new(0.267, 0.005, 0.329)).abs().max_element() < 0.02);
        assert!((hi - Vec3::new(0.993, 0.906, 0.144)).abs().max_element() < 0.02);
        let mid = viridis(0.5);
        assert!((mid - Vec3::new(0.128, 0.567, 0.551)).abs().max_element() < 0.02);
    }

    /// The names in `dir`, sorted.
    fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn an_output_is_written_whole_and_never_over_a_file_nobody_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.png");
        let write = |out: OutputFile, bytes: &'static [u8]| {
            out.write(|w| w.write_all(bytes).map_err(|e| e.to_string()))
        };
        write(OutputFile::create(&path, false).unwrap(), b"first").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"first");
        assert_eq!(
            OutputFile::create(&path, false).unwrap_err(),
            OutputError::Exists(path.clone())
        );
        // A file that appears between the check and the move is not replaced either.
        let other = dir.path().join("b.png");
        let late = OutputFile::create(&other, false).unwrap();
        std::fs::write(&other, b"theirs").unwrap();
        assert_eq!(
            write(late, b"ours").unwrap_err(),
            OutputError::Exists(other.clone())
        );
        assert_eq!(std::fs::read(&other).unwrap(), b"theirs");
        write(OutputFile::create(&path, true).unwrap(), b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        // A failed encoding leaves the destination as it was and no temporary file behind.
        let failed = OutputFile::create(&path, true)
            .unwrap()
            .write(|_| Err("no".into()));
        assert!(matches!(failed, Err(OutputError::Io { .. })));
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        assert_eq!(names(dir.path()), ["a.png", "b.png"]);
    }

    #[cfg(unix)]
    #[test]
    fn an_output_gets_the_permissions_file_create_gives() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain");
        File::create(&plain).unwrap();
        let path = dir.path().join("a.exr");
        OutputFile::create(&path, false)
            .unwrap()
            .write(|_| Ok(()))
            .unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&path), mode(&plain));
    }

    #[test]
    fn extensions_choose_the_format() {
        assert_eq!(
            ImageFormat::from_path(Path::new("a.PNG")),
            Ok(ImageFormat::Png)
        );
        assert_eq!(
            ImageFormat::from_path(Path::new("d/a.exr")),
            Ok(ImageFormat::Exr)
        );
        for bad in ["a.jpg", "a", "png"] {
            assert!(matches!(
                ImageFormat::from_path(Path::new(bad)),
                Err(OutputError::UnsupportedExtension(_))
            ));
        }
    }
}
