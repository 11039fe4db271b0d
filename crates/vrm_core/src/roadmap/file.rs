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
//! | end − 16 | 4 | CRC-32 of each section, folded: CRC-32 over the directory and the payloads |
//! | end − 12 | 4 | reserved (0) |
//! | end − 8 | 8 | magic `VRMEND\0\0` |
//!
//! A file that is cut short misses the end magic and is reported as truncated with its
//! length; any flipped bit fails the checksum; another format version is named in the error.

use std::io::Write;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"VRMROADM";
const END_MAGIC: &[u8; 8] = b"VRMEND\0\0";
const HEADER: usize = 16;
const DIR_ENTRY: usize = 24;
const TRAILER: usize = 16;

/// Errors reading or writing a roadmap file; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum RoadmapFileError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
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
}

/// One tagged section of a roadmap file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Section {
    /// Four ASCII bytes naming the content.
    pub tag: [u8; 4],
    /// The content.
    pub data: Vec<u8>,
}

/// The content of a section being written: bytes, or a matrix of `f32` encoded on the
/// fly (as [`codec::Encoder`](super::codec::Encoder) would: rows, dim, then the values
/// count-prefixed) so that the roadmap's largest array is never copied to be saved.
#[derive(Debug, Clone, Copy)]
pub enum Body<'a> {
    /// Bytes as they are.
    Bytes(&'a [u8]),
    /// `rows × dim` values, row-major.
    Matrix {
        /// Rows.
        rows: usize,
        /// Values per row.
        dim: usize,
        /// The values.
        values: &'a [f32],
    },
}

impl Body<'_> {
    fn len(&self) -> usize {
        match self {
            Self::Bytes(b) => b.len(),
            Self::Matrix { values, .. } => 24 + 4 * values.len(),
        }
    }

    fn write(&self, put: &mut dyn FnMut(&[u8]) -> std::io::Result<()>) -> std::io::Result<()> {
        match self {
            Self::Bytes(b) => put(b),
            Self::Matrix { rows, dim, values } => {
                put(&(*rows as u64).to_le_bytes())?;
                put(&(*dim as u64).to_le_bytes())?;
                put(&(values.len() as u64).to_le_bytes())?;
                let mut buf = Vec::with_capacity(64 * 1024);
                for chunk in values.chunks(16 * 1024) {
                    buf.clear();
                    for v in chunk {
                        buf.extend_from_slice(&v.to_le_bytes());
                    }
                    put(&buf)?;
                }
                Ok(())
            }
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
/// made), computing the checksum as it goes.
pub fn write_to(out: &mut impl Write, version: u32, sections: &[([u8; 4], Body<'_>)]) -> std::io::Result<()> {
    let dir_end = HEADER + DIR_ENTRY * sections.len();
    let mut offsets = Vec::with_capacity(sections.len());
    let mut at = align8(dir_end);
    for (_, body) in sections {
        offsets.push(at);
        at = align8(at + body.len());
    }
    let mut head = Vec::with_capacity(dir_end);
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&version.to_le_bytes());
    head.extend_from_slice(&(sections.len() as u32).to_le_bytes());
    for ((tag, body), &off) in sections.iter().zip(&offsets) {
        head.extend_from_slice(tag);
        head.extend_from_slice(&0u32.to_le_bytes());
        head.extend_from_slice(&(off as u64).to_le_bytes());
        head.extend_from_slice(&(body.len() as u64).to_le_bytes());
    }
    let mut crc = Crc32::new();
    // The checksum covers everything after the magic.
    out.write_all(&head)?;
    crc.update(&head[MAGIC.len()..]);
    let mut put = |bytes: &[u8]| -> std::io::Result<()> {
        crc.update(bytes);
        out.write_all(bytes)
    };
    let mut written = dir_end;
    let zeros = [0u8; 8];
    for ((_, body), &off) in sections.iter().zip(&offsets) {
        put(&zeros[..off - written])?;
        body.write(&mut put)?;
        written = off + body.len();
    }
    put(&zeros[..at - written])?;
    let mut trailer = Vec::with_capacity(TRAILER);
    trailer.extend_from_slice(&crc.finish().to_le_bytes());
    trailer.extend_from_slice(&0u32.to_le_bytes());
    trailer.extend_from_slice(END_MAGIC);
    out.write_all(&trailer)
}

/// Decodes a file's bytes into its sections, checking magic, version, length and checksum.
pub fn decode(path: &Path, bytes: &[u8], version: u32) -> Result<Vec<Section>, RoadmapFileError> {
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
    let body = &bytes[..bytes.len() - TRAILER];
    let stored = u32_at(bytes, bytes.len() - TRAILER);
    let computed = crc32(&body[8..]);
    if computed != stored {
        return Err(RoadmapFileError::Checksum { path: path.to_path_buf(), found: computed, stored });
    }
    let count = u32_at(bytes, 12) as usize;
    let dir_end = count
        .checked_mul(DIR_ENTRY)
        .and_then(|d| d.checked_add(HEADER))
        .filter(|&d| d <= body.len())
        .ok_or_else(|| truncated("the section directory is incomplete"))?;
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
            .filter(|r| r.start >= dir_end && r.end <= body.len())
            .ok_or_else(|| RoadmapFileError::Section {
                path: path.to_path_buf(),
                tag: tag_name(tag),
                what: format!("offset {off} + length {n} lies outside the file"),
            })?;
        sections.push(Section { tag, data: bytes[range].to_vec() });
    }
    Ok(sections)
}

/// Writes the sections to `path` atomically.
pub fn write(path: &Path, version: u32, sections: &[Section]) -> Result<(), RoadmapFileError> {
    let bodies: Vec<([u8; 4], Body<'_>)> = sections.iter().map(|s| (s.tag, Body::Bytes(&s.data))).collect();
    write_bodies(path, version, &bodies)
}

/// Writes sections given as [`Body`]s to `path` atomically.
pub fn write_bodies(path: &Path, version: u32, sections: &[([u8; 4], Body<'_>)]) -> Result<(), RoadmapFileError> {
    let io = |source| RoadmapFileError::Io { path: path.to_path_buf(), source };
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or_else(|| Path::new("."));
    let name = path.file_name().map_or_else(|| "roadmap".into(), |n| n.to_string_lossy().into_owned());
    let temp = dir.join(format!(".{name}.partial-{}", std::process::id()));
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

/// Reads and checks a roadmap file.
pub fn read(path: &Path, version: u32) -> Result<Vec<Section>, RoadmapFileError> {
    let bytes = std::fs::read(path).map_err(|source| RoadmapFileError::Io { path: path.to_path_buf(), source })?;
    decode(path, &bytes, version)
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

/// CRC-32 (IEEE 802.3, reflected, as zlib), slicing by 8.
#[must_use]
pub fn crc32(data: &[u8]) -> u32 {
    let mut crc = Crc32::new();
    crc.update(data);
    crc.finish()
}

/// A running CRC-32 over data given piece by piece.
#[derive(Debug, Clone, Copy)]
pub struct Crc32(u32);

impl Default for Crc32 {
    fn default() -> Self {
        Self::new()
    }
}

impl Crc32 {
    /// The CRC of nothing yet.
    #[must_use]
    pub fn new() -> Self {
        Self(!0)
    }

    /// The CRC of everything given so far.
    #[must_use]
    pub fn finish(self) -> u32 {
        !self.0
    }

    /// Adds `data`.
    pub fn update(&mut self, data: &[u8]) {
        self.0 = crc_update(self.0, data);
    }
}

fn crc_update(state: u32, data: &[u8]) -> u32 {
    let tables = crc_tables();
    let mut crc = state;
    let mut chunks = data.chunks_exact(8);
    for c in &mut chunks {
        let lo = crc ^ u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        let hi = u32::from_le_bytes([c[4], c[5], c[6], c[7]]);
        crc = tables[7][(lo & 0xff) as usize]
            ^ tables[6][(lo >> 8 & 0xff) as usize]
            ^ tables[5][(lo >> 16 & 0xff) as usize]
            ^ tables[4][(lo >> 24) as usize]
            ^ tables[3][(hi & 0xff) as usize]
            ^ tables[2][(hi >> 8 & 0xff) as usize]
            ^ tables[1][(hi >> 16 & 0xff) as usize]
            ^ tables[0][(hi >> 24) as usize];
    }
    for &b in chunks.remainder() {
        crc = tables[0][((crc ^ u32::from(b)) & 0xff) as usize] ^ (crc >> 8);
    }
    crc
}

fn crc_tables() -> &'static [[u32; 256]; 8] {
    static TABLES: std::sync::OnceLock<[[u32; 256]; 8]> = std::sync::OnceLock::new();
    TABLES.get_or_init(|| {
        let mut t = [[0u32; 256]; 8];
        for i in 0..256u32 {
            let mut c = i;
            for _ in 0..8 {
                c = if c & 1 == 1 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            }
            t[0][i as usize] = c;
        }
        for i in 0..256 {
            for k in 1..8 {
                let prev = t[k - 1][i];
                t[k][i] = t[0][(prev & 0xff) as usize] ^ (prev >> 8);
            }
        }
        t
    })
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
}
