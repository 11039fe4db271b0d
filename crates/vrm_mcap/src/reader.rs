//! Streaming message reading with bounded memory (independent of recording length), on the
//! mcap crate's sans-io readers.
//!
//! - **Indexed** when the file has a summary with chunk indexes: only the chunks that hold a
//!   selected topic and overlap the time range are read (one chunk at a time, merged in log
//!   time order when chunks overlap).
//! - **Linear** when there is no summary, the file is truncated or still growing: records are
//!   read front to back. A truncated file delivers every complete chunk's messages, then one
//!   [`Diagnostic`] (code `truncated`) naming the byte offset where the incomplete record
//!   starts. Before the first message, one quick pass over the file registers every schema and
//!   channel (decompressing chunks, decoding no message), so [`MessageStream::channels`] is
//!   complete from the start, as with a summary.
//! - **Following** ([`ReadOptions::follow`]) a file that is still being written: read linearly
//!   to the end, wait ([`FollowOptions::poll_interval`]), continue from the last complete record
//!   when the file has grown — a record still being written (a chunk whose length or header the
//!   writer has not filled in yet, or that is cut short) is read again once it is complete. It
//!   stops at the footer (the writer finished), or when the file has not grown for
//!   [`FollowOptions::quiet_period`] (default 5 s; then with a `truncated` diagnostic when it
//!   ends inside a record). A file that already has a summary when it is opened is complete and
//!   read indexed. [`MessageStream::poll_message`] says when no message is available yet, for
//!   callers that want to act on what they have before waiting.
//!
//! A chunk whose CRC does not match (or that fails to decompress) is an
//! [`IngestError::BadChunk`] naming its index and offset, or — with
//! [`ReadOptions::skip_bad_chunks`] — skipped, counted and reported as a diagnostic.
//! Nothing here panics on malformed input.

use std::collections::{BTreeMap, BinaryHeap, HashMap};
use std::io::{Read, Seek, SeekFrom};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mcap::records::{ChunkIndex, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions, SummaryReadEvent};
use serde::Serialize;

use crate::error::IngestError;
use crate::schema::MessageKind;

/// Why a record's body does not parse.
#[derive(Debug, thiserror::Error)]
enum RecordError {
    /// The mcap crate's error.
    #[error(transparent)]
    Mcap(#[from] mcap::McapError),
    /// The mcap crate panicked on the body: a malformed record all the same.
    #[error("malformed record (its fields run past its end)")]
    Malformed,
}

/// `mcap::parse_record`, except for attachments, which vrm does not read: they stay
/// unparsed (`Record::Unknown`), since the mcap crate 0.26 panics on an attachment whose
/// body is shorter than its fields. Any other panic of the crate on a malformed body is
/// turned into an error: a damaged recording is an error naming the file and byte, never a
/// crash.
fn parse_record(opcode: u8, body: &[u8]) -> Result<Record<'_>, RecordError> {
    const ATTACHMENT: u8 = 0x09;
    if opcode == ATTACHMENT {
        return Ok(Record::Unknown { opcode, data: std::borrow::Cow::Borrowed(body) });
    }
    match std::panic::catch_unwind(|| mcap::parse_record(opcode, body)) {
        Ok(result) => Ok(result?),
        Err(_) => Err(RecordError::Malformed),
    }
}

/// Options of [`MessageStream`].
#[derive(Clone, Debug)]
pub struct ReadOptions {
    /// Topics to read; `None` reads every topic.
    pub topics: Option<Vec<String>>,
    /// Earliest log time (inclusive), ns.
    pub start_ns: Option<i64>,
    /// Latest log time (exclusive), ns.
    pub end_ns: Option<i64>,
    /// Skip (and count) chunks with a bad CRC instead of failing.
    pub skip_bad_chunks: bool,
    /// Read linearly even when a summary exists.
    pub force_linear: bool,
    /// Largest record (and decompressed chunk) accepted, bytes; guards against corrupt
    /// lengths. Default 256 MiB.
    pub record_length_limit: usize,
    /// Follow a file that is still being written (see the [module docs](self)); `None` reads
    /// what is there.
    pub follow: Option<FollowOptions>,
}

/// How a growing file is followed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FollowOptions {
    /// Wait between looks at a file that has no new data; default 50 ms.
    pub poll_interval: Duration,
    /// Stop when the file has not grown for this long (and has no footer yet); default 5 s.
    pub quiet_period: Duration,
}

/// Default [`FollowOptions::quiet_period`]: 5 s.
pub const DEFAULT_QUIET_PERIOD: Duration = Duration::from_secs(5);

impl Default for FollowOptions {
    fn default() -> Self {
        Self { poll_interval: Duration::from_millis(50), quiet_period: DEFAULT_QUIET_PERIOD }
    }
}

/// What [`MessageStream::poll_message`] found.
#[derive(Debug)]
pub enum Poll {
    /// The next message.
    Message(RawMessage),
    /// Following a growing file: no new message yet (call again after
    /// [`MessageStream::wait`]).
    Pending,
    /// No more messages.
    End,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            topics: None,
            start_ns: None,
            end_ns: None,
            skip_bad_chunks: false,
            force_linear: false,
            record_length_limit: 256 << 20,
            follow: None,
        }
    }
}

/// How a file is being read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReadMode {
    /// Through the summary's chunk indexes.
    Indexed,
    /// Front to back.
    Linear,
}

/// Something the reader noticed that is not an error (a truncated file, a skipped chunk).
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Diagnostic {
    /// Stable code: `truncated`, `bad_chunk_skipped`, `bad_summary`.
    pub code: &'static str,
    /// Byte offset it refers to.
    pub offset: Option<u64>,
    /// Human-readable message (names the file).
    pub message: String,
}

/// A channel of the recording.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ChannelInfo {
    /// Channel id.
    pub id: u16,
    /// Topic.
    pub topic: String,
    /// Schema name (empty when the channel has no schema).
    pub schema_name: String,
    /// Schema encoding.
    pub schema_encoding: String,
    /// Message encoding.
    pub message_encoding: String,
    /// What vrm reads it as, `None` for unknown schemas.
    pub kind: Option<MessageKind>,
}

/// One message, owned.
#[derive(Clone, Debug)]
pub struct RawMessage {
    /// Its channel.
    pub channel: Arc<ChannelInfo>,
    /// Sequence number.
    pub sequence: u32,
    /// Log time, ns.
    pub log_time: u64,
    /// Publish time, ns.
    pub publish_time: u64,
    /// Serialized message.
    pub data: Vec<u8>,
}

#[derive(Clone, Debug)]
struct SchemaInfo {
    name: String,
    encoding: String,
}

struct Indexed {
    chunks: Vec<(usize, ChunkIndex)>,
    next: usize,
    heap: BinaryHeap<HeapItem>,
    order: u64,
}

struct HeapItem {
    log_time: u64,
    order: u64,
    msg: RawMessage,
}
impl PartialEq for HeapItem {
    fn eq(&self, o: &Self) -> bool {
        (self.log_time, self.order) == (o.log_time, o.order)
    }
}
impl Eq for HeapItem {}
impl PartialOrd for HeapItem {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for HeapItem {
    // Min-heap on (log_time, order).
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        (o.log_time, o.order).cmp(&(self.log_time, self.order))
    }
}

struct Linear {
    reader: LinearReader,
    offset: u64,
    chunk_count: usize,
    pending: std::collections::VecDeque<RawMessage>,
    done: bool,
    /// Following: the reader stopped at the end of the data; resume from `offset`.
    rewind: bool,
    /// Following: file size at the last look, and when it last grew.
    seen_size: u64,
    last_growth: Instant,
}

enum Mode {
    Indexed(Indexed),
    Linear(Box<Linear>),
}

/// Streams the messages of a recording, in log-time order (indexed) or file order (linear;
/// each chunk's messages sorted by log time).
pub struct MessageStream<R: Read + Seek> {
    source: R,
    file: String,
    file_size: u64,
    options: ReadOptions,
    mode: Mode,
    schemas: HashMap<u16, SchemaInfo>,
    channels: BTreeMap<u16, Arc<ChannelInfo>>,
    metadata: Vec<(String, BTreeMap<String, String>)>,
    diagnostics: Vec<Diagnostic>,
    bytes_read: u64,
    skipped_chunks: usize,
    failed: bool,
    buf: Vec<u8>,
    ends_with_magic: bool,
}

impl<R: Read + Seek> std::fmt::Debug for MessageStream<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MessageStream").field("file", &self.file).field("mode", &self.mode()).finish_non_exhaustive()
    }
}

const READ_SIZE: usize = 1 << 20;

fn record_name(op: u8) -> &'static str {
    match op {
        0x01 => "header",
        0x02 => "footer",
        0x03 => "schema",
        0x04 => "channel",
        0x05 => "message",
        0x06 => "chunk",
        0x07 => "message index",
        0x08 => "chunk index",
        0x09 => "attachment",
        0x0A => "attachment index",
        0x0B => "statistics",
        0x0C => "metadata",
        0x0D => "metadata index",
        0x0E => "summary offset",
        0x0F => "data end",
        _ => "unknown",
    }
}

impl MessageStream<std::fs::File> {
    /// Opens a file.
    pub fn open(path: impl AsRef<std::path::Path>, options: ReadOptions) -> Result<Self, IngestError> {
        let path = path.as_ref();
        let file =
            std::fs::File::open(path).map_err(|source| IngestError::Io { file: path.display().to_string(), source })?;
        Self::new(file, path.display().to_string(), options)
    }
}

impl<R: Read + Seek> MessageStream<R> {
    /// Reads from any seekable source; `name` is used in messages (a path, or `<memory>`).
    pub fn new(mut source: R, name: impl Into<String>, options: ReadOptions) -> Result<Self, IngestError> {
        let file = name.into();
        let io = |source| IngestError::Io { file: file.clone(), source };
        let file_size = source.seek(SeekFrom::End(0)).map_err(io)?;
        source.seek(SeekFrom::Start(0)).map_err(io)?;
        let mut stream = Self {
            source,
            file,
            file_size,
            options,
            mode: Mode::Indexed(Indexed { chunks: Vec::new(), next: 0, heap: BinaryHeap::new(), order: 0 }),
            schemas: HashMap::new(),
            channels: BTreeMap::new(),
            metadata: Vec::new(),
            diagnostics: Vec::new(),
            bytes_read: 0,
            skipped_chunks: 0,
            failed: false,
            buf: Vec::new(),
            ends_with_magic: false,
        };
        stream.ends_with_magic = stream.check_end_magic();
        let summary = if stream.options.force_linear { None } else { stream.read_summary() };
        match summary {
            Some(summary) if !summary.chunk_indexes.is_empty() => stream.init_indexed(summary)?,
            _ => stream.init_linear()?,
        }
        Ok(stream)
    }

    fn check_end_magic(&mut self) -> bool {
        if self.file_size < 16 {
            return false;
        }
        let mut tail = [0u8; 8];
        let ok = self.source.seek(SeekFrom::End(-8)).is_ok() && self.source.read_exact(&mut tail).is_ok();
        let _ = self.source.seek(SeekFrom::Start(0));
        ok && tail == *mcap::MAGIC
    }

    fn io_err(&self, source: std::io::Error) -> IngestError {
        IngestError::Io { file: self.file.clone(), source }
    }

    /// The summary, or `None` when absent or unreadable (then the file is read linearly).
    fn read_summary(&mut self) -> Option<mcap::Summary> {
        let mut reader = mcap::sans_io::SummaryReader::new_with_options(
            mcap::sans_io::SummaryReaderOptions::default()
                .with_file_size(self.file_size)
                .with_record_length_limit(self.options.record_length_limit),
        );
        while let Some(event) = reader.next_event() {
            match event {
                Ok(SummaryReadEvent::ReadRequest(n)) => {
                    let n = n.min(self.options.record_length_limit);
                    let buf = reader.insert(n);
                    let read = self.source.read(buf).ok()?;
                    self.bytes_read += read as u64;
                    reader.notify_read(read);
                }
                Ok(SummaryReadEvent::SeekRequest(to)) => {
                    let pos = self.source.seek(to).ok()?;
                    reader.notify_seeked(pos);
                }
                Err(_) => return None,
            }
        }
        reader.finish()
    }

    fn add_channel(&mut self, id: u16, topic: &str, schema_id: u16, message_encoding: &str) {
        let schema = self
            .schemas
            .get(&schema_id)
            .cloned()
            .unwrap_or(SchemaInfo { name: String::new(), encoding: String::new() });
        let kind = MessageKind::classify(&schema.name, message_encoding);
        self.channels.insert(
            id,
            Arc::new(ChannelInfo {
                id,
                topic: topic.to_owned(),
                schema_name: schema.name,
                schema_encoding: schema.encoding,
                message_encoding: message_encoding.to_owned(),
                kind,
            }),
        );
    }

    fn selected(&self, channel_id: u16) -> Option<Arc<ChannelInfo>> {
        let ch = self.channels.get(&channel_id)?;
        match &self.options.topics {
            Some(topics) if !topics.iter().any(|t| *t == ch.topic) => None,
            _ => Some(Arc::clone(ch)),
        }
    }

    fn in_range(&self, log_time: u64) -> bool {
        let t = i64::try_from(log_time).unwrap_or(i64::MAX);
        self.options.start_ns.is_none_or(|s| t >= s) && self.options.end_ns.is_none_or(|e| t < e)
    }

    fn range_overlaps(&self, start: u64, end: u64) -> bool {
        let s = i64::try_from(start).unwrap_or(i64::MAX);
        let e = i64::try_from(end).unwrap_or(i64::MAX);
        self.options.start_ns.is_none_or(|lo| e >= lo) && self.options.end_ns.is_none_or(|hi| s < hi)
    }

    fn init_indexed(&mut self, summary: mcap::Summary) -> Result<(), IngestError> {
        for (id, s) in &summary.schemas {
            self.schemas.insert(*id, SchemaInfo { name: s.name.clone(), encoding: s.encoding.clone() });
        }
        let mut chans: Vec<_> = summary.channels.values().cloned().collect();
        chans.sort_by_key(|c| c.id);
        for c in chans {
            let schema_id = c.schema.as_ref().map_or(0, |s| s.id);
            self.add_channel(c.id, &c.topic, schema_id, &c.message_encoding);
        }
        // Metadata records, through their index.
        for index in &summary.metadata_indexes {
            if let Some(Record::Metadata(m)) = self.read_record_at(index.offset, index.length)? {
                self.metadata.push((m.name, m.metadata));
            }
        }
        let mut all: Vec<ChunkIndex> = summary.chunk_indexes.clone();
        all.sort_by_key(|c| c.chunk_start_offset);
        let selected_ids: Option<Vec<u16>> = self
            .options
            .topics
            .as_ref()
            .map(|_| self.channels.keys().copied().filter(|id| self.selected(*id).is_some()).collect());
        let mut chunks: Vec<(usize, ChunkIndex)> = all
            .into_iter()
            .enumerate()
            .filter(|(_, c)| self.range_overlaps(c.message_start_time, c.message_end_time))
            .filter(|(_, c)| match &selected_ids {
                None => true,
                Some(ids) => {
                    c.message_index_offsets.is_empty() || ids.iter().any(|id| c.message_index_offsets.contains_key(id))
                }
            })
            .collect();
        chunks.sort_by_key(|(i, c)| (c.message_start_time, *i));
        self.mode = Mode::Indexed(Indexed { chunks, next: 0, heap: BinaryHeap::new(), order: 0 });
        Ok(())
    }

    fn linear_reader(&self, skip_magic: bool) -> LinearReader {
        LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_emit_chunks(true)
                .with_skip_start_magic(skip_magic)
                .with_record_length_limit(self.options.record_length_limit),
        )
    }

    fn init_linear(&mut self) -> Result<(), IngestError> {
        if self.options.follow.is_none() {
            self.scan_channels();
        }
        self.source.seek(SeekFrom::Start(0)).map_err(|e| self.io_err(e))?;
        let reader = self.linear_reader(false);
        self.mode = Mode::Linear(Box::new(Linear {
            reader,
            offset: 8,
            chunk_count: 0,
            pending: std::collections::VecDeque::new(),
            done: false,
            rewind: false,
            seen_size: self.file_size,
            last_growth: Instant::now(),
        }));
        Ok(())
    }

    /// One pass over the whole file registering schemas and channels (inside chunks too),
    /// decoding no message; stops quietly at the first problem (the real pass reports it).
    fn scan_channels(&mut self) {
        if self.source.seek(SeekFrom::Start(0)).is_err() {
            return;
        }
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default().with_record_length_limit(self.options.record_length_limit),
        );
        let mut found: Vec<Record<'static>> = Vec::new();
        while let Some(event) = reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(n)) => {
                    let buf = reader.insert(n.clamp(1, READ_SIZE));
                    match self.source.read(buf) {
                        Ok(read) => reader.notify_read(read),
                        Err(_) => break,
                    }
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    if opcode == 0x03 || opcode == 0x04 {
                        match parse_record(opcode, data) {
                            Ok(r) => found.push(r.into_owned()),
                            Err(_) => break,
                        }
                    }
                }
                Err(_) => break,
            }
        }
        for r in found {
            match r {
                Record::Schema { header, .. } => {
                    self.schemas
                        .entry(header.id)
                        .or_insert(SchemaInfo { name: header.name, encoding: header.encoding });
                }
                Record::Channel(c) if !self.channels.contains_key(&c.id) => {
                    self.add_channel(c.id, &c.topic, c.schema_id, &c.message_encoding);
                }
                _ => {}
            }
        }
    }

    /// Reads the bytes of one whole record at `offset` (opcode, length, body) into `self.buf`.
    fn read_raw_at(&mut self, offset: u64, length: u64) -> Result<(), IngestError> {
        let bad = |reason: String| IngestError::Format { file: self.file.clone(), offset, reason };
        if length < 9 || offset.saturating_add(length) > self.file_size {
            return Err(bad(format!("index points outside the file (length {length})")));
        }
        let len = usize::try_from(length)
            .ok()
            .filter(|&l| l <= self.options.record_length_limit.saturating_add(9))
            .ok_or_else(|| bad(format!("record length {length} exceeds the limit")))?;
        self.source.seek(SeekFrom::Start(offset)).map_err(|e| self.io_err(e))?;
        self.buf.clear();
        self.buf.resize(len, 0);
        let mut buf = std::mem::take(&mut self.buf);
        let r = self.source.read_exact(&mut buf);
        self.buf = buf;
        r.map_err(|e| self.io_err(e))?;
        self.bytes_read += length;
        let mut lb = [0u8; 8];
        lb.copy_from_slice(&self.buf[1..9]);
        let body_len = u64::from_le_bytes(lb);
        if body_len != length - 9 {
            return Err(bad(format!(
                "{} record length {body_len} does not match its index ({})",
                record_name(self.buf[0]),
                length - 9
            )));
        }
        Ok(())
    }

    /// Reads and parses one whole record at `offset`.
    fn read_record_at(&mut self, offset: u64, length: u64) -> Result<Option<Record<'static>>, IngestError> {
        self.read_raw_at(offset, length)?;
        let op = self.buf[0];
        parse_record(op, &self.buf[9..]).map(|r| Some(r.into_owned())).map_err(|e| IngestError::Format {
            file: self.file.clone(),
            offset,
            reason: format!("{} record: {e}", record_name(op)),
        })
    }

    /// Decodes a chunk's messages (selected topics, in range), sorted by log time; handles
    /// schema/channel records inside. `record` is the whole chunk record (opcode, length,
    /// body). The CRC is checked before anything is returned, and every length is checked
    /// against [`ReadOptions::record_length_limit`].
    fn chunk_messages(&mut self, record: &[u8], index: usize, offset: u64) -> Result<Vec<RawMessage>, IngestError> {
        let mut out = Vec::new();
        let fail = |reason: String| IngestError::BadChunk { file: self.file.clone(), index, offset, reason };
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_skip_start_magic(true)
                .with_skip_end_magic(true)
                .with_prevalidate_chunk_crcs(true)
                .with_record_length_limit(self.options.record_length_limit),
        );
        let mut input = record;
        let mut records = Vec::new();
        while let Some(event) = reader.next_event() {
            match event.map_err(|e| fail(e.to_string()))? {
                LinearReadEvent::ReadRequest(n) => {
                    let k = n.min(input.len());
                    reader.insert(k).copy_from_slice(&input[..k]);
                    reader.notify_read(k);
                    input = &input[k..];
                }
                LinearReadEvent::Record { opcode, data } => {
                    let r =
                        parse_record(opcode, data).map_err(|e| fail(format!("{} record: {e}", record_name(opcode))))?;
                    records.push(r.into_owned());
                }
            }
        }
        for r in records {
            match r {
                Record::Schema { header, .. } => {
                    self.schemas
                        .entry(header.id)
                        .or_insert(SchemaInfo { name: header.name, encoding: header.encoding });
                }
                Record::Channel(c) if !self.channels.contains_key(&c.id) => {
                    self.add_channel(c.id, &c.topic, c.schema_id, &c.message_encoding);
                }
                Record::Message { header, data } => {
                    if !self.in_range(header.log_time) {
                        continue;
                    }
                    if let Some(channel) = self.selected(header.channel_id) {
                        out.push(RawMessage {
                            channel,
                            sequence: header.sequence,
                            log_time: header.log_time,
                            publish_time: header.publish_time,
                            data: data.into_owned(),
                        });
                    }
                }
                _ => {}
            }
        }
        out.sort_by_key(|m| m.log_time);
        Ok(out)
    }

    fn skip_or_fail(&mut self, err: IngestError) -> Result<(), IngestError> {
        match err {
            IngestError::BadChunk { index, offset, reason, .. } if self.options.skip_bad_chunks => {
                self.skipped_chunks += 1;
                self.diagnostics.push(Diagnostic {
                    code: "bad_chunk_skipped",
                    offset: Some(offset),
                    message: format!("{}: skipped corrupt chunk {index} at byte {offset}: {reason}", self.file),
                });
                Ok(())
            }
            e => Err(e),
        }
    }

    fn next_indexed(&mut self) -> Option<Result<RawMessage, IngestError>> {
        loop {
            let Mode::Indexed(ix) = &mut self.mode else {
                return None;
            };
            let load = match ix.chunks.get(ix.next) {
                None => false,
                Some((_, c)) => ix.heap.peek().is_none_or(|top| c.message_start_time <= top.log_time),
            };
            if !load {
                return ix.heap.pop().map(|item| Ok(item.msg));
            }
            let (index, chunk) = ix.chunks[ix.next].clone();
            ix.next += 1;
            let offset = chunk.chunk_start_offset;
            let result = self
                .read_raw_at(offset, chunk.chunk_length)
                .map_err(|e| match e {
                    IngestError::Format { reason, .. } => {
                        IngestError::BadChunk { file: self.file.clone(), index, offset, reason }
                    }
                    e => e,
                })
                .and_then(|()| {
                    if self.buf.first() != Some(&0x06) {
                        return Err(IngestError::BadChunk {
                            file: self.file.clone(),
                            index,
                            offset,
                            reason: "chunk index does not point at a chunk record".into(),
                        });
                    }
                    let record = std::mem::take(&mut self.buf);
                    let r = self.chunk_messages(&record, index, offset);
                    self.buf = record;
                    r
                });
            match result {
                Ok(msgs) => {
                    let Mode::Indexed(ix) = &mut self.mode else {
                        return None;
                    };
                    for msg in msgs {
                        ix.order += 1;
                        ix.heap.push(HeapItem { log_time: msg.log_time, order: ix.order, msg });
                    }
                }
                Err(e) => {
                    if let Err(e) = self.skip_or_fail(e) {
                        return Some(Err(e));
                    }
                }
            }
        }
    }

    /// Following: after the reader reached the end of the data, resume from the last complete
    /// record if the file has grown (`Ok(true)`), else say whether to keep waiting.
    fn resume(&mut self) -> Result<Option<Poll>, IngestError> {
        let Some(follow) = self.options.follow else {
            return Ok(None);
        };
        let size = self.source.seek(SeekFrom::End(0)).map_err(|e| self.io_err(e))?;
        let Mode::Linear(lin) = &mut self.mode else {
            return Ok(None);
        };
        if size <= lin.seen_size {
            if lin.last_growth.elapsed() < follow.quiet_period {
                return Ok(Some(Poll::Pending));
            }
            // Quiet for too long: what is there is all there is.
            lin.done = true;
            let (offset, chunks) = (lin.offset, lin.chunk_count);
            if offset < size {
                let secs = follow.quiet_period.as_secs_f64();
                self.truncated(offset, chunks, &format!("the file stopped growing ({secs:.1} s without new data)"));
            }
            return Ok(Some(Poll::End));
        }
        lin.seen_size = size;
        lin.last_growth = Instant::now();
        self.file_size = size;
        let offset = lin.offset;
        let skip = offset > 8;
        self.source.seek(SeekFrom::Start(if skip { offset } else { 0 })).map_err(|e| self.io_err(e))?;
        let reader = self.linear_reader(skip);
        if let Mode::Linear(lin) = &mut self.mode {
            lin.reader = reader;
            lin.rewind = false;
        }
        Ok(None)
    }

    /// Following: the data ends inside (or at) the record at the current offset — wait.
    fn wait_for_more(&mut self) -> Option<Poll> {
        self.options.follow?;
        if let Mode::Linear(lin) = &mut self.mode {
            lin.rewind = true;
        }
        Some(Poll::Pending)
    }

    fn poll_linear(&mut self) -> Result<Poll, IngestError> {
        loop {
            let Mode::Linear(lin) = &mut self.mode else {
                return Ok(Poll::End);
            };
            if let Some(m) = lin.pending.pop_front() {
                return Ok(Poll::Message(m));
            }
            if lin.done {
                return Ok(Poll::End);
            }
            if lin.rewind {
                if let Some(p) = self.resume()? {
                    return Ok(p);
                }
                continue;
            }
            let record_offset = lin.offset;
            let following = self.options.follow.is_some();
            let event = match lin.reader.next_event() {
                None => {
                    lin.done = true;
                    return Ok(Poll::End);
                }
                Some(e) => e,
            };
            let (opcode, data) = match event {
                Ok(LinearReadEvent::ReadRequest(n)) => {
                    let buf = lin.reader.insert(n.clamp(1, READ_SIZE));
                    match self.source.read(buf) {
                        Ok(0) if following => {
                            if let Some(p) = self.wait_for_more() {
                                return Ok(p);
                            }
                        }
                        Ok(read) => {
                            self.bytes_read += read as u64;
                            lin.reader.notify_read(read);
                        }
                        Err(e) => {
                            lin.done = true;
                            return Err(IngestError::Io { file: self.file.clone(), source: e });
                        }
                    }
                    continue;
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    lin.offset += 9 + data.len() as u64;
                    let mut record = Vec::with_capacity(data.len() + 9);
                    record.push(opcode);
                    record.extend_from_slice(&(data.len() as u64).to_le_bytes());
                    record.extend_from_slice(data);
                    (opcode, record)
                }
                Err(mcap::McapError::UnexpectedEof) => {
                    lin.done = true;
                    let chunks = lin.chunk_count;
                    self.truncated(record_offset, chunks, "it ends inside the record");
                    return Ok(Poll::End);
                }
                Err(mcap::McapError::RecordTooLarge { len, .. })
                    if record_offset.saturating_add(9).saturating_add(len) > self.file_size =>
                {
                    if let Some(p) = self.wait_for_more() {
                        return Ok(p);
                    }
                    // A record longer than what is left of the file: the file was cut, or the
                    // writer is still filling in this chunk (mcap writes u64::MAX until then).
                    let Mode::Linear(lin) = &mut self.mode else {
                        return Ok(Poll::End);
                    };
                    lin.done = true;
                    let chunks = lin.chunk_count;
                    let what = if len == u64::MAX {
                        "its last chunk is still being written (length not yet filled in), starting"
                    } else {
                        "it ends inside the record"
                    };
                    self.truncated(record_offset, chunks, what);
                    return Ok(Poll::End);
                }
                Err(e) => {
                    lin.done = true;
                    return Err(IngestError::Format {
                        file: self.file.clone(),
                        offset: record_offset,
                        reason: e.to_string(),
                    });
                }
            };
            if opcode == 0x06 {
                let index = lin.chunk_count;
                match self.chunk_messages(&data, index, record_offset) {
                    Ok(msgs) => {
                        if let Mode::Linear(lin) = &mut self.mode {
                            lin.chunk_count += 1;
                            lin.pending.extend(msgs);
                        }
                    }
                    Err(e) => {
                        // Following, the last chunk of the file may still be being filled in
                        // (its header is written after its length): read it again later.
                        let at_end = record_offset.saturating_add(data.len() as u64) >= self.current_size();
                        if following && at_end {
                            if let Mode::Linear(lin) = &mut self.mode {
                                lin.offset = record_offset;
                            }
                            if let Some(p) = self.wait_for_more() {
                                return Ok(p);
                            }
                        }
                        if let Mode::Linear(lin) = &mut self.mode {
                            lin.chunk_count += 1;
                        }
                        self.skip_or_fail(e)?;
                    }
                }
                continue;
            }
            let record = match parse_record(opcode, &data[9..]) {
                Ok(r) => r,
                Err(e) => {
                    lin.done = true;
                    return Err(IngestError::Format {
                        file: self.file.clone(),
                        offset: record_offset,
                        reason: format!("{} record: {e}", record_name(opcode)),
                    });
                }
            };
            match record {
                Record::Schema { header, .. } => {
                    self.schemas
                        .entry(header.id)
                        .or_insert(SchemaInfo { name: header.name, encoding: header.encoding });
                }
                Record::Channel(c) if !self.channels.contains_key(&c.id) => {
                    self.add_channel(c.id, &c.topic, c.schema_id, &c.message_encoding);
                }
                Record::Message { header, data } => {
                    if !self.in_range(header.log_time) {
                        continue;
                    }
                    if let Some(channel) = self.selected(header.channel_id) {
                        return Ok(Poll::Message(RawMessage {
                            channel,
                            sequence: header.sequence,
                            log_time: header.log_time,
                            publish_time: header.publish_time,
                            data: data.into_owned(),
                        }));
                    }
                }
                Record::Metadata(m) => self.metadata.push((m.name, m.metadata)),
                Record::DataEnd(_) | Record::Footer(_) => {
                    let end = if let Mode::Linear(lin) = &mut self.mode {
                        lin.done = true;
                        lin.offset
                    } else {
                        0
                    };
                    // Following, the writer writes the summary and footer after this: not a truncation.
                    let complete = self.ends_with_magic || following;
                    if !complete {
                        self.diagnostics.push(Diagnostic {
                            code: "truncated",
                            offset: Some(end),
                            message: format!(
                                "{}: file is truncated after the data section (which ends at byte {end}): every message \
                                 was read, but the summary and index are missing or incomplete",
                                self.file
                            ),
                        });
                    }
                }
                _ => {}
            }
        }
    }

    /// The source's current size (it grows while following), without moving the read position
    /// for good.
    fn current_size(&mut self) -> u64 {
        let Ok(pos) = self.source.stream_position() else {
            return self.file_size;
        };
        let size = self.source.seek(SeekFrom::End(0)).unwrap_or(self.file_size);
        let _ = self.source.seek(SeekFrom::Start(pos));
        size
    }

    fn truncated(&mut self, offset: u64, chunks: usize, what: &str) {
        let tail = self.file_size.saturating_sub(offset);
        self.diagnostics.push(Diagnostic {
            code: "truncated",
            offset: Some(offset),
            message: format!(
                "{}: file is truncated (or still being written): {what} at byte {offset} \
                 ({tail} bytes ignored); the {chunks} complete chunks before it were read",
                self.file
            ),
        });
    }

    /// How the file is read.
    #[must_use]
    pub fn mode(&self) -> ReadMode {
        match self.mode {
            Mode::Indexed(_) => ReadMode::Indexed,
            Mode::Linear(_) => ReadMode::Linear,
        }
    }

    /// The file name used in messages.
    #[must_use]
    pub fn file(&self) -> &str {
        &self.file
    }

    /// Channels known so far (all of them in indexed mode; those seen so far in linear mode).
    pub fn channels(&self) -> impl Iterator<Item = &Arc<ChannelInfo>> {
        self.channels.values()
    }

    /// Metadata records seen so far (all of them in indexed mode).
    #[must_use]
    pub fn metadata(&self) -> &[(String, BTreeMap<String, String>)] {
        &self.metadata
    }

    /// Diagnostics so far (truncation, skipped chunks).
    #[must_use]
    pub fn diagnostics(&self) -> &[Diagnostic] {
        &self.diagnostics
    }

    /// Chunks skipped because they were corrupt.
    #[must_use]
    pub fn skipped_chunks(&self) -> usize {
        self.skipped_chunks
    }

    /// Bytes read from the source so far.
    #[must_use]
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    /// Size of the source in bytes.
    #[must_use]
    pub fn total_bytes(&self) -> u64 {
        self.file_size
    }

    /// The next message, or [`Poll::Pending`] when following a growing file that has no new
    /// message yet (then [`wait`](Self::wait) and call again), or [`Poll::End`]. After an
    /// error, [`Poll::End`].
    pub fn poll_message(&mut self) -> Result<Poll, IngestError> {
        if self.failed {
            return Ok(Poll::End);
        }
        let item = match self.mode {
            Mode::Indexed(_) => match self.next_indexed() {
                None => Ok(Poll::End),
                Some(r) => r.map(Poll::Message),
            },
            Mode::Linear(_) => self.poll_linear(),
        };
        if item.is_err() {
            self.failed = true;
        }
        item
    }

    /// Sleeps one [`FollowOptions::poll_interval`] (nothing when not following).
    pub fn wait(&self) {
        if let Some(f) = self.options.follow {
            std::thread::sleep(f.poll_interval);
        }
    }

    /// True when following a growing file (follow asked for, and the file had no summary).
    #[must_use]
    pub fn is_following(&self) -> bool {
        self.options.follow.is_some() && matches!(self.mode, Mode::Linear(_))
    }

    /// Whether the stream has a summary-derived view of all channels up front.
    #[must_use]
    pub fn has_summary(&self) -> bool {
        matches!(self.mode, Mode::Indexed(_))
    }
}

impl<R: Read + Seek> Iterator for MessageStream<R> {
    type Item = Result<RawMessage, IngestError>;

    /// The next message; when following a growing file, waits for it (see
    /// [`poll_message`](MessageStream::poll_message) to act on what is there first).
    fn next(&mut self) -> Option<Self::Item> {
        loop {
            match self.poll_message() {
                Ok(Poll::Message(m)) => return Some(Ok(m)),
                Ok(Poll::End) => return None,
                Ok(Poll::Pending) => self.wait(),
                Err(e) => return Some(Err(e)),
            }
        }
    }
}
