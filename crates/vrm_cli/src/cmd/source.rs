//! Options shared by every subcommand that reads a recording: which cameras, how to sync
//! them, which time range, and what to do with corrupt chunks.

use vrm_core::roadmap::Roadmap;
use vrm_mcap::{DecodeOptions, FollowOptions, IngestOptions, ReadOptions, SyncOptions};

/// How to read a recording (flattened into each subcommand's arguments).
#[derive(Debug, Clone, clap::Args)]
pub struct RecordingArgs {
    /// Camera image topics, in view order (comma separated); default: every image topic.
    #[arg(long, value_delimiter = ',')]
    pub cameras: Option<Vec<String>>,
    /// Frame-set grouping tolerance in milliseconds; default: half the median frame interval
    /// of the slowest camera (the one every set is anchored on), or 50 ms when no camera has
    /// two images to measure it from (a one-shot capture).
    #[arg(long)]
    pub tolerance_ms: Option<f64>,
    /// Read only messages logged at or after this time (ns since the epoch).
    #[arg(long)]
    pub start_ns: Option<i64>,
    /// Read only messages logged before this time (ns since the epoch).
    #[arg(long)]
    pub end_ns: Option<i64>,
    /// Skip (and count) chunks whose CRC does not match instead of failing.
    #[arg(long)]
    pub skip_bad_chunks: bool,
    /// Keep frame sets without a joint state (by default they are dropped and counted when
    /// the recording has joint states).
    #[arg(long)]
    pub allow_missing_joints: bool,
    /// Follow a recording that is still being written: read to its end, wait for more, and
    /// stop at its footer or after --quiet-s seconds without new data.
    #[arg(long)]
    pub follow: bool,
    /// With --follow: stop after this many seconds without new data.
    #[arg(long, default_value_t = 5.0, requires = "follow")]
    pub quiet_s: f64,
    /// Decode JPEG images in full even when they are used at a half, quarter or eighth of
    /// their size (by default they are decoded at that scale, which is faster).
    #[arg(long)]
    pub full_decode: bool,
}

impl RecordingArgs {
    /// The reader options these arguments ask for.
    pub fn ingest_options(&self) -> anyhow::Result<IngestOptions> {
        let tolerance_ns = match self.tolerance_ms {
            None => None,
            Some(ms) if ms.is_finite() && ms > 0.0 => Some((ms * 1e6).round() as i64),
            Some(ms) => anyhow::bail!("--tolerance-ms must be a positive number, got {ms}"),
        };
        if let (Some(start), Some(end)) = (self.start_ns, self.end_ns) {
            if start >= end {
                anyhow::bail!("--start-ns {start} must be before --end-ns {end}");
            }
        }
        let follow = if self.follow {
            if !(self.quiet_s.is_finite() && self.quiet_s > 0.0) {
                anyhow::bail!("--quiet-s must be a positive number of seconds, got {}", self.quiet_s);
            }
            Some(FollowOptions {
                quiet_period: std::time::Duration::from_secs_f64(self.quiet_s),
                ..FollowOptions::default()
            })
        } else {
            None
        };
        Ok(IngestOptions {
            read: ReadOptions {
                start_ns: self.start_ns,
                end_ns: self.end_ns,
                skip_bad_chunks: self.skip_bad_chunks,
                follow,
                ..ReadOptions::default()
            },
            sync: SyncOptions {
                cameras: self.cameras.clone(),
                tolerance_ns,
                require_joints: !self.allow_missing_joints,
                ..SyncOptions::default()
            },
            // The caller sets the working size (`IngestOptions::for_preprocess`).
            decode: DecodeOptions { full_decode: self.full_decode, ..DecodeOptions::default() },
        })
    }
}

/// How to read the one-shot query recordings of `vrm plan` (obstacles, start, goal): their
/// cameras are the roadmap's, and their images are decoded at its working size.
#[derive(Debug, Clone, clap::Args)]
pub struct QueryArgs {
    /// Frame-set grouping tolerance of the obstacle, start and goal recordings, in
    /// milliseconds; default: half their median frame interval, or 50 ms for a one-shot
    /// capture (one image per camera).
    #[arg(long)]
    pub tolerance_ms: Option<f64>,
    /// Decode JPEG query images in full instead of at the roadmap's working scale.
    #[arg(long)]
    pub full_decode: bool,
}

impl QueryArgs {
    /// The reader options for query recordings of `roadmap`: decoded at its working size, and
    /// each camera's images required at the roadmap camera's recorded size (another size is
    /// an error naming the camera and both sizes).
    pub fn ingest_options(&self, roadmap: &Roadmap) -> anyhow::Result<IngestOptions> {
        let recording = RecordingArgs {
            cameras: None,
            tolerance_ms: self.tolerance_ms,
            start_ns: None,
            end_ns: None,
            skip_bad_chunks: false,
            allow_missing_joints: true,
            follow: false,
            quiet_s: 5.0,
            full_decode: self.full_decode,
        };
        Ok(roadmap_queries(recording.ingest_options()?, roadmap))
    }
}

/// `options` for query recordings of `roadmap`: decoded for its preprocessing, and each
/// camera's images required at the roadmap camera's recorded size.
pub fn roadmap_queries(options: IngestOptions, roadmap: &Roadmap) -> IngestOptions {
    let mut options = options.for_preprocess(&roadmap.params().preprocess);
    options.decode.camera_working_size =
        roadmap.params().cameras.iter().map(|c| (c.name.clone(), (c.width, c.height))).collect();
    options.decode.camera_source_size = roadmap.camera_sizes();
    options
}
