//! Observers: sinks of the pipeline's stage events. Every method is a no-op by
//! default, so an observer implements only what it shows; the pipeline never knows
//! which observers are attached. Progress bars, `--json` printing, the Rerun logger
//! and the zenoh path publisher are observers.
//!
//! Observers are called from the thread doing the work (several at once in the plan
//! service), so they take `&self` and are `Send + Sync`.

use std::sync::Arc;

use vrm_core::plan::{NodeStatus, UpdateReport};
use vrm_core::preprocess::{BackgroundSet, ProcessedFrameSet};
use vrm_core::roadmap::Roadmap;
use vrm_core::{BitMask, FrameSet};

use crate::build::BuildSummary;
use crate::source::{SourceInfo, SourceProgress};
use crate::wire::{IkResult, PlanQuery, PlanResponse};

/// A long stage, for progress display.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Estimating the background (buffering the first frame sets for the median).
    Background,
    /// Reading and preprocessing frame sets.
    Reading,
    /// The k-NN graph and the dimension estimate.
    Graph,
}

/// A batch of frame sets has been preprocessed (build or insertion).
#[derive(Clone, Copy, Debug)]
pub struct FrameSetsPreprocessed<'a> {
    /// Index of the batch's first frame set in the source (0-based).
    pub first_index: u64,
    /// The frame sets as the source gave them.
    pub raw: &'a [FrameSet],
    /// After preprocessing (working resolution, foreground masks, link masks).
    pub processed: &'a [ProcessedFrameSet],
    /// The source's progress after the batch.
    pub progress: SourceProgress,
}

/// A roadmap was built.
#[derive(Clone, Copy, Debug)]
pub struct RoadmapBuilt<'a> {
    /// The roadmap (backgrounds inside).
    pub roadmap: &'a Roadmap,
    /// Its statistics (nodes, edges, components, the scree and the estimated DOF, timings).
    pub summary: &'a BuildSummary,
}

/// Obstacles were applied to a roadmap.
#[derive(Clone, Copy, Debug)]
pub struct ObstaclesApplied<'a> {
    /// The roadmap.
    pub roadmap: &'a Roadmap,
    /// The obstacle images as given, when they came as images.
    pub images: Option<&'a FrameSet>,
    /// The obstacle masks (grown by the margin), one per roadmap view in camera order.
    pub masks: &'a [BitMask],
    /// Every node's status.
    pub statuses: &'a [NodeStatus],
    /// What an incremental update rechecked; `None` after a full check.
    pub update: Option<UpdateReport>,
    /// The obstacle state's version (it counts updates, from 0 for none).
    pub version: u64,
}

/// A plan request was answered.
#[derive(Clone, Copy, Debug)]
pub struct PlanAnswered<'a> {
    /// The roadmap it was answered on.
    pub roadmap: &'a Roadmap,
    /// Every node's status in the obstacle state that answered.
    pub statuses: &'a [NodeStatus],
    /// The request.
    pub query: &'a PlanQuery,
    /// The answer.
    pub response: &'a PlanResponse,
}

/// A query image was located on the roadmap (visual IK).
#[derive(Clone, Copy, Debug)]
pub struct PoseLocated<'a> {
    /// The roadmap.
    pub roadmap: &'a Roadmap,
    /// The query after preprocessing.
    pub query: &'a ProcessedFrameSet,
    /// Where it is.
    pub result: &'a IkResult,
}

/// Frame sets were inserted into a live roadmap.
#[derive(Clone, Copy, Debug)]
pub struct FrameSetsInserted<'a> {
    /// The roadmap after insertion.
    pub roadmap: &'a Roadmap,
    /// The first new node.
    pub first_node: usize,
    /// New nodes.
    pub count: usize,
    /// The frame sets as they were given (the source images).
    pub frames: &'a [FrameSet],
}

/// A sink of stage events; every method does nothing by default.
pub trait Observer: Send + Sync {
    /// A source is about to be read.
    fn source_opened(&self, _info: &SourceInfo) {}
    /// A long stage starts.
    fn stage_started(&self, _stage: Stage) {}
    /// A long stage ended.
    fn stage_finished(&self, _stage: Stage) {}
    /// The background models are known (before any frame set is preprocessed).
    fn background_ready(&self, _backgrounds: &BackgroundSet) {}
    /// A batch of frame sets was preprocessed.
    fn frame_sets_preprocessed(&self, _event: &FrameSetsPreprocessed<'_>) {}
    /// The roadmap was built.
    fn roadmap_built(&self, _event: &RoadmapBuilt<'_>) {}
    /// Obstacles were applied.
    fn obstacles_applied(&self, _event: &ObstaclesApplied<'_>) {}
    /// A plan request was answered.
    fn plan_answered(&self, _event: &PlanAnswered<'_>) {}
    /// A query was located.
    fn pose_located(&self, _event: &PoseLocated<'_>) {}
    /// Frame sets were inserted.
    fn frame_sets_inserted(&self, _event: &FrameSetsInserted<'_>) {}
}

/// The observer that observes nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;

impl Observer for NoObserver {}

/// Several observers, called in the order they were added.
#[derive(Clone, Default)]
pub struct Observers(Vec<Arc<dyn Observer>>);

impl std::fmt::Debug for Observers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Observers({})", self.0.len())
    }
}

impl Observers {
    /// No observer.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `observer`.
    pub fn push(&mut self, observer: Arc<dyn Observer>) {
        self.0.push(observer);
    }

    /// The same list with `observer` added.
    #[must_use]
    pub fn with(mut self, observer: Arc<dyn Observer>) -> Self {
        self.push(observer);
        self
    }

    /// Adds every observer of `others`, in their order.
    pub fn extend(&mut self, others: &Observers) {
        self.0.extend(others.0.iter().cloned());
    }

    /// Number of observers.
    #[must_use]
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// True when there is none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl Observer for Observers {
    fn source_opened(&self, info: &SourceInfo) {
        self.0.iter().for_each(|o| o.source_opened(info));
    }
    fn stage_started(&self, stage: Stage) {
        self.0.iter().for_each(|o| o.stage_started(stage));
    }
    fn stage_finished(&self, stage: Stage) {
        self.0.iter().for_each(|o| o.stage_finished(stage));
    }
    fn background_ready(&self, backgrounds: &BackgroundSet) {
        self.0.iter().for_each(|o| o.background_ready(backgrounds));
    }
    fn frame_sets_preprocessed(&self, event: &FrameSetsPreprocessed<'_>) {
        self.0.iter().for_each(|o| o.frame_sets_preprocessed(event));
    }
    fn roadmap_built(&self, event: &RoadmapBuilt<'_>) {
        self.0.iter().for_each(|o| o.roadmap_built(event));
    }
    fn obstacles_applied(&self, event: &ObstaclesApplied<'_>) {
        self.0.iter().for_each(|o| o.obstacles_applied(event));
    }
    fn plan_answered(&self, event: &PlanAnswered<'_>) {
        self.0.iter().for_each(|o| o.plan_answered(event));
    }
    fn pose_located(&self, event: &PoseLocated<'_>) {
        self.0.iter().for_each(|o| o.pose_located(event));
    }
    fn frame_sets_inserted(&self, event: &FrameSetsInserted<'_>) {
        self.0.iter().for_each(|o| o.frame_sets_inserted(event));
    }
}
