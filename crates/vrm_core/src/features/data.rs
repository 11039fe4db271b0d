//! The values of a [`FeatureMatrix`](super::FeatureMatrix): in memory, or read in place
//! from shared bytes (the `FEAT` section of a memory-mapped roadmap file), so that
//! opening a roadmap does not copy its largest section.

use std::ops::{Deref, DerefMut, Range};
use std::sync::Arc;

/// Bytes that outlive the matrices reading them (a mapped roadmap file).
pub trait SharedBytes: Send + Sync {
    /// All the bytes.
    fn shared_bytes(&self) -> &[u8];
}

/// Row-major `f32` values: a `Vec<f32>`, or little-endian `f32`s in place in
/// [`SharedBytes`]. Reading is a slice either way ([`Deref`]); the first change
/// ([`DerefMut`], [`to_mut`](Self::to_mut)) copies shared values into memory.
#[derive(Clone)]
pub struct FeatureData(Repr);

#[derive(Clone)]
enum Repr {
    Owned(Vec<f32>),
    Shared(Arc<dyn SharedBytes>, Range<usize>),
}

impl FeatureData {
    /// Values read in place from `bytes[range]`, when they can be: the range lies in
    /// the bytes, is 4-byte aligned and a whole number of values long, and the machine
    /// is little-endian (the file's order). Otherwise `None` (copy them instead).
    #[must_use]
    pub fn shared(bytes: Arc<dyn SharedBytes>, range: Range<usize>) -> Option<Self> {
        let raw = bytes.shared_bytes().get(range.clone())?;
        (cfg!(target_endian = "little") && bytemuck::try_cast_slice::<u8, f32>(raw).is_ok())
            .then(|| Self(Repr::Shared(bytes, range)))
    }

    /// Whether the values are read in place (not yet copied into memory).
    #[must_use]
    pub fn is_shared(&self) -> bool {
        matches!(self.0, Repr::Shared(..))
    }

    /// The values as a vector, copying shared values into memory first.
    pub fn to_mut(&mut self) -> &mut Vec<f32> {
        if let Repr::Shared(..) = self.0 {
            self.0 = Repr::Owned(self.deref().to_vec());
        }
        match &mut self.0 {
            Repr::Owned(v) => v,
            Repr::Shared(..) => unreachable!("made owned above"),
        }
    }

    /// The values as a vector.
    #[must_use]
    pub fn into_vec(self) -> Vec<f32> {
        match self.0 {
            Repr::Owned(v) => v,
            Repr::Shared(..) => self.deref().to_vec(),
        }
    }
}

impl Deref for FeatureData {
    type Target = [f32];

    fn deref(&self) -> &[f32] {
        match &self.0 {
            Repr::Owned(v) => v,
            // Checked in `shared`: in range, aligned, whole values; the bytes never change.
            Repr::Shared(bytes, range) => bytes
                .shared_bytes()
                .get(range.clone())
                .and_then(|raw| bytemuck::try_cast_slice(raw).ok())
                .unwrap_or_default(),
        }
    }
}

impl DerefMut for FeatureData {
    fn deref_mut(&mut self) -> &mut [f32] {
        self.to_mut()
    }
}

impl Default for FeatureData {
    fn default() -> Self {
        Self(Repr::Owned(Vec::new()))
    }
}

impl From<Vec<f32>> for FeatureData {
    fn from(v: Vec<f32>) -> Self {
        Self(Repr::Owned(v))
    }
}

impl PartialEq for FeatureData {
    fn eq(&self, other: &Self) -> bool {
        self.deref() == other.deref()
    }
}

impl std::fmt::Debug for FeatureData {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} values{}", self.len(), if self.is_shared() { " (shared)" } else { "" })
    }
}

impl serde::Serialize for FeatureData {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.deref().serialize(s)
    }
}

impl<'de> serde::Deserialize<'de> for FeatureData {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Vec::<f32>::deserialize(d).map(Self::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Bytes(Vec<u8>);

    impl SharedBytes for Bytes {
        fn shared_bytes(&self) -> &[u8] {
            &self.0
        }
    }

    /// Shared values read as the bytes say, equal the owned copy, and change only
    /// after a copy; misaligned, ragged or out-of-range bytes are refused.
    #[test]
    fn shared_values_read_in_place_and_copy_on_change() {
        let values = [1.5f32, -2.0, 3.25, 0.0, 7.0];
        // 8 bytes of padding so that the values start 8-aligned in a u64-backed buffer.
        let mut raw = vec![0u8; 8];
        raw.extend(values.iter().flat_map(|v| v.to_le_bytes()));
        raw.extend([0u8; 3]);
        let words: Vec<u64> = raw
            .chunks(8)
            .map(|c| {
                let mut w = [0u8; 8];
                w[..c.len()].copy_from_slice(c);
                u64::from_le_bytes(w)
            })
            .collect();
        let aligned: Vec<u8> = bytemuck::cast_slice(&words).to_vec();
        let bytes: Arc<dyn SharedBytes> = Arc::new(Bytes(aligned));
        let start = 8;
        let mut data = FeatureData::shared(Arc::clone(&bytes), start..start + 20).expect("aligned values");
        assert!(data.is_shared());
        assert_eq!(&*data, &values);
        assert_eq!(data, FeatureData::from(values.to_vec()));
        assert_eq!(format!("{data:?}"), "5 values (shared)");
        data[1] = 4.0;
        assert!(!data.is_shared());
        assert_eq!(&*data, &[1.5, 4.0, 3.25, 0.0, 7.0]);
        assert_eq!(bytes.shared_bytes()[start + 4..start + 8], (-2.0f32).to_le_bytes(), "the bytes are untouched");
        // Misaligned, not whole values, out of range.
        assert!(
            FeatureData::shared(Arc::clone(&bytes), start + 1..start + 5).is_none() || !cfg!(target_endian = "little")
        );
        assert!(FeatureData::shared(Arc::clone(&bytes), start..start + 6).is_none());
        assert!(FeatureData::shared(Arc::clone(&bytes), start..start + 4000).is_none());
        let json = serde_json::to_string(&FeatureData::shared(bytes, start..start + 8).unwrap()).unwrap();
        assert_eq!(json, "[1.5,-2.0]");
        assert_eq!(serde_json::from_str::<FeatureData>(&json).unwrap().into_vec(), vec![1.5, -2.0]);
    }
}
