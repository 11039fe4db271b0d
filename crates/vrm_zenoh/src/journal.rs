//! The learn mode's journal: every frame set the service receives is appended (and flushed)
//! to an MCAP file before it goes on to be inserted, so that a crash loses nothing.
//!
//! Layout of the journal directory:
//! - `journal-<first>.mcap`: frame sets numbered from `<first>` (12 digits) in arrival order,
//!   written by `vrm_mcap`'s [`RecordingWriter`] (`foxglove.RawImage`, lz4 chunks, one chunk
//!   flushed per frame set). A new file is started at every start of the service and after
//!   every checkpoint.
//! - `checkpoint.json` ([`Checkpoint`]): which frame sets the roadmap file holds. It is
//!   written (atomically) *before* the roadmap file, naming both the new and the previous
//!   state; the roadmap's node count on restart says which of the two the file has.
//!
//! A restart replays every journaled frame set past the checkpoint ([`Journal::replay`]) and
//! deletes the files the checkpoint covers entirely.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use vrm_core::FrameSet;
use vrm_mcap::{ChunkCompression, FrameSetReader, ImageFormat, IngestOptions, RecordingWriter, WriterOptions};

/// A journal failure, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    /// A file or directory operation failed.
    #[error("journal {path}: {what}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done.
        what: &'static str,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// Writing a frame set failed.
    #[error("journal {path}: writing frame set {seq}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The frame set's number.
        seq: u64,
        /// The cause.
        #[source]
        source: vrm_mcap::WriteError,
    },
    /// Reading a journal file failed.
    #[error("journal {path}: reading")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: vrm_mcap::IngestError,
    },
    /// The checkpoint file cannot be parsed.
    #[error("journal {path}: {reason}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The checkpoint file is not a checkpoint's JSON, or one could not be written as JSON.
    #[error("journal {path}: checkpoint JSON")]
    CheckpointJson {
        /// The file.
        path: PathBuf,
        /// serde_json's error.
        #[source]
        source: serde_json::Error,
    },
}

/// Which journaled frame sets a roadmap file holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CheckpointState {
    /// The roadmap holds the journal's frame sets numbered below this.
    pub covered: u64,
    /// The roadmap's node count in that state.
    pub nodes: usize,
}

/// `checkpoint.json`: the state being written and the one before it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The state the roadmap file is being (or was) saved in.
    pub current: CheckpointState,
    /// The state before, which the roadmap file still has if the save did not complete.
    pub previous: CheckpointState,
}

impl Checkpoint {
    /// The frame sets the roadmap holds, given its node count (`None`: no roadmap file).
    pub fn covered(&self, nodes: Option<usize>, path: &Path) -> Result<u64, JournalError> {
        match nodes {
            None if self.current.nodes == 0 || self.previous.nodes == 0 => {
                Ok(if self.current.nodes == 0 { self.current.covered } else { self.previous.covered })
            }
            Some(n) if n == self.current.nodes => Ok(self.current.covered),
            Some(n) if n == self.previous.nodes => Ok(self.previous.covered),
            _ => Err(JournalError::Checkpoint {
                path: path.to_path_buf(),
                reason: format!(
                    "the roadmap has {} nodes, the checkpoint expects {} or {}: the roadmap file is not the one this journal belongs to",
                    nodes.map_or_else(|| "no".to_owned(), |n| n.to_string()),
                    self.current.nodes,
                    self.previous.nodes
                ),
            }),
        }
    }
}

fn io(path: &Path, what: &'static str) -> impl FnOnce(std::io::Error) -> JournalError {
    let path = path.to_path_buf();
    move |source| JournalError::Io { path, what, source }
}

/// Writes `bytes` to `path` atomically (temp file in the same directory, fsync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), JournalError> {
    use std::io::Write as _;
    let tmp = path.with_extension("tmp");
    let mut f = File::create(&tmp).map_err(io(&tmp, "creating"))?;
    f.write_all(bytes).map_err(io(&tmp, "writing"))?;
    f.sync_all().map_err(io(&tmp, "syncing"))?;
    std::fs::rename(&tmp, path).map_err(io(path, "renaming into place"))
}

/// The journal directory (see the [module docs](self)).
#[derive(Debug, Clone)]
pub struct Journal {
    dir: PathBuf,
}

/// An open journal file.
pub struct JournalWriter {
    path: PathBuf,
    writer: RecordingWriter<BufWriter<File>>,
    next_seq: u64,
}

impl std::fmt::Debug for JournalWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("JournalWriter").field("path", &self.path).field("next_seq", &self.next_seq).finish()
    }
}

/// A file of the journal.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JournalFile {
    /// Its path.
    pub path: PathBuf,
    /// The number of its first frame set.
    pub first: u64,
}

impl Journal {
    /// The journal in `dir` (created when missing).
    pub fn open(dir: &Path) -> Result<Self, JournalError> {
        std::fs::create_dir_all(dir).map_err(io(dir, "creating the directory"))?;
        Ok(Self { dir: dir.to_path_buf() })
    }

    /// The directory.
    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn checkpoint_path(&self) -> PathBuf {
        self.dir.join("checkpoint.json")
    }

    /// The checkpoint, when one was written.
    pub fn checkpoint(&self) -> Result<Option<Checkpoint>, JournalError> {
        let path = self.checkpoint_path();
        match std::fs::read(&path) {
            Ok(bytes) => {
                serde_json::from_slice(&bytes).map(Some).map_err(|source| JournalError::CheckpointJson { path, source })
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io(&path, "reading")(e)),
        }
    }

    /// Writes the checkpoint (atomically).
    pub fn write_checkpoint(&self, checkpoint: &Checkpoint) -> Result<(), JournalError> {
        let path = self.checkpoint_path();
        let bytes = serde_json::to_vec_pretty(checkpoint)
            .map_err(|source| JournalError::CheckpointJson { path: path.clone(), source })?;
        write_atomic(&path, &bytes)
    }

    /// The journal files, by first frame set.
    pub fn files(&self) -> Result<Vec<JournalFile>, JournalError> {
        let mut files = Vec::new();
        for entry in std::fs::read_dir(&self.dir).map_err(io(&self.dir, "listing"))? {
            let entry = entry.map_err(io(&self.dir, "listing"))?;
            let name = entry.file_name();
            let Some(first) = name
                .to_str()
                .and_then(|n| n.strip_prefix("journal-"))
                .and_then(|n| n.strip_suffix(".mcap"))
                .and_then(|n| n.parse::<u64>().ok())
            else {
                continue;
            };
            files.push(JournalFile { path: entry.path(), first });
        }
        files.sort_by_key(|f| f.first);
        Ok(files)
    }

    /// The frame sets of one file, in order. A file killed mid-write gives every frame set
    /// flushed before; a file too short to hold the MCAP header (killed at creation) is empty.
    pub fn read_file(&self, file: &JournalFile, options: &IngestOptions) -> Result<Vec<FrameSet>, JournalError> {
        let len = std::fs::metadata(&file.path).map_err(io(&file.path, "reading"))?.len();
        if len < 64 {
            return Ok(Vec::new());
        }
        let reader = FrameSetReader::open(&file.path, options.clone())
            .map_err(|source| JournalError::Read { path: file.path.clone(), source })?;
        reader.collect::<Result<Vec<_>, _>>().map_err(|source| JournalError::Read { path: file.path.clone(), source })
    }

    /// Every journaled frame set numbered `covered` or later, with its number, in order;
    /// also the number the next frame set gets.
    pub fn replay(&self, covered: u64, options: &IngestOptions) -> Result<(Vec<(u64, FrameSet)>, u64), JournalError> {
        let mut out = Vec::new();
        let mut next = covered;
        let files = self.files()?;
        for (i, file) in files.iter().enumerate() {
            if files.get(i + 1).is_some_and(|n| n.first <= covered) {
                continue; // entirely covered
            }
            let sets = self.read_file(file, options)?;
            let count = sets.len() as u64;
            for (k, fs) in sets.into_iter().enumerate() {
                let seq = file.first + k as u64;
                if seq >= covered {
                    out.push((seq, fs));
                }
            }
            next = next.max(file.first + count);
        }
        Ok((out, next))
    }

    /// Deletes the files holding only frame sets numbered below `covered`.
    pub fn prune(&self, covered: u64) -> Result<usize, JournalError> {
        let files = self.files()?;
        let mut removed = 0;
        for pair in files.windows(2) {
            if pair[1].first <= covered {
                std::fs::remove_file(&pair[0].path).map_err(io(&pair[0].path, "deleting"))?;
                removed += 1;
            }
        }
        Ok(removed)
    }

    /// Starts a new file whose first frame set is numbered `first`.
    pub fn create(&self, first: u64) -> Result<JournalWriter, JournalError> {
        let path = self.dir.join(format!("journal-{first:012}.mcap"));
        let file = File::create(&path).map_err(io(&path, "creating"))?;
        let options = WriterOptions {
            image_format: ImageFormat::FoxgloveRaw,
            compression: ChunkCompression::Lz4,
            ..WriterOptions::default()
        };
        let writer = RecordingWriter::new(BufWriter::new(file), options).map_err(|source| JournalError::Write {
            path: path.clone(),
            seq: first,
            source,
        })?;
        Ok(JournalWriter { path, writer, next_seq: first })
    }
}

impl JournalWriter {
    /// Appends a frame set and flushes it to the file; returns its number.
    pub fn append(&mut self, fs: &FrameSet) -> Result<u64, JournalError> {
        let seq = self.next_seq;
        let err = |source| JournalError::Write { path: self.path.clone(), seq, source };
        self.writer.write_frame_set(fs).map_err(err)?;
        self.writer.flush().map_err(|source| JournalError::Write { path: self.path.clone(), seq, source })?;
        self.next_seq += 1;
        Ok(seq)
    }

    /// The number the next frame set gets.
    #[must_use]
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// The file.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes the summary and closes the file.
    pub fn finish(self) -> Result<(), JournalError> {
        let path = self.path.clone();
        self.writer.finish().map(drop).map_err(|source| JournalError::Write { path, seq: self.next_seq, source })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vrm_core::{JointState, RgbImage, View};

    fn set(k: i64) -> FrameSet {
        let t = 1_000_000_000 + k * 100_000_000;
        FrameSet {
            time_ns: t,
            views: vec![View {
                camera: "top".into(),
                stamp_ns: t,
                image: RgbImage::filled(4, 3, [k as u8, 1, 2]),
                tracked_points: None,
            }],
            joints: Some(JointState { names: vec!["j1".into()], positions: vec![k as f64 * 0.1] }),
        }
    }

    fn options() -> IngestOptions {
        let mut o = IngestOptions::default();
        o.sync.tolerance_ns = Some(10_000_000);
        o
    }

    #[test]
    fn unfinished_file_replays_every_flushed_set_and_checkpoints_skip() {
        let dir = tempfile::tempdir().unwrap();
        let j = Journal::open(dir.path()).unwrap();
        let mut w = j.create(0).unwrap();
        for k in 0..5 {
            assert_eq!(w.append(&set(k)).unwrap(), k as u64);
        }
        // Not finished: as after a SIGKILL (the BufWriter is flushed per set).
        std::mem::forget(w);
        let (sets, next) = j.replay(0, &options()).unwrap();
        assert_eq!(next, 5);
        assert_eq!(sets.iter().map(|s| s.1.clone()).collect::<Vec<_>>(), (0..5).map(set).collect::<Vec<_>>());
        let mut w = j.create(next).unwrap();
        w.append(&set(5)).unwrap();
        w.finish().unwrap();
        let (sets, next) = j.replay(3, &options()).unwrap();
        assert_eq!(sets.iter().map(|s| s.0).collect::<Vec<_>>(), [3, 4, 5]);
        assert_eq!(next, 6);
        assert_eq!(j.prune(5).unwrap(), 1);
        assert_eq!(j.files().unwrap().len(), 1);
    }

    #[test]
    fn checkpoint_says_which_state_the_roadmap_has() {
        let c = Checkpoint {
            current: CheckpointState { covered: 120, nodes: 100 },
            previous: CheckpointState { covered: 70, nodes: 50 },
        };
        let p = Path::new("x");
        assert_eq!(c.covered(Some(100), p).unwrap(), 120);
        assert_eq!(c.covered(Some(50), p).unwrap(), 70);
        assert!(c.covered(Some(77), p).is_err());
        let fresh =
            Checkpoint { current: CheckpointState { covered: 40, nodes: 40 }, previous: CheckpointState::default() };
        assert_eq!(fresh.covered(None, p).unwrap(), 0);
        assert_eq!(fresh.covered(Some(40), p).unwrap(), 40);
    }
}
