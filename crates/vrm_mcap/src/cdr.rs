//! A small CDR (XCDR1, as ROS 2 uses it) encoder and decoder, and the three ROS 2 messages
//! vrm uses: `sensor_msgs/msg/Image`, `sensor_msgs/msg/CompressedImage` and
//! `sensor_msgs/msg/JointState`.
//!
//! Every message starts with the 4-byte encapsulation header (`00 01 00 00` = little-endian
//! CDR, written; `00 00 00 00` big-endian is also read). Primitives are aligned to their size
//! relative to the end of that header; strings are a `u32` length that counts the trailing
//! NUL, then the bytes and the NUL; sequences are a `u32` count then the elements.
//!
//! # Why not a crate
//!
//! rerun's `re_cdr` (in the dependency tree through rerun) decodes the same messages with
//! serde and borrows the pixels as this decoder does; `benches/cdr.rs` runs both on a
//! 640×480 rgb8 `Image` and a 7-joint `JointState`, and the figures are in
//! docs/performance.md ("CDR"): `re_cdr` is faster per message, and both take tens to
//! hundreds of nanoseconds, next to the tenth of a millisecond and more that reading the
//! image a message carries takes. It is not used because it needs Rust 1.92 where this crate
//! promises the workspace's 1.89 (`scripts/msrv.sh`), and because a malformed message from a
//! remote peer is reported here by field and byte offset ([`CdrError`]), which the service
//! and the readers pass on, where serde's errors say "unexpected end of input". The three
//! messages are a hundred lines; the choice is worth revisiting when the MSRV reaches 1.92.
//! `re_cdr` is the independent reader of the messages written here (`tests/cdr_peer.rs`).

/// A CDR decoding failure: which field, at which byte offset of the message, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("CDR field `{field}` at byte {offset}: {reason}")]
pub struct CdrError {
    /// The field being read.
    pub field: &'static str,
    /// Byte offset in the message (including the encapsulation header).
    pub offset: usize,
    /// What went wrong.
    pub reason: String,
}

/// Little-endian CDR encoder.
#[derive(Debug)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A writer holding only the encapsulation header.
    #[must_use]
    pub fn new() -> Self {
        Self::with_capacity(64)
    }

    /// As [`new`](Self::new), reserving `capacity` bytes.
    #[must_use]
    pub fn with_capacity(capacity: usize) -> Self {
        let mut buf = Vec::with_capacity(capacity + 4);
        buf.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        Self { buf }
    }

    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - 4;
        let pad = (n - pos % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    /// Writes a `u8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// Writes an aligned `u32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// Writes an aligned `i32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// Writes an aligned `f64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// Writes a sequence length. Lengths beyond `u32` are a caller bug; saturates.
    pub fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }
    /// Writes a string (length with NUL, bytes, NUL).
    pub fn string(&mut self, s: &str) {
        self.len(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// Writes a `uint8[]`.
    pub fn bytes(&mut self, b: &[u8]) {
        self.len(b.len());
        self.buf.extend_from_slice(b);
    }
    /// Writes a `std_msgs/Header`.
    pub fn header(&mut self, h: &Header<'_>) {
        self.i32(h.stamp.sec);
        self.u32(h.stamp.nanosec);
        self.string(h.frame_id);
    }
    /// The encoded message.
    #[must_use]
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// CDR decoder over one message.
#[derive(Debug)]
pub struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header.
    pub fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        let err = |reason: String| CdrError { field: "encapsulation", offset: 0, reason };
        if data.len() < 4 {
            return Err(err(format!("message is {} bytes, shorter than the 4-byte header", data.len())));
        }
        let little = match (data[0], data[1]) {
            (0x00, 0x01) => true,
            (0x00, 0x00) => false,
            (a, b) => return Err(err(format!("unsupported encapsulation kind {a:#04x}{b:02x}"))),
        };
        Ok(Self { data, pos: 4, little })
    }

    fn fail(&self, field: &'static str, reason: impl Into<String>) -> CdrError {
        CdrError { field, offset: self.pos, reason: reason.into() }
    }

    fn take(&mut self, n: usize, align: usize, field: &'static str) -> Result<&'a [u8], CdrError> {
        let rel = self.pos - 4;
        let start = self.pos + (align - rel % align) % align;
        let end = start.checked_add(n).filter(|&e| e <= self.data.len()).ok_or_else(|| {
            self.fail(field, format!("needs {n} bytes, message has {} left", self.data.len().saturating_sub(start)))
        })?;
        self.pos = end;
        Ok(&self.data[start..end])
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        let s = self.take(N, N, field)?;
        let mut a = [0; N];
        a.copy_from_slice(s);
        if !self.little {
            a.reverse();
        }
        Ok(a)
    }

    /// Reads a `u8`.
    pub fn u8(&mut self, field: &'static str) -> Result<u8, CdrError> {
        Ok(self.take(1, 1, field)?[0])
    }
    /// Reads a `u32`.
    pub fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        self.array::<4>(field).map(u32::from_le_bytes)
    }
    /// Reads an `i32`.
    pub fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        self.array::<4>(field).map(i32::from_le_bytes)
    }
    /// Reads an `f64`.
    pub fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        self.array::<8>(field).map(f64::from_le_bytes)
    }
    /// Reads a sequence length, checked against the bytes left (each element ≥ `min_size`).
    pub fn len(&mut self, field: &'static str, min_size: usize) -> Result<usize, CdrError> {
        let n = self.u32(field)? as usize;
        let left = self.data.len() - self.pos;
        if n.saturating_mul(min_size) > left {
            return Err(self.fail(field, format!("length {n} exceeds the {left} bytes left")));
        }
        Ok(n)
    }
    /// Reads a string.
    pub fn string(&mut self, field: &'static str) -> Result<&'a str, CdrError> {
        let n = self.len(field, 1)?;
        if n == 0 {
            return Ok("");
        }
        let bytes = self.take(n, 1, field)?;
        let bytes = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        std::str::from_utf8(bytes).map_err(|e| self.fail(field, format!("not UTF-8: {e}")))
    }
    /// Reads a `uint8[]`.
    pub fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], CdrError> {
        let n = self.len(field, 1)?;
        self.take(n, 1, field)
    }
    /// Reads a `float64[]`.
    pub fn f64_seq(&mut self, field: &'static str) -> Result<Vec<f64>, CdrError> {
        let n = self.len(field, 8)?;
        (0..n).map(|_| self.f64(field)).collect()
    }
    /// Reads a `string[]`.
    pub fn string_seq(&mut self, field: &'static str) -> Result<Vec<&'a str>, CdrError> {
        let n = self.len(field, 4)?;
        (0..n).map(|_| self.string(field)).collect()
    }
    /// Reads a `std_msgs/Header`.
    pub fn header(&mut self) -> Result<Header<'a>, CdrError> {
        let sec = self.i32("header.stamp.sec")?;
        let nanosec = self.u32("header.stamp.nanosec")?;
        let frame_id = self.string("header.frame_id")?;
        Ok(Header { stamp: Time { sec, nanosec }, frame_id })
    }
}

/// `builtin_interfaces/Time`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds; `None` when the seconds do not fit `i32` (after 2038).
    #[must_use]
    pub fn from_ns(ns: i64) -> Option<Self> {
        let sec = i32::try_from(ns.div_euclid(1_000_000_000)).ok()?;
        let nanosec = u32::try_from(ns.rem_euclid(1_000_000_000)).ok()?;
        Some(Self { sec, nanosec })
    }

    /// To nanoseconds.
    #[must_use]
    pub fn to_ns(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Header<'a> {
    /// Stamp.
    pub stamp: Time,
    /// Frame id.
    pub frame_id: &'a str,
}

/// `sensor_msgs/msg/Image`, borrowing its strings and pixels from the message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Image<'a> {
    /// Header.
    pub header: Header<'a>,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding.
    pub encoding: &'a str,
    /// Non-zero when multi-byte pixels are big-endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// Pixels, `step * height` bytes.
    pub data: &'a [u8],
}

impl<'a> Image<'a> {
    /// Encodes to CDR.
    #[must_use]
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::with_capacity(self.data.len() + 64);
        w.header(&self.header);
        w.u32(self.height);
        w.u32(self.width);
        w.string(self.encoding);
        w.u8(self.is_bigendian);
        w.u32(self.step);
        w.bytes(self.data);
        w.finish()
    }

    /// Decodes from CDR.
    pub fn decode(data: &'a [u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(data)?;
        Ok(Self {
            header: r.header()?,
            height: r.u32("height")?,
            width: r.u32("width")?,
            encoding: r.string("encoding")?,
            is_bigendian: r.u8("is_bigendian")?,
            step: r.u32("step")?,
            data: r.bytes("data")?,
        })
    }
}

/// `sensor_msgs/msg/CompressedImage`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CompressedImage<'a> {
    /// Header.
    pub header: Header<'a>,
    /// `png`, `jpeg`, or e.g. `rgb8; png compressed bgr8` (image_transport).
    pub format: &'a str,
    /// Compressed bytes.
    pub data: &'a [u8],
}

impl<'a> CompressedImage<'a> {
    /// Encodes to CDR.
    #[must_use]
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::with_capacity(self.data.len() + 64);
        w.header(&self.header);
        w.string(self.format);
        w.bytes(self.data);
        w.finish()
    }

    /// Decodes from CDR.
    pub fn decode(data: &'a [u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(data)?;
        Ok(Self { header: r.header()?, format: r.string("format")?, data: r.bytes("data")? })
    }
}

/// `sensor_msgs/msg/JointState`.
#[derive(Clone, Debug, PartialEq)]
pub struct JointState<'a> {
    /// Header.
    pub header: Header<'a>,
    /// Joint names.
    pub name: Vec<&'a str>,
    /// Positions.
    pub position: Vec<f64>,
    /// Velocities (may be empty).
    pub velocity: Vec<f64>,
    /// Efforts (may be empty).
    pub effort: Vec<f64>,
}

impl<'a> JointState<'a> {
    /// Encodes to CDR.
    #[must_use]
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        w.header(&self.header);
        w.len(self.name.len());
        for n in &self.name {
            w.string(n);
        }
        for seq in [&self.position, &self.velocity, &self.effort] {
            w.len(seq.len());
            for &v in seq {
                w.f64(v);
            }
        }
        w.finish()
    }

    /// Decodes from CDR.
    pub fn decode(data: &'a [u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(data)?;
        Ok(Self {
            header: r.header()?,
            name: r.string_seq("name")?,
            position: r.f64_seq("position")?,
            velocity: r.f64_seq("velocity")?,
            effort: r.f64_seq("effort")?,
        })
    }
}

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StringMsg<'a> {
    /// The text.
    pub data: &'a str,
}

impl<'a> StringMsg<'a> {
    /// Encodes to CDR.
    #[must_use]
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::with_capacity(self.data.len() + 8);
        w.string(self.data);
        w.finish()
    }

    /// Decodes from CDR.
    pub fn decode(data: &'a [u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(data)?;
        Ok(Self { data: r.string("data")? })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn string_layout_and_round_trip() {
        let bytes = StringMsg { data: "{\"a\":1}" }.encode();
        // Header, length 8 (7 bytes and the NUL), the bytes, the NUL.
        assert_eq!(bytes, [&[0, 1, 0, 0, 8, 0, 0, 0][..], b"{\"a\":1}", &[0]].concat());
        assert_eq!(StringMsg::decode(&bytes).unwrap().data, "{\"a\":1}");
        assert!(StringMsg::decode(&bytes[..9]).is_err());
    }

    #[test]
    fn joint_state_layout_and_round_trip() {
        let js = JointState {
            header: Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: "" },
            name: vec!["j1", "j2"],
            position: vec![0.5, -1.25],
            velocity: vec![],
            effort: vec![],
        };
        let bytes = js.encode();
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        // header: sec(4) nanosec(4) frame_id len(4)=1 + "\0" -> pad to 4 -> names...
        assert_eq!(&bytes[4..8], &1i32.to_le_bytes());
        assert_eq!(&bytes[12..16], &1u32.to_le_bytes());
        let back = JointState::decode(&bytes).unwrap();
        assert_eq!(back, js);
        // float64 aligned to 8 relative to the end of the encapsulation header
        let pos_off = bytes.windows(8).position(|w| w == 0.5f64.to_le_bytes()).unwrap();
        assert_eq!((pos_off - 4) % 8, 0);
    }

    #[test]
    fn image_round_trip_and_truncation() {
        let img = Image {
            header: Header { stamp: Time::from_ns(1_700_000_000_123_456_789).unwrap(), frame_id: "cam" },
            height: 1,
            width: 2,
            encoding: "rgb8",
            is_bigendian: 0,
            step: 6,
            data: &[1, 2, 3, 4, 5, 6],
        };
        let bytes = img.encode();
        assert_eq!(Image::decode(&bytes).unwrap(), img);
        for n in 0..bytes.len() {
            assert!(Image::decode(&bytes[..n]).is_err(), "prefix {n}");
        }
        let err = Image::decode(&bytes[..bytes.len() - 1]).unwrap_err();
        assert_eq!(err.field, "data");
    }

    #[test]
    fn big_endian_is_read() {
        let mut b = vec![0, 0, 0, 0];
        b.extend_from_slice(&7i32.to_be_bytes());
        b.extend_from_slice(&9u32.to_be_bytes());
        b.extend_from_slice(&1u32.to_be_bytes());
        b.push(0);
        b.extend_from_slice(&[0, 0, 0]);
        b.extend_from_slice(&0u32.to_be_bytes());
        b.extend_from_slice(&0u32.to_be_bytes());
        let c = CompressedImage::decode(&b).unwrap();
        assert_eq!(c.header.stamp, Time { sec: 7, nanosec: 9 });
        assert_eq!(c.format, "");
    }
}
