//! [`RerunObserver`]: the pipeline's stage events, logged to Rerun.
//!
//! Attach it like any other observer (to [`vrm_pipeline::build_roadmap`] or a
//! [`vrm_pipeline::PlanService`]); it logs:
//! - `source_opened` / first frame sets: the cameras (annotation contexts, the blueprint);
//! - `frame_sets_preprocessed`: the images and foreground masks of about
//!   [`LogOptions::max_images`] frame sets (an even stride when the source's length is known);
//! - `roadmap_built`: the roadmap (embedding, edges, graph, scree) and `stats/build`;
//! - `obstacles_applied`: the obstacle masks and the nodes' statuses (colliding in black);
//! - `plan_answered`: the path and `stats/plan`;
//! - `pose_located`: the pose on the embedding (`roadmap/located`) and `stats/ik`;
//! - `frame_sets_inserted`: the roadmap again.
//!
//! A live observer ([`RerunObserver::live`], what `vrm serve --rerun-save` attaches) logs the
//! roadmap on the `wall_time` timeline instead of as static data, and on `frame_sets_inserted`
//! the new nodes among their neighbours ([`RoadmapLogger::log_inserted`]: the roadmap laid out
//! anew each time it has grown by half, so layouts cost a constant factor of one), the last new
//! frame set's images at most once per [`LiveOptions::image_interval`], and the `live/` time
//! series (nodes, insertion rate, colliding nodes, plan time).
//!
//! A roadmap that was not built under the observer (a command that loads a roadmap file) is
//! logged on the first event that carries it, with sampled node images.
//!
//! Observer methods cannot return errors: the first logging error is kept and returned by
//! [`RerunObserver::finish`], which the command calls at its end (it also flushes the stream and
//! completes an `.rrd` file).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use vrm_core::roadmap::Roadmap;
use vrm_pipeline::{
    FrameSetsInserted, FrameSetsPreprocessed, Observer, Observers, ObstaclesApplied, PlanAnswered, PoseLocated,
    RoadmapBuilt, SourceInfo,
};

use crate::blueprint::LayoutOptions;
use crate::logger::{frame_sampled, sample_indices, LogOptions, RoadmapLogger};
use crate::{paths, RerunError, RerunOutput};

/// Logs the pipeline's stage events to one Rerun recording (see the [module docs](self)).
#[derive(Debug)]
pub struct RerunObserver {
    logger: RoadmapLogger,
    /// Whether the blueprint has the path row.
    with_path: bool,
    /// The live service's rates and counters (`None`: a command that ends).
    live: Option<Live>,
    cameras_declared: AtomicBool,
    expected_frame_sets: Mutex<Option<u64>>,
    first_error: Mutex<Option<RerunError>>,
    ik_rows: Mutex<Vec<(String, String)>>,
}

impl RerunObserver {
    /// An observer logging to `rec`; `with_path`: the layout has a row for the path's images
    /// (commands that plan).
    #[must_use]
    pub fn new(rec: rerun::RecordingStream, options: LogOptions, with_path: bool) -> Self {
        Self {
            logger: RoadmapLogger::new(rec, options),
            with_path,
            live: None,
            cameras_declared: AtomicBool::new(false),
            expected_frame_sets: Mutex::new(None),
            first_error: Mutex::new(None),
            ik_rows: Mutex::new(Vec::new()),
        }
    }

    /// An observer of the live service (see the [module docs](self)), logging to `rec`.
    #[must_use]
    pub fn live(rec: rerun::RecordingStream, options: LogOptions, live: LiveOptions) -> Self {
        Self {
            logger: RoadmapLogger::live(rec, options),
            with_path: true,
            live: Some(Live { options: live, counters: Mutex::new(LiveCounters::default()) }),
            cameras_declared: AtomicBool::new(false),
            expected_frame_sets: Mutex::new(None),
            first_error: Mutex::new(None),
            ik_rows: Mutex::new(Vec::new()),
        }
    }

    /// The observer the `--rerun-*` flags ask for (`None` without them); the recording is named
    /// after `command`.
    pub fn from_output(output: &RerunOutput, command: &str, with_path: bool) -> Result<Option<Self>, RerunError> {
        Ok(output.open(command)?.map(|rec| Self::new(rec, LogOptions::default(), with_path)))
    }

    /// Opens the output the `--rerun-*` flags ask for and adds the observer to `observers`;
    /// `None` (and nothing added) without the flags. Call [`Self::finish`] on the result at
    /// the end of the command.
    pub fn attach(
        output: &RerunOutput,
        command: &str,
        with_path: bool,
        observers: &mut Observers,
    ) -> Result<Option<Arc<Self>>, RerunError> {
        let Some(observer) = Self::from_output(output, command, with_path)? else { return Ok(None) };
        let observer = Arc::new(observer);
        observers.push(observer.clone());
        Ok(Some(observer))
    }

    /// The logger underneath, for what the events do not carry.
    #[must_use]
    pub fn logger(&self) -> &RoadmapLogger {
        &self.logger
    }

    fn keep(&self, result: Result<(), RerunError>) {
        if let Err(err) = result {
            tracing::warn!("rerun: {err}");
            let mut first = self.first_error.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            first.get_or_insert(err);
        }
    }

    /// Declares the cameras and sends the layout, once; `with_sources`: the recording's frames
    /// (and so the source images) will be logged.
    fn declare_cameras(&self, cameras: &[String], with_sources: bool) -> Result<(), RerunError> {
        if cameras.is_empty() || self.cameras_declared.swap(true, Ordering::SeqCst) {
            return Ok(());
        }
        self.logger.log_cameras(cameras)?;
        let layout = LayoutOptions {
            with_path: self.with_path,
            with_sources: with_sources || self.live.is_some(),
            live: self.live.is_some(),
        };
        self.logger.send_blueprint(layout)
    }

    /// Logs `roadmap` (and images of sampled nodes when `node_images`) unless it is the one
    /// logged last (same node count).
    pub fn log_roadmap(&self, roadmap: &Roadmap, node_images: bool) -> Result<(), RerunError> {
        if self.logger.logged_nodes() == Some(roadmap.len()) {
            return Ok(());
        }
        let cameras: Vec<String> = roadmap.params().cameras.iter().map(|c| c.name.clone()).collect();
        self.declare_cameras(&cameras, false)?;
        self.logger.log_roadmap(roadmap)?;
        if node_images {
            self.logger.log_node_images(roadmap, &sample_indices(roadmap.len(), self.logger.options().max_images))?;
        }
        Ok(())
    }

    /// Flushes the stream, completes an `.rrd` file, and returns the first error any event
    /// met. Call once, at the end of the command.
    pub fn finish(&self) -> Result<(), RerunError> {
        let flushed = self.logger.finish();
        let first = self.first_error.lock().unwrap_or_else(std::sync::PoisonError::into_inner).take();
        match first {
            Some(err) => Err(err),
            None => flushed,
        }
    }
}

fn timings_rows(timings: &[(&str, f64)]) -> Vec<(String, String)> {
    timings.iter().map(|(k, v)| (format!("time: {k}"), format!("{v:.1} ms"))).collect()
}

impl Observer for RerunObserver {
    fn source_opened(&self, info: &SourceInfo) {
        *self.expected_frame_sets.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = info.expected_frame_sets;
        self.keep(self.declare_cameras(&info.cameras, true));
    }

    fn frame_sets_preprocessed(&self, event: &FrameSetsPreprocessed<'_>) {
        let result = (|| {
            if let Some(first) = event.processed.first() {
                let cameras: Vec<String> = first.cameras().map(str::to_owned).collect();
                self.declare_cameras(&cameras, !event.raw.is_empty())?;
            }
            let expected = *self.expected_frame_sets.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            for (i, processed) in event.processed.iter().enumerate() {
                let index = event.first_index + i as u64;
                if frame_sampled(index, expected, self.logger.options().max_images) {
                    self.logger.log_frame_set(index, event.raw.get(i), processed)?;
                }
            }
            Ok(())
        })();
        self.keep(result);
    }

    fn roadmap_built(&self, event: &RoadmapBuilt<'_>) {
        let result = (|| {
            // The frames were logged as they were read: no node images again.
            self.log_roadmap(event.roadmap, false)?;
            let s = event.summary;
            let t = &s.timings_ms;
            let mut rows = vec![
                ("source".to_owned(), s.source.clone()),
                ("metric".to_owned(), format!("{}, k = {}", s.metric, s.k)),
                ("cameras".to_owned(), s.cameras.join(", ")),
                ("nodes".to_owned(), s.nodes.to_string()),
                ("edges".to_owned(), s.edges.to_string()),
                ("components".to_owned(), format!("{} (largest {})", s.components, s.largest_component)),
                ("estimated DOF".to_owned(), s.estimated_dof.map_or_else(|| "-".to_owned(), |d| d.to_string())),
                ("dropped frame sets".to_owned(), s.dropped_frame_sets.to_string()),
            ];
            if let Some(r) = s.recall {
                rows.push(("k-NN recall (approximate)".to_owned(), format!("{r:.4}")));
            }
            rows.extend(timings_rows(&[
                ("background", t.background),
                ("read + preprocess", t.read_and_preprocess),
                ("features", t.features),
                ("k-NN", t.knn),
                ("dimension", t.dimension),
                ("total", t.total),
            ]));
            self.logger.log_table(paths::STATS_BUILD, "Build", &rows)
        })();
        self.keep(result);
    }

    fn obstacles_applied(&self, event: &ObstaclesApplied<'_>) {
        let result = (|| {
            self.log_roadmap(event.roadmap, true)?;
            self.logger.log_obstacles(event.masks)?;
            self.logger.log_statuses(event.statuses)?;
            if self.live.is_some() {
                self.logger.log_node_details(event.roadmap)?;
                let colliding = event.statuses.iter().filter(|s| !s.is_free()).count();
                self.logger.log_scalar(paths::LIVE_COLLIDING, colliding as f64)?;
            }
            Ok(())
        })();
        self.keep(result);
    }

    fn plan_answered(&self, event: &PlanAnswered<'_>) {
        let result = (|| {
            self.log_roadmap(event.roadmap, true)?;
            if event.statuses.len() == event.roadmap.len() {
                self.logger.log_statuses(event.statuses)?;
            }
            let r = event.response;
            let path: Vec<usize> = r.path.iter().map(|p| p.node).collect();
            self.logger.log_path(event.roadmap, &path)?;
            let mut rows = vec![
                ("status".to_owned(), r.status.as_str().to_owned()),
                ("local planner".to_owned(), r.local_planner.clone()),
                ("cost".to_owned(), format!("{:.4}", r.cost)),
                ("path".to_owned(), format!("{} nodes", r.path.len())),
                ("colliding nodes".to_owned(), format!("{} of {}", r.colliding_nodes, event.roadmap.len())),
                ("edges validated".to_owned(), format!("{} ({} rejected)", r.edges_validated, r.edges_rejected)),
                ("obstacles version".to_owned(), r.obstacles_version.to_string()),
            ];
            if let Some(id) = &r.id {
                rows.push(("request id".to_owned(), id.clone()));
            }
            let timings: Vec<(&str, f64)> = r.timings_ms.iter().map(|(k, v)| (k.as_str(), *v)).collect();
            rows.extend(timings_rows(&timings));
            if let (Some(live), Some(&total)) = (&self.live, r.timings_ms.get("total")) {
                live.lock().plans += 1;
                self.logger.log_scalar(paths::LIVE_PLAN_MS, total)?;
            }
            self.logger.log_table(paths::STATS_PLAN, "Plan", &rows)
        })();
        self.keep(result);
    }

    fn pose_located(&self, event: &PoseLocated<'_>) {
        let result = (|| {
            self.log_roadmap(event.roadmap, true)?;
            let r = event.result;
            let neighbors: Vec<(usize, f64)> = r.neighbors.iter().map(|n| (n.node, n.weight)).collect();
            self.logger.log_located(&neighbors, &format!("query {}", r.query))?;
            let joints = r.joints.as_ref().map_or_else(
                || "-".to_owned(),
                |j| j.positions.iter().map(|p| format!("{:.1}°", p.to_degrees())).collect::<Vec<_>>().join(", "),
            );
            let err = r.max_error_deg.map_or_else(String::new, |e| format!(" (max error {e:.2}°)"));
            let nearest = r.neighbors.first().map_or_else(|| "-".to_owned(), |n| format!("node {}", n.node));
            let rows = {
                let mut rows = self.ik_rows.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                rows.push((format!("query {}", r.query), format!("nearest {nearest}; joints {joints}{err}")));
                rows.clone()
            };
            self.logger.log_table(paths::STATS_IK, "Located poses", &rows)
        })();
        self.keep(result);
    }

    fn frame_sets_inserted(&self, event: &FrameSetsInserted<'_>) {
        let Some(live) = &self.live else {
            self.keep(self.log_roadmap(event.roadmap, false));
            return;
        };
        let result = (|| {
            let cameras: Vec<String> = event.roadmap.params().cameras.iter().map(|c| c.name.clone()).collect();
            self.declare_cameras(&cameras, true)?;
            let now = Instant::now();
            let (images, rate) = {
                let mut c = live.lock();
                let images = c.last_images.is_none_or(|t| now.duration_since(t) >= live.options.image_interval);
                if images {
                    c.last_images = Some(now);
                }
                // Frame sets per second over windows of at least a second (one value each).
                let start = *c.window_start.get_or_insert(now);
                c.window_count += event.count as u64;
                let span = now.duration_since(start).as_secs_f64();
                let rate = (span >= 1.0).then(|| {
                    let r = c.window_count as f64 / span;
                    c.window_start = Some(now);
                    c.window_count = 0;
                    r
                });
                (images, rate)
            };
            let started = Instant::now();
            let logged =
                self.logger.log_inserted(event.roadmap, event.first_node, event.count, event.frames, images)?;
            if let Some(rate) = rate {
                self.logger.log_scalar(paths::LIVE_INSERT_RATE, rate)?;
            }
            let table = {
                let mut c = live.lock();
                c.frame_sets += event.count as u64;
                c.batches += 1;
                if logged.relaid {
                    c.layouts += 1;
                    c.last_layout_ms = started.elapsed().as_secs_f64() * 1e3;
                }
                images.then(|| c.rows(event.roadmap.len()))
            };
            if let Some(rows) = table {
                self.logger.log_table(paths::STATS_LIVE, "Live service", &rows)?;
            }
            Ok(())
        })();
        self.keep(result);
    }
}

/// Rates of the live observer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LiveOptions {
    /// At most one inserted frame set's images per this interval (default 1 s): a 30 Hz
    /// stream stays a few hundred MB an hour.
    pub image_interval: Duration,
}

impl Default for LiveOptions {
    fn default() -> Self {
        Self { image_interval: Duration::from_secs(1) }
    }
}

#[derive(Debug)]
struct Live {
    options: LiveOptions,
    counters: Mutex<LiveCounters>,
}

impl Live {
    fn lock(&self) -> std::sync::MutexGuard<'_, LiveCounters> {
        self.counters.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

#[derive(Debug, Default)]
struct LiveCounters {
    frame_sets: u64,
    batches: u64,
    layouts: u64,
    last_layout_ms: f64,
    plans: u64,
    last_images: Option<Instant>,
    /// The insertion-rate window: its start and the frame sets inserted since.
    window_start: Option<Instant>,
    window_count: u64,
}

impl LiveCounters {
    fn rows(&self, nodes: usize) -> Vec<(String, String)> {
        vec![
            ("nodes".to_owned(), nodes.to_string()),
            (
                "frame sets inserted (logged here)".to_owned(),
                format!("{} in {} batches", self.frame_sets, self.batches),
            ),
            (
                "layouts".to_owned(),
                format!(
                    "{} (the roadmap is laid out anew each time it grows by half; the last took {:.0} ms)",
                    self.layouts, self.last_layout_ms
                ),
            ),
            ("plans answered".to_owned(), self.plans.to_string()),
        ]
    }
}
