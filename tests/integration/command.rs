//! The `servocell` binary as a child process, for the tests of the command
//! line (`cli`) and of the `rerun` feature (tests/rerun.rs, a binary of its
//! own): running and spawning it, signalling it, waiting on it, and the
//! folders and files it leaves.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Instant;

use crate::common::{WAIT_LIMIT, wait_until};

/// Runs `servocell ARGS` to its end.
pub fn servocell(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servocell"))
        .args(args)
        .output()
        .expect("the servocell binary runs")
}

/// Fails the test with the command's stderr unless it exited with 0.
pub fn assert_succeeded(result: &Output) {
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
}

/// A fresh folder under the system temp dir, unique to this test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("servocell-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Starts `servocell ARGS --out OUT`, waits until `ready(OUT)` holds (the
/// child is in the state to interrupt, `what` naming it), sends it SIGINT,
/// and checks it ended as an interrupted run: exit code 130.
pub fn interrupt_when(args: &[&str], out: &Path, what: &str, ready: impl Fn(&Path) -> bool) {
    let mut child = spawn(args, out);
    wait_for(&mut child, what, || ready(out));
    signal(&child, "INT");
    let result = child.wait_with_output().unwrap();
    assert_eq!(
        result.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
}

/// The stereo scenario of the assets folder.
pub fn stereo_asset() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/stereo.toml")
        .display()
        .to_string()
}

/// Every temporary, partial or lock file under `dir`, recursively.
pub fn leftovers(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let name = entry.file_name().to_string_lossy().to_string();
            if path.is_dir() {
                stack.push(path);
            } else if name.ends_with(".tmp")
                || name.ends_with(".partial")
                || name == ".servocell.lock"
                || name.contains("write-probe")
            {
                found.push(path);
            }
        }
    }
    found
}

/// Starts `servocell ARGS --out OUT` and returns the child.
pub fn spawn(args: &[&str], out: &Path) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_servocell"))
        .args(args)
        .args(["--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

pub fn signal(child: &std::process::Child, name: &str) {
    let status = Command::new("kill")
        .args([format!("-{name}"), child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

/// Waits until `ready` holds: the child is in the state the test acts on,
/// `what` naming it. Polls against a deadline ([`WAIT_LIMIT`], a bound on
/// a hang only, never a measure); fails at once, with the child's stderr,
/// when the child ends first, and kills the child when the wait fails.
pub fn wait_for(child: &mut std::process::Child, what: &str, ready: impl Fn() -> bool) {
    let waited = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        wait_until(Instant::now() + WAIT_LIMIT, what, || {
            if ready() {
                return true;
            }
            if let Some(status) = child.try_wait().unwrap() {
                let mut stderr = String::new();
                if let Some(pipe) = child.stderr.as_mut() {
                    let _ = std::io::Read::read_to_string(pipe, &mut stderr);
                }
                panic!("servocell ended ({status}) while the test waited for {what}:\n{stderr}");
            }
            false
        });
    }));
    if let Err(panic) = waited {
        let _ = child.kill();
        let _ = child.wait();
        std::panic::resume_unwind(panic);
    }
}

/// Whether the run writing into `out` has saved frame set `index` as PNG
/// under frames/ (in any camera's folder; a PNG is written under a
/// temporary name and renamed, so it is there only once whole).
pub fn saved_frame(out: &Path, index: u64) -> bool {
    let name = format!("{index:06}.png");
    std::fs::read_dir(out.join("frames")).is_ok_and(|cameras| {
        cameras
            .flatten()
            .any(|camera| camera.path().join(&name).is_file())
    })
}
