//! Errors of writing and reading recordings. Messages name the file, topic, time (ns) and
//! field where they are known.

/// Why an image or a message could not be encoded.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// The JPEG encoder (the `image` crate) failed.
    #[error("JPEG encoder")]
    Jpeg(#[source] Box<image::ImageError>),
    /// The PNG encoder failed.
    #[error("PNG encoder")]
    Png(#[source] png::EncodingError),
    /// A row of the image does not fit the message's 32-bit step.
    #[error("image {width} pixels wide: its row does not fit a 32-bit step")]
    TooWide {
        /// The image's width.
        width: u32,
    },
    /// The tracked points could not be written as JSON.
    #[error("tracked points as JSON")]
    Json(#[source] serde_json::Error),
}

/// An error while writing a recording.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The MCAP writer failed.
    #[error("writing MCAP ({context})")]
    Mcap {
        /// What was being written (topic, record).
        context: String,
        /// The mcap crate's error.
        #[source]
        source: mcap::McapError,
    },
    /// An image or a tracked-points message could not be encoded.
    #[error("encoding the message of topic {topic} at {stamp_ns} ns")]
    Encode {
        /// Topic.
        topic: String,
        /// Image stamp.
        stamp_ns: i64,
        /// Why.
        #[source]
        source: EncodeError,
    },
    /// A time cannot be represented in the field of the message format.
    #[error("topic {topic}: time {stamp_ns} ns does not fit field `{field}`")]
    Time {
        /// Topic.
        topic: String,
        /// The time.
        stamp_ns: i64,
        /// The field (`log_time`, `header.stamp.sec`, ...).
        field: &'static str,
    },
    /// A camera name that cannot form a topic.
    #[error("camera name {0:?} is not a valid topic segment (empty, or contains '/' or whitespace)")]
    CameraName(String),
    /// `finish` was already called.
    #[error("the recording writer was already finished")]
    Finished,
}

/// An error while reading a recording. Each names the file.
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    /// Reading the file failed.
    #[error("{file}: I/O error")]
    Io {
        /// File.
        file: String,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a readable MCAP at some record.
    #[error("{file}: invalid MCAP at byte {offset}: {reason}")]
    Format {
        /// File.
        file: String,
        /// Byte offset of the record.
        offset: u64,
        /// What is wrong.
        reason: String,
    },
    /// A chunk failed its CRC or could not be decompressed or parsed.
    #[error("{file}: chunk {index} at byte {offset} is corrupt: {reason} (set skip_bad_chunks to skip it)")]
    BadChunk {
        /// File.
        file: String,
        /// Chunk number, counting from 0 in file order.
        index: usize,
        /// Byte offset of the chunk record.
        offset: u64,
        /// What is wrong (CRC mismatch, ...).
        reason: String,
    },
    /// Nothing to read: no messages, no image topic, or no complete frame set.
    #[error("{file}: {reason}")]
    Empty {
        /// File.
        file: String,
        /// What is missing.
        reason: String,
    },
    /// A requested topic does not exist or carries no image schema vrm reads.
    #[error("{file}: topic {topic}: {reason}")]
    Topic {
        /// File.
        file: String,
        /// Topic.
        topic: String,
        /// Why.
        reason: String,
    },
    /// An image's size differs from the earlier images of its topic.
    #[error(
        "{file}: topic {topic} at {time_ns} ns: image size changed from {old_width}x{old_height} to {width}x{height}"
    )]
    SizeChange {
        /// File.
        file: String,
        /// Topic.
        topic: String,
        /// Stamp of the offending image.
        time_ns: i64,
        /// Earlier width.
        old_width: u32,
        /// Earlier height.
        old_height: u32,
        /// New width.
        width: u32,
        /// New height.
        height: u32,
    },
    /// A camera's images are not the size the caller expects of that camera (e.g. a query
    /// image of another size than the roadmap's camera).
    #[error(transparent)]
    CameraSize(Box<CameraSizeError>),
    /// An option has an invalid value.
    #[error("invalid option {option}: {reason}")]
    Option {
        /// Option name.
        option: &'static str,
        /// Why.
        reason: String,
    },
}

/// A camera's image of another size than the caller expects of that camera
/// ([`IngestError::CameraSize`]; boxed, so that every `Result<_, IngestError>` stays small).
#[derive(Debug, thiserror::Error)]
#[error(
    "{file}: topic {topic} at {time_ns} ns: camera `{camera}` image is {width}x{height}, but the camera is \
     {expected_width}x{expected_height} (worked at {working_width}x{working_height})"
)]
pub struct CameraSizeError {
    /// File.
    pub file: String,
    /// Topic.
    pub topic: String,
    /// The camera.
    pub camera: String,
    /// Stamp of the offending image.
    pub time_ns: i64,
    /// The expected width.
    pub expected_width: u32,
    /// The expected height.
    pub expected_height: u32,
    /// The camera's working width.
    pub working_width: u32,
    /// The camera's working height.
    pub working_height: u32,
    /// The image's width (as encoded).
    pub width: u32,
    /// The image's height (as encoded).
    pub height: u32,
}
