//! The roadmap file container: a versioned, checksummed list of tagged sections, written
//! atomically (temporary file in the same folder, synced, renamed into place).
//!
//! Layout (all integers little endian):
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 8 | magic `VRMROADM` |
//! | 8 | 4 | format version |
//! | 12 | 4 | number of sections `s` |
//! | 16 | 24·s | directory: tag (4 bytes ASCII), reserved u32, offset u64, length u64 |
//! | … | … | section payloads, each starting on an 8-byte boundary |
//! | end − 16 | 4 | CRC-32 of everything after the magic up to here (the whole file) |
//! | end − 12 | 4 | CRC-32 of the index: the header after the magic, the directory and the `CRCS` section; 0 in files written before it |
//! | end − 8 | 8 | magic `VRMEND\0\0` |
//!
//! The last section, `CRCS`, holds the CRC-32 of every [`CHUNK`]-byte piece of every other
//! section (a `u64` chunk size, then the pieces' CRCs as `u32`, section after section in
//! directory order). With it a reader can open a file without reading all of it
//! ([`MappedFile`]: the file is memory-mapped, the index is checked on opening, and each
//! piece of a section is checked the first time it is used), and check pieces in parallel.
//! Readers that do not know `CRCS` ignore it (sections are found by tag) and check the
//! whole-file CRC as before; a file without it (or with a 0 index CRC) is checked whole
//! on opening.
//!
//! A file that is cut short misses the end magic and is reported as truncated with its
//! length; any flipped bit fails a checksum (the whole-file one for [`decode`] and
//! [`read`]; for a [`MappedFile`], the index on opening or the piece when it is checked,
//! an error naming the section); another format version is named in the error.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;

use rayon::prelude::*;

use super::codec::Piece;

const MAGIC: &[u8; 8] = b"VRMROADM";
const END_MAGIC: &[u8; 8] = b"VRMEND\0\0";
const HEADER: usize = 16;
const DIR_ENTRY: usize = 24;
const TRAILER: usize = 16;
/// A section's tag and its bytes in the file.
type Entry = ([u8; 4], std::ops::Range<usize>);
/// A section's pieces' stored checksums and their check states.
type Pieces = (Vec<u32>, Vec<AtomicU8>);

/// The tag of the section of piece checksums.
pub const CRCS_TAG: [u8; 4] = *b"CRCS";
/// Bytes per checksummed piece of a section (the last piece of a section may be shorter).
pub const CHUNK: usize = 1 << 16;

/// Errors reading or writing a roadmap file; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum RoadmapFileError {
    /// The file could not be read or written.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file does not start with the roadmap magic.
    #[error("{path}: not a vrm roadmap file (no VRMROADM magic)")]
    NotARoadmap {
        /// The file.
        path: PathBuf,
    },
    /// The file was written by another format version.
    #[error("{path}: roadmap format version {found}, but this vrm reads version {expected}; rebuild the roadmap with `vrm build`")]
    Version {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// Version this build reads.
        expected: u32,
    },
    /// The file ends early.
    #[error("{path}: truncated roadmap file ({len} bytes): {what}")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Its length.
        len: u64,
        /// What is missing.
        what: String,
    },
    /// The checksum does not match the content.
    #[error("{path}: roadmap file is corrupted: checksum {found:08x} != stored {stored:08x}")]
    Checksum {
        /// The file.
        path: PathBuf,
        /// Computed over the content.
        found: u32,
        /// Stored in the trailer.
        stored: u32,
    },
    /// A piece of a section does not match its checksum (found when the piece is
    /// first used, for a [`MappedFile`]).
    #[error("{path}: roadmap file is corrupted: section {tag}, bytes {start}..{end}: checksum {found:08x} != stored {stored:08x}")]
    SectionChecksum {
        /// The file.
        path: PathBuf,
        /// The section's tag (`index` for the header, directory and piece checksums).
        tag: String,
        /// First byte of the piece, in the section.
        start: usize,
        /// End of the piece, in the section.
        end: usize,
        /// Computed over the piece.
        found: u32,
        /// Stored in the file.
        stored: u32,
    },
    /// A section is missing or its content does not decode.
    #[error("{path}: section {tag}: {what}")]
    Section {
        /// The file.
        path: PathBuf,
        /// The section's tag.
        tag: String,
        /// What is wrong.
        what: String,
    },
    /// A section's content is rejected by the decoder of what it holds (JSON, the codec,
    /// the feature matrix, the graph): the decoder's error is the source.
    #[error("{path}: section {tag} does not decode")]
    SectionContent {
        /// The file.
        path: PathBuf,
        /// The section's tag.
        tag: String,
        /// The decoder's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The roadmap's header could not be encoded as JSON for `path`.
    #[error("{path}: encoding the roadmap's header")]
    Header {
        /// The file being written.
        path: PathBuf,
        /// serde_json's error.
        #[source]
        source: serde_json::Error,
    },
}

/// One tagged section of a roadmap file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Section {
    /// Four ASCII bytes naming the content.
    pub tag: [u8; 4],
    /// The content.
    pub data: Vec<u8>,
}

/// The content of a section being written: bytes, or pieces written one after the other
/// (a section encoded around the roadmap's large arrays, which are never copied to be
/// saved: see [`PieceEncoder`](super::codec::PieceEncoder)).
#[derive(Debug, Clone, Copy)]
pub enum Body<'a> {
    /// Bytes as they are.
    Bytes(&'a [u8]),
    /// Pieces, in order.
    Pieces(&'a [Piece<'a>]),
}

impl Body<'_> {
    fn len(&self) -> usize {
        match self {
            Self::Bytes(b) => b.len(),
            Self::Pieces(p) => p.iter().map(Piece::len).sum(),
        }
    }

    fn write(&self, put: &mut dyn FnMut(&[u8]) -> std::io::Result<()>) -> std::io::Result<()> {
        match self {
            Self::Bytes(b) => put(b),
            Self::Pieces(pieces) => pieces.iter().try_for_each(|p| p.write(put)),
        }
    }
}

/// Encodes sections into the file layout.
#[must_use]
pub fn encode(version: u32, sections: &[Section]) -> Vec<u8> {
    let bodies: Vec<([u8; 4], Body<'_>)> = sections.iter().map(|s| (s.tag, Body::Bytes(&s.data))).collect();
    let mut out = Vec::new();
    // Writing into a Vec cannot fail.
    let _ = write_to(&mut out, version, &bodies);
    out
}

/// Writes the file layout to `out`, section by section (no copy of the whole file is
/// made), computing the checksums as it goes; the `CRCS` section of piece checksums is
/// added last.
pub fn write_to(out: &mut impl Write, version: u32, sections: &[([u8; 4], Body<'_>)]) -> std::io::Result<()> {
    let pieces: usize = sections.iter().map(|(_, b)| b.len().div_ceil(CHUNK)).sum();
    let crcs_len = 8 + 4 * pieces;
    let count = sections.len() + 1;
    let dir_end = HEADER + DIR_ENTRY * count;
    let mut offsets = Vec::with_capacity(count);
    let mut at = align8(dir_end);
    for len in sections.iter().map(|(_, b)| b.len()).chain([crcs_len]) {
        offsets.push(at);
        at = align8(at + len);
    }
    let mut head = Vec::with_capacity(dir_end);
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&version.to_le_bytes());
    head.extend_from_slice(&(count as u32).to_le_bytes());
    let tags_lens = sections.iter().map(|(t, b)| (*t, b.len())).chain([(CRCS_TAG, crcs_len)]);
    for ((tag, len), &off) in tags_lens.zip(&offsets) {
        head.extend_from_slice(&tag);
        head.extend_from_slice(&0u32.to_le_bytes());
        head.extend_from_slice(&(off as u64).to_le_bytes());
        head.extend_from_slice(&(len as u64).to_le_bytes());
    }
    // The whole-file checksum covers everything after the magic; the index checksum the
    // header after the magic, the directory and the piece checksums.
    let mut whole = crc32fast::Hasher::new();
    let mut index = crc32fast::Hasher::new();
    out.write_all(&head)?;
    whole.update(&head[MAGIC.len()..]);
    index.update(&head[MAGIC.len()..]);
    let mut crcs: Vec<u8> = Vec::with_capacity(crcs_len);
    crcs.extend_from_slice(&(CHUNK as u64).to_le_bytes());
    let mut written = dir_end;
    let zeros = [0u8; 8];
    for ((_, body), &off) in sections.iter().zip(&offsets) {
        out.write_all(&zeros[..off - written])?;
        whole.update(&zeros[..off - written]);
        let mut piece = crc32fast::Hasher::new();
        let mut fill = 0usize;
        let mut put = |mut bytes: &[u8]| -> std::io::Result<()> {
            whole.update(bytes);
            out.write_all(bytes)?;
            while !bytes.is_empty() {
                let take = (CHUNK - fill).min(bytes.len());
                piece.update(&bytes[..take]);
                fill += take;
                bytes = &bytes[take..];
                if fill == CHUNK {
                    let done = std::mem::replace(&mut piece, crc32fast::Hasher::new());
                    crcs.extend_from_slice(&done.finalize().to_le_bytes());
                    fill = 0;
                }
            }
            Ok(())
        };
        body.write(&mut put)?;
        if fill > 0 {
            crcs.extend_from_slice(&piece.finalize().to_le_bytes());
        }
        written = off + body.len();
    }
    let off = offsets[count - 1];
    out.write_all(&zeros[..off - written])?;
    whole.update(&zeros[..off - written]);
    out.write_all(&crcs)?;
    whole.update(&crcs);
    index.update(&crcs);
    written = off + crcs.len();
    out.write_all(&zeros[..at - written])?;
    whole.update(&zeros[..at - written]);
    let mut trailer = Vec::with_capacity(TRAILER);
    trailer.extend_from_slice(&whole.finalize().to_le_bytes());
    trailer.extend_from_slice(&index.finalize().to_le_bytes());
    trailer.extend_from_slice(END_MAGIC);
    out.write_all(&trailer)
}

/// Decodes a file's bytes into its sections (the `CRCS` section of piece checksums is
/// not returned), checking magic, version, length and the whole-file checksum.
pub fn decode(path: &Path, bytes: &[u8], version: u32) -> Result<Vec<Section>, RoadmapFileError> {
    check_frame(path, bytes, version)?;
    let stored = u32_at(bytes, bytes.len() - TRAILER);
    let computed = whole_crc(bytes);
    if computed != stored {
        return Err(RoadmapFileError::Checksum { path: path.to_path_buf(), found: computed, stored });
    }
    let sections = directory(path, bytes)?;
    check_index(path, bytes, &sections)?;
    Ok(sections
        .into_iter()
        .filter(|(tag, _)| *tag != CRCS_TAG)
        .map(|(tag, range)| Section { tag, data: bytes[range].to_vec() })
        .collect())
}

/// Checks the magic, the version and the end marker.
fn check_frame(path: &Path, bytes: &[u8], version: u32) -> Result<(), RoadmapFileError> {
    let len = bytes.len() as u64;
    let truncated = |what: &str| RoadmapFileError::Truncated { path: path.to_path_buf(), len, what: what.to_string() };
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        if bytes.len() < 8 && MAGIC.starts_with(bytes) && !bytes.is_empty() {
            return Err(truncated("the header is incomplete"));
        }
        return Err(RoadmapFileError::NotARoadmap { path: path.to_path_buf() });
    }
    if bytes.len() < HEADER {
        return Err(truncated("the header is incomplete"));
    }
    let found = u32_at(bytes, 8);
    if found != version {
        return Err(RoadmapFileError::Version { path: path.to_path_buf(), found, expected: version });
    }
    if bytes.len() < HEADER + TRAILER || &bytes[bytes.len() - 8..] != END_MAGIC {
        return Err(truncated("the end marker is missing"));
    }
    Ok(())
}

/// The CRC-32 of everything after the magic up to the trailer, in parallel pieces.
fn whole_crc(bytes: &[u8]) -> u32 {
    let body = &bytes[MAGIC.len()..bytes.len() - TRAILER];
    let parts: Vec<crc32fast::Hasher> = body
        .par_chunks(CHUNK)
        .map(|c| {
            let mut h = crc32fast::Hasher::new();
            h.update(c);
            h
        })
        .collect();
    let mut all = crc32fast::Hasher::new();
    for p in &parts {
        all.combine(p);
    }
    all.finalize()
}

/// Checks the index checksum of a file with a `CRCS` section; returns whether it has one.
fn check_index(path: &Path, bytes: &[u8], sections: &[Entry]) -> Result<bool, RoadmapFileError> {
    let Some((_, r)) = sections.iter().find(|(t, _)| *t == CRCS_TAG) else {
        return Ok(false);
    };
    let dir_end = HEADER + DIR_ENTRY * sections.len();
    let mut index = crc32fast::Hasher::new();
    index.update(&bytes[MAGIC.len()..dir_end]);
    index.update(&bytes[r.clone()]);
    let found = index.finalize();
    let stored = u32_at(bytes, bytes.len() - TRAILER + 4);
    if found != stored {
        return Err(RoadmapFileError::SectionChecksum {
            path: path.to_path_buf(),
            tag: "index".into(),
            start: 0,
            end: dir_end,
            found,
            stored,
        });
    }
    Ok(true)
}

/// The directory: each section's tag and byte range, checked to lie inside the file.
fn directory(path: &Path, bytes: &[u8]) -> Result<Vec<Entry>, RoadmapFileError> {
    let len = bytes.len() as u64;
    let body_end = bytes.len() - TRAILER;
    let count = u32_at(bytes, 12) as usize;
    let dir_end =
        count.checked_mul(DIR_ENTRY).and_then(|d| d.checked_add(HEADER)).filter(|&d| d <= body_end).ok_or_else(
            || RoadmapFileError::Truncated {
                path: path.to_path_buf(),
                len,
                what: "the section directory is incomplete".into(),
            },
        )?;
    let mut sections = Vec::with_capacity(count);
    for i in 0..count {
        let e = HEADER + i * DIR_ENTRY;
        let mut tag = [0u8; 4];
        tag.copy_from_slice(&bytes[e..e + 4]);
        let off = u64_at(bytes, e + 8);
        let n = u64_at(bytes, e + 16);
        let range = usize::try_from(off)
            .ok()
            .zip(usize::try_from(n).ok())
            .and_then(|(o, n)| Some(o..o.checked_add(n)?))
            .filter(|r| r.start >= dir_end && r.end <= body_end)
            .ok_or_else(|| RoadmapFileError::Section {
                path: path.to_path_buf(),
                tag: tag_name(tag),
                what: format!("offset {off} + length {n} lies outside the file"),
            })?;
        sections.push((tag, range));
    }
    Ok(sections)
}

/// A roadmap file opened without reading all of it: memory-mapped, its frame and index
/// checked on opening, each [`CHUNK`]-byte piece of a section checked against its
/// checksum the first time it is asked for ([`check`](Self::check)); a file written
/// before piece checksums existed is checked whole on opening.
///
/// The map is read-only and private to this process; as with any memory-mapped file,
/// another process truncating or rewriting the file in place while it is open is not
/// supported (vrm itself replaces roadmap files atomically, by renaming a new file over
/// the old one, which leaves an open map intact).
pub struct MappedFile {
    path: PathBuf,
    map: memmap2::Mmap,
    sections: Vec<Entry>,
    /// Per section: its pieces' stored checksums and whether each was checked (0 not
    /// yet, 1 good, 2 bad); `None` when the whole file was checked on opening.
    pieces: Option<Vec<Pieces>>,
}

impl std::fmt::Debug for MappedFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MappedFile")
            .field("path", &self.path)
            .field("len", &self.map.len())
            .field("sections", &self.sections.iter().map(|(t, r)| (tag_name(*t), r.len())).collect::<Vec<_>>())
            .finish_non_exhaustive()
    }
}

impl MappedFile {
    /// Maps `path` and checks its frame (magic, version, end marker), its directory and
    /// its index checksum (or, for a file without piece checksums, the whole file).
    pub fn open(path: &Path, version: u32) -> Result<Arc<Self>, RoadmapFileError> {
        let io = |source| RoadmapFileError::Io { path: path.to_path_buf(), source };
        let file = std::fs::File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        if len < (HEADER + TRAILER) as u64 {
            // Too short to map usefully; the checks name what is missing.
            let bytes = std::fs::read(path).map_err(io)?;
            check_frame(path, &bytes, version)?;
            return Err(RoadmapFileError::Truncated { path: path.to_path_buf(), len, what: "no section fits".into() });
        }
        // SAFETY: the map is read-only and private; the file is not modified through it.
        // See the type's docs for files changed by other processes while mapped.
        #[allow(unsafe_code)]
        let map = unsafe { memmap2::MmapOptions::new().map(&file) }.map_err(io)?;
        let bytes: &[u8] = &map;
        check_frame(path, bytes, version)?;
        let whole = |bytes: &[u8]| {
            let stored = u32_at(bytes, bytes.len() - TRAILER);
            let found = whole_crc(bytes);
            if found == stored {
                Ok(())
            } else {
                Err(RoadmapFileError::Checksum { path: path.to_path_buf(), found, stored })
            }
        };
        let sections = match directory(path, bytes) {
            Ok(s) => s,
            Err(e) => {
                // A damaged directory is reported as the corruption it is.
                whole(bytes)?;
                return Err(e);
            }
        };
        let pieces = if check_index(path, bytes, &sections)? {
            let crcs = sections.iter().find(|(t, _)| *t == CRCS_TAG).map_or(&[][..], |(_, r)| &bytes[r.clone()]);
            Some(piece_table(path, crcs, &sections)?)
        } else {
            whole(bytes)?;
            None
        };
        let sections = sections.into_iter().filter(|(t, _)| *t != CRCS_TAG).collect();
        Ok(Arc::new(Self { path: path.to_path_buf(), map, sections, pieces }))
    }

    /// The file.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The tags of the sections, in file order (without `CRCS`).
    #[must_use]
    pub fn tags(&self) -> Vec<[u8; 4]> {
        self.sections.iter().map(|(t, _)| *t).collect()
    }

    /// The bytes of section `tag`, not yet checked (see [`check`](Self::check)).
    #[must_use]
    pub fn unchecked(&self, tag: [u8; 4]) -> Option<&[u8]> {
        self.sections.iter().find(|(t, _)| *t == tag).map(|(_, r)| &self.map[r.clone()])
    }

    /// Where section `tag` starts in the file.
    pub(crate) fn section_start(&self, tag: [u8; 4]) -> Option<usize> {
        self.sections.iter().find(|(t, _)| *t == tag).map(|(_, r)| r.start)
    }

    /// Bytes of the file (not checked); empty out of range.
    pub(crate) fn bytes(&self, range: std::ops::Range<usize>) -> &[u8] {
        self.map.get(range).unwrap_or_default()
    }

    /// The bytes of section `tag`, every piece checked.
    pub fn checked(&self, tag: [u8; 4]) -> Result<Option<&[u8]>, RoadmapFileError> {
        let Some(data) = self.unchecked(tag) else {
            return Ok(None);
        };
        self.check(tag, 0..data.len())?;
        Ok(Some(data))
    }

    /// Checks the pieces of section `tag` that hold the bytes `range` of it (in
    /// parallel; each piece only once); the error names the section and the piece.
    pub fn check(&self, tag: [u8; 4], range: std::ops::Range<usize>) -> Result<(), RoadmapFileError> {
        self.check_many(&[(tag, range)])
    }

    /// [`check`](Self::check) for several ranges at once (all their pieces in parallel).
    pub fn check_many(&self, ranges: &[([u8; 4], std::ops::Range<usize>)]) -> Result<(), RoadmapFileError> {
        let Some(pieces) = &self.pieces else {
            return Ok(());
        };
        let mut todo = Vec::new();
        for (tag, range) in ranges {
            let Some(s) = self.sections.iter().position(|(t, _)| t == tag) else {
                continue;
            };
            let len = self.sections[s].1.len();
            if range.start >= range.end.min(len) {
                continue;
            }
            let (first, last) = (range.start / CHUNK, (range.end.min(len) - 1) / CHUNK);
            for p in first..=last {
                if pieces[s].1[p].load(Ordering::Acquire) != 1 {
                    todo.push((s, p));
                }
            }
        }
        todo.sort_unstable();
        todo.dedup();
        let bad = todo
            .par_iter()
            .filter_map(|&(s, p)| {
                let (tag, r) = &self.sections[s];
                let start = p * CHUNK;
                let end = (start + CHUNK).min(r.len());
                let found = crc32fast::hash(&self.map[r.start + start..r.start + end]);
                let stored = pieces[s].0[p];
                let ok = found == stored;
                pieces[s].1[p].store(if ok { 1 } else { 2 }, Ordering::Release);
                (!ok).then(|| (s, p, tag_name(*tag), start, end, found, stored))
            })
            .min_by_key(|b| (b.0, b.1));
        match bad {
            None => Ok(()),
            Some((_, _, tag, start, end, found, stored)) => {
                Err(RoadmapFileError::SectionChecksum { path: self.path.clone(), tag, start, end, found, stored })
            }
        }
    }

    /// Checks every piece of every section.
    pub fn check_all(&self) -> Result<(), RoadmapFileError> {
        let all: Vec<_> = self.sections.iter().map(|(t, r)| (*t, 0..r.len())).collect();
        self.check_many(&all)
    }

    /// The sections as owned [`Section`]s, every piece checked.
    pub fn to_sections(&self) -> Result<Vec<Section>, RoadmapFileError> {
        self.check_all()?;
        Ok(self.sections.iter().map(|(tag, r)| Section { tag: *tag, data: self.map[r.clone()].to_vec() }).collect())
    }
}

/// Splits the `CRCS` payload into each section's piece checksums.
fn piece_table(path: &Path, crcs: &[u8], sections: &[Entry]) -> Result<Vec<Pieces>, RoadmapFileError> {
    let bad = |what: String| RoadmapFileError::Section { path: path.to_path_buf(), tag: tag_name(CRCS_TAG), what };
    if crcs.len() < 8 || u64_at(crcs, 0) != CHUNK as u64 {
        return Err(bad(format!("piece size is not {CHUNK} bytes")));
    }
    let mut at = 8;
    let mut out = Vec::with_capacity(sections.len());
    for (tag, r) in sections {
        if *tag == CRCS_TAG {
            out.push((Vec::new(), Vec::new()));
            continue;
        }
        let count = r.len().div_ceil(CHUNK);
        let end = at + 4 * count;
        if end > crcs.len() {
            return Err(bad(format!("no checksums for section {}", tag_name(*tag))));
        }
        let stored: Vec<u32> = (0..count).map(|i| u32_at(crcs, at + 4 * i)).collect();
        out.push((stored, (0..count).map(|_| AtomicU8::new(0)).collect()));
        at = end;
    }
    if at != crcs.len() {
        return Err(bad(format!("{} bytes of checksums for {} expected", crcs.len(), at)));
    }
    Ok(out)
}

/// Writes the sections to `path` atomically.
pub fn write(path: &Path, version: u32, sections: &[Section]) -> Result<(), RoadmapFileError> {
    let bodies: Vec<([u8; 4], Body<'_>)> = sections.iter().map(|s| (s.tag, Body::Bytes(&s.data))).collect();
    write_bodies(path, version, &bodies)
}

/// Writes sections given as [`Body`]s to `path` atomically.
pub fn write_bodies(path: &Path, version: u32, sections: &[([u8; 4], Body<'_>)]) -> Result<(), RoadmapFileError> {
    let io = |source| RoadmapFileError::Io { path: path.to_path_buf(), source };
    let temp = partial_path(path, std::process::id());
    let result = (|| {
        let mut file = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&temp)?);
        write_to(&mut file, version, sections)?;
        let file = file.into_inner().map_err(std::io::IntoInnerError::into_error)?;
        file.sync_all()?;
        std::fs::rename(&temp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temp);
    }
    result.map_err(io)
}

/// The temporary file [`write_bodies`] writes `path`'s bytes to before renaming it into
/// place: `.<name>.partial-<pid>` beside it. A process killed during a save leaves it behind.
#[must_use]
pub fn partial_path(path: &Path, pid: u32) -> std::path::PathBuf {
    let (dir, name) = dir_and_name(path);
    dir.join(format!(".{name}.partial-{pid}"))
}

fn dir_and_name(path: &Path) -> (&Path, String) {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or_else(|| Path::new("."));
    let name = path.file_name().map_or_else(|| "roadmap".into(), |n| n.to_string_lossy().into_owned());
    (dir, name)
}

/// Deletes the temporary files of saves of `path` that never completed (see
/// [`partial_path`]) and returns them. Call it only where no other process is saving `path`.
pub fn remove_stale_partials(path: &Path) -> Result<Vec<std::path::PathBuf>, RoadmapFileError> {
    let (dir, name) = dir_and_name(path);
    let io = |source| RoadmapFileError::Io { path: dir.to_path_buf(), source };
    let prefix = format!(".{name}.partial-");
    let mut removed = Vec::new();
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(removed),
        Err(e) => return Err(io(e)),
    };
    for entry in entries {
        let entry = entry.map_err(io)?;
        let stale = entry
            .file_name()
            .to_str()
            .and_then(|n| n.strip_prefix(&prefix))
            .is_some_and(|pid| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()));
        if stale {
            std::fs::remove_file(entry.path()).map_err(io)?;
            removed.push(entry.path());
        }
    }
    Ok(removed)
}

/// Reads and checks a roadmap file (every section; see [`MappedFile`] to read only
/// what is used).
pub fn read(path: &Path, version: u32) -> Result<Vec<Section>, RoadmapFileError> {
    MappedFile::open(path, version)?.to_sections()
}

/// The tag as text, for messages.
#[must_use]
pub fn tag_name(tag: [u8; 4]) -> String {
    String::from_utf8_lossy(&tag).into_owned()
}

fn align8(n: usize) -> usize {
    n.div_ceil(8) * 8
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    let mut a = [0u8; 4];
    a.copy_from_slice(&b[at..at + 4]);
    u32::from_le_bytes(a)
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

/// CRC-32 (IEEE 802.3, reflected, as zlib), by `crc32fast`.
#[must_use]
pub fn crc32(data: &[u8]) -> u32 {
    crc32fast::hash(data)
}

/// A running CRC-32 over data given piece by piece.
#[derive(Debug, Clone, Default)]
pub struct Crc32(crc32fast::Hasher);

impl Crc32 {
    /// The CRC of nothing yet.
    #[must_use]
    pub fn new() -> Self {
        Self(crc32fast::Hasher::new())
    }

    /// The CRC of everything given so far.
    #[must_use]
    pub fn finish(self) -> u32 {
        self.0.finalize()
    }

    /// Adds `data`.
    pub fn update(&mut self, data: &[u8]) {
        self.0.update(data);
    }
}

/// A mapped file's bytes outlive the feature matrices read in place from them.
impl crate::features::SharedBytes for MappedFile {
    fn shared_bytes(&self) -> &[u8] {
        &self.map
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<Section> {
        vec![
            Section { tag: *b"HEAD", data: b"{\"k\":10}".to_vec() },
            Section { tag: *b"EMPT", data: vec![] },
            Section { tag: *b"DATA", data: (0..=255u8).cycle().take(1001).collect() },
        ]
    }

    #[test]
    fn stale_partial_saves_are_removed_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("arm1.vrm");
        write(&path, 1, &sample()).unwrap();
        let stale = partial_path(&path, 4242);
        assert_eq!(stale, dir.path().join(".arm1.vrm.partial-4242"));
        std::fs::write(&stale, b"half a roadmap").unwrap();
        // Not a save's temporary file of this roadmap: kept.
        let others = [".arm1.vrm.partial-", ".arm1.vrm.partial-12x", ".arm2.vrm.partial-7", "arm1.vrm.partial-7"];
        for name in others {
            std::fs::write(dir.path().join(name), b"x").unwrap();
        }
        assert_eq!(remove_stale_partials(&path).unwrap(), vec![stale.clone()]);
        assert!(!stale.exists());
        for name in others {
            assert!(dir.path().join(name).exists(), "{name}");
        }
        assert_eq!(read(&path, 1).unwrap(), sample());
        assert!(remove_stale_partials(&dir.path().join("missing/arm1.vrm")).unwrap().is_empty());
    }

    #[test]
    fn crc32_matches_the_standard_check_value() {
        // The CRC-32 check value of "123456789" (zlib, PNG, Ethernet).
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32(b"The quick brown fox jumps over the lazy dog"), 0x414F_A339);
        // Piece by piece gives the same as at once.
        let mut c = Crc32::new();
        for part in [&b"The quick brown fox"[..], b" jumps over", b" the lazy dog"] {
            c.update(part);
        }
        assert_eq!(c.finish(), 0x414F_A339);
    }

    #[test]
    fn round_trip_through_a_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.vrm");
        write(&path, 3, &sample()).unwrap();
        assert_eq!(read(&path, 3).unwrap(), sample());
        // No temporary file is left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn every_truncation_and_every_bit_flip_is_an_error() {
        let bytes = encode(1, &sample());
        let p = Path::new("x.vrm");
        for cut in 0..bytes.len() {
            assert!(decode(p, &bytes[..cut], 1).is_err(), "cut at {cut} accepted");
        }
        for at in (0..bytes.len()).step_by(7) {
            let mut b = bytes.clone();
            b[at] ^= 0x10;
            assert!(decode(p, &b, 1).is_err(), "flip at {at} accepted");
        }
        let err = decode(p, &bytes[..bytes.len() - 3], 1).unwrap_err();
        assert!(err.to_string().contains("truncated"), "{err}");
        let mut flipped = bytes.clone();
        flipped[100] ^= 1;
        assert!(decode(p, &flipped, 1).unwrap_err().to_string().contains("corrupted"));
    }

    #[test]
    fn another_version_is_named() {
        let bytes = encode(2, &sample());
        let err = decode(Path::new("old.vrm"), &bytes, 3).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("old.vrm") && msg.contains("version 2") && msg.contains("version 3"), "{msg}");
        let err = decode(Path::new("a.png"), b"\x89PNG\r\n\x1a\n....", 3).unwrap_err();
        assert!(err.to_string().contains("not a vrm roadmap"), "{err}");
    }

    /// The layout as written before piece checksums: no `CRCS`, index field 0.
    fn old_layout(version: u32, sections: &[Section]) -> Vec<u8> {
        let dir_end = HEADER + DIR_ENTRY * sections.len();
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&version.to_le_bytes());
        out.extend_from_slice(&(sections.len() as u32).to_le_bytes());
        let mut at = align8(dir_end);
        let mut offsets = Vec::new();
        for s in sections {
            out.extend_from_slice(&s.tag);
            out.extend_from_slice(&0u32.to_le_bytes());
            out.extend_from_slice(&(at as u64).to_le_bytes());
            out.extend_from_slice(&(s.data.len() as u64).to_le_bytes());
            offsets.push(at);
            at = align8(at + s.data.len());
        }
        for (s, &off) in sections.iter().zip(&offsets) {
            out.resize(off, 0);
            out.extend_from_slice(&s.data);
        }
        out.resize(at, 0);
        let crc = crc32(&out[8..]);
        out.extend_from_slice(&crc.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        out.extend_from_slice(END_MAGIC);
        out
    }

    #[test]
    fn mapped_file_checks_the_index_on_opening_and_each_piece_on_use() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.vrm");
        // A section of several pieces, so that one piece can be checked alone.
        let big: Vec<u8> = (0..CHUNK * 2 + 77).map(|i| (i * 31 % 251) as u8).collect();
        let mut sections = sample();
        sections.push(Section { tag: *b"BIGS", data: big.clone() });
        write(&path, 1, &sections).unwrap();
        let good = std::fs::read(&path).unwrap();
        let m = MappedFile::open(&path, 1).unwrap();
        assert_eq!(m.to_sections().unwrap(), sections);
        assert_eq!(m.checked(*b"HEAD").unwrap(), Some(&b"{\"k\":10}"[..]));
        assert_eq!(m.unchecked(*b"NONE"), None);

        // Which bytes a piece checksum covers: the payloads of the sections. The header,
        // the directory and CRCS are covered by the index checksum.
        let entries = directory(&path, &good).unwrap();
        let payload = |at: usize| entries.iter().any(|(t, r)| *t != CRCS_TAG && r.contains(&at));
        let indexed = |at: usize| {
            (8..HEADER + DIR_ENTRY * entries.len()).contains(&at)
                || entries.iter().any(|(t, r)| *t == CRCS_TAG && r.contains(&at))
                || (good.len() - 12..good.len() - 8).contains(&at)
        };
        let (mut at_open, mut at_use) = (0, 0);
        // Every 5th byte of the small sections, the start and end of the big one, and the
        // index and trailer.
        let (_, big_range) = entries.iter().find(|(t, _)| t == b"BIGS").unwrap().clone();
        let positions = (0..big_range.start + 64)
            .step_by(5)
            .chain((big_range.end - 64..good.len()).step_by(3))
            .chain([big_range.start + CHUNK + 1000]);
        for at in positions {
            let mut b = good.clone();
            b[at] ^= 0x04;
            std::fs::write(&path, &b).unwrap();
            match MappedFile::open(&path, 1) {
                Err(e) => {
                    assert!(indexed(at) || at < 16 || at >= good.len() - 16, "flip at {at} failed opening: {e}");
                    at_open += 1;
                }
                Ok(m) if payload(at) => {
                    let e = m.check_all().unwrap_err();
                    let msg = e.to_string();
                    assert!(msg.contains("m.vrm") && msg.contains("corrupted") && msg.contains("section"), "{msg}");
                    at_use += 1;
                }
                Ok(m) => {
                    // Padding between sections, and the whole-file checksum, which only
                    // `read` uses: not data.
                    assert!(m.check_all().is_ok(), "flip at {at}");
                    assert!(read(&path, 1).is_err() || !payload(at), "flip at {at}");
                }
            }
        }
        assert!(at_open > 20 && at_use > 100, "{at_open} at opening, {at_use} on use");
        // A flipped byte in the big section's second piece: the first piece still
        // checks, the second names the section and its bytes.
        let mut b = good.clone();
        let (_, r) = entries.iter().find(|(t, _)| t == b"BIGS").unwrap();
        b[r.start + CHUNK + 5] ^= 1;
        std::fs::write(&path, &b).unwrap();
        let m = MappedFile::open(&path, 1).unwrap();
        m.check(*b"BIGS", 0..CHUNK).unwrap();
        let msg = m.check(*b"BIGS", CHUNK..CHUNK + 10).unwrap_err().to_string();
        assert!(msg.contains("section BIGS") && msg.contains(&format!("bytes {}..{}", CHUNK, 2 * CHUNK)), "{msg}");
        // And again (the result is kept, not forgotten).
        assert!(m.checked(*b"BIGS").is_err());
    }

    #[test]
    fn files_without_piece_checksums_are_checked_whole() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.vrm");
        let old = old_layout(1, &sample());
        std::fs::write(&path, &old).unwrap();
        assert_eq!(read(&path, 1).unwrap(), sample());
        assert_eq!(MappedFile::open(&path, 1).unwrap().to_sections().unwrap(), sample());
        let mut b = old.clone();
        b[old.len() - 40] ^= 2;
        std::fs::write(&path, &b).unwrap();
        let msg = MappedFile::open(&path, 1).unwrap_err().to_string();
        assert!(msg.contains("old.vrm") && msg.contains("corrupted"), "{msg}");
        // Truncated and empty files are named as such.
        std::fs::write(&path, &old[..old.len() - 1]).unwrap();
        assert!(MappedFile::open(&path, 1).unwrap_err().to_string().contains("truncated"));
        std::fs::write(&path, b"VRMRO").unwrap();
        assert!(MappedFile::open(&path, 1).unwrap_err().to_string().contains("truncated"));
        std::fs::write(&path, b"").unwrap();
        assert!(MappedFile::open(&path, 1).unwrap_err().to_string().contains("not a vrm roadmap"));
    }
}
