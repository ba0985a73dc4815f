//! Reading the files a user names, bounded: a scenario, a URDF and its
//! meshes, a calibration file, a case file, a suite, a PNG. Every read
//! stops one byte past the kind's limit and fails there, so a file that is
//! too large, or a device named as a file (`/dev/zero`, whose metadata says
//! 0 bytes), costs at most the limit in memory and time, never the
//! machine's. The error is an [`std::io::Error`] of kind
//! [`std::io::ErrorKind::FileTooLarge`] that says the limit, so every
//! reader's own error type (naming the file) carries it unchanged.
//!
//! And how a message shows a number the user gave ([`readable`]).

use std::io::{self, Read};
use std::path::Path;

/// The largest scenario or suite file read, bytes (a shipped one is a few
/// kB).
pub const MAX_SCENARIO_BYTES: u64 = 16 << 20;
/// The largest URDF read, bytes.
pub const MAX_URDF_BYTES: u64 = 64 << 20;
/// The largest mesh file read, bytes.
pub const MAX_MESH_BYTES: u64 = 256 << 20;
/// The largest case file read, bytes.
pub const MAX_CASE_FILE_BYTES: u64 = 64 << 20;
/// The largest PNG read, bytes.
pub const MAX_PNG_BYTES: u64 = 256 << 20;

/// The bytes of the file at `path`, refused past `limit` bytes.
pub fn read_at_most(path: &Path, limit: u64) -> io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(limit.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(io::Error::new(
            io::ErrorKind::FileTooLarge,
            format!("over the limit: such a file is at most {limit} bytes"),
        ));
    }
    Ok(bytes)
}

/// The text of the file at `path` (UTF-8), refused past `limit` bytes.
pub fn read_text_at_most(path: &Path, limit: u64) -> io::Result<String> {
    String::from_utf8(read_at_most(path, limit)?).map_err(|_| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            "stream did not contain valid UTF-8",
        )
    })
}

/// [`read_at_most`] with [`MAX_MESH_BYTES`]: the mesh loader's reader.
pub fn read_mesh(path: &Path) -> io::Result<Vec<u8>> {
    read_at_most(path, MAX_MESH_BYTES)
}

/// A number as a message shows it: plain, or in exponent notation when very
/// large or very small (`1e308`, not 309 digits).
pub fn readable(value: f64) -> String {
    let magnitude = value.abs();
    if value.is_finite() && magnitude != 0.0 && !(1e-4..1e6).contains(&magnitude) {
        format!("{value:e}")
    } else {
        format!("{value}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_device_or_a_file_past_the_limit_is_refused_after_the_limit() {
        let error = read_at_most(Path::new("/dev/zero"), 1 << 10).unwrap_err();
        assert_eq!(error.kind(), io::ErrorKind::FileTooLarge);
        assert!(error.to_string().contains("at most 1024 bytes"), "{error}");
        let dir = std::env::temp_dir().join(format!("servocell-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("ten.txt");
        std::fs::write(&file, "0123456789").unwrap();
        assert_eq!(read_text_at_most(&file, 10).unwrap(), "0123456789");
        assert!(read_text_at_most(&file, 9).is_err());
        std::fs::write(&file, [0xff, 0xfe]).unwrap();
        assert_eq!(
            read_text_at_most(&file, 10).unwrap_err().kind(),
            io::ErrorKind::InvalidData
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
