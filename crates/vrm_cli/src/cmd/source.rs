//! Options shared by every subcommand that reads a recording: which cameras, how to sync
//! them, which time range, and what to do with corrupt chunks.

use vrm_mcap::{IngestOptions, ReadOptions, SyncOptions};

/// How to read a recording (flattened into each subcommand's arguments).
#[derive(Debug, Clone, clap::Args)]
pub struct RecordingArgs {
    /// Camera image topics, in view order (comma separated); default: every image topic.
    #[arg(long, value_delimiter = ',')]
    pub cameras: Option<Vec<String>>,
    /// Frame-set grouping tolerance in milliseconds; default: half the median frame interval.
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
        Ok(IngestOptions {
            read: ReadOptions {
                start_ns: self.start_ns,
                end_ns: self.end_ns,
                skip_bad_chunks: self.skip_bad_chunks,
                ..ReadOptions::default()
            },
            sync: SyncOptions {
                cameras: self.cameras.clone(),
                tolerance_ns,
                require_joints: !self.allow_missing_joints,
                ..SyncOptions::default()
            },
        })
    }
}
