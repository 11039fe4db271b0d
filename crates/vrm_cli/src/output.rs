//! Writing results: stdout that tolerates a closed pipe, and atomic file output.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context as _;

/// True when the error chain ends in a broken pipe (e.g. `vrm inspect ... | head`).
pub fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|cause| {
        cause.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Prints a line to stdout, returning the IO error (a broken pipe is handled by `main`).
pub fn print_line(line: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{line}")?;
    out.flush()?;
    Ok(())
}

/// Prints a value as one line of JSON.
pub fn print_json(value: &impl serde::Serialize) -> anyhow::Result<()> {
    let text = serde_json::to_string(value).context("serialising the JSON output")?;
    print_line(&text)
}

/// A file written next to its destination and renamed into place on [`AtomicFile::commit`],
/// so a failed or interrupted run never leaves a half-written output behind.
pub struct AtomicFile {
    dest: PathBuf,
    file: std::io::BufWriter<tempfile::NamedTempFile>,
}

impl AtomicFile {
    /// Creates the temporary file beside `dest`.
    pub fn create(dest: &Path) -> anyhow::Result<Self> {
        let dir = dest.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or_else(|| Path::new("."));
        if !dir.is_dir() {
            anyhow::bail!("output folder {} does not exist", dir.display());
        }
        let mut builder = tempfile::Builder::new();
        builder.prefix(".vrm-partial-");
        // A finished output is an ordinary file (the temporary file's default is 0600).
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            builder.permissions(std::fs::Permissions::from_mode(0o644));
        }
        let temp =
            builder.tempfile_in(dir).with_context(|| format!("creating a temporary file in {}", dir.display()))?;
        Ok(Self { dest: dest.to_path_buf(), file: std::io::BufWriter::new(temp) })
    }

    /// The writer to fill.
    pub fn writer(&mut self) -> &mut std::io::BufWriter<tempfile::NamedTempFile> {
        &mut self.file
    }

    /// Flushes, syncs and renames the file into place.
    pub fn commit(self) -> anyhow::Result<()> {
        let dest = self.dest;
        let temp = self
            .file
            .into_inner()
            .map_err(std::io::IntoInnerError::into_error)
            .with_context(|| format!("writing {}", dest.display()))?;
        temp.as_file().sync_all().with_context(|| format!("syncing {}", dest.display()))?;
        temp.persist(&dest)
            .map_err(|e| e.error)
            .with_context(|| format!("moving the finished file to {}", dest.display()))?;
        Ok(())
    }
}
