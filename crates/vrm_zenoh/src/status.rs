//! The service's counters and the [`Status`] it publishes on `vrm/<robot>/status`.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

/// Counters shared by the service's threads.
#[derive(Debug, Default)]
pub struct Counters {
    /// Camera images received (before the queue).
    pub images_received: AtomicU64,
    /// Joint states received.
    pub joint_states_received: AtomicU64,
    /// Samples dropped because the sample queue stayed full (after the backpressure wait).
    pub samples_dropped_queue_full: AtomicU64,
    /// Samples that never arrived, from the gaps in rmw_zenoh publishers' sequence numbers.
    pub samples_lost_upstream: AtomicU64,
    /// Frame sets that came out of the sync.
    pub frame_sets_synced: AtomicU64,
    /// Frame sets appended to the journal.
    pub frame_sets_journaled: AtomicU64,
    /// Frame sets the journal could not be written for (a full disk): not learned.
    pub frame_sets_not_journaled: AtomicU64,
    /// Journal files found torn or damaged at the start (each also in `last_errors`).
    pub journal_files_damaged: AtomicU64,
    /// Frame sets inserted into the roadmap (initial build included).
    pub frame_sets_inserted: AtomicU64,
    /// Frame sets the roadmap refused (cameras, sizes or joints differ from the roadmap's).
    pub frame_sets_rejected: AtomicU64,
    /// Frame sets replayed from the journal at start.
    pub frame_sets_replayed: AtomicU64,
    /// Frame sets dropped because the service does not learn (serve mode).
    pub frame_sets_ignored: AtomicU64,
    /// Checkpoints written.
    pub checkpoints: AtomicU64,
    /// Obstacle images received.
    pub obstacles_received: AtomicU64,
    /// Obstacle updates applied.
    pub obstacles_applied: AtomicU64,
    /// Obstacle images dropped because the obstacle queue stayed full.
    pub obstacles_dropped_queue_full: AtomicU64,
    /// Plan requests received.
    pub plans_received: AtomicU64,
    /// Plan requests answered with a plan.
    pub plans_answered: AtomicU64,
    /// Plan requests answered with an error (malformed, no roadmap yet, planner error).
    pub plans_failed: AtomicU64,
    /// Plan requests refused because the plan queue was full.
    pub plans_refused_busy: AtomicU64,
    /// Paths published (JSON).
    pub paths_published: AtomicU64,
    /// Joint trajectories published.
    pub trajectories_published: AtomicU64,
    /// Publications that failed (path, trajectory, status).
    pub publish_errors: AtomicU64,
    /// Malformed payloads per key expression.
    pub malformed: Mutex<BTreeMap<String, u64>>,
    /// The last error messages (at most [`LAST_ERRORS`]).
    pub last_errors: Mutex<Vec<String>>,
}

/// How many recent error messages the status keeps.
pub const LAST_ERRORS: usize = 8;

/// Increments a counter.
pub fn inc(c: &AtomicU64) {
    c.fetch_add(1, Ordering::Relaxed);
}

fn get(c: &AtomicU64) -> u64 {
    c.load(Ordering::Relaxed)
}

impl Counters {
    /// Counts a malformed payload on `key` and remembers the message.
    pub fn malformed(&self, key: &str, message: String) {
        *self.malformed.lock().unwrap_or_else(std::sync::PoisonError::into_inner).entry(key.to_owned()).or_insert(0) +=
            1;
        self.error(message);
    }

    /// Remembers an error message (the most recent [`LAST_ERRORS`]).
    pub fn error(&self, message: String) {
        tracing::warn!("{message}");
        let mut last = self.last_errors.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if last.len() == LAST_ERRORS {
            last.remove(0);
        }
        last.push(message);
    }
}

/// Sync counts of the live streams.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SyncStatus {
    /// Incomplete sets dropped.
    pub dropped_sets: u64,
    /// By reason.
    pub dropped_by_reason: BTreeMap<String, u64>,
    /// Images that arrived after their instant was decided, per stream.
    pub late: BTreeMap<String, u64>,
}

/// What `vrm/<robot>/status` carries (JSON). Every drop is counted here.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// The robot.
    pub robot: String,
    /// `learn` or `serve`.
    pub mode: String,
    /// `learning` (no roadmap yet), `ready`, or `stopped`.
    pub state: String,
    /// Roadmap nodes (0 before the first build).
    pub nodes: usize,
    /// Roadmap edges.
    pub edges: usize,
    /// Nodes free of the current obstacles.
    pub free_nodes: usize,
    /// The obstacle state's version.
    pub obstacles_version: u64,
    /// The local planner plans use (empty before the first build).
    #[serde(default)]
    pub local_planner: String,
    /// Why it is that one (what of the roadmap decided `auto`, or that it was named).
    #[serde(default)]
    pub local_planner_reason: String,
    /// Frame sets collected towards the first build (learn mode without a roadmap).
    pub initial_frame_sets: usize,
    /// Counters (see [`Counters`] for each).
    pub counts: BTreeMap<String, u64>,
    /// Frame-set sync drops.
    pub sync: SyncStatus,
    /// Malformed payloads per key.
    pub malformed: BTreeMap<String, u64>,
    /// Recent errors.
    pub last_errors: Vec<String>,
    /// Bytes held by the sample, frame-set and plan queues, their peaks and bounds.
    #[serde(default)]
    pub queues: BTreeMap<String, crate::budget::QueueBytes>,
}

impl Status {
    /// A counter by name (0 when absent).
    #[must_use]
    pub fn count(&self, name: &str) -> u64 {
        self.counts.get(name).copied().unwrap_or(0)
    }

    /// Every drop: samples, sync, obstacles, refused plans, frame sets not journaled.
    #[must_use]
    pub fn dropped_total(&self) -> u64 {
        self.count("samples_dropped_queue_full")
            + self.sync.dropped_sets
            + self.sync.late.values().sum::<u64>()
            + self.count("obstacles_dropped_queue_full")
            + self.count("plans_refused_busy")
            + self.count("frame_sets_ignored")
            + self.count("frame_sets_not_journaled")
            + self.count("samples_lost_upstream")
    }
}

impl Counters {
    /// The counters by name.
    #[must_use]
    pub fn snapshot(&self) -> (BTreeMap<String, u64>, BTreeMap<String, u64>, Vec<String>) {
        let counts = [
            ("images_received", &self.images_received),
            ("joint_states_received", &self.joint_states_received),
            ("samples_dropped_queue_full", &self.samples_dropped_queue_full),
            ("samples_lost_upstream", &self.samples_lost_upstream),
            ("frame_sets_synced", &self.frame_sets_synced),
            ("frame_sets_journaled", &self.frame_sets_journaled),
            ("frame_sets_not_journaled", &self.frame_sets_not_journaled),
            ("journal_files_damaged", &self.journal_files_damaged),
            ("frame_sets_inserted", &self.frame_sets_inserted),
            ("frame_sets_rejected", &self.frame_sets_rejected),
            ("frame_sets_replayed", &self.frame_sets_replayed),
            ("frame_sets_ignored", &self.frame_sets_ignored),
            ("checkpoints", &self.checkpoints),
            ("obstacles_received", &self.obstacles_received),
            ("obstacles_applied", &self.obstacles_applied),
            ("obstacles_dropped_queue_full", &self.obstacles_dropped_queue_full),
            ("plans_received", &self.plans_received),
            ("plans_answered", &self.plans_answered),
            ("plans_failed", &self.plans_failed),
            ("plans_refused_busy", &self.plans_refused_busy),
            ("paths_published", &self.paths_published),
            ("trajectories_published", &self.trajectories_published),
            ("publish_errors", &self.publish_errors),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), get(v)))
        .collect();
        let malformed = self.malformed.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone();
        let last = self.last_errors.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone();
        (counts, malformed, last)
    }
}

/// An error and its causes on one line, `outer: cause: root cause` (the status's error list is
/// one line per error; each error says only its own part, its causes are its sources).
pub(crate) fn with_causes(e: &(dyn std::error::Error + '_)) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}
