//! Helpers shared by the end-to-end tests.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `vrm` with the given arguments (quiet progress) and returns its output.
pub fn vrm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vrm")).args(args).current_dir(repo()).output().expect("running the vrm binary")
}

/// Runs `vrm` and asserts it succeeded; returns stdout.
pub fn vrm_ok(args: &[&str]) -> String {
    let out = vrm(args);
    assert!(
        out.status.success(),
        "vrm {args:?} failed with {}:\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 stdout")
}

/// Runs `vrm`, asserts it failed, and returns stderr.
pub fn vrm_err(args: &[&str]) -> String {
    let out = vrm(args);
    assert!(
        !out.status.success(),
        "vrm {args:?} should have failed:\nstdout:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8(out.stderr).expect("utf-8 stderr")
}

/// A path as a `&str` argument.
pub fn arg(path: &Path) -> &str {
    path.to_str().expect("utf-8 temp path")
}
