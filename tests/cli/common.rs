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

/// Rewrites the recording `src` into `dst` with its images as `format`, each frame set
/// passed through `edit` first (frame sets without joints or tracked points are read
/// too, as a rig records them); returns the number of frame sets.
pub fn rewrite_recording(
    src: &Path,
    dst: &Path,
    format: vrm_mcap::writer::ImageFormat,
    mut edit: impl FnMut(&mut vrm_core::FrameSet),
) -> usize {
    use vrm_mcap::writer::{RecordingWriter, WriterOptions};
    let mut options = vrm_mcap::IngestOptions::default();
    options.sync.require_joints = false;
    options.sync.require_tracked_points = false;
    let file = std::fs::File::create(dst).expect("creating the rewritten recording");
    let options_out = WriterOptions { image_format: format, ..WriterOptions::default() };
    let mut w = RecordingWriter::new(std::io::BufWriter::new(file), options_out).expect("an MCAP writer");
    let mut n = 0;
    for fs in vrm_mcap::FrameSetReader::open(src, options).expect("reading the recording") {
        let mut fs = fs.expect("a frame set");
        edit(&mut fs);
        w.write_frame_set(&fs).expect("writing a frame set");
        n += 1;
    }
    w.finish().expect("finishing the recording");
    n
}

/// Runs the pinned Python with `args` and parses its standard output as JSON.
pub fn python_json(args: &[PathBuf]) -> serde_json::Value {
    let out = Command::new(python()).args(args).output().expect("running python");
    assert!(
        out.status.success(),
        "{:?} failed:\nstdout:\n{}\nstderr:\n{}",
        args,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the script prints JSON")
}

/// The Python of the interop checks (rerun-sdk, OMPL): `$VRM_PYTHON`, else `<repo>/.venv/bin/python`.
pub fn python() -> PathBuf {
    let hint = format!(
        "create the venv with `bash {}/scripts/python-env.sh` (it prints the interpreter to set as VRM_PYTHON)",
        repo().display()
    );
    if let Some(p) = std::env::var_os("VRM_PYTHON") {
        let p = PathBuf::from(p);
        assert!(p.exists(), "VRM_PYTHON={} does not exist; {hint}", p.display());
        return p;
    }
    let p = repo().join(".venv/bin/python");
    assert!(p.exists(), "no Python for the interop checks (VRM_PYTHON unset, {} missing): {hint}", p.display());
    p
}
