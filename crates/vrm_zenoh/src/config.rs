//! The service's configuration (`vrm serve --config vrm.toml`) and the zenoh configuration it
//! opens its session with.
//!
//! ```toml
//! robot = "arm1"                      # keys under vrm/arm1/...
//! zenoh_config = "zenoh.json5"        # optional: the user's zenoh config (TLS, usrpwd, ACL, ...)
//! listen = ["tcp/127.0.0.1:7447"]     # used when the zenoh config sets no listen endpoints
//! ros_namespace = ""                  # prefix of ROS topic keys (zenoh-bridge-ros2dds namespace)
//!
//! [roadmap]
//! file = "arm1.vrm"                   # loaded; in learn mode created and checkpointed
//! learn = true                        # grow the roadmap from the camera streams
//! journal_dir = "arm1.journal"        # default: <file>.journal
//! checkpoint_every_sets = 1000
//! checkpoint_every_s = 30.0
//! initial_frame_sets = 100            # learn mode without a roadmap file: build after this many
//! background = "median"               # or an MCAP recording of the empty scene
//! metric = "rp-l2"
//! k = 10
//! insert_batch = 1024                 # at most this many queued frame sets inserted at once
//!
//! [[cameras]]
//! name = "top"
//! topic = "/top/image"                # a ROS topic (key: top/image), or: key = "any/zenoh/key"
//! format = "ros2_image"               # ros2_image | ros2_compressed_image | foxglove_raw_image | foxglove_compressed_image
//!
//! [joints]                            # optional: joint states, ROS 2 sensor_msgs/msg/JointState CDR
//! topic = "/joint_states"
//!
//! [sync]
//! tolerance_ms = 10.0
//!
//! [queues]                            # each bounded in items and in bytes
//! samples = 1024                      # samples waiting to be decoded ...
//! samples_mb = 256.0                  # ... and at most this many MB of their payloads
//! frame_sets = 1024                   # frame sets waiting to be learned ...
//! frame_sets_mb = 512.0               # ... and at most this many MB of their images
//! plans = 64                          # plan requests waiting; more are refused (error reply) ...
//! plans_mb = 256.0                    # ... as are those past this many MB of requests
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use zenoh::key_expr::KeyExpr;

use crate::keys::{self, ImagePayloadFormat, KeyError};
use crate::trajectory::TrajectoryTiming;

/// The default listen endpoint: loopback only.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

/// The default `roadmap.insert_batch` (and `queues.frame_sets`): at 20,000 nodes an insertion
/// costs about 0.4 s whatever its size, so ingest reaches 500 frame sets/s only in batches of
/// several hundred.
pub const DEFAULT_INSERT_BATCH: usize = 1024;

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A key or name is not a valid zenoh key (chunk).
    #[error("configuration: {0}")]
    Key(#[from] KeyError),
    /// A field is missing or inconsistent.
    #[error("configuration field `{field}`: {reason}")]
    Field {
        /// The field.
        field: String,
        /// Why.
        reason: String,
    },
    /// The zenoh configuration file cannot be read.
    #[error("zenoh configuration {path}")]
    ZenohFile {
        /// The file.
        path: PathBuf,
        /// zenoh's reason.
        #[source]
        source: zenoh::Error,
    },
    /// A zenoh configuration key cannot be set.
    #[error("zenoh configuration key `{key}`")]
    ZenohKey {
        /// The key.
        key: &'static str,
        /// zenoh's reason.
        #[source]
        source: zenoh::Error,
    },
}

fn field(field: impl Into<String>, reason: impl Into<String>) -> ConfigError {
    ConfigError::Field { field: field.into(), reason: reason.into() }
}

/// One camera stream.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// The camera's name: the roadmap's view name, and the chunk of its obstacle key.
    pub name: String,
    /// A ROS 2 topic (as `zenoh-bridge-ros2dds` routes it); exclusive with `key`.
    #[serde(default)]
    pub topic: Option<String>,
    /// A zenoh key expression given verbatim; exclusive with `topic`.
    #[serde(default)]
    pub key: Option<String>,
    /// Payload format of the images (and of this camera's obstacle images).
    pub format: ImagePayloadFormat,
}

/// The joint-state stream (ROS 2 `sensor_msgs/msg/JointState` CDR).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JointsConfig {
    /// A ROS 2 topic; exclusive with `key`.
    #[serde(default)]
    pub topic: Option<String>,
    /// A zenoh key expression given verbatim.
    #[serde(default)]
    pub key: Option<String>,
}

/// The roadmap and learn mode.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RoadmapConfig {
    /// The roadmap file: loaded when it exists; in learn mode created and checkpointed.
    pub file: PathBuf,
    /// Grow the roadmap from the camera streams (frame sets journaled, inserted, checkpointed).
    #[serde(default)]
    pub learn: bool,
    /// Journal directory (learn mode); default `<file>.journal`.
    #[serde(default)]
    pub journal_dir: Option<PathBuf>,
    /// Checkpoint after this many inserted frame sets.
    #[serde(default = "default_checkpoint_sets")]
    pub checkpoint_every_sets: u64,
    /// Checkpoint at least this often while frame sets arrive, seconds.
    #[serde(default = "default_checkpoint_s")]
    pub checkpoint_every_s: f64,
    /// Learn mode without a roadmap file: frame sets collected before the first build.
    #[serde(default = "default_initial")]
    pub initial_frame_sets: usize,
    /// Background of the first build: `median` (of the initial frame sets) or an MCAP
    /// recording of the empty scene.
    #[serde(default = "default_background")]
    pub background: String,
    /// Metric of the first build (`vrm build --metric`).
    #[serde(default = "default_metric")]
    pub metric: String,
    /// Neighbours per node of the first build.
    #[serde(default = "default_k")]
    pub k: usize,
    /// At most this many frame sets inserted at once: the learner takes what is queued, up
    /// to this many, so a slow stream inserts each set as it comes and a fast one in large
    /// batches. Each insertion passes once over every node (about 0.4 s at 20,000 nodes), so
    /// the batch is what lets ingest keep up with a fast stream.
    #[serde(default = "default_insert_batch")]
    pub insert_batch: usize,
}

fn default_checkpoint_sets() -> u64 {
    1000
}
fn default_checkpoint_s() -> f64 {
    30.0
}
fn default_initial() -> usize {
    100
}
fn default_background() -> String {
    "median".into()
}
fn default_metric() -> String {
    "rp-l2".into()
}
fn default_k() -> usize {
    10
}
fn default_insert_batch() -> usize {
    DEFAULT_INSERT_BATCH
}

/// Frame sync of the live streams.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SyncConfig {
    /// Images of one frame set are at most this far apart, ms.
    pub tolerance_ms: f64,
    /// How far stamps may arrive out of order across cameras, ms.
    pub reorder_window_ms: f64,
    /// With no new image for this long, buffered images are decided (a set is not held back
    /// waiting for the next one), ms.
    pub idle_flush_ms: u64,
}

impl Default for SyncConfig {
    fn default() -> Self {
        Self { tolerance_ms: 10.0, reorder_window_ms: 0.0, idle_flush_ms: 100 }
    }
}

/// The ROS 2 middleware the robot's nodes use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RosMiddleware {
    /// `zenoh-bridge-ros2dds` (DDS nodes): a topic `/a/b` on the key `a/b`, raw CDR.
    #[default]
    Bridge,
    /// rmw_zenoh (`RMW_IMPLEMENTATION=rmw_zenoh_cpp`): topic keys with domain, type name and
    /// hash, an attachment on every sample, liveliness tokens that ROS 2 tools list; the
    /// joint trajectory and a plan topic pair are offered as ROS 2 topics too.
    RmwZenoh,
}

/// `[ros]`: how ROS 2 nodes reach the service.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RosConfig {
    /// `bridge` (default) or `rmw_zenoh`.
    pub middleware: RosMiddleware,
    /// The ROS domain (`ROS_DOMAIN_ID`), used by rmw_zenoh.
    pub domain_id: u32,
}

/// Queue sizes and the backpressure policy.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct QueueConfig {
    /// Samples (images, joint states) waiting to be decoded and synchronised.
    pub samples: usize,
    /// Frame sets waiting to be inserted (learn mode); the next batch is taken from here, so
    /// it should be at least `roadmap.insert_batch`. Memory: this many frame sets' decoded
    /// images (1024 sets of two 100×100 rgb8 cameras: 60 MB; of three 640×480: 2.8 GB, so lower
    /// both for large cameras).
    pub frame_sets: usize,
    /// Plan requests waiting for a planner; more are refused with an error reply.
    pub plans: usize,
    /// Obstacle images waiting to be applied.
    pub obstacles: usize,
    /// A full sample queue holds the zenoh receive thread this long (backpressure on the
    /// publisher's link) before the sample is dropped and counted, ms.
    pub block_ms: u64,
    /// Plan requests answered at once.
    pub planners: usize,
    /// The sample queue holds at most this many MB (10⁶ bytes) of payloads.
    pub samples_mb: f64,
    /// The frame-set queue holds at most this many MB of decoded images (three 640×480 rgb8
    /// cameras: 0.92 MB a frame set).
    pub frame_sets_mb: f64,
    /// The plan queue holds at most this many MB of requests (images in a request count);
    /// more are refused with an error reply.
    pub plans_mb: f64,
}

impl Default for QueueConfig {
    fn default() -> Self {
        Self {
            samples: 1024,
            frame_sets: DEFAULT_INSERT_BATCH,
            plans: 64,
            obstacles: 16,
            block_ms: 50,
            planners: 2,
            samples_mb: 256.0,
            frame_sets_mb: 512.0,
            plans_mb: 256.0,
        }
    }
}

/// The whole `vrm serve` configuration. See the [module docs](self) for the TOML form.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ServeConfig {
    /// Robot name (one key chunk).
    pub robot: String,
    /// The user's zenoh configuration file (JSON5), passed through.
    #[serde(default)]
    pub zenoh_config: Option<PathBuf>,
    /// Listen endpoints when the zenoh configuration sets none (default: loopback only).
    #[serde(default = "default_listen")]
    pub listen: Vec<String>,
    /// Prefix of ROS topic keys (`zenoh-bridge-ros2dds` namespace; with rmw_zenoh, the
    /// topics' namespace).
    #[serde(default)]
    pub ros_namespace: Option<String>,
    /// How ROS 2 nodes reach the service.
    #[serde(default)]
    pub ros: RosConfig,
    /// The roadmap.
    pub roadmap: RoadmapConfig,
    /// Camera streams, in roadmap view order.
    pub cameras: Vec<CameraConfig>,
    /// Joint states.
    #[serde(default)]
    pub joints: Option<JointsConfig>,
    /// Frame sync.
    #[serde(default)]
    pub sync: SyncConfig,
    /// Queues.
    #[serde(default)]
    pub queues: QueueConfig,
    /// Status publication period, ms.
    #[serde(default = "default_status_ms")]
    pub status_period_ms: u64,
    /// Timing of published joint trajectories.
    #[serde(default)]
    pub trajectory: TrajectoryTiming,
}

fn default_listen() -> Vec<String> {
    vec![DEFAULT_LISTEN.to_owned()]
}
fn default_status_ms() -> u64 {
    1000
}

impl ServeConfig {
    /// Paths relative to `dir` (the configuration file's directory) made absolute.
    pub fn resolve_paths(&mut self, dir: &Path) {
        let fix = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = dir.join(&*p);
            }
        };
        fix(&mut self.roadmap.file);
        if let Some(j) = &mut self.roadmap.journal_dir {
            fix(j);
        }
        if let Some(z) = &mut self.zenoh_config {
            fix(z);
        }
        if self.roadmap.background != "median" {
            let mut b = PathBuf::from(&self.roadmap.background);
            fix(&mut b);
            self.roadmap.background = b.to_string_lossy().into_owned();
        }
    }

    /// The journal directory.
    #[must_use]
    pub fn journal_dir(&self) -> PathBuf {
        self.roadmap.journal_dir.clone().unwrap_or_else(|| {
            let mut s = self.roadmap.file.clone().into_os_string();
            s.push(".journal");
            PathBuf::from(s)
        })
    }

    fn stream_key(
        &self,
        what: String,
        topic: &Option<String>,
        key: &Option<String>,
        ros_type: Option<&keys::RosType>,
    ) -> Result<KeyExpr<'static>, ConfigError> {
        match (topic, key) {
            (Some(t), None) if self.ros.middleware == RosMiddleware::RmwZenoh => {
                let Some(ty) = ros_type else {
                    return Err(field(
                        what,
                        "a foxglove format is not a ROS 2 message type: with ros.middleware = \"rmw_zenoh\" give a `key` or a ROS 2 format",
                    ));
                };
                let name = keys::ros_topic_name(self.ros_namespace.as_deref(), t);
                Ok(keys::rmw_zenoh_topic_key(self.ros.domain_id, &name, ty, true)?)
            }
            (Some(t), None) => Ok(keys::ros2_topic_key(self.ros_namespace.as_deref(), t)?),
            (None, Some(k)) => Ok(keys::verbatim(k)?),
            _ => Err(field(what, "give exactly one of `topic` (a ROS topic) or `key` (a zenoh key)")),
        }
    }

    /// The key of camera `index`.
    pub fn camera_key(&self, index: usize) -> Result<KeyExpr<'static>, ConfigError> {
        let c = self.cameras.get(index).ok_or_else(|| field("cameras", format!("no camera {index}")))?;
        self.stream_key(format!("cameras[{index}] ({})", c.name), &c.topic, &c.key, c.format.ros_type())
    }

    /// The key of the joint states, when configured.
    pub fn joints_key(&self) -> Result<Option<KeyExpr<'static>>, ConfigError> {
        match &self.joints {
            None => Ok(None),
            Some(j) => {
                self.stream_key("joints".into(), &j.topic, &j.key, Some(&keys::ros_types::JOINT_STATE)).map(Some)
            }
        }
    }

    /// Checks names, keys and numbers.
    pub fn validate(&self) -> Result<(), ConfigError> {
        keys::Keys::new(&self.robot)?;
        if self.cameras.is_empty() {
            return Err(field("cameras", "at least one camera is needed"));
        }
        let mut names = std::collections::BTreeSet::new();
        for (i, c) in self.cameras.iter().enumerate() {
            keys::Keys::new(&self.robot)?.obstacles(&c.name)?;
            if !names.insert(c.name.as_str()) {
                return Err(field(format!("cameras[{i}].name"), format!("camera {:?} appears twice", c.name)));
            }
            self.camera_key(i)?;
        }
        self.joints_key()?;
        let ros_name = |c: char| c.is_ascii_alphanumeric() || c == '_';
        if self.ros.middleware == RosMiddleware::RmwZenoh && !self.robot.chars().all(ros_name) {
            return Err(field(
                "robot",
                format!(
                    "{:?}: with ros.middleware = \"rmw_zenoh\" the robot name is part of the ROS 2 node name vrm_<robot> and of the topics /vrm/<robot>/…: letters, digits and _ only",
                    self.robot
                ),
            ));
        }
        let q = &self.queues;
        for (name, v) in [
            ("queues.samples", q.samples),
            ("queues.frame_sets", q.frame_sets),
            ("queues.plans", q.plans),
            ("queues.obstacles", q.obstacles),
            ("queues.planners", q.planners),
            ("roadmap.insert_batch", self.roadmap.insert_batch),
        ] {
            if v == 0 {
                return Err(field(name, "must be at least 1"));
            }
        }
        for (name, v) in [
            ("queues.samples_mb", q.samples_mb),
            ("queues.frame_sets_mb", q.frame_sets_mb),
            ("queues.plans_mb", q.plans_mb),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(field(name, "must be a positive number of MB"));
            }
        }
        if !(self.sync.tolerance_ms.is_finite() && self.sync.tolerance_ms >= 0.0) {
            return Err(field("sync.tolerance_ms", "must be ≥ 0"));
        }
        if self.roadmap.learn && self.roadmap.initial_frame_sets < 2 {
            return Err(field("roadmap.initial_frame_sets", "must be at least 2"));
        }
        Ok(())
    }

    /// How the journal is read back ([`Journal::replay`](crate::journal::Journal::replay)):
    /// the live sync's tolerance, joints required when they are subscribed.
    #[must_use]
    pub fn journal_read_options(&self) -> vrm_mcap::IngestOptions {
        let mut o = vrm_mcap::IngestOptions::default();
        o.sync.tolerance_ns = Some((self.sync.tolerance_ms * 1e6) as i64);
        o.sync.require_joints = self.joints.is_some();
        o.sync.require_tracked_points = false;
        o
    }

    /// The zenoh configuration: the user's file (or zenoh's defaults), then the secure defaults
    /// for what the file leaves unset: listen on [`listen`](Self::listen) (loopback) only,
    /// multicast and gossip scouting off. Everything else (TLS / mTLS, `transport.auth.usrpwd`,
    /// `access_control`, connect endpoints, mode) comes from the file untouched. The file is
    /// JSON5 (`.json5` / `.json`), as zenoh reads it.
    pub fn zenoh_config(&self) -> Result<zenoh::Config, ConfigError> {
        match &self.zenoh_config {
            Some(path) => {
                let zerr = |source| ConfigError::ZenohFile { path: path.clone(), source };
                let text = std::fs::read_to_string(path).map_err(|e| zerr(e.into()))?;
                let given: serde_json::Value = json5::from_str(&text).map_err(|e| zerr(e.into()))?;
                let config = zenoh::Config::from_file(path).map_err(zerr)?;
                secure_defaults(config, &given, &self.listen)
            }
            None => secure_defaults(zenoh::Config::default(), &serde_json::Value::Null, &self.listen),
        }
    }
}

/// Applies the secure defaults (see [`ServeConfig::zenoh_config`]) to `config`, whose source
/// file's own content is `given` (JSON): a key `given` sets is kept as the user set it.
pub fn secure_defaults(
    mut config: zenoh::Config,
    given: &serde_json::Value,
    listen: &[String],
) -> Result<zenoh::Config, ConfigError> {
    let set = |config: &mut zenoh::Config, key: &'static str, value: &str| {
        config.insert_json5(key, value).map_err(|source| ConfigError::ZenohKey { key, source })
    };
    let user_sets = |path: &[&str]| path.iter().try_fold(given, |v, k| v.get(k)).is_some();
    if !user_sets(&["listen", "endpoints"]) {
        let endpoints = serde_json::Value::from(listen.to_vec()).to_string();
        set(&mut config, "listen/endpoints", &endpoints)?;
    }
    if !user_sets(&["scouting", "multicast", "enabled"]) {
        set(&mut config, "scouting/multicast/enabled", "false")?;
    }
    if !user_sets(&["scouting", "gossip", "enabled"]) {
        set(&mut config, "scouting/gossip/enabled", "false")?;
    }
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(middleware: RosMiddleware, format: &str) -> ServeConfig {
        serde_json::from_value(serde_json::json!({
            "robot": "arm1",
            "ros_namespace": "/bot",
            "ros": { "middleware": middleware, "domain_id": 7 },
            "roadmap": { "file": "arm1.vrm" },
            "cameras": [{ "name": "top", "topic": "/top/image", "format": format }],
            "joints": { "topic": "/joint_states" },
        }))
        .unwrap()
    }

    #[test]
    fn topics_map_to_the_keys_of_the_chosen_middleware() {
        let bridge = config(RosMiddleware::Bridge, "ros2_image");
        assert_eq!(bridge.camera_key(0).unwrap().as_str(), "bot/top/image");
        assert_eq!(bridge.joints_key().unwrap().unwrap().as_str(), "bot/joint_states");
        let rmw = config(RosMiddleware::RmwZenoh, "ros2_compressed_image");
        assert_eq!(rmw.camera_key(0).unwrap().as_str(), "7/bot/top/image/sensor_msgs::msg::dds_::CompressedImage_/*");
        assert_eq!(
            rmw.joints_key().unwrap().unwrap().as_str(),
            "7/bot/joint_states/sensor_msgs::msg::dds_::JointState_/*"
        );
        rmw.validate().unwrap();
        let mut dashed = config(RosMiddleware::RmwZenoh, "ros2_image");
        dashed.robot = "arm-1".into();
        let err = dashed.validate().unwrap_err().to_string();
        assert!(err.contains("robot") && err.contains("vrm_<robot>"), "{err}");
        dashed.ros.middleware = RosMiddleware::Bridge;
        dashed.validate().unwrap();
        // A foxglove payload has no ROS 2 type to put in the key.
        let err = config(RosMiddleware::RmwZenoh, "foxglove_raw_image").validate().unwrap_err().to_string();
        assert!(err.contains("cameras[0]") && err.contains("rmw_zenoh"), "{err}");
    }
}
