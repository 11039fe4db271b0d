//! The Visual Roadmap flow as a library, between the algorithms (`vrm_core`), the
//! recordings (`vrm_mcap`) and the front ends (the `vrm` command line, the live zenoh
//! service, the Rerun views):
//!
//! ```text
//! source ──> preprocess ──> features ──> roadmap ──> plan service ──> observers
//! (McapSource,  (one pass: background,     (build_roadmap)  (obstacles, plan,   (progress, JSON,
//!  simulator,    masks, features)                            locate, insert)     Rerun, zenoh)
//!  zenoh)
//! ```
//!
//! - [`source`]: [`FrameSetSource`] yields frame sets with their [`SourceInfo`];
//!   [`McapSource`] reads a recording once, as a stream.
//! - [`observer`]: [`Observer`] receives the stage events (frame sets preprocessed,
//!   roadmap built, obstacles applied, plan answered, pose located), every method a no-op
//!   by default; [`Observers`] fans out to several.
//! - [`build`]: [`build_roadmap`] — one pass over the source, the background included,
//!   returning a complete roadmap.
//! - [`service`]: [`PlanService`] owns a roadmap, its preprocessor and the obstacles'
//!   validity checker, and answers [`PlanQuery`]s and IK from several threads at once,
//!   while obstacles are updated or nodes inserted; [`PlanState`] is one consistent state.
//! - [`wire`]: the serde types of requests and answers ([`PlanRequest`],
//!   [`PlanResponse`], [`IkResult`]): docs/wire.md.
//!
//! # Example
//!
//! ```no_run
//! use vrm_pipeline::{build_roadmap, Background, BuildConfig, McapSource, NoObserver};
//! use vrm_pipeline::{PlanQuery, PlanService, Pose, ServiceOptions};
//!
//! # fn main() -> Result<(), vrm_pipeline::PipelineError> {
//! // Build: one pass over the recording, the background estimated on the way.
//! let mut source = McapSource::open("robot.mcap", Default::default())?;
//! let built = build_roadmap(&mut source, Background::median(), &BuildConfig::default(), &NoObserver)?;
//! println!("{} nodes, estimated DOF {:?}", built.summary.nodes, built.summary.estimated_dof);
//!
//! // Plan around the obstacles the cameras see, between two images.
//! let service = PlanService::new(built.roadmap, ServiceOptions::default())?;
//! let scene = McapSource::read_nth("obstacles.mcap", 0, Default::default())?;
//! service.set_obstacles(&scene, "obstacles.mcap")?;
//! let start = McapSource::read_nth("queries.mcap", 0, Default::default())?;
//! let goal = McapSource::read_nth("queries.mcap", 1, Default::default())?;
//! let answer = service.plan(&PlanQuery::new(Pose::Images(start), Pose::Images(goal)))?;
//! println!("{}", serde_json::to_string(&answer).unwrap_or_default());
//! # Ok(())
//! # }
//! ```

pub mod build;
pub mod error;
pub mod observer;
pub mod service;
pub mod source;
pub mod wire;

pub use build::{
    build_roadmap, median_background, Background, BuildConfig, BuildSummary, BuiltRoadmap, StageTimings, BATCH,
    MEDIAN_BUFFER_BYTES,
};
pub use error::{PipelineError, SourceError};
pub use observer::{
    FrameSetsInserted, FrameSetsPreprocessed, NoObserver, Observer, Observers, ObstaclesApplied, PlanAnswered,
    PoseLocated, RoadmapBuilt, Stage,
};
pub use service::{
    InsertReport, ObstacleUpdate, PendingInsertion, PlanService, PlanState, ServiceOptions, ServiceStatus,
    SweepSettings,
};
pub use source::{link_colors, FrameSetSource, McapSource, SourceInfo, SourceProgress, VecSource};
pub use wire::{
    IkResult, ImageEncoding, Joints, Neighbor, PathNode, PlanQuery, PlanRequest, PlanResponse, Pose, PoseSpec,
    WireImage,
};

/// Milliseconds since `since`.
#[must_use]
pub fn elapsed_ms(since: std::time::Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}
