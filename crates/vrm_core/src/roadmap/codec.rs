//! Little-endian encoding of the roadmap's sections: a writer that appends and a reader
//! that checks every length against what is left, so a damaged section is an error
//! naming it, never a panic.

/// Appends little-endian values.
#[derive(Debug, Default)]
pub struct Encoder {
    buf: Vec<u8>,
}

impl Encoder {
    /// An empty encoder.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// The bytes written.
    #[must_use]
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }

    /// A `u8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// A `u32`.
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `u64`.
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A length or count (as `u64`).
    pub fn len(&mut self, v: usize) {
        self.u64(v as u64);
    }

    /// Raw bytes with their length first.
    pub fn bytes(&mut self, v: &[u8]) {
        self.len(v.len());
        self.buf.extend_from_slice(v);
    }

    /// `i64` values, count first.
    pub fn i64s(&mut self, v: &[i64]) {
        self.len(v.len());
        self.buf.reserve(v.len() * 8);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }

    /// `u64` values, count first.
    pub fn u64s(&mut self, v: &[u64]) {
        self.len(v.len());
        self.buf.reserve(v.len() * 8);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }

    /// `u32` values, count first.
    pub fn u32s(&mut self, v: &[u32]) {
        self.len(v.len());
        self.buf.reserve(v.len() * 4);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }

    /// `f32` values, count first.
    pub fn f32s(&mut self, v: &[f32]) {
        self.len(v.len());
        self.buf.reserve(v.len() * 4);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }

    /// `f64` values, count first.
    pub fn f64s(&mut self, v: &[f64]) {
        self.len(v.len());
        self.buf.reserve(v.len() * 8);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
}

/// A piece of a section as [`PieceEncoder`] gives it: bytes encoded there, or a large
/// array borrowed where it lies, written little-endian when the section is written.
#[derive(Debug, Clone)]
pub enum Piece<'a> {
    /// Encoded bytes.
    Owned(Vec<u8>),
    /// Bytes as they are.
    Bytes(&'a [u8]),
    /// `u64` values.
    Words(&'a [u64]),
    /// `f32` values.
    Floats(&'a [f32]),
}

impl Piece<'_> {
    /// Its length in bytes.
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            Self::Owned(v) => v.len(),
            Self::Bytes(v) => v.len(),
            Self::Words(v) => 8 * v.len(),
            Self::Floats(v) => 4 * v.len(),
        }
    }

    /// Whether it has no bytes.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Gives its bytes to `put`, arrays in pieces of 64 KiB (never a copy of the whole).
    pub fn write(&self, put: &mut dyn FnMut(&[u8]) -> std::io::Result<()>) -> std::io::Result<()> {
        fn chunked<T: Copy, const N: usize>(
            values: &[T],
            le: impl Fn(T) -> [u8; N],
            put: &mut dyn FnMut(&[u8]) -> std::io::Result<()>,
        ) -> std::io::Result<()> {
            let mut buf = Vec::with_capacity(64 * 1024);
            for chunk in values.chunks(64 * 1024 / N) {
                buf.clear();
                for &v in chunk {
                    buf.extend_from_slice(&le(v));
                }
                put(&buf)?;
            }
            Ok(())
        }
        match self {
            Self::Owned(v) => put(v),
            Self::Bytes(v) => put(v),
            Self::Words(v) => chunked(v, u64::to_le_bytes, put),
            Self::Floats(v) => chunked(v, f32::to_le_bytes, put),
        }
    }
}

/// Encodes a section as [`Piece`]s: what [`Encoder`] would write, with the large arrays
/// borrowed instead of copied, so that a section can be written to a file without a copy
/// of it in memory.
#[derive(Debug, Default)]
pub struct PieceEncoder<'a> {
    small: Encoder,
    pieces: Vec<Piece<'a>>,
}

impl<'a> PieceEncoder<'a> {
    /// An empty encoder.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// The encoder of the small values at the current end.
    pub fn small(&mut self) -> &mut Encoder {
        &mut self.small
    }

    /// Raw bytes with their length first ([`Encoder::bytes`]), borrowed.
    pub fn bytes(&mut self, v: &'a [u8]) {
        self.small.len(v.len());
        self.push(Piece::Bytes(v));
    }

    /// `u64` values, count first ([`Encoder::u64s`]), borrowed.
    pub fn u64s(&mut self, v: &'a [u64]) {
        self.small.len(v.len());
        self.push(Piece::Words(v));
    }

    /// `f32` values, count first ([`Encoder::f32s`]), borrowed.
    pub fn f32s(&mut self, v: &'a [f32]) {
        self.small.len(v.len());
        self.push(Piece::Floats(v));
    }

    fn push(&mut self, piece: Piece<'a>) {
        self.flush();
        self.pieces.push(piece);
    }

    fn flush(&mut self) {
        if !self.small.buf.is_empty() {
            self.pieces.push(Piece::Owned(std::mem::take(&mut self.small.buf)));
        }
    }

    /// The pieces, in order.
    #[must_use]
    pub fn finish(mut self) -> Vec<Piece<'a>> {
        self.flush();
        self.pieces
    }
}

/// The bytes of `pieces` one after the other.
#[must_use]
pub fn concat(pieces: &[Piece<'_>]) -> Vec<u8> {
    let mut out = Vec::with_capacity(pieces.iter().map(Piece::len).sum());
    for p in pieces {
        // Writing into a Vec cannot fail.
        let _ = p.write(&mut |b| {
            out.extend_from_slice(b);
            Ok(())
        });
    }
    out
}

/// Reads what [`Encoder`] wrote; every read is bounds-checked.
#[derive(Debug)]
pub struct Decoder<'a> {
    data: &'a [u8],
    at: usize,
}

/// A read past the end of a section, or a count that cannot fit.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what}: needs {needed} bytes at offset {at}, the section has {len}")]
pub struct DecodeError {
    /// What was being read.
    pub what: &'static str,
    /// Bytes needed.
    pub needed: u64,
    /// Offset in the section.
    pub at: usize,
    /// Section length.
    pub len: usize,
}

impl<'a> Decoder<'a> {
    /// Reads `data` from the start.
    #[must_use]
    pub fn new(data: &'a [u8]) -> Self {
        Self { data, at: 0 }
    }

    /// Bytes read so far (the offset of the next read in the section).
    #[must_use]
    pub fn position(&self) -> usize {
        self.at
    }

    /// A count, then that many values of `size` bytes, as raw little-endian bytes (for
    /// readers that use them in place).
    pub fn raw_values(&mut self, size: usize, what: &'static str) -> Result<&'a [u8], DecodeError> {
        let n = self.len(what)?;
        self.take((n as u64).saturating_mul(size as u64), what)
    }

    /// True when every byte was read.
    #[must_use]
    pub fn is_done(&self) -> bool {
        self.at == self.data.len()
    }

    fn take(&mut self, n: u64, what: &'static str) -> Result<&'a [u8], DecodeError> {
        let err = DecodeError { what, needed: n, at: self.at, len: self.data.len() };
        let n = usize::try_from(n).map_err(|_| err.clone())?;
        let end = self.at.checked_add(n).filter(|&e| e <= self.data.len()).ok_or(err)?;
        let out = &self.data[self.at..end];
        self.at = end;
        Ok(out)
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], DecodeError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N as u64, what)?);
        Ok(a)
    }

    /// A `u8`.
    pub fn u8(&mut self, what: &'static str) -> Result<u8, DecodeError> {
        Ok(self.array::<1>(what)?[0])
    }

    /// A `u32`.
    pub fn u32(&mut self, what: &'static str) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }

    /// A `u64`.
    pub fn u64(&mut self, what: &'static str) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }

    /// A length or count; it must fit in `usize`.
    pub fn len(&mut self, what: &'static str) -> Result<usize, DecodeError> {
        let at = self.at;
        let v = self.u64(what)?;
        usize::try_from(v).map_err(|_| DecodeError { what, needed: v, at, len: self.data.len() })
    }

    /// Raw bytes with their length first.
    pub fn bytes(&mut self, what: &'static str) -> Result<&'a [u8], DecodeError> {
        let n = self.len(what)?;
        self.take(n as u64, what)
    }

    fn values<const N: usize, T>(
        &mut self,
        what: &'static str,
        f: impl Fn([u8; N]) -> T,
    ) -> Result<Vec<T>, DecodeError> {
        let n = self.len(what)?;
        let raw = self.take((n as u64).saturating_mul(N as u64), what)?;
        Ok(raw
            .chunks_exact(N)
            .map(|c| {
                let mut a = [0u8; N];
                a.copy_from_slice(c);
                f(a)
            })
            .collect())
    }

    /// `i64` values, count first.
    pub fn i64s(&mut self, what: &'static str) -> Result<Vec<i64>, DecodeError> {
        self.values(what, i64::from_le_bytes)
    }

    /// `u64` values, count first.
    pub fn u64s(&mut self, what: &'static str) -> Result<Vec<u64>, DecodeError> {
        self.values(what, u64::from_le_bytes)
    }

    /// `u32` values, count first.
    pub fn u32s(&mut self, what: &'static str) -> Result<Vec<u32>, DecodeError> {
        self.values(what, u32::from_le_bytes)
    }

    /// `f32` values, count first.
    pub fn f32s(&mut self, what: &'static str) -> Result<Vec<f32>, DecodeError> {
        self.values(what, f32::from_le_bytes)
    }

    /// `f64` values, count first.
    pub fn f64s(&mut self, what: &'static str) -> Result<Vec<f64>, DecodeError> {
        self.values(what, f64::from_le_bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_are_the_bytes_the_encoder_writes() {
        // Arrays longer than one 64 KiB write, so that they are written in several pieces.
        let words: Vec<u64> = (0..20_000u64).map(|i| i.wrapping_mul(0x9E37_79B9_7F4A_7C15)).collect();
        let floats: Vec<f32> = (0..40_000).map(|i| i as f32 * 0.25 - 7.0).collect();
        let bytes: Vec<u8> = (0..70_000u32).map(|i| (i % 251) as u8).collect();
        let mut e = Encoder::new();
        e.u32(9);
        e.u64s(&words);
        e.u64s(&[1, 2]);
        e.bytes(&bytes);
        e.f32s(&floats);
        e.f32s(&[]);
        let mut p = PieceEncoder::new();
        p.small().u32(9);
        p.u64s(&words);
        p.small().u64s(&[1, 2]);
        p.bytes(&bytes);
        p.f32s(&floats);
        p.f32s(&[]);
        let pieces = p.finish();
        assert_eq!(pieces.iter().filter(|p| !matches!(p, Piece::Owned(_))).count(), 4);
        let want = e.finish();
        assert_eq!(pieces.iter().map(Piece::len).sum::<usize>(), want.len());
        assert_eq!(concat(&pieces), want);
    }

    #[test]
    fn round_trip_and_bounds() {
        let mut e = Encoder::new();
        e.u8(7);
        e.u32(0xDEAD_BEEF);
        e.i64s(&[-1, i64::MAX]);
        e.f32s(&[1.5, -0.0]);
        e.f64s(&[std::f64::consts::PI]);
        e.u64s(&[u64::MAX]);
        e.u32s(&[3, 4]);
        e.bytes(b"abc");
        let bytes = e.finish();
        let mut d = Decoder::new(&bytes);
        assert_eq!(d.u8("a").unwrap(), 7);
        assert_eq!(d.u32("b").unwrap(), 0xDEAD_BEEF);
        assert_eq!(d.i64s("c").unwrap(), [-1, i64::MAX]);
        assert_eq!(d.f32s("d").unwrap(), [1.5, -0.0]);
        assert_eq!(d.f64s("e").unwrap(), [std::f64::consts::PI]);
        assert_eq!(d.u64s("f").unwrap(), [u64::MAX]);
        assert_eq!(d.u32s("g").unwrap(), [3, 4]);
        assert_eq!(d.bytes("h").unwrap(), b"abc");
        assert!(d.is_done());
        assert!(d.u8("past the end").is_err());
        // A count claiming more values than the section holds is an error, not a panic
        // or a huge allocation.
        let mut e = Encoder::new();
        e.u64(u64::MAX / 2);
        let bytes = e.finish();
        let err = Decoder::new(&bytes).f64s("huge").unwrap_err();
        assert_eq!(err.what, "huge");
    }
}
