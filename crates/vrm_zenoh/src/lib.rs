//! # vrm_zenoh — the live service (`vrm serve`) over zenoh
//!
//! A robot's cameras (and joint states) stream in over zenoh — from a ROS 2 robot behind
//! `zenoh-bridge-ros2dds`, or any publisher of foxglove images — and `vrm serve` keeps a Visual
//! Roadmap current, watches obstacles, answers plan requests and publishes the paths.
//!
//! Key types and modules:
//! - [`keys`]: every key expression, each with its payload format ([`keys::Keys`],
//!   [`keys::ros2_topic_key`], [`keys::ImagePayloadFormat`]).
//! - [`trajectory`]: a path as ROS 2 `trajectory_msgs/msg/JointTrajectory` CDR.
//! - [`config`]: [`ServeConfig`] (the `vrm.toml` of `vrm serve`) and the zenoh configuration
//!   with the secure defaults (loopback listener, no multicast or gossip scouting; the user's
//!   zenoh file — TLS, user/password, access control — passed through).
//! - [`source`]: [`ZenohSource`], the subscribers as a `vrm_pipeline::FrameSetSource`
//!   (bounded queue with backpressure, `vrm_mcap` decoders and streaming sync).
//! - [`journal`]: the learn mode's MCAP journal and checkpoints (crash recovery).
//! - [`service`]: [`VrmService`], which wires them to a `vrm_pipeline::PlanService`;
//!   [`PathPublisher`] is the path publisher as a `vrm_pipeline::Observer`.
//! - [`status`]: [`Status`], published on `vrm/<robot>/status` with every drop counted.
//!
//! ## Example
//!
//! ```no_run
//! use vrm_zenoh::{ServeConfig, VrmService};
//!
//! # async fn run() -> Result<(), Box<dyn std::error::Error>> {
//! let text = std::fs::read_to_string("vrm.toml")?;
//! let config: ServeConfig = toml_like_parse(&text)?; // e.g. the `toml` crate, as `vrm serve` does
//! let service = VrmService::start(config).await?;   // inside a multi-thread tokio runtime
//! println!("{} nodes", service.status().nodes);
//! let final_status = service.close().await?;
//! # let _ = final_status;
//! # Ok(())
//! # }
//! # fn toml_like_parse(_: &str) -> Result<ServeConfig, Box<dyn std::error::Error>> { Err("".into()) }
//! ```
//!
//! The keys and the trajectory encoding need no session:
//!
//! ```
//! use vrm_zenoh::keys::{ros2_topic_key, Keys};
//! use vrm_zenoh::trajectory::{JointTrajectory, TrajectoryTiming};
//!
//! let keys = Keys::new("arm1")?;
//! assert_eq!(keys.plan()?.as_str(), "vrm/arm1/plan");
//! assert_eq!(ros2_topic_key(None, "/top/image_raw")?.as_str(), "top/image_raw");
//!
//! let t = JointTrajectory::timed(vec!["j1".into()], vec![vec![0.0], vec![0.5]], TrajectoryTiming::default())?;
//! let cdr = t.encode()?;
//! assert_eq!(&cdr[..4], &[0, 1, 0, 0]); // little-endian CDR encapsulation header
//! assert_eq!(JointTrajectory::decode(&cdr)?, t);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod budget;
pub mod config;
pub mod journal;
pub mod keys;
pub mod rmw;
mod ros;
pub mod service;
pub mod source;
pub mod status;
pub mod trajectory;

pub use config::{CameraConfig, JointsConfig, QueueConfig, RoadmapConfig, ServeConfig, SyncConfig};
pub use service::{PathPublisher, ServeError, VrmService};
pub use source::ZenohSource;
pub use status::Status;
