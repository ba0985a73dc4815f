//! Output folders and atomic file writes: a reader never sees a
//! half-written file, and an interrupted or failed run leaves only complete
//! ones.
//!
//! - [`write_atomic`] / [`write_atomic_with`]: the one writer of every
//!   output file. The bytes go to `.NAME.PID.N.tmp` in the destination's
//!   folder, are flushed to disk and renamed over `NAME`; on any error the
//!   temporary file is removed, and while it exists it is registered with
//!   [`crate::cancel`] so a process quitting at once removes it too.
//! - [`OutDir::claim`]: a command's `--out` folder, owned for the run's
//!   duration through an exclusive lock file, refusing a folder that holds
//!   another run's outputs unless asked to replace them, and removing the
//!   folder again on failure when this process created it and it is empty.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use thiserror::Error;

use crate::cancel::CleanupGuard;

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
    /// An image, a plot or a table could not be encoded.
    #[error("cannot encode {path}: {source}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// What the encoder (or the plot, or the writer thread) said.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// Another live process holds the folder's lock.
    #[error(
        "{path} is in use by another servocell process (PID {pid}, lock file {lock}); wait for it to finish or choose another folder"
    )]
    Locked {
        /// The folder.
        path: PathBuf,
        /// The process holding the lock (0 when the lock file is being
        /// written).
        pid: u32,
        /// The lock file.
        lock: PathBuf,
    },
    /// The folder holds the outputs of an earlier run.
    #[error(
        "{path} already holds the outputs of another run ({names}); pass --overwrite to replace them, or choose another folder"
    )]
    HoldsOutputs {
        /// The folder.
        path: PathBuf,
        /// The outputs found, comma-separated.
        names: String,
    },
    /// An output name is taken by something `--overwrite` must not remove.
    #[error("{path} is a folder, not a servocell output file; remove or rename it by hand")]
    NotAnOutput {
        /// The entry.
        path: PathBuf,
    },
}

impl OutputError {
    /// [`OutputError::Encode`] of `path`, with what the encoder said.
    pub fn encode(
        path: &Path,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> Self {
        OutputError::Encode {
            path: path.to_path_buf(),
            source: source.into(),
        }
    }
}

/// The temporary name [`write_atomic_with`] writes `path` through:
/// `.NAME.PID.N.tmp` in the same folder, unique within the process.
pub fn temporary_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .map_or_else(|| "output".into(), |name| name.to_string_lossy());
    path.with_file_name(format!(
        ".{name}.{}.{}.tmp",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ))
}

/// Writes the file at `path` atomically with `write`, which streams the
/// content into a buffered writer: through [`temporary_path`], flushed to
/// disk and renamed over `path`, so `path` is either absent, the old file,
/// or the whole new one. The parent folder must exist. On any error the
/// temporary file is removed.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), OutputError> {
    let error = |source| OutputError::Write {
        path: path.to_path_buf(),
        source,
    };
    if path.file_name().is_none() {
        return Err(error(io::Error::new(
            io::ErrorKind::InvalidInput,
            "the path has no file name",
        )));
    }
    let temporary = temporary_path(path);
    // Registered before it exists: a process quitting at once removes it.
    let _cleanup = CleanupGuard::file(&temporary);
    let result = (|| -> io::Result<()> {
        let file = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temporary)?;
        let mut writer = BufWriter::with_capacity(1 << 16, file);
        write(&mut writer)?;
        let file = writer.into_inner().map_err(|e| e.into_error())?;
        file.sync_data()?;
        drop(file);
        fs::rename(&temporary, path)
    })();
    result.map_err(|source| {
        let _ = fs::remove_file(&temporary);
        error(source)
    })
}

/// Writes `bytes` to `path` atomically ([`write_atomic_with`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    write_atomic_with(path, |writer| writer.write_all(bytes))
}

/// Encodes an RGB image as PNG and writes it atomically.
pub fn write_png_atomic(path: &Path, image: &image::RgbImage) -> Result<(), OutputError> {
    let mut bytes = Vec::new();
    image
        .write_to(&mut io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| OutputError::encode(path, e))?;
    write_atomic(path, &bytes)
}

/// Creates `dir` (and its parents) and proves it writable by writing and
/// removing a probe file with a name unique to this process, so that a
/// long run fails before it starts rather than at its end. [`OutDir::claim`]
/// does this and more for a command's output folder.
pub fn prepare_dir(dir: &Path) -> Result<(), OutputError> {
    let unwritable = |source| OutputError::Unwritable {
        path: dir.to_path_buf(),
        source,
    };
    fs::create_dir_all(dir).map_err(unwritable)?;
    let probe = temporary_path(&dir.join(".servocell-write-probe"));
    let _cleanup = CleanupGuard::file(&probe);
    fs::write(&probe, b"").map_err(unwritable)?;
    fs::remove_file(&probe).map_err(unwritable)
}

/// The lock file of an output folder.
pub const LOCK_FILE: &str = ".servocell.lock";

/// Everything any servocell command (or `servocell.run` from Python)
/// writes into its output folder: a folder holding one of them holds
/// another run's outputs, which [`OutDir::claim`] refuses unless told to
/// overwrite them. Folders end in `/`.
pub const OUTPUTS: &[&str] = &[
    // run
    "summary.json",
    "log.csv",
    "features.csv",
    "frames/",
    "error.png",
    "image_error.png",
    "velocities.png",
    "joints.png",
    "image_plane.png",
    "animation.gif",
    // render
    "stereo_left.png",
    "stereo_right.png",
    "wrist.png",
    // the sweeps
    "summary.md",
    "results.csv",
    "convergence.png",
    "outward.png",
    "offset_results.csv",
    "offset.png",
    "physics_results.csv",
    // the benchmark
    "results.json",
    "index.html",
    "benchmark_success.png",
    "benchmark_retreat.png",
    "benchmark_path.png",
    "benchmark_kim_region.png",
    "physics.png",
    "success.png",
    "section4-26.csv",
    "section4-26.png",
    "section4-26-planned.csv",
    "section4-26-planned.png",
    "delta_results.csv",
    "case_results.csv",
    // a sweep's journal (experiment::shard::JOURNAL)
    "cases.jsonl",
];

/// A command's output folder, owned while this value lives.
///
/// [`OutDir::claim`] creates the folder (remembering which folders it
/// created), takes the folder's lock file `.servocell.lock` (created
/// exclusively, holding the PID; a lock left by a process that no longer
/// runs is taken over), and refuses a folder holding outputs of an earlier
/// run unless `overwrite`, which removes them first. Dropping it removes
/// the lock and then every folder it created that is still empty, so a
/// command failing after the claim leaves nothing behind.
#[derive(Debug)]
pub struct OutDir {
    dir: PathBuf,
    lock: PathBuf,
    /// Folders this claim created, outermost first.
    created: Vec<PathBuf>,
    _cleanups: Vec<CleanupGuard>,
}

impl OutDir {
    /// Claims `dir` for a command writing the outputs named in `outputs`
    /// (file names, or folder names ending in `/`, such as `frames/`).
    /// With `overwrite`, outputs of an earlier run found there are removed
    /// (files, and the listed folders with their content); without, they
    /// are an error listing them.
    pub fn claim(dir: &Path, outputs: &[&str], overwrite: bool) -> Result<Self, OutputError> {
        let unwritable = |source| OutputError::Unwritable {
            path: dir.to_path_buf(),
            source,
        };
        let mut created = Vec::new();
        let mut ancestor = Some(dir);
        while let Some(path) = ancestor.filter(|p| !p.as_os_str().is_empty()) {
            if fs::symlink_metadata(path).is_ok() {
                break;
            }
            created.push(path.to_path_buf());
            ancestor = path.parent();
        }
        created.reverse();
        // Registered first, so a process quitting at once removes them.
        let mut cleanups: Vec<CleanupGuard> =
            created.iter().map(|p| CleanupGuard::empty_dir(p)).collect();
        let remove_created = |created: &[PathBuf]| {
            for path in created.iter().rev() {
                let _ = fs::remove_dir(path);
            }
        };
        if let Err(error) = fs::create_dir_all(dir) {
            remove_created(&created);
            return Err(unwritable(error));
        }
        let lock = dir.join(LOCK_FILE);
        cleanups.push(CleanupGuard::file(&lock));
        if let Err(error) = take_lock(dir, &lock) {
            remove_created(&created);
            return Err(error);
        }
        let claim = Self {
            dir: dir.to_path_buf(),
            lock,
            created,
            _cleanups: cleanups,
        };
        claim.clear(outputs, overwrite)?;
        Ok(claim)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Checks for (and with `overwrite` removes) earlier outputs.
    fn clear(&self, outputs: &[&str], overwrite: bool) -> Result<(), OutputError> {
        let found: Vec<(&str, PathBuf, fs::Metadata)> = outputs
            .iter()
            .filter_map(|name| {
                let path = self.dir.join(name.trim_end_matches('/'));
                fs::symlink_metadata(&path)
                    .ok()
                    .map(|metadata| (*name, path, metadata))
            })
            .collect();
        if found.is_empty() {
            return Ok(());
        }
        if !overwrite {
            return Err(OutputError::HoldsOutputs {
                path: self.dir.clone(),
                names: found
                    .iter()
                    .map(|(name, ..)| *name)
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        for (name, path, metadata) in &found {
            let removed = if metadata.is_dir() {
                if !name.ends_with('/') {
                    return Err(OutputError::NotAnOutput { path: path.clone() });
                }
                fs::remove_dir_all(path)
            } else {
                fs::remove_file(path)
            };
            removed.map_err(|source| OutputError::Write {
                path: path.clone(),
                source,
            })?;
        }
        Ok(())
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if read_lock(&self.lock) == Some(std::process::id()) {
            let _ = fs::remove_file(&self.lock);
        }
        held_locks()
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|held| held != &self.lock);
        for path in self.created.iter().rev() {
            // Only an empty folder is removed.
            let _ = fs::remove_dir(path);
        }
    }
}

/// The PID in a lock file.
fn read_lock(lock: &Path) -> Option<u32> {
    fs::read_to_string(lock).ok()?.trim().parse().ok()
}

/// The lock files this process holds.
fn held_locks() -> &'static std::sync::Mutex<Vec<PathBuf>> {
    static HELD: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());
    &HELD
}

/// Whether the process `pid` holds `lock` (on systems without `/proc`, any
/// other process is assumed to be running).
fn lock_holder_alive(pid: u32, lock: &Path) -> bool {
    if pid == std::process::id() {
        // Ours only when this process took it; otherwise it was left by an
        // earlier process with the same PID (PIDs are reused, e.g. in
        // containers), so it is stale.
        return held_locks()
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .any(|held| held == lock);
    }
    if Path::new("/proc/self").exists() {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}

/// Creates `lock` exclusively with this process's PID; takes over a stale
/// one once.
fn take_lock(dir: &Path, lock: &Path) -> Result<(), OutputError> {
    let create = || -> io::Result<()> {
        let mut file = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(lock)?;
        writeln!(file, "{}", std::process::id())?;
        file.sync_data()
    };
    let unwritable = |source| OutputError::Unwritable {
        path: dir.to_path_buf(),
        source,
    };
    for attempt in 0..2 {
        match create() {
            Ok(()) => {
                held_locks()
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push(lock.to_path_buf());
                return Ok(());
            }
            Err(error) if error.kind() == io::ErrorKind::AlreadyExists && attempt == 0 => {
                match read_lock(lock) {
                    Some(pid) if lock_holder_alive(pid, lock) => {
                        return Err(OutputError::Locked {
                            path: dir.to_path_buf(),
                            pid,
                            lock: lock.to_path_buf(),
                        });
                    }
                    Some(_) => {}
                    None => {
                        // Unreadable: another process may be writing it
                        // right now; stale only when it is not recent.
                        let recent = fs::metadata(lock)
                            .and_then(|m| m.modified())
                            .ok()
                            .and_then(|t| t.elapsed().ok())
                            .is_none_or(|age| age.as_secs() < 5);
                        if recent {
                            return Err(OutputError::Locked {
                                path: dir.to_path_buf(),
                                pid: 0,
                                lock: lock.to_path_buf(),
                            });
                        }
                    }
                }
                // Stale: take it over.
                fs::remove_file(lock).map_err(unwritable)?;
            }
            Err(error) if error.kind() == io::ErrorKind::AlreadyExists => {
                return Err(OutputError::Locked {
                    path: dir.to_path_buf(),
                    pid: read_lock(lock).unwrap_or(0),
                    lock: lock.to_path_buf(),
                });
            }
            Err(error) => {
                // A half-created lock file must not be left behind.
                let _ = fs::remove_file(lock);
                return Err(unwritable(error));
            }
        }
    }
    unreachable!("the loop returns on its second attempt")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("servocell-output-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_failed_write_leaves_no_temporary_file() {
        let dir = scratch("failed-write");
        fs::create_dir_all(dir.join("log.csv")).unwrap();
        let error = write_atomic(&dir.join("log.csv"), b"t_s\n").unwrap_err();
        assert!(error.to_string().contains("log.csv"), "{error}");
        assert_eq!(entries(&dir), vec!["log.csv"]);
        // A writer that fails half-way (a full disk, an encoder error).
        let error = write_atomic_with(&dir.join("a.png"), |w| {
            w.write_all(b"half")?;
            Err(io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(error.to_string().contains("disk full"), "{error}");
        assert_eq!(entries(&dir), vec!["log.csv"]);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn temporary_names_are_hidden_unique_and_beside_the_file() {
        let a = temporary_path(Path::new("out/log.csv"));
        let b = temporary_path(Path::new("out/log.csv"));
        assert_ne!(a, b);
        assert_eq!(a.parent(), Some(Path::new("out")));
        let name = a.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            name.starts_with(&format!(".log.csv.{}.", std::process::id()))
                && name.ends_with(".tmp"),
            "{name}"
        );
    }

    #[test]
    fn a_claim_owns_its_folder_and_refuses_or_replaces_earlier_outputs() {
        let dir = scratch("claim").join("nested/out");
        let outputs = ["summary.json", "log.csv", "frames/"];
        {
            let claim = OutDir::claim(&dir, &outputs, false).unwrap();
            assert_eq!(claim.path(), dir);
            assert_eq!(read_lock(&dir.join(LOCK_FILE)), Some(std::process::id()));
            fs::write(dir.join("summary.json"), b"{}").unwrap();
            fs::create_dir_all(dir.join("frames/wrist")).unwrap();
            fs::write(dir.join("frames/wrist/000030.png"), b"old").unwrap();
        }
        assert!(!dir.join(LOCK_FILE).exists());
        let error = OutDir::claim(&dir, &outputs, false).unwrap_err();
        let text = error.to_string();
        assert!(
            text.contains("summary.json")
                && text.contains("frames/")
                && text.contains("--overwrite"),
            "{text}"
        );
        assert!(!dir.join(LOCK_FILE).exists());
        fs::write(dir.join("notes.txt"), b"mine").unwrap();
        let claim = OutDir::claim(&dir, &outputs, true).unwrap();
        assert_eq!(entries(&dir), vec![LOCK_FILE, "notes.txt"]);
        // A second claim while the first lives.
        let error = OutDir::claim(&dir, &outputs, true).unwrap_err();
        assert!(matches!(error, OutputError::Locked { .. }), "{error}");
        drop(claim);
        assert_eq!(entries(&dir), vec!["notes.txt"]);
        // A stale lock from a process that is gone is taken over.
        fs::write(dir.join(LOCK_FILE), "4000000000\n").unwrap();
        if Path::new("/proc/self").exists() {
            drop(OutDir::claim(&dir, &outputs, false).unwrap());
        }
        // A folder named like an output file is not removed.
        fs::create_dir_all(dir.join("log.csv")).unwrap();
        let error = OutDir::claim(&dir, &outputs, true).unwrap_err();
        assert!(matches!(error, OutputError::NotAnOutput { .. }), "{error}");
        let _ = fs::remove_dir_all(dir.parent().unwrap().parent().unwrap());
    }

    #[test]
    fn a_claim_dropped_on_error_removes_the_folders_it_created_when_empty() {
        let root = scratch("claim-empty");
        fs::create_dir_all(&root).unwrap();
        let dir = root.join("a/b");
        drop(OutDir::claim(&dir, &["log.csv"], false).unwrap());
        assert_eq!(entries(&root), Vec::<String>::new());
        // A folder it did not create stays.
        fs::create_dir_all(&dir).unwrap();
        drop(OutDir::claim(&dir, &["log.csv"], false).unwrap());
        assert!(dir.is_dir());
        let _ = fs::remove_dir_all(&root);
    }
}
