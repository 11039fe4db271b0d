//! [`VrmService`]: the live service. One zenoh session; the subscribers feed bounded queues,
//! std threads do the work (sync + journal, insertion + checkpoints, obstacles, planners), and
//! the plan service answers from several threads at once while frame sets are inserted.
//!
//! ```text
//! camera/joint keys ─callback─> sample queue ─> ZenohSource (decode, sync) ─> journal ─> frame-set queue ─> learner (insert, checkpoint)
//! vrm/<r>/obstacles/* ─callback─> obstacle queue ─> obstacle thread ─> PlanService::set_obstacles
//! vrm/<r>/plan (queryable) ─callback─> plan queue (full: reply_err) ─> planner threads ─> reply / reply_err
//!                                                                      └─ PathPublisher (Observer) ─> vrm/<r>/path, vrm/<r>/path/joint_trajectory
//! status task ─> vrm/<r>/status (also a queryable), liveliness token vrm/<r>/alive
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError, RwLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use vrm_core::roadmap::{BuildOptions, Roadmap};
use vrm_core::{FrameSet, View};
use vrm_mcap::IngestOptions;
use vrm_pipeline::{
    build_roadmap, median_background, Background, BuildConfig, FrameSetSource, McapSource, Observer, Observers,
    PlanAnswered, PlanRequest, PlanService, ServiceOptions, VecSource,
};
use zenoh::bytes::Encoding;
use zenoh::key_expr::KeyExpr;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::query::{Query, Queryable};
use zenoh::{Session, Wait};

use crate::budget::{ByteBudget, Held, QueueBytes};
use crate::config::{ConfigError, RosMiddleware, ServeConfig};
use crate::journal::{Checkpoint, CheckpointState, Journal, JournalError, JournalWriter};
use crate::keys::{ImagePayloadFormat, KeyError, Keys};
use crate::rmw::{RosPublisher, SequenceGaps};
use crate::ros::RosNode;
use crate::source::{decode_image, sample_queue, Input, SyncSettings, ZenohSource};
use crate::status::{inc, with_causes, Counters, Status, SyncStatus};
use crate::trajectory::{JointTrajectory, TrajectoryTiming};

/// A failure to start (or stop) the service.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A key.
    #[error(transparent)]
    Key(#[from] KeyError),
    /// A zenoh operation.
    #[error("zenoh: {what}")]
    Zenoh {
        /// What was being done.
        what: String,
        /// zenoh's reason.
        #[source]
        source: zenoh::Error,
    },
    /// The roadmap or the first build.
    #[error("roadmap {path}")]
    Pipeline {
        /// The roadmap file.
        path: PathBuf,
        /// The cause (boxed: pipeline errors carry file, camera and sizes).
        #[source]
        source: Box<vrm_pipeline::PipelineError>,
    },
    /// The journal.
    #[error(transparent)]
    Journal(#[from] JournalError),
    /// Serve mode needs a roadmap.
    #[error("roadmap {0}: no such file (serve mode needs a roadmap; set roadmap.learn = true to learn one)")]
    NoRoadmap(PathBuf),
    /// A thread could not be started.
    #[error("starting the {what} thread")]
    Thread {
        /// Which.
        what: &'static str,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

fn zerr(what: impl Into<String>) -> impl FnOnce(zenoh::Error) -> ServeError {
    let what = what.into();
    move |source| ServeError::Zenoh { what, source }
}

/// State shared by the service's threads.
struct Shared {
    config: ServeConfig,
    keys: Keys,
    counters: Arc<Counters>,
    plan: RwLock<Option<Arc<PlanService>>>,
    initial: AtomicUsize,
    sync: Arc<Mutex<SyncStatus>>,
    stopped: AtomicBool,
    /// Observers besides the path publisher (e.g. a Rerun logger): they see the first build,
    /// every insertion, obstacle change and plan.
    observers: Observers,
    budgets: Budgets,
}

/// The byte bounds of the queues (`queues.*_mb`).
struct Budgets {
    samples: Arc<ByteBudget>,
    frame_sets: Arc<ByteBudget>,
    plans: Arc<ByteBudget>,
}

impl Budgets {
    fn new(q: &crate::config::QueueConfig) -> Self {
        Self {
            samples: ByteBudget::megabytes(q.samples_mb),
            frame_sets: ByteBudget::megabytes(q.frame_sets_mb),
            plans: ByteBudget::megabytes(q.plans_mb),
        }
    }

    fn usage(&self) -> BTreeMap<String, QueueBytes> {
        [("samples", &self.samples), ("frame_sets", &self.frame_sets), ("plans", &self.plans)]
            .into_iter()
            .map(|(name, b)| (name.to_owned(), b.usage()))
            .collect()
    }
}

impl Shared {
    fn plan_service(&self) -> Option<Arc<PlanService>> {
        self.plan.read().unwrap_or_else(PoisonError::into_inner).clone()
    }

    fn status(&self) -> Status {
        let (counts, malformed, last_errors) = self.counters.snapshot();
        let mut status = Status {
            robot: self.keys.robot().to_owned(),
            mode: if self.config.roadmap.learn { "learn" } else { "serve" }.into(),
            state: "learning".into(),
            initial_frame_sets: self.initial.load(Ordering::Relaxed),
            counts,
            sync: self.sync.lock().unwrap_or_else(PoisonError::into_inner).clone(),
            malformed,
            last_errors,
            queues: self.budgets.usage(),
            ..Status::default()
        };
        if let Some(plan) = self.plan_service() {
            let s = plan.status();
            status.state = "ready".into();
            status.nodes = s.nodes;
            status.edges = s.edges;
            status.free_nodes = s.free_nodes;
            status.obstacles_version = s.obstacles_version;
            status.local_planner = s.local_planner;
            status.local_planner_reason = s.local_planner_reason;
        }
        if self.stopped.load(Ordering::Relaxed) {
            status.state = "stopped".into();
        }
        status
    }
}

/// Publishes every found path (an [`Observer`] of the plan service): the JSON on
/// `vrm/<robot>/path`, and a JointTrajectory CDR on `vrm/<robot>/path/joint_trajectory` when the
/// path's nodes have joints.
pub struct PathPublisher {
    path: Publisher<'static>,
    trajectory: Publisher<'static>,
    /// The same trajectory on its rmw_zenoh topic (`ros.middleware = "rmw_zenoh"`), or on the
    /// key a bridge with a namespace (`ros_namespace`) routes `/vrm/<robot>/path/joint_trajectory` on.
    ros_trajectory: Option<Arc<RosPublisher>>,
    timing: TrajectoryTiming,
    counters: Arc<Counters>,
}

impl std::fmt::Debug for PathPublisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PathPublisher").field("path", self.path.key_expr()).finish_non_exhaustive()
    }
}

impl PathPublisher {
    /// The trajectory of a response, when its path has joints.
    pub fn trajectory(
        response: &vrm_pipeline::PlanResponse,
        timing: TrajectoryTiming,
    ) -> Option<Result<JointTrajectory, crate::trajectory::TrajectoryError>> {
        let first = response.path.first()?.joints.as_ref()?;
        let names = first.names.clone();
        let mut waypoints = Vec::with_capacity(response.path.len());
        for node in &response.path {
            match &node.joints {
                Some(j) if j.names == names => waypoints.push(j.positions.clone()),
                _ => return Some(Err(crate::trajectory::TrajectoryError::NoJoints { node: node.node })),
            }
        }
        Some(JointTrajectory::timed(names, waypoints, timing))
    }
}

impl Observer for PathPublisher {
    fn plan_answered(&self, event: &PlanAnswered<'_>) {
        let response = event.response;
        if response.status != vrm_core::plan::PlanStatus::Found {
            return;
        }
        match serde_json::to_vec(response) {
            Ok(json) => match self.path.put(json).encoding(Encoding::APPLICATION_JSON).wait() {
                Ok(()) => inc(&self.counters.paths_published),
                Err(e) => {
                    inc(&self.counters.publish_errors);
                    self.counters.error(format!("publishing on {}: {}", self.path.key_expr(), with_causes(&*e)));
                }
            },
            Err(e) => self.counters.error(format!("path JSON: {}", with_causes(&e))),
        }
        let Some(trajectory) = Self::trajectory(response, self.timing) else { return };
        match trajectory.and_then(|t| t.encode()) {
            Ok(cdr) => {
                if let Some(ros) = &self.ros_trajectory {
                    if let Err(e) = ros.put(cdr.clone()) {
                        inc(&self.counters.publish_errors);
                        self.counters.error(format!("publishing on {}: {}", ros.key_expr(), with_causes(&*e)));
                    }
                }
                match self.trajectory.put(cdr).encoding(Encoding::APPLICATION_CDR).wait() {
                    Ok(()) => inc(&self.counters.trajectories_published),
                    Err(e) => {
                        inc(&self.counters.publish_errors);
                        self.counters.error(format!(
                            "publishing on {}: {}",
                            self.trajectory.key_expr(),
                            with_causes(&*e)
                        ));
                    }
                }
            }
            Err(e) => self.counters.error(format!("joint trajectory of the path: {}", with_causes(&e))),
        }
    }
}

/// The running service (see the [module docs](self)). Dropping it without
/// [`close`](Self::close) stops the zenoh entities but does not write a final checkpoint.
pub struct VrmService {
    shared: Arc<Shared>,
    session: Session,
    subscribers: Vec<Subscriber<()>>,
    queryables: Vec<Queryable<()>>,
    token: Option<zenoh::liveliness::LivelinessToken>,
    /// The rmw_zenoh node, with `ros.middleware = "rmw_zenoh"`.
    ros: Option<RosNode>,
    threads: Vec<(&'static str, JoinHandle<()>)>,
    status_task: Option<tokio::task::JoinHandle<()>>,
}

impl std::fmt::Debug for VrmService {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VrmService").field("robot", &self.shared.keys.robot()).finish_non_exhaustive()
    }
}

fn spawn(what: &'static str, f: impl FnOnce() + Send + 'static) -> Result<(&'static str, JoinHandle<()>), ServeError> {
    std::thread::Builder::new()
        .name(format!("vrm-{what}"))
        .spawn(f)
        .map(|h| (what, h))
        .map_err(|source| ServeError::Thread { what, source })
}

/// What the learner starts from.
struct LearnStart {
    journal: Journal,
    writer: JournalWriter,
    replay: Vec<FrameSet>,
    covered: u64,
    checkpoint: Checkpoint,
}

impl VrmService {
    /// Starts the service: opens the zenoh session (the configuration's, with the secure
    /// defaults), loads the roadmap or prepares learning (journal replay), declares every
    /// entity and starts the threads. Must run inside a multi-thread tokio runtime.
    pub async fn start(config: ServeConfig) -> Result<Self, ServeError> {
        Self::start_observed(config, Observers::new()).await
    }

    /// [`Self::start`], with `observers` attached to the service's pipeline besides the path
    /// publisher: the first build of learn mode, every insertion, obstacle change and plan.
    pub async fn start_observed(config: ServeConfig, observers: Observers) -> Result<Self, ServeError> {
        config.validate()?;
        let keys = Keys::new(&config.robot)?;
        let zconfig = config.zenoh_config()?;
        let session = zenoh::open(zconfig).await.map_err(zerr("opening the session"))?;
        let counters = Arc::new(Counters::default());
        let file = config.roadmap.file.clone();
        let roadmap = if file.exists() {
            Some(
                Roadmap::open(&file)
                    .map_err(|e| ServeError::Pipeline { path: file.clone(), source: Box::new(e.into()) })?,
            )
        } else if config.roadmap.learn {
            None
        } else {
            return Err(ServeError::NoRoadmap(file));
        };

        // Learn mode: the journal, what the roadmap file already holds, what to replay.
        let learn = if config.roadmap.learn {
            let journal = Journal::open(&config.journal_dir())?;
            let nodes = roadmap.as_ref().map(Roadmap::len);
            let checkpoint = match journal.checkpoint()? {
                Some(c) => c,
                None => {
                    if !journal.files()?.is_empty() && nodes.is_some() {
                        return Err(JournalError::Checkpoint {
                            path: journal.dir().to_path_buf(),
                            reason: "journal files without a checkpoint beside an existing roadmap: cannot tell which frame sets the roadmap holds".into(),
                        }
                        .into());
                    }
                    let state = CheckpointState { covered: 0, nodes: nodes.unwrap_or(0) };
                    let c = Checkpoint { current: state, previous: state };
                    journal.write_checkpoint(&c)?;
                    c
                }
            };
            let covered = checkpoint.covered(nodes, journal.dir())?;
            // A save killed before its rename leaves its temporary file: never a roadmap.
            match vrm_core::roadmap::file::remove_stale_partials(&file) {
                Ok(removed) => {
                    for p in removed {
                        tracing::info!("removed {}, left by a save of the roadmap that did not complete", p.display());
                    }
                }
                Err(e) => {
                    counters.error(format!("removing unfinished saves of {}: {}", file.display(), with_causes(&e)))
                }
            }
            let replayed = journal.replay(covered, &config.journal_read_options())?;
            for line in &replayed.damage {
                inc(&counters.journal_files_damaged);
                counters.error(line.clone());
            }
            let (replay, next) = (replayed.sets, replayed.next);
            let writer = journal.create(next)?;
            let checkpoint =
                Checkpoint { current: CheckpointState { covered, nodes: nodes.unwrap_or(0) }, ..checkpoint };
            counters.frame_sets_replayed.store(replay.len() as u64, Ordering::Relaxed);
            Some(LearnStart { journal, writer, replay: replay.into_iter().map(|r| r.1).collect(), covered, checkpoint })
        } else {
            None
        };

        let mut ros = match config.ros.middleware {
            RosMiddleware::RmwZenoh => Some(RosNode::declare(&session, config.ros.domain_id, &keys).await?),
            RosMiddleware::Bridge => None,
        };
        let path_pub = session.declare_publisher(keys.path()?).await.map_err(zerr("declaring the path publisher"))?;
        let traj_pub = session
            .declare_publisher(keys.joint_trajectory()?)
            .await
            .map_err(zerr("declaring the joint trajectory publisher"))?;
        let publisher = Arc::new(PathPublisher {
            path: path_pub,
            trajectory: traj_pub,
            ros_trajectory: match (
                ros.as_ref(),
                config.ros_namespace.as_deref().filter(|n| !n.trim_matches('/').is_empty()),
            ) {
                (Some(r), _) => Some(Arc::clone(&r.trajectory)),
                // A bridge with a namespace routes the ROS 2 topic on the key under it.
                (None, Some(ns)) => {
                    let key = crate::keys::ros2_topic_key(Some(ns), &keys.ros_bridged_joint_trajectory_topic())?;
                    Some(bridged_publisher(&session, key, "joint trajectory").await?)
                }
                (None, None) => None,
            },
            timing: config.trajectory,
            counters: Arc::clone(&counters),
        });
        let shared = Arc::new(Shared {
            keys: keys.clone(),
            counters: Arc::clone(&counters),
            plan: RwLock::new(None),
            initial: AtomicUsize::new(0),
            sync: Arc::default(),
            stopped: AtomicBool::new(false),
            config: config.clone(),
            observers,
            budgets: Budgets::new(&config.queues),
        });
        if let Some(roadmap) = roadmap {
            let service = make_service(roadmap, &publisher, &shared.observers)
                .map_err(|source| ServeError::Pipeline { path: file.clone(), source: Box::new(source) })?;
            *shared.plan.write().unwrap_or_else(PoisonError::into_inner) = Some(service);
        }

        let mut threads = Vec::new();
        let mut subscribers = Vec::new();
        let mut queryables = Vec::new();
        let handle = tokio::runtime::Handle::current();

        // Obstacles.
        let (obs_tx, obs_rx) = flume::bounded::<(String, String, Vec<u8>)>(config.queues.obstacles);
        {
            let shared2 = Arc::clone(&shared);
            threads.push(spawn("obstacles", move || obstacle_loop(&shared2, &obs_rx))?);
            let keys2 = keys.clone();
            let counters2 = Arc::clone(&counters);
            let block = Duration::from_millis(config.queues.block_ms);
            let sub = session
                .declare_subscriber(keys.obstacles_all()?)
                .callback(move |sample| {
                    let key = sample.key_expr().as_str().to_owned();
                    inc(&counters2.obstacles_received);
                    let Some(camera) = keys2.obstacle_camera(&key).map(str::to_owned) else { return };
                    let payload = sample.payload().to_bytes().into_owned();
                    if obs_tx.send_timeout((camera, key, payload), block).is_err() {
                        inc(&counters2.obstacles_dropped_queue_full);
                    }
                })
                .await
                .map_err(zerr("declaring the obstacle subscriber"))?;
            subscribers.push(sub);
        }

        // Plans.
        let (plan_tx, plan_rx) = flume::bounded::<(Query, Held)>(config.queues.plans);
        let plans_budget = Arc::clone(&shared.budgets.plans);
        let plans_mb = config.queues.plans_mb;
        for _ in 0..config.queues.planners {
            let shared2 = Arc::clone(&shared);
            let rx = plan_rx.clone();
            threads.push(spawn("planner", move || planner_loop(&shared2, &rx))?);
        }
        {
            let counters2 = Arc::clone(&counters);
            let handle2 = handle.clone();
            let q = session
                .declare_queryable(keys.plan()?)
                .callback(move |query| {
                    inc(&counters2.plans_received);
                    let bytes = query.payload().map_or(0, |p| p.len());
                    let refused = match plans_budget.try_reserve(bytes) {
                        None => Some((
                            query,
                            format!(
                                "busy: the queued plan requests hold {:.1} MB, and this one of {:.1} MB does not fit in queues.plans_mb = {plans_mb}; try again",
                                plans_budget.usage().bytes as f64 / 1e6,
                                bytes as f64 / 1e6
                            ),
                        )),
                        Some(held) => match plan_tx.try_send((query, held)) {
                            Ok(()) => None,
                            Err(flume::TrySendError::Full((query, _)) | flume::TrySendError::Disconnected((query, _))) => {
                                let msg = format!(
                                    "busy: {} plan requests are queued (queues.plans); try again",
                                    plan_tx.capacity().unwrap_or(0)
                                );
                                Some((query, msg))
                            }
                        },
                    };
                    if let Some((query, msg)) = refused {
                        inc(&counters2.plans_refused_busy);
                        handle2.spawn(async move {
                            let _ = query.reply_err(msg).await;
                        });
                    }
                })
                .await
                .map_err(zerr("declaring the plan queryable"))?;
            queryables.push(q);
        }

        // Plans as a ROS 2 topic pair, on rmw_zenoh's keys or on the keys the bridge routes
        // the two topics on: requests queued like the queryable's, answered by their own thread.
        {
            let topic = keys.ros_plan_request_topic();
            let ty = &crate::keys::ros_types::STRING;
            let (key, response) = match ros.as_ref() {
                Some(ros) => (ros.subscription_key(&topic, ty)?, Arc::clone(&ros.plan_response)),
                None => {
                    let ns = config.ros_namespace.as_deref();
                    let response_key = crate::keys::ros2_topic_key(ns, &keys.ros_plan_response_topic())?;
                    let response = bridged_publisher(&session, response_key, "plan response").await?;
                    (crate::keys::ros2_topic_key(ns, &topic)?, response)
                }
            };
            let (tx, rx) = flume::bounded::<(String, Vec<u8>)>(config.queues.plans);
            let counters2 = Arc::clone(&counters);
            let sub = session
                .declare_subscriber(key.clone())
                .callback(move |sample| {
                    inc(&counters2.plans_received);
                    let item = (sample.key_expr().as_str().to_owned(), sample.payload().to_bytes().into_owned());
                    if tx.try_send(item).is_err() {
                        inc(&counters2.plans_refused_busy);
                    }
                })
                .await
                .map_err(zerr(format!("declaring the plan request subscriber on {key}")))?;
            subscribers.push(sub);
            if let Some(ros) = ros.as_mut() {
                ros.announce_subscription(&session, &topic, ty).await?;
            }
            let shared2 = Arc::clone(&shared);
            threads.push(spawn("ros-planner", move || ros_planner_loop(&shared2, &rx, &response))?);
        }

        // Status: a queryable and a periodic publication.
        {
            let shared2 = Arc::clone(&shared);
            let handle2 = handle.clone();
            let status_key = keys.status()?;
            let q = session
                .declare_queryable(status_key.clone())
                .callback(move |query| {
                    let json = serde_json::to_vec(&shared2.status()).unwrap_or_default();
                    let key = query.key_expr().clone();
                    handle2.spawn(async move {
                        let _ = query.reply(key, json).encoding(Encoding::APPLICATION_JSON).await;
                    });
                })
                .await
                .map_err(zerr("declaring the status queryable"))?;
            queryables.push(q);
        }
        let status_pub =
            session.declare_publisher(keys.status()?).await.map_err(zerr("declaring the status publisher"))?;
        let shared2 = Arc::clone(&shared);
        let period = Duration::from_millis(config.status_period_ms.max(10));
        let status_task = handle.spawn(async move {
            let mut tick = tokio::time::interval(period);
            while !shared2.stopped.load(Ordering::Relaxed) {
                tick.tick().await;
                let json = serde_json::to_vec(&shared2.status()).unwrap_or_default();
                if status_pub.put(json).encoding(Encoding::APPLICATION_JSON).await.is_err() {
                    inc(&shared2.counters.publish_errors);
                }
            }
        });

        // Learning: cameras and joints -> sync -> journal -> insertion.
        if let Some(start) = learn {
            let (queue, rx) = sample_queue(
                config.queues.samples,
                Duration::from_millis(config.queues.block_ms),
                Arc::clone(&shared.budgets.samples),
                Arc::clone(&counters),
            );
            let cameras: Vec<(String, ImagePayloadFormat)> =
                config.cameras.iter().map(|c| (c.name.clone(), c.format)).collect();
            let settings = SyncSettings {
                cameras,
                has_joints: config.joints.is_some(),
                tolerance_ns: (config.sync.tolerance_ms * 1e6) as i64,
                reorder_window_ns: (config.sync.reorder_window_ms * 1e6) as i64,
                idle: Duration::from_millis(config.sync.idle_flush_ms.max(1)),
            };
            let source = ZenohSource::new(format!("zenoh vrm/{}", keys.robot()), rx, settings, Arc::clone(&counters));
            let source = source.with_shared_sync_status(Arc::clone(&shared.sync));
            let (set_tx, set_rx) = flume::bounded::<(FrameSet, Held)>(config.queues.frame_sets);
            let rotate = Arc::new(AtomicBool::new(false));
            let LearnStart { journal, writer, replay, covered, checkpoint } = start;
            {
                let shared2 = Arc::clone(&shared);
                let rotate2 = Arc::clone(&rotate);
                let journal2 = journal.clone();
                threads
                    .push(spawn("ingest", move || ingest_loop(&shared2, source, journal2, writer, &rotate2, &set_tx))?);
            }
            {
                let shared2 = Arc::clone(&shared);
                let publisher2 = Arc::clone(&publisher);
                let learner = Learner {
                    shared: shared2,
                    journal,
                    rotate,
                    seq: covered,
                    checkpoint,
                    publisher: publisher2,
                    last_checkpoint: Instant::now(),
                    since_checkpoint: 0,
                    pending: Vec::new(),
                };
                threads.push(spawn("learner", move || learner.run(replay, &set_rx))?);
            }
            // rmw_zenoh's sequence numbers say what the link lost before it reached us.
            let gaps = (config.ros.middleware == RosMiddleware::RmwZenoh).then(|| Arc::new(SequenceGaps::default()));
            let count_gaps =
                move |counters: &Counters, sample: &zenoh::sample::Sample, gaps: &Option<Arc<SequenceGaps>>| {
                    if let (Some(g), Some(a)) = (gaps, sample.attachment()) {
                        counters.samples_lost_upstream.fetch_add(g.observe(&a.to_bytes()), Ordering::Relaxed);
                    }
                };
            for i in 0..config.cameras.len() {
                let key = config.camera_key(i)?;
                let q = queue.clone();
                let counters2 = Arc::clone(&counters);
                let gaps2 = gaps.clone();
                let sub = session
                    .declare_subscriber(key.clone())
                    .callback(move |sample| {
                        inc(&counters2.images_received);
                        count_gaps(&counters2, &sample, &gaps2);
                        let key = sample.key_expr().as_str().to_owned();
                        q.push(Input::Image { camera: i, key, payload: sample.payload().to_bytes().into_owned() });
                    })
                    .await
                    .map_err(zerr(format!("declaring the camera subscriber on {key}")))?;
                subscribers.push(sub);
                let camera = &config.cameras[i];
                if let (Some(ros), Some(topic), Some(ty)) = (ros.as_mut(), &camera.topic, camera.format.ros_type()) {
                    let name = crate::keys::ros_topic_name(config.ros_namespace.as_deref(), topic);
                    ros.announce_subscription(&session, &name, ty).await?;
                }
            }
            if let Some(key) = config.joints_key()? {
                let q = queue.clone();
                let counters2 = Arc::clone(&counters);
                let gaps2 = gaps.clone();
                let sub = session
                    .declare_subscriber(key.clone())
                    .callback(move |sample| {
                        inc(&counters2.joint_states_received);
                        count_gaps(&counters2, &sample, &gaps2);
                        let key = sample.key_expr().as_str().to_owned();
                        q.push(Input::Joints { key, payload: sample.payload().to_bytes().into_owned() });
                    })
                    .await
                    .map_err(zerr(format!("declaring the joint-state subscriber on {key}")))?;
                subscribers.push(sub);
                if let (Some(ros), Some(topic)) = (ros.as_mut(), config.joints.as_ref().and_then(|j| j.topic.as_ref()))
                {
                    let name = crate::keys::ros_topic_name(config.ros_namespace.as_deref(), topic);
                    ros.announce_subscription(&session, &name, &crate::keys::ros_types::JOINT_STATE).await?;
                }
            }
            drop(queue);
        }

        let token = session
            .liveliness()
            .declare_token(keys.liveliness()?)
            .await
            .map_err(zerr("declaring the liveliness token"))?;
        Ok(Self {
            shared,
            session,
            subscribers,
            queryables,
            token: Some(token),
            ros,
            threads,
            status_task: Some(status_task),
        })
    }

    /// The current status.
    #[must_use]
    pub fn status(&self) -> Status {
        self.shared.status()
    }

    /// The plan service, once there is a roadmap.
    #[must_use]
    pub fn plan_service(&self) -> Option<Arc<PlanService>> {
        self.shared.plan_service()
    }

    /// The zenoh session.
    #[must_use]
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The key expressions.
    #[must_use]
    pub fn keys(&self) -> &Keys {
        &self.shared.keys
    }

    /// Stops: undeclares the subscribers (the queued frame sets are still journaled and
    /// inserted), writes a final checkpoint in learn mode, joins the threads, closes the
    /// session.
    pub async fn close(mut self) -> Result<Status, ServeError> {
        if let Some(t) = self.token.take() {
            t.undeclare().await.map_err(zerr("undeclaring the liveliness token"))?;
        }
        if let Some(ros) = self.ros.take() {
            ros.undeclare().await?;
        }
        for s in self.subscribers.drain(..) {
            s.undeclare().await.map_err(zerr("undeclaring a subscriber"))?;
        }
        for q in self.queryables.drain(..) {
            q.undeclare().await.map_err(zerr("undeclaring a queryable"))?;
        }
        if let Some(t) = self.status_task.take() {
            t.abort();
        }
        let threads = std::mem::take(&mut self.threads);
        tokio::task::spawn_blocking(move || {
            for (what, t) in threads {
                if t.join().is_err() {
                    tracing::error!("the {what} thread panicked");
                }
            }
        })
        .await
        .map_err(|e| ServeError::Zenoh { what: "joining the threads".into(), source: Box::new(e) })?;
        self.shared.stopped.store(true, Ordering::Relaxed);
        let status = self.shared.status();
        self.session.close().await.map_err(zerr("closing the session"))?;
        Ok(status)
    }
}

fn make_service(
    roadmap: Roadmap,
    publisher: &Arc<PathPublisher>,
    others: &Observers,
) -> Result<Arc<PlanService>, vrm_pipeline::PipelineError> {
    let observer: Arc<dyn Observer> = Arc::clone(publisher) as Arc<dyn Observer>;
    let mut observers = Observers::new().with(observer);
    observers.extend(others);
    let service = PlanService::new(roadmap, ServiceOptions::default())?.with_observers(observers);
    service.warm_default_planner();
    Ok(Arc::new(service))
}

/// Answers plan queries until the queryable is gone.
fn planner_loop(shared: &Shared, rx: &flume::Receiver<(Query, Held)>) {
    // The request's bytes stay in the plan queue's budget until it is answered.
    while let Ok((query, _held)) = rx.recv() {
        let answer = answer_plan(shared, &query);
        let sent = match answer {
            Ok(json) => query.reply(query.key_expr().clone(), json).encoding(Encoding::APPLICATION_JSON).wait(),
            Err(message) => {
                inc(&shared.counters.plans_failed);
                query.reply_err(message).encoding(Encoding::TEXT_PLAIN).wait()
            }
        };
        if let Err(e) = sent {
            inc(&shared.counters.publish_errors);
            shared.counters.error(format!("replying on {}: {}", query.key_expr(), with_causes(&*e)));
        }
    }
}

/// A publisher of ROS 2 CDR on `key`, a key zenoh-bridge-ros2dds routes to a ROS 2 topic
/// (`what` names it in the error).
async fn bridged_publisher(
    session: &Session,
    key: KeyExpr<'static>,
    what: &str,
) -> Result<Arc<RosPublisher>, ServeError> {
    let publisher = session
        .declare_publisher(key.clone())
        .await
        .map_err(zerr(format!("declaring the {what} publisher on {key}")))?;
    Ok(Arc::new(RosPublisher::bridged(publisher)))
}

/// Answers the plan requests of the ROS 2 topic pair: each `std_msgs/msg/String` request's
/// answer (the response JSON, or `{"error": …, "id": …}`) published on the response topic.
fn ros_planner_loop(shared: &Shared, rx: &flume::Receiver<(String, Vec<u8>)>, response: &RosPublisher) {
    while let Ok((key, payload)) = rx.recv() {
        let answer = match vrm_mcap::cdr::StringMsg::decode(&payload) {
            Ok(msg) => answer_plan_bytes(shared, &key, msg.data.as_bytes()).map_err(|e| {
                let id = serde_json::from_str::<serde_json::Value>(msg.data).ok().and_then(|v| v.get("id").cloned());
                (e, id)
            }),
            Err(e) => {
                let msg = format!("{key}: not a std_msgs/msg/String CDR ({} bytes): {e}", payload.len());
                shared.counters.malformed(&key, msg.clone());
                Err((msg, None))
            }
        };
        let json = match answer {
            Ok(json) => json,
            Err((message, id)) => {
                inc(&shared.counters.plans_failed);
                serde_json::json!({ "error": message, "id": id }).to_string().into_bytes()
            }
        };
        let text = String::from_utf8_lossy(&json);
        if let Err(e) = response.put(vrm_mcap::cdr::StringMsg { data: &text }.encode()) {
            inc(&shared.counters.publish_errors);
            shared.counters.error(format!("publishing on {}: {}", response.key_expr(), with_causes(&*e)));
        }
    }
}

fn answer_plan(shared: &Shared, query: &Query) -> Result<Vec<u8>, String> {
    let key = query.key_expr().as_str().to_owned();
    let Some(payload) = query.payload() else {
        shared.counters.malformed(&key, format!("{key}: a plan query without a payload"));
        return Err(format!("{key}: the query needs a PlanRequest JSON payload"));
    };
    answer_plan_bytes(shared, &key, &payload.to_bytes())
}

/// Answers one plan request's JSON `bytes`, received on `key`: the response JSON, or the
/// error message.
fn answer_plan_bytes(shared: &Shared, key: &str, bytes: &[u8]) -> Result<Vec<u8>, String> {
    let key = key.to_owned();
    let request: PlanRequest = match serde_json::from_slice(bytes) {
        Ok(r) => r,
        Err(e) => {
            let msg = format!("{key}: the payload ({} bytes) is not a PlanRequest JSON: {e}", bytes.len());
            shared.counters.malformed(&key, msg.clone());
            return Err(msg);
        }
    };
    let Some(service) = shared.plan_service() else {
        shared.counters.error(format!("{key}: a plan request before the first build"));
        return Err(format!(
            "{key}: no roadmap yet: learning, {} of {} initial frame sets received",
            shared.initial.load(Ordering::Relaxed),
            shared.config.roadmap.initial_frame_sets
        ));
    };
    let response = service.plan_request(request).map_err(|e| {
        let mut msg = format!("{key}: {e}");
        let mut cause = std::error::Error::source(&e);
        while let Some(c) = cause {
            msg.push_str(&format!(": {c}"));
            cause = c.source();
        }
        shared.counters.error(msg.clone());
        msg
    })?;
    inc(&shared.counters.plans_answered);
    serde_json::to_vec(&response).map_err(|e| format!("{key}: encoding the response: {e}"))
}

/// Applies obstacle images: the latest per camera; once every camera has one, they are
/// applied (again at every new image).
fn obstacle_loop(shared: &Shared, rx: &flume::Receiver<(String, String, Vec<u8>)>) {
    let cameras: BTreeMap<String, ImagePayloadFormat> =
        shared.config.cameras.iter().map(|c| (c.name.clone(), c.format)).collect();
    let mut latest: BTreeMap<String, View> = BTreeMap::new();
    let mut pending = false;
    loop {
        match rx.recv_timeout(Duration::from_millis(200)) {
            Ok((camera, key, payload)) => {
                let Some(&format) = cameras.get(&camera) else {
                    shared.counters.malformed(&key, format!("{key}: no camera named {camera:?} is configured"));
                    continue;
                };
                match decode_image(format, &payload) {
                    Ok(decoded) => {
                        let view = View {
                            camera: camera.clone(),
                            stamp_ns: decoded.stamp_ns,
                            image: decoded.image,
                            tracked_points: None,
                        };
                        latest.insert(camera, view);
                        pending = true;
                    }
                    Err(e) => {
                        shared
                            .counters
                            .malformed(&key, format!("{key}: {format:?} payload of {} bytes: {e}", payload.len()));
                        continue;
                    }
                }
            }
            Err(flume::RecvTimeoutError::Timeout) => {}
            Err(flume::RecvTimeoutError::Disconnected) => return,
        }
        if !pending || latest.len() < cameras.len() {
            continue;
        }
        let Some(service) = shared.plan_service() else { continue };
        let views: Vec<View> = shared.config.cameras.iter().filter_map(|c| latest.get(&c.name).cloned()).collect();
        let time_ns = views.iter().map(|v| v.stamp_ns).max().unwrap_or(0);
        let scene = FrameSet { time_ns, views, joints: None };
        let what =
            format!("obstacle images on {}", shared.keys.obstacles_all().map(|k| k.to_string()).unwrap_or_default());
        match service.set_obstacles(&scene, &what) {
            Ok(_) => inc(&shared.counters.obstacles_applied),
            Err(e) => shared.counters.error(format!("{what}: {}", with_causes(&e))),
        }
        pending = false;
    }
}

/// Sync, journal, hand on. Only a frame set the journal holds goes on to be learned: the
/// roadmap never holds one that a restart could not rebuild, and the journal's numbers stay
/// the learner's. While the journal cannot be written (a full disk), frame sets are counted
/// as `frame_sets_not_journaled` and a new journal file is tried for each.
fn ingest_loop(
    shared: &Shared,
    mut source: ZenohSource,
    journal: Journal,
    writer: JournalWriter,
    rotate: &AtomicBool,
    tx: &flume::Sender<(FrameSet, Held)>,
) {
    let mut next_seq = writer.next_seq();
    let mut writer = Some(writer);
    while let Some(item) = source.next_frame_set() {
        let fs = match item {
            Ok(fs) => fs,
            Err(e) => {
                shared.counters.error(format!("live source: {}", with_causes(&e)));
                continue;
            }
        };
        if rotate.swap(false, Ordering::AcqRel) {
            if let Some(old) = writer.take() {
                let path = old.path().to_path_buf();
                if let Err(e) = old.finish() {
                    shared.counters.error(format!("closing journal {}: {}", path.display(), with_causes(&e)));
                }
            }
        }
        if writer.is_none() {
            match journal.create(next_seq) {
                Ok(w) => writer = Some(w),
                Err(e) => shared.counters.error(format!("starting a journal file: {}", with_causes(&e))),
            }
        }
        let Some(w) = writer.as_mut() else {
            inc(&shared.counters.frame_sets_not_journaled);
            continue;
        };
        match w.append(&fs) {
            Ok(seq) => {
                next_seq = seq + 1;
                inc(&shared.counters.frame_sets_journaled);
                // Waits (backpressure on the sample queue) while the queued frame sets hold
                // queues.frame_sets_mb.
                let bytes = fs.views.iter().map(|v| v.image.as_raw().len()).sum();
                let held = loop {
                    if let Some(h) = shared.budgets.frame_sets.reserve(bytes, Duration::from_millis(200)) {
                        break Some(h);
                    }
                    if tx.is_disconnected() {
                        break None;
                    }
                };
                let Some(held) = held else { break };
                if tx.send((fs, held)).is_err() {
                    break;
                }
            }
            Err(e) => {
                inc(&shared.counters.frame_sets_not_journaled);
                shared.counters.error(format!("{} (not learned)", with_causes(&e)));
                if let Some(broken) = writer.take() {
                    if let Err(e) = broken.abandon() {
                        shared.counters.error(with_causes(&e));
                    }
                }
            }
        }
    }
    if let Some(w) = writer {
        if let Err(e) = w.finish() {
            shared.counters.error(format!("closing the journal: {}", with_causes(&e)));
        }
    }
}

struct Learner {
    shared: Arc<Shared>,
    journal: Journal,
    rotate: Arc<AtomicBool>,
    /// Journal number of the next frame set to insert.
    seq: u64,
    checkpoint: Checkpoint,
    publisher: Arc<PathPublisher>,
    last_checkpoint: Instant,
    since_checkpoint: u64,
    pending: Vec<FrameSet>,
}

impl Learner {
    fn run(mut self, replay: Vec<FrameSet>, rx: &flume::Receiver<(FrameSet, Held)>) {
        let batch = self.shared.config.roadmap.insert_batch;
        for chunk in replay.chunks(batch) {
            self.take(chunk.to_vec());
        }
        loop {
            match rx.recv_timeout(Duration::from_millis(200)) {
                Ok(first) => {
                    // The sets' bytes leave the frame-set queue's budget once inserted.
                    let (sets, _held): (Vec<FrameSet>, Vec<Held>) =
                        std::iter::once(first).chain(rx.try_iter().take(batch - 1)).unzip();
                    self.take(sets);
                }
                Err(flume::RecvTimeoutError::Timeout) => {
                    // No frame sets waiting: the search's landmark distances, which the
                    // last insertion dropped, are computed again.
                    if let Some(service) = self.shared.plan_service() {
                        service.warm_search();
                    }
                }
                Err(flume::RecvTimeoutError::Disconnected) => break,
            }
            self.maybe_checkpoint(false);
        }
        self.maybe_checkpoint(true);
    }

    fn take(&mut self, sets: Vec<FrameSet>) {
        let n = sets.len() as u64;
        match self.shared.plan_service() {
            Some(service) => {
                let what = format!("live frame sets {}..{}", self.seq, self.seq + n);
                match service.insert(&sets, &what) {
                    Ok(_) => {
                        self.shared.counters.frame_sets_inserted.fetch_add(n, Ordering::Relaxed);
                    }
                    Err(_) => {
                        // One at a time, so that one bad frame set does not lose the others.
                        for (i, fs) in sets.iter().enumerate() {
                            let what = format!("live frame set {}", self.seq + i as u64);
                            match service.insert(std::slice::from_ref(fs), &what) {
                                Ok(_) => inc(&self.shared.counters.frame_sets_inserted),
                                Err(e) => {
                                    inc(&self.shared.counters.frame_sets_rejected);
                                    self.shared.counters.error(format!("{what}: {}", with_causes(&e)));
                                }
                            }
                        }
                    }
                }
                self.seq += n;
                self.since_checkpoint += n;
            }
            None => {
                self.pending.extend(sets);
                self.seq += n;
                self.shared.initial.store(self.pending.len(), Ordering::Relaxed);
                if self.pending.len() >= self.shared.config.roadmap.initial_frame_sets {
                    self.first_build();
                }
            }
        }
    }

    fn first_build(&mut self) {
        let config = &self.shared.config.roadmap;
        let sets = std::mem::take(&mut self.pending);
        let count = sets.len() as u64;
        let background = if config.background == "median" {
            Ok(Background::median())
        } else {
            McapSource::open(&config.background, McapSource::query_options(IngestOptions::default()))
                .and_then(|mut s| median_background(&mut s))
                .map(|models| Background::Models { models, description: format!("recording {}", config.background) })
        };
        let metric = config
            .metric
            .parse::<vrm_core::features::Metric>()
            .map_err(|e| vrm_pipeline::PipelineError::Invalid(format!("roadmap.metric: {e}")));
        let built = background.and_then(|background| {
            let options = BuildOptions { metric: metric?, k: config.k, ..BuildOptions::default() };
            let build = BuildConfig { options, ..BuildConfig::default() };
            let mut source = VecSource::new(format!("live vrm/{}", self.shared.keys.robot()), sets.clone());
            build_roadmap(&mut source as &mut dyn FrameSetSource, background, &build, &self.shared.observers)
        });
        match built.and_then(|b| make_service(b.roadmap, &self.publisher, &self.shared.observers)) {
            Ok(service) => {
                *self.shared.plan.write().unwrap_or_else(PoisonError::into_inner) = Some(service);
                self.shared.counters.frame_sets_inserted.fetch_add(count, Ordering::Relaxed);
                self.since_checkpoint += count;
                self.maybe_checkpoint(true);
            }
            Err(e) => {
                self.shared.counters.error(format!("the first build of {count} frame sets: {}", with_causes(&e)));
                // Keep them: the next frame sets retry the build with more.
                self.pending = sets;
            }
        }
    }

    fn maybe_checkpoint(&mut self, force: bool) {
        if self.since_checkpoint == 0 {
            return;
        }
        let config = &self.shared.config.roadmap;
        let due = force
            || self.since_checkpoint >= config.checkpoint_every_sets
            || self.last_checkpoint.elapsed().as_secs_f64() >= config.checkpoint_every_s;
        if !due {
            return;
        }
        let Some(service) = self.shared.plan_service() else { return };
        let nodes = service.status().nodes;
        let next =
            Checkpoint { current: CheckpointState { covered: self.seq, nodes }, previous: self.checkpoint.current };
        let file = config.file.clone();
        let result = self.journal.write_checkpoint(&next).map_err(|e| with_causes(&e)).and_then(|()| {
            #[cfg(feature = "failpoints")]
            {
                fail::fail_point!("checkpoint-between-files", |_| std::process::abort());
                fail::fail_point!("roadmap-save-torn", |_| save_torn_and_abort(&service, &file));
            }
            service.save(&file).map_err(|e| format!("saving {}: {}", file.display(), with_causes(&e)))
        });
        match result {
            Ok(()) => {
                self.checkpoint = next;
                self.since_checkpoint = 0;
                self.last_checkpoint = Instant::now();
                inc(&self.shared.counters.checkpoints);
                self.rotate.store(true, Ordering::Release);
                if let Err(e) = self.journal.prune(self.seq) {
                    self.shared.counters.error(format!("pruning the journal: {}", with_causes(&e)));
                }
            }
            Err(e) => self.shared.counters.error(format!("checkpoint: {e}")),
        }
    }
}

/// A kill in the middle of saving the roadmap: its temporary file holds half of the new
/// bytes, the roadmap file is untouched.
#[cfg(feature = "failpoints")]
fn save_torn_and_abort(service: &PlanService, file: &std::path::Path) -> ! {
    let whole = file.with_extension("whole");
    if service.save(&whole).is_ok() {
        if let Ok(bytes) = std::fs::read(&whole) {
            let partial = vrm_core::roadmap::file::partial_path(file, std::process::id());
            let _ = std::fs::write(partial, &bytes[..bytes.len() / 2]);
        }
        let _ = std::fs::remove_file(&whole);
    }
    std::process::abort()
}
