//! Saving frames as PNG, atomically: the image is written to a temporary
//! file in the destination folder and renamed over the final name, so a run
//! interrupted at any point leaves either the whole PNG or none.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use image::ImageEncoder;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};

use super::{Frame, RenderError};
use crate::output::{OutputError, write_atomic_with};

/// A view name must be usable as one folder name.
pub(crate) fn check_view_name(name: &str) -> Result<(), RenderError> {
    let ok = !name.is_empty()
        && name != "."
        && name != ".."
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(RenderError::BadViewName {
            name: name.to_owned(),
        })
    }
}

/// `dir/frames/<camera>/<frame_index, six digits>.png`.
pub fn frame_png_path(
    dir: impl AsRef<Path>,
    camera: &str,
    frame_index: u64,
) -> Result<PathBuf, RenderError> {
    check_view_name(camera)?;
    Ok(dir
        .as_ref()
        .join("frames")
        .join(camera)
        .join(format!("{frame_index:06}.png")))
}

/// Saves `frame` to [`frame_png_path`], creating the folders; returns the path.
pub fn save_frame_png(
    dir: impl AsRef<Path>,
    camera: &str,
    frame_index: u64,
    frame: &Frame,
) -> Result<PathBuf, RenderError> {
    let path = frame_png_path(dir, camera, frame_index)?;
    save_png_atomic(frame, &path)?;
    Ok(path)
}

/// Writes `frame` as an 8-bit RGBA PNG at `path`, creating the parent
/// folder, through the crate's one atomic writer
/// ([`crate::output::write_atomic_with`]): encoded into `.<name>.<pid>.<n>.tmp`
/// beside it, flushed to disk, then renamed over `path`. On error the
/// temporary file is removed.
pub fn save_png_atomic(frame: &Frame, path: &Path) -> Result<(), RenderError> {
    let write_error = |path: &Path, detail: String| RenderError::Write {
        path: path.to_owned(),
        detail,
    };
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    fs::create_dir_all(parent).map_err(|e| write_error(parent, e.to_string()))?;
    write_atomic_with(path, |writer| {
        let encoder = PngEncoder::new_with_quality(writer, CompressionType::Fast, FilterType::Up);
        encoder
            .write_image(
                &frame.packed_pixels(),
                frame.width(),
                frame.height(),
                image::ExtendedColorType::Rgba8,
            )
            .map_err(io::Error::other)
    })
    .map_err(|error| match error {
        OutputError::Write { source, .. } => write_error(path, source.to_string()),
        other => write_error(path, other.to_string()),
    })
}
