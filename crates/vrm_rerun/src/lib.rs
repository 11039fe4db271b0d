//! # vrm_rerun — Visual Roadmaps in the Rerun viewer
//!
//! Logs what only vrm knows — foreground and obstacle masks, the roadmap as a manifold, which
//! nodes the obstacles remove, planned paths, the scree plot behind the DOF estimate — to a
//! [Rerun](https://rerun.io) recording (`.rrd` file, spawned viewer or gRPC connection).
//!
//! Key types:
//! - [`RerunObserver`]: a [`vrm_pipeline::Observer`] that logs the pipeline's stage events
//!   (frame sets preprocessed, roadmap built, obstacles applied, plan answered, pose located).
//! - [`RoadmapLogger`]: logging functions on vrm_core's types (`FrameSet`/`ProcessedFrameSet`,
//!   `BitMask`, `Roadmap`, `NodeStatus`, paths as `&[usize]`) under the entity paths below.
//! - [`RerunOutput`]: the `--rerun-save FILE.rrd` / `--rerun-spawn` / `--rerun-connect [URL]`
//!   flags every command flattens; `vrm view` uses Rerun's own [`rerun::clap::RerunArgs`].
//! - [`Embedding`]: the deterministic 3-D embedding of the roadmap, by its geodesics (landmark
//!   Isomap, the default) or its principal components (see [`embed`]); [`ColorBy`]: what the
//!   nodes are coloured by; [`RerunStyle`]: the `--embedding` / `--color-by` flags.
//! - [`RerunObserver::live`]: the live service (`vrm serve --rerun-save`) as a Rerun source.
//! - [`blueprint::layout`]: the viewer layout, sent from Rust.
//!
//! ## Entity paths and timelines
//!
//! Timelines: `frame` (sequence: the frame-set index in the recording; for roadmap nodes the
//! node index, nodes being in recording order), `time` (timestamp: the recording's own time of
//! the frame set), `path_step` (sequence: the step along a planned path), `node` (sequence: the
//! roadmap node whose images are shown), `wall_time` (timestamp, the live service only: when
//! it logged). Everything not on a timeline below is static, except that a live observer logs
//! the roadmap's entities on `wall_time`. `<cam>` is the camera name with characters other than letters,
//! digits, `-` and `_` replaced by `_` ([`paths::camera_part`]).
//!
//! | entity | archetype | timeline | what |
//! |---|---|---|---|
//! | `cameras` | AnnotationContext | static | mask classes: 0 none (transparent), 1 robot, 2 obstacle (translucent fills), 3 robot outline, 4 obstacle outline (opaque) |
//! | `cameras/<cam>/image` | Image (RGB) | `frame`, `time`; `path_step` | the camera image at the working resolution (a roadmap node: its foreground over the background); on `path_step` the path's nodes |
//! | `cameras/<cam>/foreground` | SegmentationImage | `frame`, `time`; `path_step` | the robot's foreground mask (class 1) |
//! | `cameras/<cam>/obstacle` | SegmentationImage | static | the obstacle mask (class 2, outline 4) |
//! | `sources/<cam>` | EncodedImage (JPEG) | `frame`, `time` | the source image as recorded, when the recording's frames are logged |
//! | `roadmap` | AnnotationContext | static | node classes: 1 free, 2 colliding (black), 3 start, 4 goal, 5 path |
//! | `roadmap/nodes` | Points3D + `node`, `time_s`, `joint <name> (deg)` | static | every node at its [`Embedding`] position, class by status, free nodes coloured by [`ColorBy`]; the extra columns are each node's details (the selection panel lists them for a clicked node) |
//! | `roadmap/node_cursor` | Points3D | `node` | the node whose images are shown |
//! | `roadmap/inserted` | Points3D | `wall_time` | live: the nodes of the last inserted batch |
//! | `roadmap/edges` | LineStrips3D | static | the graph's edges; thinned above [`LogOptions::max_edges`] (said in `roadmap/info`) |
//! | `roadmap/trajectory` | LineStrips3D | static | the recorded motion: consecutive frame sets joined where they are graph neighbours, one strip a run |
//! | `roadmap/path` | LineStrips3D | static | the planned path through the embedding |
//! | `roadmap/path_cursor` | Points3D | `path_step` | the node at the current path step |
//! | `roadmap/located` | Points3D | static | poses located by visual IK, at the weighted mean of their neighbours' positions |
//! | `roadmap/graph` | GraphNodes + GraphEdges | static | the graph itself, roadmaps of at most [`LogOptions::max_graph_nodes`] nodes |
//! | `roadmap/info` | TextDocument | static | sizes, metric, cameras, embedding, edge thinning, estimated DOF |
//! | `dimension/scree` | BarChart | static | local-PCA residual variance for d = 1, 2, ... |
//! | `dimension/estimated_dof` | BarChart | static | one bar at the estimated number of degrees of freedom |
//! | `stats/build`, `stats/plan`, `stats/ik` | TextDocument | static | build / plan / IK statistics |
//! | `path` | AnnotationContext | static | the mask classes again |
//! | `path/<cam>/image` | Image (RGB) | `path_step` | the path node's foreground over the background |
//! | `path/<cam>/obstacle` | SegmentationImage | static | the obstacle mask over the path's images |
//! | `live/nodes`, `live/inserted_per_s`, `live/colliding`, `live/plan_ms` | Scalars | `wall_time` | live: nodes, insertion rate, colliding nodes, plan time |
//! | `stats/live` | TextDocument | `wall_time` | live: counters (frame sets, batches, layouts, plans) |
//!
//! Large roadmaps stay usable: images are logged for at most about [`LogOptions::max_images`]
//! frame sets or nodes (an even stride), edges are thinned to each node's nearest few, and
//! the graph view is only made for small roadmaps. [`RoadmapLogger::finish`] flushes the
//! stream; when the last handle is dropped the `.rrd` footer is written.
//!
//! ## Examples
//!
//! As an observer of the pipeline (what `vrm build --rerun-save build.rrd` does):
//!
//! ```no_run
//! use std::sync::Arc;
//! use vrm_pipeline::{build_roadmap, Background, BuildConfig, McapSource, Observers};
//! use vrm_rerun::{LogOptions, RerunObserver};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let rec = rerun::RecordingStreamBuilder::new(vrm_rerun::APPLICATION_ID).save("build.rrd")?;
//! let rerun = Arc::new(RerunObserver::new(rec, LogOptions::default(), false));
//! let observers = Observers::new().with(rerun.clone());
//! let mut source = McapSource::open("robot.mcap", Default::default())?;
//! let built = build_roadmap(&mut source, Background::median(), &BuildConfig::default(), &observers)?;
//! rerun.finish()?; // flushed, the .rrd footer written
//! # let _ = built;
//! # Ok(())
//! # }
//! ```
//!
//! On vrm_core's types directly:
//!
//! ```no_run
//! use vrm_rerun::{LogOptions, RoadmapLogger};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let roadmap = vrm_core::roadmap::Roadmap::load(std::path::Path::new("robot.vrm"))?;
//! let rec = rerun::RecordingStreamBuilder::new(vrm_rerun::APPLICATION_ID).save("robot.rrd")?;
//! let logger = RoadmapLogger::new(rec, LogOptions::default());
//! let cameras: Vec<String> = roadmap.params().cameras.iter().map(|c| c.name.clone()).collect();
//! logger.log_cameras(&cameras)?;
//! logger.send_blueprint(Default::default())?;
//! let drawn = logger.log_roadmap(&roadmap)?;
//! println!("{} nodes, {} of {} edges drawn", drawn.nodes, drawn.edges_shown, drawn.edges);
//! logger.log_node_images(&roadmap, &vrm_rerun::sample_indices(roadmap.len(), 300))?;
//! logger.finish()?; // flushed; the .rrd is complete
//! # Ok(())
//! # }
//! ```

pub mod args;
pub mod blueprint;
pub mod color;
pub mod embed;
mod error;
pub mod logger;
pub mod observer;
pub mod paths;

pub use args::{RerunOutput, RerunStyle, APPLICATION_ID};
pub use color::ColorBy;
pub use embed::{Embedding, EmbeddingMethod};
pub use error::RerunError;
pub use logger::{frame_sampled, sample_indices, Inserted, LogOptions, RoadmapLogged, RoadmapLogger};
pub use observer::{LiveOptions, RerunObserver};
/// The rerun SDK this crate logs with (so that `vrm_cli` needs no dependency of its own).
pub use rerun;
