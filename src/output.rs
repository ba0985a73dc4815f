//! Output folders and atomic file writes: a reader never sees a
//! half-written file, and an interrupted run leaves only complete ones.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use thiserror::Error;

/// A failure to prepare or write an output.
#[derive(Debug, Error)]
pub enum OutputError {
    /// The output folder cannot be created or written.
    #[error("cannot write to output folder {path}: {source}")]
    Unwritable {
        /// The folder.
        path: PathBuf,
        /// What the system said.
        source: io::Error,
    },
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: io::Error,
    },
    /// An image could not be encoded.
    #[error("cannot encode {path}: {message}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// What the encoder said.
        message: String,
    },
}

/// Creates `dir` (and its parents) and proves it writable by writing and
/// removing a probe file, so that a long run fails before it starts rather
/// than at its end.
pub fn prepare_dir(dir: &Path) -> Result<(), OutputError> {
    let unwritable = |source| OutputError::Unwritable {
        path: dir.to_path_buf(),
        source,
    };
    fs::create_dir_all(dir).map_err(unwritable)?;
    let probe = dir.join(".servocell-write-probe");
    fs::write(&probe, b"").map_err(unwritable)?;
    fs::remove_file(&probe).map_err(unwritable)
}

/// Writes `bytes` to `path` through a temporary file in the same folder and
/// a rename, so `path` is either absent, the old file, or the whole new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let error = |source| OutputError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut temporary = path.as_os_str().to_owned();
    temporary.push(".partial");
    let temporary = PathBuf::from(temporary);
    let mut file = fs::File::create(&temporary).map_err(error)?;
    file.write_all(bytes).map_err(error)?;
    file.sync_data().map_err(error)?;
    drop(file);
    fs::rename(&temporary, path).map_err(error)
}

/// Encodes an RGB image as PNG and writes it atomically.
pub fn write_png_atomic(path: &Path, image: &image::RgbImage) -> Result<(), OutputError> {
    let mut bytes = Vec::new();
    image
        .write_to(&mut io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| OutputError::Encode {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    write_atomic(path, &bytes)
}
