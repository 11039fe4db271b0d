//! The learn mode's journal: every frame set the service receives is appended (and flushed)
//! to an MCAP file before it goes on to be inserted, so that a crash loses nothing.
//!
//! Layout of the journal directory:
//! - `journal-<first>.mcap`: frame sets numbered from `<first>` (12 digits) in arrival order,
//!   written by `vrm_mcap`'s [`RecordingWriter`] (`foxglove.RawImage`, lz4 chunks, one chunk
//!   flushed per frame set, every view stamped with its set's time so that the replay's sync
//!   regroups exactly the views the live sync put together). A new file is started at every
//!   start of the service and after every checkpoint.
//! - `checkpoint.json` ([`Checkpoint`]): which frame sets the roadmap file holds. It is
//!   written (atomically) *before* the roadmap file, naming both the new and the previous
//!   state; the roadmap's node count on restart says which of the two the file has.
//!
//! A restart replays every journaled frame set past the checkpoint ([`Journal::replay`]) and
//! deletes the files the checkpoint covers entirely.
//!
//! What each failure leaves, and what a restart makes of it (tests/crash.rs):
//! - a kill in the middle of an append: a file ending inside the frame set's chunk (a torn
//!   tail); every frame set before it is replayed, the torn one is lost, the next file
//!   continues the numbering;
//! - a kill between `checkpoint.json` and the roadmap file, or during the roadmap's save
//!   (written to a temporary file and renamed into place): the roadmap file has the previous
//!   state, which the checkpoint names, and the journal is replayed from there; the save's
//!   temporary file is removed at the start;
//! - a file damaged in the middle: the frame sets before the damage are replayed, the file is
//!   kept as `<name>.damaged`, and the damage is reported (counted, and in the status);
//! - a full disk: the failed append is cut back ([`JournalWriter::abandon`]) and the frame set
//!   is not learned, so that the roadmap never holds one the journal does not.
//!
//! Appends are flushed to the operating system, not synced to the disk: a killed process
//! loses nothing flushed, a power cut may lose the last seconds.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::status::with_causes;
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
    /// The file's length after the last frame set appended whole.
    good_len: u64,
}

/// What [`Journal::replay`] found.
#[derive(Debug, Default)]
pub struct Replay {
    /// Every journaled frame set numbered `covered` or later, with its number, in order.
    pub sets: Vec<(u64, FrameSet)>,
    /// The number the next frame set gets.
    pub next: u64,
    /// One line a file that was torn or damaged: what was replayed from it and why no more.
    pub damage: Vec<String>,
}

/// What [`Journal::read_file`] read from one file.
#[derive(Debug, Default)]
pub struct FileContents {
    /// The frame sets, in order.
    pub sets: Vec<FrameSet>,
    /// Why the reading stopped before the file's end, if it did.
    pub damage: Option<FileDamage>,
}

/// Why a journal file was not read to its end.
#[derive(Debug)]
pub struct FileDamage {
    /// A torn tail: the file ends inside a record (a kill or a full disk mid-append).
    pub torn: bool,
    /// What, and how many frame sets were read before it.
    pub reason: String,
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

    /// The frame sets of one file, in order, and what stopped the reading short.
    ///
    /// A file killed mid-append gives every frame set flushed before and notes the torn
    /// tail; a file too short to hold the MCAP header (killed at creation) is empty. A file
    /// unreadable from some record on (a bad chunk, a damaged header) gives the frame sets
    /// before that record and notes the damage; it is not an error, so that one damaged file
    /// does not keep the service from starting.
    pub fn read_file(&self, file: &JournalFile, options: &IngestOptions) -> Result<FileContents, JournalError> {
        let len = std::fs::metadata(&file.path).map_err(io(&file.path, "reading"))?.len();
        if len < 64 {
            return Ok(FileContents::default());
        }
        let mut reader = match FrameSetReader::open(&file.path, options.clone()) {
            Ok(r) => r,
            Err(e) => {
                let reason = format!("unreadable ({}): no frame set replayed from it", with_causes(&e));
                return Ok(FileContents { sets: Vec::new(), damage: Some(FileDamage { torn: false, reason }) });
            }
        };
        let mut sets = Vec::new();
        let mut damage = None;
        for item in reader.by_ref() {
            match item {
                Ok(fs) => sets.push(fs),
                Err(e) => {
                    let reason = format!(
                        "unreadable from frame set {} on ({}): {} frame sets replayed from it",
                        file.first + sets.len() as u64,
                        with_causes(&e),
                        sets.len()
                    );
                    damage = Some(FileDamage { torn: false, reason });
                    break;
                }
            }
        }
        if damage.is_none() {
            // An unfinished file ends at a record's end (no summary): only bytes past the
            // last whole record make a torn tail.
            let torn =
                reader.stats().diagnostics.iter().find(|d| d.code == "truncated" && d.offset.is_some_and(|o| o < len));
            if let Some(d) = torn {
                let reason = format!("torn tail ({}): {} frame sets replayed from it", d.message, sets.len());
                damage = Some(FileDamage { torn: true, reason });
            }
        }
        Ok(FileContents { sets, damage })
    }

    /// Every journaled frame set numbered `covered` or later, with its number, in order; the
    /// number the next frame set gets; and what was torn or damaged. A damaged file (not a
    /// torn tail, which every kill mid-append leaves) is renamed `<name>.damaged` and kept:
    /// the next file may take its number.
    pub fn replay(&self, covered: u64, options: &IngestOptions) -> Result<Replay, JournalError> {
        let mut out = Replay { next: covered, ..Replay::default() };
        let files = self.files()?;
        for (i, file) in files.iter().enumerate() {
            if files.get(i + 1).is_some_and(|n| n.first <= covered) {
                continue; // entirely covered
            }
            let contents = self.read_file(file, options)?;
            let count = contents.sets.len() as u64;
            for (k, fs) in contents.sets.into_iter().enumerate() {
                let seq = file.first + k as u64;
                if seq >= covered {
                    out.sets.push((seq, fs));
                }
            }
            out.next = out.next.max(file.first + count);
            if let Some(d) = contents.damage {
                let mut line = format!("journal {}: {}", file.path.display(), d.reason);
                if !d.torn {
                    let aside = file.path.with_extension("mcap.damaged");
                    std::fs::rename(&file.path, &aside).map_err(io(&file.path, "setting a damaged file aside"))?;
                    line.push_str(&format!("; kept as {}", aside.display()));
                }
                out.damage.push(line);
            }
        }
        Ok(out)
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
        Ok(JournalWriter { path, writer, next_seq: first, good_len: 0 })
    }
}

impl JournalWriter {
    /// Appends a frame set and flushes it to the file; returns its number. After an error
    /// the file may end inside the frame set: [`abandon`](Self::abandon) the writer.
    pub fn append(&mut self, fs: &FrameSet) -> Result<u64, JournalError> {
        let seq = self.next_seq;
        let err = |source| JournalError::Write { path: self.path.clone(), seq, source };
        // One instant for all views: the replay's sync regroups exactly this set's views.
        self.writer.write_frame_set_as_one_instant(fs).map_err(err)?;
        self.writer.flush().map_err(|source| JournalError::Write { path: self.path.clone(), seq, source })?;
        let len = std::fs::metadata(&self.path).map_err(io(&self.path, "reading the length of"))?.len();
        #[cfg(feature = "failpoints")]
        fail::fail_point!("journal-append-torn", |_| {
            // A kill in the middle of writing this frame set: the file ends half way into it.
            let mid = self.good_len + (len - self.good_len) / 2;
            let _ = std::fs::OpenOptions::new().write(true).open(&self.path).and_then(|f| f.set_len(mid));
            std::process::abort()
        });
        self.good_len = len;
        self.next_seq += 1;
        Ok(seq)
    }

    /// Closes a writer whose last append failed: the file is cut back to the frame sets
    /// appended whole (no summary), as a kill would have left it but without the torn tail.
    pub fn abandon(self) -> Result<(), JournalError> {
        let Self { path, writer, good_len, .. } = self;
        // mcap's writer writes its summary when dropped (errors ignored); the cut removes it.
        drop(writer);
        std::fs::OpenOptions::new()
            .write(true)
            .open(&path)
            .and_then(|f| f.set_len(good_len))
            .map_err(io(&path, "cutting back after a failed append"))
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
        let r = j.replay(0, &options()).unwrap();
        assert_eq!(r.next, 5);
        assert!(r.damage.is_empty(), "{:?}", r.damage);
        assert_eq!(r.sets.iter().map(|s| s.1.clone()).collect::<Vec<_>>(), (0..5).map(set).collect::<Vec<_>>());
        let next = r.next;
        let mut w = j.create(next).unwrap();
        w.append(&set(5)).unwrap();
        w.finish().unwrap();
        let r = j.replay(3, &options()).unwrap();
        assert_eq!(r.sets.iter().map(|s| s.0).collect::<Vec<_>>(), [3, 4, 5]);
        assert_eq!(r.next, 6);
        assert_eq!(j.prune(5).unwrap(), 1);
        assert_eq!(j.files().unwrap().len(), 1);
    }

    /// A journal of `n` sets in one unfinished file, and the file's length after each append.
    fn journal_of(n: i64) -> (tempfile::TempDir, Journal, Vec<u64>) {
        let dir = tempfile::tempdir().unwrap();
        let j = Journal::open(dir.path()).unwrap();
        let mut w = j.create(0).unwrap();
        let lens = (0..n)
            .map(|k| {
                w.append(&set(k)).unwrap();
                std::fs::metadata(w.path()).unwrap().len()
            })
            .collect();
        std::mem::forget(w); // as after a kill
        (dir, j, lens)
    }

    #[test]
    fn a_kill_at_any_byte_of_an_append_replays_every_set_before_it() {
        let (dir, _j, lens) = journal_of(5);
        let file = dir.path().join("journal-000000000000.mcap");
        let bytes = std::fs::read(&file).unwrap();
        assert_eq!(bytes.len() as u64, lens[4]);
        let mut last = 4;
        for cut in lens[3]..=lens[4] {
            let d = tempfile::tempdir().unwrap();
            std::fs::write(d.path().join("journal-000000000000.mcap"), &bytes[..cut as usize]).unwrap();
            let j = Journal::open(d.path()).unwrap();
            let r = j.replay(0, &options()).unwrap();
            let n = r.sets.len();
            // The fifth set is back only once its chunk is whole; never a set that is not one.
            assert!(n == 4 || n == 5, "cut at {cut}: {n} sets");
            assert!(n >= last, "cut at {cut}: {n} sets after {last} at a shorter cut");
            last = n;
            assert_eq!(
                r.sets.iter().map(|s| s.1.clone()).collect::<Vec<_>>(),
                (0..n as i64).map(set).collect::<Vec<_>>()
            );
            assert_eq!(r.sets.iter().map(|s| s.0).collect::<Vec<_>>(), (0..n as u64).collect::<Vec<_>>());
            assert_eq!(r.next, n as u64, "cut at {cut}");
            if cut > lens[3] && cut < lens[4] && n == 4 {
                assert_eq!(r.damage.len(), 1, "cut at {cut}: {:?}", r.damage);
                assert!(r.damage[0].contains("torn tail"), "{}", r.damage[0]);
            }
            // A torn tail is not set aside: the next file continues the numbering beside it.
            assert!(j.files().unwrap().len() == 1);
        }
        assert_eq!(last, 5);
        // After a cut half way into the fifth set, the restart's file continues at 4.
        let d = tempfile::tempdir().unwrap();
        let mid = (lens[3] + lens[4]) / 2;
        std::fs::write(d.path().join("journal-000000000000.mcap"), &bytes[..mid as usize]).unwrap();
        let j = Journal::open(d.path()).unwrap();
        let r = j.replay(0, &options()).unwrap();
        assert_eq!(r.next, 4);
        let mut w = j.create(r.next).unwrap();
        w.append(&set(40)).unwrap();
        w.finish().unwrap();
        let r = j.replay(0, &options()).unwrap();
        assert_eq!(r.sets.iter().map(|s| s.0).collect::<Vec<_>>(), [0, 1, 2, 3, 4]);
        assert_eq!(r.sets[4].1, set(40));
    }

    #[test]
    fn a_damaged_file_replays_the_sets_before_the_damage_and_is_kept_aside() {
        let (dir, j, lens) = journal_of(6);
        let file = dir.path().join("journal-000000000000.mcap");
        let mut bytes = std::fs::read(&file).unwrap();
        // Garbage over the middle of the third set's bytes.
        let mid = ((lens[1] + lens[2]) / 2) as usize;
        for b in &mut bytes[mid - 8..mid + 8] {
            *b ^= 0xA5;
        }
        std::fs::write(&file, &bytes).unwrap();
        let r = j.replay(0, &options()).unwrap();
        assert_eq!(r.sets.iter().map(|s| s.1.clone()).collect::<Vec<_>>(), (0..2).map(set).collect::<Vec<_>>());
        assert_eq!(r.next, 2);
        assert_eq!(r.damage.len(), 1, "{:?}", r.damage);
        assert!(r.damage[0].contains("unreadable from frame set 2 on"), "{}", r.damage[0]);
        assert!(r.damage[0].contains("kept as"), "{}", r.damage[0]);
        // Kept for the user under another name; the next file can take number 2.
        assert!(!file.exists());
        assert_eq!(std::fs::read(dir.path().join("journal-000000000000.mcap.damaged")).unwrap(), bytes);
        assert!(j.files().unwrap().is_empty());
        let mut w = j.create(r.next).unwrap();
        w.append(&set(2)).unwrap();
        w.finish().unwrap();
        let r = j.replay(0, &options()).unwrap();
        assert_eq!(r.sets.iter().map(|s| s.0).collect::<Vec<_>>(), [2]);
        assert!(r.damage.is_empty());
    }

    #[test]
    fn an_abandoned_writer_leaves_the_sets_appended_whole() {
        let dir = tempfile::tempdir().unwrap();
        let j = Journal::open(dir.path()).unwrap();
        let mut w = j.create(0).unwrap();
        for k in 0..3 {
            w.append(&set(k)).unwrap();
        }
        let path = w.path().to_path_buf();
        let whole = std::fs::metadata(&path).unwrap().len();
        // As after a failed append: bytes of a set that did not make it past the last one.
        {
            use std::io::Write as _;
            let mut f = std::fs::OpenOptions::new().append(true).open(&path).unwrap();
            f.write_all(&[0x06, 1, 2, 3]).unwrap();
        }
        w.abandon().unwrap();
        assert_eq!(std::fs::metadata(&path).unwrap().len(), whole);
        let r = j.replay(0, &options()).unwrap();
        assert_eq!(r.sets.iter().map(|s| s.1.clone()).collect::<Vec<_>>(), (0..3).map(set).collect::<Vec<_>>());
        assert!(r.damage.is_empty(), "{:?}", r.damage);
    }

    #[test]
    fn a_set_whose_views_were_stamped_apart_replays_as_the_same_views() {
        let view = |camera: &str, stamp_ns: i64, shade: u8| View {
            camera: camera.into(),
            stamp_ns,
            image: RgbImage::filled(4, 3, [shade, 0, 0]),
            tracked_points: None,
        };
        let joints = |k: f64| Some(JointState { names: vec!["j1".into()], positions: vec![k] });
        let ms = 1_000_000;
        // The live sync took `side` 5 ms after `front` into the first set (tolerance 10 ms);
        // it is nearer the second set's `front`, 1 ms later.
        let first = FrameSet {
            time_ns: 1000 * ms,
            views: vec![view("front", 1000 * ms, 1), view("side", 1005 * ms, 2)],
            joints: joints(0.1),
        };
        let second = FrameSet {
            time_ns: 1006 * ms,
            views: vec![view("front", 1006 * ms, 3), view("side", 1006 * ms, 4)],
            joints: joints(0.2),
        };
        let dir = tempfile::tempdir().unwrap();
        let j = Journal::open(dir.path()).unwrap();
        let mut w = j.create(0).unwrap();
        w.append(&first).unwrap();
        w.append(&second).unwrap();
        w.finish().unwrap();
        let r = j.replay(0, &options()).unwrap();
        let shades = |fs: &FrameSet| fs.views.iter().map(|v| (v.camera.clone(), v.image.get(0, 0))).collect::<Vec<_>>();
        assert_eq!(r.sets.len(), 2);
        for ((_, got), want) in r.sets.iter().zip([&first, &second]) {
            assert_eq!(got.time_ns, want.time_ns);
            assert_eq!(got.joints, want.joints);
            assert_eq!(shades(got), shades(want));
        }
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
