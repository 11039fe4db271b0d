//! What a service needs to be seen by ROS 2 nodes that run rmw_zenoh (ROS 2's zenoh
//! middleware) without a bridge: the attachment rmw_zenoh puts on every sample, the
//! publisher GID it carries, and a publisher that writes both. The keys themselves (topic
//! keys with type name and hash, liveliness tokens) are built in [`crate::keys`].
//!
//! The attachment is zenoh-ext's serialization of `(sequence_number: i64, source_timestamp:
//! i64, source_gid: [u8; 16])`: two little-endian `i64`s, then the GID as a sequence (its
//! length 16 as one LEB128 byte, then the bytes) — 33 bytes. The GID is rmw_zenoh's: the
//! XXH3-128 hash of the entity's liveliness key, its low 64 bits then its high 64 bits,
//! little-endian.

use std::sync::atomic::{AtomicI64, Ordering};

use zenoh::bytes::Encoding;
use zenoh::key_expr::KeyExpr;
use zenoh::pubsub::Publisher;
use zenoh::Wait as _;

/// The length of the attachment.
pub const ATTACHMENT_LEN: usize = 33;

/// rmw_zenoh's GID of the entity whose liveliness key is `liveliness_key`.
#[must_use]
pub fn gid(liveliness_key: &str) -> [u8; 16] {
    xxhash_rust::xxh3::xxh3_128(liveliness_key.as_bytes()).to_le_bytes()
}

/// The attachment of one sample (see the [module docs](self)).
#[must_use]
pub fn attachment(sequence_number: i64, source_timestamp_ns: i64, gid: &[u8; 16]) -> [u8; ATTACHMENT_LEN] {
    let mut a = [0u8; ATTACHMENT_LEN];
    a[..8].copy_from_slice(&sequence_number.to_le_bytes());
    a[8..16].copy_from_slice(&source_timestamp_ns.to_le_bytes());
    a[16] = 16;
    a[17..].copy_from_slice(gid);
    a
}

/// A sample's attachment, read back.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's sequence number of the sample.
    pub sequence_number: i64,
    /// When it was published, ns since the Unix epoch.
    pub source_timestamp_ns: i64,
    /// The publisher's GID.
    pub gid: [u8; 16],
}

/// Reads an attachment; `None` when it is not rmw_zenoh's (vrm then ignores it: the
/// payload is all it needs).
#[must_use]
pub fn parse_attachment(bytes: &[u8]) -> Option<Attachment> {
    if bytes.len() != ATTACHMENT_LEN || bytes[16] != 16 {
        return None;
    }
    let i64_at = |at: usize| bytes.get(at..at + 8).and_then(|b| b.try_into().ok()).map(i64::from_le_bytes);
    Some(Attachment {
        sequence_number: i64_at(0)?,
        source_timestamp_ns: i64_at(8)?,
        gid: bytes.get(17..)?.try_into().ok()?,
    })
}

/// Counts the samples that never arrived, from the sequence numbers in the attachments of
/// each publisher (by GID): rmw_zenoh numbers a publisher's samples 1, 2, 3, …, so a jump
/// from `n` to `n + 1 + k` is `k` samples lost on the way (dropped by a congested link at the
/// sender, say). A number at or below the last one (a restarted publisher) starts it again.
#[derive(Debug, Default)]
pub struct SequenceGaps {
    last: std::sync::Mutex<std::collections::HashMap<[u8; 16], i64>>,
}

impl SequenceGaps {
    /// The samples missing before the one whose attachment is `attachment` (0 when it is not
    /// rmw_zenoh's).
    pub fn observe(&self, attachment: &[u8]) -> u64 {
        let Some(a) = parse_attachment(attachment) else { return 0 };
        let mut last = self.last.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let previous = last.insert(a.gid, a.sequence_number);
        match previous {
            Some(p) if a.sequence_number > p => u64::try_from(a.sequence_number - p - 1).unwrap_or(0),
            _ => 0,
        }
    }
}

fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// A publisher of ROS 2 CDR messages: on an rmw_zenoh topic key, every sample with
/// rmw_zenoh's attachment (sequence numbers from 1, the publisher's GID from its liveliness
/// key); on the key zenoh-bridge-ros2dds routes a topic on, the bare CDR (the bridge adds
/// nothing either).
pub struct RosPublisher {
    publisher: Publisher<'static>,
    /// `None` on a bridge's key.
    gid: Option<[u8; 16]>,
    sequence: AtomicI64,
}

impl std::fmt::Debug for RosPublisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosPublisher").field("key", &self.publisher.key_expr().as_str()).finish_non_exhaustive()
    }
}

impl RosPublisher {
    /// Wraps `publisher`, whose liveliness token is `liveliness_key`.
    #[must_use]
    pub fn new(publisher: Publisher<'static>, liveliness_key: &KeyExpr<'_>) -> Self {
        Self { publisher, gid: Some(gid(liveliness_key.as_str())), sequence: AtomicI64::new(0) }
    }

    /// Wraps `publisher` on a key zenoh-bridge-ros2dds routes to a ROS 2 topic.
    #[must_use]
    pub fn bridged(publisher: Publisher<'static>) -> Self {
        Self { publisher, gid: None, sequence: AtomicI64::new(0) }
    }

    /// The key it publishes on.
    #[must_use]
    pub fn key_expr(&self) -> &KeyExpr<'static> {
        self.publisher.key_expr()
    }

    /// Publishes one CDR message.
    pub fn put(&self, cdr: Vec<u8>) -> zenoh::Result<()> {
        let put = self.publisher.put(cdr).encoding(Encoding::APPLICATION_CDR);
        match &self.gid {
            Some(gid) => {
                let seq = self.sequence.fetch_add(1, Ordering::Relaxed) + 1;
                put.attachment(attachment(seq, now_ns(), gid).to_vec()).wait()
            }
            None => put.wait(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attachment_layout_and_round_trip() {
        let gid: [u8; 16] = std::array::from_fn(|i| i as u8);
        let a = attachment(5, 7, &gid);
        let mut want = Vec::new();
        want.extend_from_slice(&5i64.to_le_bytes());
        want.extend_from_slice(&7i64.to_le_bytes());
        want.push(16);
        want.extend(0..16u8);
        assert_eq!(a.to_vec(), want);
        assert_eq!(parse_attachment(&a), Some(Attachment { sequence_number: 5, source_timestamp_ns: 7, gid }));
        assert_eq!(parse_attachment(&a[..32]), None);
        assert_eq!(parse_attachment(b""), None);
    }

    #[test]
    fn sequence_gaps_are_counted_per_publisher() {
        let gaps = SequenceGaps::default();
        let (a, b) = ([1u8; 16], [2u8; 16]);
        let seen = |seq: i64, gid: &[u8; 16]| gaps.observe(&attachment(seq, 0, gid));
        assert_eq!([seen(1, &a), seen(2, &a), seen(5, &a)], [0, 0, 2]);
        assert_eq!([seen(1, &b), seen(3, &b)], [0, 1]);
        // A restarted publisher counts from 1 again: no loss.
        assert_eq!([seen(1, &a), seen(2, &a)], [0, 0]);
        assert_eq!(gaps.observe(b"not rmw_zenoh's"), 0);
    }

    #[test]
    fn the_gid_is_the_xxh3_128_of_the_liveliness_key() {
        // XXH3-128 of the empty input (xxHash's test vector): 99aa06d3014798d86001c324468d497f.
        // Low 64 bits 6001c324468d497f first, little-endian.
        let want = [0x7f, 0x49, 0x8d, 0x46, 0x24, 0xc3, 0x01, 0x60, 0xd8, 0x98, 0x47, 0x01, 0xd3, 0x06, 0xaa, 0x99];
        assert_eq!(gid(""), want);
    }
}
