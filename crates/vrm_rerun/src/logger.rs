//! [`RoadmapLogger`]: logging vrm_core's types (frame sets, masks, roadmaps, node statuses,
//! paths) to a Rerun [`RecordingStream`] under the entity paths of [`crate::paths`].

use std::sync::{Arc, Mutex};

use rerun::external::arrow;
use rerun::{
    AnnotationContext, AnyValues, AsComponents, BarChart, EncodedImage, GraphEdges, GraphNodes, Image, LineStrips3D,
    Points3D, RecordingStream, Rgba32, Scalars, SegmentationImage, TextDocument,
};
use vrm_core::plan::NodeStatus;
use vrm_core::preprocess::{resize_area, ProcessedFrameSet};
use vrm_core::roadmap::Roadmap;
use vrm_core::{BitMask, FrameSet, RgbImage};

use crate::blueprint::LayoutOptions;
use crate::color::{node_colors, ColorBy};
use crate::embed::{Embedding, EmbeddingMethod};
use crate::error::{log_err, RerunError};
use crate::paths;

/// Mask classes of the segmentation images under `cameras/` and `path/`.
pub mod mask_class {
    /// Not robot, not obstacle (transparent).
    pub const NONE: u16 = 0;
    /// The robot's foreground.
    pub const ROBOT: u16 = 1;
    /// An obstacle.
    pub const OBSTACLE: u16 = 2;
    /// The robot's outline (opaque, so the mask reads at a glance over any image).
    pub const ROBOT_EDGE: u16 = 3;
    /// An obstacle's outline.
    pub const OBSTACLE_EDGE: u16 = 4;
}

/// Node classes of `roadmap/nodes` (the annotation context at `roadmap` names and colours them).
pub mod node_class {
    /// A free node.
    pub const FREE: u16 = 1;
    /// A node in collision with the obstacles (black, as in the paper's figures).
    pub const COLLIDING: u16 = 2;
    /// The path's first node (the start's neighbour on the roadmap).
    pub const START: u16 = 3;
    /// The path's last node (the goal's neighbour).
    pub const GOAL: u16 = 4;
    /// A node on the path.
    pub const PATH: u16 = 5;
}

const NODE_COLORS: [(u16, &str, [u8; 3]); 5] = [
    (node_class::FREE, "free", [90, 140, 210]),
    (node_class::COLLIDING, "colliding", [0, 0, 0]),
    (node_class::START, "start", [30, 200, 60]),
    (node_class::GOAL, "goal", [230, 40, 40]),
    (node_class::PATH, "path", [255, 170, 0]),
];

fn node_color(class: u16) -> [u8; 3] {
    NODE_COLORS.iter().find(|c| c.0 == class).map_or([128, 128, 128], |c| c.2)
}

/// Limits that keep large roadmaps usable in the viewer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogOptions {
    /// Above this many undirected edges, only each node's nearest few k-NN edges are drawn
    /// (`max_edges / n` of them, at least one), and `roadmap/info` says so.
    pub max_edges: usize,
    /// Roadmaps with at most this many nodes are also logged as GraphNodes/GraphEdges.
    pub max_graph_nodes: usize,
    /// At most about this many frame sets (recording) or nodes (roadmap) get their images
    /// logged; the rest are sampled at an even stride.
    pub max_images: usize,
    /// How the roadmap is laid out in 3-D.
    pub embedding: EmbeddingMethod,
    /// What the nodes are coloured by.
    pub color_by: ColorBy,
    /// JPEG quality of the source images under `sources/`.
    pub source_jpeg_quality: u8,
}

impl Default for LogOptions {
    fn default() -> Self {
        Self {
            max_edges: 40_000,
            max_graph_nodes: 500,
            max_images: 300,
            embedding: EmbeddingMethod::default(),
            color_by: ColorBy::default(),
            source_jpeg_quality: 85,
        }
    }
}

/// What [`RoadmapLogger::log_roadmap`] drew.
#[derive(Clone, Debug, PartialEq)]
pub struct RoadmapLogged {
    /// Nodes drawn (all of them).
    pub nodes: usize,
    /// Undirected edges in the roadmap.
    pub edges: usize,
    /// Edges drawn.
    pub edges_shown: usize,
    /// True when the edges were thinned for display.
    pub thinned: bool,
    /// True when the graph was also logged as GraphNodes/GraphEdges.
    pub graph: bool,
    /// Consecutive frame sets of the recording that are graph neighbours: the steps of
    /// the recorded motion drawn on `roadmap/trajectory`.
    pub trajectory_steps: usize,
    /// The runs of such steps, one line strip each.
    pub trajectory_runs: usize,
    /// The layout's method (Isomap falls back to PCA on a graph without edges).
    pub embedding: EmbeddingMethod,
    /// The mean fraction of a node's graph neighbours among its nearest points in the layout.
    pub preservation: f64,
    /// What the nodes are coloured by, in words.
    pub colors: String,
}

#[derive(Default)]
struct State {
    /// Camera names and their entity-path parts, in roadmap view order.
    cameras: Vec<(String, String)>,
    embedding: Option<Embedding>,
    /// Per node: free / colliding.
    colliding: Vec<bool>,
    /// The last path.
    path: Vec<usize>,
    /// Obstacle masks, per view, for the path views.
    obstacles: Vec<BitMask>,
    /// Backgrounds at the working resolution, per view (for node images).
    backgrounds: Vec<Option<RgbImage>>,
    /// Located poses: embedding position and label.
    located: Vec<([f32; 3], String)>,
    /// Per node: its colour when free and not on the path.
    node_colors: Vec<[u8; 3]>,
    /// Live: nodes when the roadmap was last laid out anew, and when the node cloud was
    /// last logged.
    laid_out: usize,
    relogged: usize,
}

/// Live: the roadmap is laid out anew once it has this many times the nodes it had when it
/// was last laid out (so the layouts of a growing roadmap cost a constant factor of one).
pub const LIVE_RELAYOUT_GROWTH: f64 = 1.5;
/// Live: the node cloud (new nodes placed among their neighbours) is logged again once the
/// roadmap has this many times the nodes of the last cloud logged.
pub const LIVE_RELOG_GROWTH: f64 = 1.05;

/// What [`RoadmapLogger::log_inserted`] logged.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Inserted {
    /// The roadmap was laid out anew and logged whole.
    pub relaid: bool,
    /// New nodes placed among their neighbours.
    pub placed: usize,
    /// The node cloud was logged again.
    pub relogged: bool,
    /// The last new node's images were logged.
    pub images: bool,
}

/// Logs vrm's data to one Rerun recording. `&self` methods, safe to share between threads
/// (every method sets the timelines it logs on, on the calling thread).
pub struct RoadmapLogger {
    rec: RecordingStream,
    options: LogOptions,
    /// Live: what is static for a finished roadmap is logged on [`paths::WALL_TIME`] instead,
    /// so the viewer shows the roadmap as it grows.
    live: bool,
    state: Mutex<State>,
}

impl std::fmt::Debug for RoadmapLogger {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RoadmapLogger").field("options", &self.options).finish_non_exhaustive()
    }
}

/// A mask as a segmentation image: its pixels `class` (a translucent fill), the pixels on
/// its border (a 4-neighbour outside the mask or the image) the class's opaque outline.
fn mask_segmentation(mask: &BitMask, class: u16) -> SegmentationImage {
    let (w, h) = (mask.width(), mask.height());
    let mut data = vec![0u8; w as usize * h as usize];
    let edge = if class == mask_class::OBSTACLE { mask_class::OBSTACLE_EDGE } else { mask_class::ROBOT_EDGE };
    for y in 0..h {
        for (wi, &word) in mask.row(y).iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                let x = wi as u32 * 64 + bits.trailing_zeros();
                bits &= bits - 1;
                if x < w {
                    let border = x == 0
                        || y == 0
                        || x + 1 == w
                        || y + 1 == h
                        || !mask.get(x - 1, y)
                        || !mask.get(x + 1, y)
                        || !mask.get(x, y - 1)
                        || !mask.get(x, y + 1);
                    data[y as usize * w as usize + x as usize] = if border { edge as u8 } else { class as u8 };
                }
            }
        }
    }
    SegmentationImage::new(data, rerun::components::ImageFormat::segmentation([w, h], rerun::ChannelDatatype::U8))
        .with_opacity(1.0)
        .with_draw_order(if class == mask_class::OBSTACLE { 2.0 } else { 1.0 })
}

/// The mask classes' names and colours: fills translucent, outlines opaque.
fn mask_annotations() -> AnnotationContext {
    AnnotationContext::new([
        (mask_class::NONE, "none", Rgba32::from_unmultiplied_rgba(0, 0, 0, 0)),
        (mask_class::ROBOT, "robot", Rgba32::from_unmultiplied_rgba(0, 255, 120, 90)),
        (mask_class::OBSTACLE, "obstacle", Rgba32::from_unmultiplied_rgba(255, 40, 200, 110)),
        (mask_class::ROBOT_EDGE, "robot outline", Rgba32::from_rgb(0, 255, 120)),
        (mask_class::OBSTACLE_EDGE, "obstacle outline", Rgba32::from_rgb(255, 40, 200)),
    ])
}

/// An image as JPEG for `sources/` (camera images are several times the working size; JPEG is
/// what most cameras send anyway).
fn jpeg_image(image: &RgbImage, quality: u8) -> Option<EncodedImage> {
    let mut bytes = Vec::new();
    let mut encoder = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality.clamp(1, 100));
    encoder.encode(image.as_raw(), image.width(), image.height(), image::ExtendedColorType::Rgb8).ok()?;
    Some(EncodedImage::from_file_contents(bytes).with_media_type(rerun::MediaType::JPEG))
}

/// Now, in nanoseconds since the epoch (the live service's timeline).
fn wall_clock_ns() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i64)
}

fn rgb_image(image: &RgbImage) -> Image {
    Image::from_rgb24(image.as_raw().to_vec(), [image.width(), image.height()])
}

/// The node's foreground over the background (where the mask is off).
fn composite(foreground: &RgbImage, mask: &BitMask, background: Option<&RgbImage>) -> RgbImage {
    let Some(bg) = background.filter(|b| (b.width(), b.height()) == (foreground.width(), foreground.height())) else {
        return foreground.clone();
    };
    let mut out = bg.clone();
    let (w, h) = (mask.width(), mask.height());
    let src = foreground.as_raw();
    let dst = out.as_raw_mut();
    for y in 0..h {
        for x in 0..w {
            if mask.get(x, y) {
                let p = (y as usize * w as usize + x as usize) * 3;
                dst[p..p + 3].copy_from_slice(&src[p..p + 3]);
            }
        }
    }
    out
}

/// `count` indices out of `0..n` at an even stride (all of them when `n <= count`).
#[must_use]
pub fn sample_indices(n: usize, count: usize) -> Vec<usize> {
    if n <= count {
        return (0..n).collect();
    }
    if count == 0 {
        return Vec::new();
    }
    (0..count).map(|t| t * n / count).collect()
}

/// True when frame set `index` of a stream of `expected` (if known) should get its images,
/// so that about `max` frame sets do: every one up to `max`, then an even stride when the
/// length is known, else a stride that doubles each time another `max` have gone by.
#[must_use]
pub fn frame_sampled(index: u64, expected: Option<u64>, max: usize) -> bool {
    let max = max.max(1) as u64;
    match expected {
        Some(n) if n > max => index.is_multiple_of(n.div_ceil(max)),
        Some(_) => true,
        None if index < max => true,
        None => index.is_multiple_of((index / max + 1).next_power_of_two()),
    }
}

fn markdown_table(rows: &[(String, String)]) -> String {
    let mut s = String::from("| | |\n|---|---|\n");
    for (k, v) in rows {
        s.push_str(&format!("| {k} | {v} |\n"));
    }
    s
}

impl RoadmapLogger {
    /// A logger on `rec`.
    #[must_use]
    pub fn new(rec: RecordingStream, options: LogOptions) -> Self {
        Self { rec, options, live: false, state: Mutex::new(State::default()) }
    }

    /// A logger for a live roadmap: the roadmap, obstacles, statuses, paths and tables are
    /// logged on [`paths::WALL_TIME`] (now, at each call), not as static data.
    #[must_use]
    pub fn live(rec: RecordingStream, options: LogOptions) -> Self {
        Self { rec, options, live: true, state: Mutex::new(State::default()) }
    }

    /// True for a [`Self::live`] logger.
    #[must_use]
    pub fn is_live(&self) -> bool {
        self.live
    }

    /// Logs what a finished roadmap logs as static: static, or at the wall clock when live.
    fn put(&self, entity: &str, archetype: &impl AsComponents) -> Result<(), RerunError> {
        if self.live {
            self.rec.reset_time();
            self.rec.set_timestamp_nanos_since_epoch(paths::WALL_TIME, wall_clock_ns());
            let logged = self.rec.log(entity, archetype).map_err(log_err(entity));
            self.rec.reset_time();
            logged
        } else {
            self.rec.log_static(entity, archetype).map_err(log_err(entity))
        }
    }

    /// The recording stream.
    #[must_use]
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// The limits in use.
    #[must_use]
    pub fn options(&self) -> &LogOptions {
        &self.options
    }

    fn state(&self) -> std::sync::MutexGuard<'_, State> {
        // A panic in another logging thread leaves plain data behind: keep using it.
        self.state.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn camera_part_of(&self, camera: &str) -> Option<String> {
        self.state().cameras.iter().find(|(c, _)| c == camera).map(|(_, p)| p.clone())
    }

    /// Declares the cameras (in roadmap view order) and logs the static annotation contexts
    /// (mask classes under `cameras/` and `path/`, node classes under `roadmap/`). Call once,
    /// before the per-camera methods.
    pub fn log_cameras(&self, cameras: &[String]) -> Result<(), RerunError> {
        let parts = paths::camera_parts(cameras);
        self.state().cameras = cameras.iter().cloned().zip(parts).collect();
        let masks = mask_annotations();
        for parent in [paths::CAMERAS, paths::PATH] {
            self.rec.log_static(parent, &masks).map_err(log_err(parent))?;
        }
        let nodes =
            AnnotationContext::new(NODE_COLORS.map(|(id, label, [r, g, b])| (id, label, Rgba32::from_rgb(r, g, b))));
        self.rec.log_static(paths::ROADMAP, &nodes).map_err(log_err(paths::ROADMAP))
    }

    /// Sends the viewer layout for the declared cameras (see [`crate::blueprint`]).
    pub fn send_blueprint(&self, layout: LayoutOptions) -> Result<(), RerunError> {
        let parts: Vec<String> = self.state().cameras.iter().map(|(_, p)| p.clone()).collect();
        let bp = crate::blueprint::layout(&parts, LayoutOptions { live: self.live, ..layout });
        bp.send(&self.rec, rerun::blueprint::BlueprintActivation { make_active: true, make_default: true })
            .map_err(RerunError::Blueprint)
    }

    fn set_frame_time(&self, index: u64, time_ns: i64) {
        self.rec.reset_time();
        self.rec.set_time_sequence(paths::FRAME, index as i64);
        self.rec.set_timestamp_nanos_since_epoch(paths::TIME, time_ns);
        if self.live {
            self.rec.set_timestamp_nanos_since_epoch(paths::WALL_TIME, wall_clock_ns());
        }
    }

    /// Logs frame set `index` of a recording at its own time: per camera the image (the raw
    /// image resized to the working resolution when `raw` is given, else the foreground)
    /// and the foreground mask, and with `raw` the source image as recorded (JPEG, under
    /// `sources/`). Cameras not declared by [`Self::log_cameras`] are skipped.
    pub fn log_frame_set(
        &self,
        index: u64,
        raw: Option<&FrameSet>,
        processed: &ProcessedFrameSet,
    ) -> Result<(), RerunError> {
        self.set_frame_time(index, processed.time_ns);
        for view in &processed.views {
            let Some(part) = self.camera_part_of(&view.camera) else { continue };
            let (w, h) = (view.foreground.width(), view.foreground.height());
            let source = raw.and_then(|r| r.view(&view.camera));
            if let Some(v) = source {
                self.log_source(&part, &v.image)?;
            }
            let image = match source {
                Some(v) if (v.image.width(), v.image.height()) == (w, h) => v.image.clone(),
                Some(v) => resize_area(&v.image, w, h),
                None => view.foreground.clone(),
            };
            let e = paths::camera_image(&part);
            self.rec.log(e.as_str(), &rgb_image(&image)).map_err(log_err(&e))?;
            let e = paths::camera_foreground(&part);
            self.rec.log(e.as_str(), &mask_segmentation(&view.mask, mask_class::ROBOT)).map_err(log_err(&e))?;
        }
        self.rec.reset_time();
        Ok(())
    }

    /// Logs a camera's source image (JPEG) under `sources/<part>` at the current time; an image
    /// the encoder refuses is skipped.
    fn log_source(&self, part: &str, image: &RgbImage) -> Result<(), RerunError> {
        let Some(encoded) = jpeg_image(image, self.options.source_jpeg_quality) else { return Ok(()) };
        let e = paths::source_image(part);
        self.rec.log(e.as_str(), &encoded).map_err(log_err(&e))
    }

    /// Logs the obstacle masks (one per declared camera, in order) as static segmentation
    /// images over each camera's view and path view.
    pub fn log_obstacles(&self, masks: &[BitMask]) -> Result<(), RerunError> {
        let parts: Vec<String> = self.state().cameras.iter().map(|(_, p)| p.clone()).collect();
        if masks.len() != parts.len() {
            return Err(RerunError::Shape {
                what: "obstacle masks (one per camera)",
                expected: parts.len(),
                actual: masks.len(),
            });
        }
        for (part, mask) in parts.iter().zip(masks) {
            let seg = mask_segmentation(mask, mask_class::OBSTACLE);
            for e in [paths::camera_obstacle(part), paths::path_obstacle(part)] {
                self.put(e.as_str(), &seg)?;
            }
        }
        self.state().obstacles = masks.to_vec();
        Ok(())
    }

    /// Logs the roadmap: its 3-D embedding (all nodes free until [`Self::log_statuses`]),
    /// its edges (thinned above [`LogOptions::max_edges`]), the graph for small roadmaps,
    /// the scree plot and `roadmap/info`. Static (the roadmap is the same at every time).
    /// Declares the roadmap's cameras if [`Self::log_cameras`] was not called.
    pub fn log_roadmap(&self, roadmap: &Roadmap) -> Result<RoadmapLogged, RerunError> {
        if self.state().cameras.is_empty() {
            let names: Vec<String> = roadmap.params().cameras.iter().map(|c| c.name.clone()).collect();
            self.log_cameras(&names)?;
        }
        let n = roadmap.len();
        let embedding = Embedding::of_roadmap(roadmap, self.options.embedding);
        let colors = node_colors(roadmap, &self.options.color_by).map_err(RerunError::Choice)?;
        {
            let mut st = self.state();
            st.node_colors = colors.colors;
            st.colliding = vec![false; n];
            st.path.clear();
            st.located.clear();
            st.backgrounds = roadmap
                .params()
                .cameras
                .iter()
                .map(|c| {
                    roadmap.backgrounds().get(&c.name).map(|b| {
                        let img = b.image();
                        if (img.width(), img.height()) == (c.width, c.height) {
                            img.clone()
                        } else {
                            resize_area(img, c.width, c.height)
                        }
                    })
                })
                .collect();
        }
        let preservation = embedding.preservation(roadmap);
        let pos = &embedding.positions;

        // Edges: all, or each node's nearest m k-NN edges.
        let total_edges = roadmap.graph().edge_count();
        let thinned = total_edges > self.options.max_edges;
        let mut strips: Vec<[[f32; 3]; 2]> = Vec::with_capacity(total_edges.min(self.options.max_edges));
        if thinned {
            let m = (self.options.max_edges / n.max(1)).max(1);
            let mut seen = std::collections::HashSet::new();
            for i in 0..n {
                for &j in roadmap.graph().knn_ids(i).iter().filter(|&&j| (j as usize) < n).take(m) {
                    let key = (i.min(j as usize), i.max(j as usize));
                    if seen.insert(key) {
                        strips.push([pos[key.0], pos[key.1]]);
                    }
                }
            }
        } else {
            for (a, b, _) in roadmap.graph().edges() {
                if let (Some(&pa), Some(&pb)) = (pos.get(a as usize), pos.get(b as usize)) {
                    strips.push([pa, pb]);
                }
            }
        }
        let edges_shown = strips.len();
        self.put(
            paths::ROADMAP_EDGES,
            &LineStrips3D::new(strips)
                .with_colors([Rgba32::from_unmultiplied_rgba(150, 150, 150, 40)])
                .with_radii([rerun::Radius::new_ui_points(0.3)]),
        )?;

        // The recorded motion: nodes are in recording order, and consecutive frame sets that
        // are graph neighbours are one step of it (a video's frames are; independent poses'
        // rarely). Each run of such steps is one strip.
        let mut runs: Vec<Vec<[f32; 3]>> = Vec::new();
        let mut run: Vec<[f32; 3]> = Vec::new();
        let mut trajectory_steps = 0;
        for i in 0..n.saturating_sub(1) {
            let step = roadmap.graph().neighbors(i).binary_search(&((i + 1) as u32)).is_ok();
            if step {
                if run.is_empty() {
                    run.push(pos[i]);
                }
                run.push(pos[i + 1]);
                trajectory_steps += 1;
            } else if !run.is_empty() {
                runs.push(std::mem::take(&mut run));
            }
        }
        if !run.is_empty() {
            runs.push(run);
        }
        let trajectory_runs = runs.len();
        self.put(
            paths::ROADMAP_TRAJECTORY,
            &LineStrips3D::new(runs)
                .with_colors([Rgba32::from_rgb(60, 160, 220)])
                .with_radii([rerun::Radius::new_ui_points(1.5)]),
        )?;

        let graph = n <= self.options.max_graph_nodes;
        if graph {
            // The nodes (with their colours) follow in `log_nodes`.
            let e = paths::ROADMAP_GRAPH;
            let edges: Vec<(String, String)> =
                roadmap.graph().edges().map(|(a, b, _)| (a.to_string(), b.to_string())).collect();
            self.put(e, &GraphEdges::new(edges).with_undirected_edges())?;
        }

        // Scree.
        if let Some(dim) = roadmap.dimension() {
            let abscissa: Vec<f64> = (1..=dim.residual.len()).map(|d| d as f64).collect();
            self.put(
                paths::DIMENSION_SCREE,
                &BarChart::new(dim.residual.as_slice())
                    .with_abscissa(abscissa.as_slice())
                    .with_color(Rgba32::from_rgb(120, 120, 120)),
            )?;
            if let Some(&r) = dim.estimated_dof.checked_sub(1).and_then(|d| dim.residual.get(d)) {
                self.put(
                    paths::DIMENSION_ESTIMATED_DOF,
                    &BarChart::new([r].as_slice())
                        .with_abscissa([dim.estimated_dof as f64].as_slice())
                        .with_color(Rgba32::from_rgb(255, 140, 0)),
                )?;
            }
        }

        let components = roadmap.graph().connected_components().count;
        let mut rows = vec![
            ("nodes".to_owned(), n.to_string()),
            ("edges".to_owned(), total_edges.to_string()),
            (
                "edges shown".to_owned(),
                if thinned {
                    format!(
                        "**{edges_shown} of {total_edges} — thinned for display** (each node's {} nearest)",
                        (self.options.max_edges / n.max(1)).max(1)
                    )
                } else {
                    format!("{edges_shown} (all)")
                },
            ),
            ("connected components".to_owned(), components.to_string()),
            ("metric".to_owned(), format!("{}, k = {}", roadmap.params().metric, roadmap.params().k)),
            (
                "cameras".to_owned(),
                roadmap
                    .params()
                    .cameras
                    .iter()
                    .map(|c| format!("{} ({}×{})", c.name, c.width, c.height))
                    .collect::<Vec<_>>()
                    .join(", "),
            ),
            (
                "embedding".to_owned(),
                format!(
                    "{}: {}; {} {:.3e}, {:.3e}, {:.3e}",
                    embedding.method,
                    embedding.source,
                    if embedding.method == EmbeddingMethod::Isomap { "MDS eigenvalues" } else { "variances" },
                    embedding.variances[0],
                    embedding.variances[1],
                    embedding.variances[2]
                ),
            ),
            (
                "neighbourhoods kept".to_owned(),
                format!("{preservation:.3} (mean share of a node's graph neighbours among its nearest points in the view)"),
            ),
            ("node colours".to_owned(), colors.legend.clone()),
            (
                "node details".to_owned(),
                format!(
                    "click a node: its id, recording time and joints (selection panel); its images are on the `{}` timeline (sampled nodes)",
                    paths::NODE
                ),
            ),
        ];
        if let Some(dim) = roadmap.dimension() {
            rows.push(("estimated DOF".to_owned(), dim.estimated_dof.to_string()));
        }
        rows.push((
            "recorded trajectory".to_owned(),
            format!(
                "{trajectory_steps} of {} consecutive frame sets are neighbours, in {trajectory_runs} runs \
                 (drawn on {})",
                n.saturating_sub(1),
                paths::ROADMAP_TRAJECTORY
            ),
        ));
        rows.push((
            "graph view".to_owned(),
            if graph { "yes".to_owned() } else { format!("no (more than {} nodes)", self.options.max_graph_nodes) },
        ));
        let md = format!("# Roadmap\n\n{}", markdown_table(&rows));
        self.put(paths::ROADMAP_INFO, &TextDocument::from_markdown(md))?;

        let method = embedding.method;
        self.state().embedding = Some(embedding);
        self.log_nodes(graph)?;
        self.log_node_details(roadmap)?;
        Ok(RoadmapLogged {
            nodes: n,
            edges: total_edges,
            edges_shown,
            thinned,
            graph,
            trajectory_steps,
            trajectory_runs,
            embedding: method,
            preservation,
            colors: colors.legend,
        })
    }

    /// Per node of `roadmap/nodes`, the details the viewer lists for a selected node: `node` (its id),
    /// `time_s` (seconds since the first node), and per recorded joint `joint <name> (deg)`.
    pub(crate) fn log_node_details(&self, roadmap: &Roadmap) -> Result<(), RerunError> {
        use arrow::array::{ArrayRef, Float64Array, UInt32Array};
        let nodes = roadmap.nodes();
        let t0 = nodes.iter().map(|n| n.time_ns).min().unwrap_or(0);
        let ids: ArrayRef = Arc::new(UInt32Array::from_iter_values(0..nodes.len() as u32));
        let times: ArrayRef = Arc::new(Float64Array::from_iter_values(
            nodes.iter().map(|n| (n.time_ns.saturating_sub(t0)) as f64 * 1e-9),
        ));
        let mut details =
            AnyValues::default().with_component_from_data("node", ids).with_component_from_data("time_s", times);
        for (j, name) in roadmap.joint_names().iter().enumerate() {
            let values: ArrayRef = Arc::new(Float64Array::from_iter(
                nodes.iter().map(|n| n.joints.as_ref().and_then(|q| q.get(j)).map(|a| a.to_degrees())),
            ));
            // A joint name makes a non-empty identifier with the prefix.
            if let Ok(field) = rerun::ComponentIdentifier::try_new(format!("joint {name} (deg)")) {
                details = details.with_component_from_data(field, values);
            }
        }
        self.put(paths::ROADMAP_NODES, &details)
    }

    /// Per-node classes from the statuses and the last path.
    fn classes(st: &State) -> Vec<u16> {
        let mut c: Vec<u16> =
            st.colliding.iter().map(|&x| if x { node_class::COLLIDING } else { node_class::FREE }).collect();
        for &i in &st.path {
            if let Some(v) = c.get_mut(i) {
                *v = node_class::PATH;
            }
        }
        if let (Some(&first), Some(&last)) = (st.path.first(), st.path.last()) {
            if let Some(v) = c.get_mut(last) {
                *v = node_class::GOAL;
            }
            if let Some(v) = c.get_mut(first) {
                *v = node_class::START;
            }
        }
        c
    }

    /// (Re)logs `roadmap/nodes` (and the graph's node colours) from the current state.
    fn log_nodes(&self, graph: bool) -> Result<(), RerunError> {
        let st = self.state();
        let Some(emb) = &st.embedding else { return Ok(()) };
        let classes = Self::classes(&st);
        let radii: Vec<rerun::Radius> = classes
            .iter()
            .map(|&c| {
                rerun::Radius::new_ui_points(if c == node_class::FREE || c == node_class::COLLIDING {
                    2.0
                } else {
                    4.0
                })
            })
            .collect();
        // Free nodes in their own colour (joint or time); colliding, start, goal and path
        // nodes in their class's.
        let colors: Vec<Rgba32> = classes
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                let [r, g, b] = match st.node_colors.get(i) {
                    Some(&own) if c == node_class::FREE => own,
                    _ => node_color(c),
                };
                Rgba32::from_rgb(r, g, b)
            })
            .collect();
        self.put(
            paths::ROADMAP_NODES,
            &Points3D::new(emb.positions.iter().copied())
                .with_class_ids(classes.iter().copied())
                .with_colors(colors.iter().copied())
                .with_radii(radii),
        )?;
        if graph {
            let ids: Vec<String> = (0..classes.len()).map(|i| i.to_string()).collect();
            self.put(paths::ROADMAP_GRAPH, &GraphNodes::new(ids).with_colors(colors))?;
        }
        Ok(())
    }

    /// Nodes of the roadmap logged last (`None` before any).
    #[must_use]
    pub fn logged_nodes(&self) -> Option<usize> {
        self.state().embedding.as_ref().map(|e| e.positions.len())
    }

    /// Logs a located pose (visual IK) at the weighted mean of its neighbours' embedding
    /// positions, with `label`; every pose located so far stays in `roadmap/located`.
    pub fn log_located(&self, neighbors: &[(usize, f64)], label: &str) -> Result<(), RerunError> {
        let (positions, labels) = {
            let mut st = self.state();
            let Some(emb) = &st.embedding else {
                return Err(RerunError::Shape { what: "roadmap logged before a located pose", expected: 1, actual: 0 });
            };
            let mut p = [0.0f64; 3];
            let mut total = 0.0;
            for &(node, w) in neighbors {
                let Some(q) = emb.positions.get(node) else {
                    return Err(RerunError::PathNode { step: 0, node, nodes: emb.positions.len() });
                };
                for (a, &b) in p.iter_mut().zip(q) {
                    *a += w * f64::from(b);
                }
                total += w;
            }
            if total > 0.0 {
                let at = p.map(|a| (a / total) as f32);
                st.located.push((at, label.to_owned()));
            }
            (
                st.located.iter().map(|l| l.0).collect::<Vec<_>>(),
                st.located.iter().map(|l| l.1.clone()).collect::<Vec<_>>(),
            )
        };
        self.put(
            paths::ROADMAP_LOCATED,
            &Points3D::new(positions)
                .with_labels(labels)
                .with_colors([Rgba32::from_rgb(200, 0, 200)])
                .with_radii([rerun::Radius::new_ui_points(5.0)]),
        )
    }

    fn graph_logged(&self) -> bool {
        self.state().embedding.as_ref().is_some_and(|e| e.positions.len() <= self.options.max_graph_nodes)
    }

    /// Colours the nodes by their status against the obstacles (colliding nodes black).
    pub fn log_statuses(&self, statuses: &[NodeStatus]) -> Result<(), RerunError> {
        {
            let mut st = self.state();
            if statuses.len() != st.colliding.len() {
                return Err(RerunError::Shape {
                    what: "node statuses (one per roadmap node)",
                    expected: st.colliding.len(),
                    actual: statuses.len(),
                });
            }
            st.colliding = statuses.iter().map(|s| !s.is_free()).collect();
        }
        self.log_nodes(self.graph_logged())
    }

    /// Logs images of roadmap nodes: per camera, the node's foreground over the camera's
    /// background and its foreground mask, on `frame` and `node` = node index and `time` = the
    /// node's recording time, with the node marked on the embedding (`roadmap/node_cursor`).
    /// Pass [`sample_indices`]`(n, max_images)` for a large roadmap.
    pub fn log_node_images(&self, roadmap: &Roadmap, nodes: &[usize]) -> Result<(), RerunError> {
        let (parts, backgrounds) = {
            let st = self.state();
            (st.cameras.iter().map(|(_, p)| p.clone()).collect::<Vec<_>>(), st.backgrounds.clone())
        };
        if parts.len() != roadmap.views().len() {
            return Err(RerunError::Shape {
                what: "cameras (roadmap views)",
                expected: roadmap.views().len(),
                actual: parts.len(),
            });
        }
        for &i in nodes {
            let Some(node) = roadmap.nodes().get(i) else {
                return Err(RerunError::PathNode { step: i, node: i, nodes: roadmap.len() });
            };
            self.set_frame_time(i as u64, node.time_ns);
            self.rec.set_time_sequence(paths::NODE, i as i64);
            let at = self.state().embedding.as_ref().and_then(|e| e.positions.get(i).copied());
            if let Some(at) = at {
                let e = paths::ROADMAP_NODE_CURSOR;
                self.rec
                    .log(
                        e,
                        &Points3D::new([at])
                            .with_radii([rerun::Radius::new_ui_points(8.0)])
                            .with_colors([Rgba32::from_rgb(255, 255, 255)])
                            .with_labels([format!("node {i}")]),
                    )
                    .map_err(log_err(e))?;
            }
            for (v, (view, part)) in roadmap.views().iter().zip(&parts).enumerate() {
                let Some(mask) = view.mask(i) else { continue };
                let img = composite(&view.foreground(i), &mask, backgrounds.get(v).and_then(Option::as_ref));
                let e = paths::camera_image(part);
                self.rec.log(e.as_str(), &rgb_image(&img)).map_err(log_err(&e))?;
                let e = paths::camera_foreground(part);
                self.rec.log(e.as_str(), &mask_segmentation(&mask, mask_class::ROBOT)).map_err(log_err(&e))?;
            }
        }
        self.rec.reset_time();
        Ok(())
    }

    /// Live: logs frame sets just inserted into `roadmap` (nodes `first_node..first_node +
    /// count`; `frames` as received, for the source images). The first call, and any call
    /// once the roadmap has grown by half since it was last laid out, logs the whole roadmap
    /// anew ([`Self::log_roadmap`]); otherwise the new nodes are placed at the mean position of
    /// their neighbours already placed (`roadmap/inserted` shows them, the node cloud is logged
    /// again once it has grown by [`LIVE_RELOG_GROWTH`]). With `images`, the last new node's
    /// images, mask and source image are logged too. `live/nodes` gets the node count.
    pub fn log_inserted(
        &self,
        roadmap: &Roadmap,
        first_node: usize,
        count: usize,
        frames: &[FrameSet],
        images: bool,
    ) -> Result<Inserted, RerunError> {
        let n = roadmap.len();
        let (laid_out, placed) = {
            let st = self.state();
            (st.laid_out, st.embedding.as_ref().map_or(0, |e| e.positions.len()))
        };
        let relayout = laid_out == 0 || n as f64 >= laid_out as f64 * LIVE_RELAYOUT_GROWTH || placed != first_node;
        let mut inserted = Inserted { relaid: relayout, ..Inserted::default() };
        if relayout {
            self.log_roadmap(roadmap)?;
            let mut st = self.state();
            st.laid_out = n;
            st.relogged = n;
        } else {
            let colors = node_colors(roadmap, &self.options.color_by).map_err(RerunError::Choice)?;
            let (new, relog) = {
                let mut st = self.state();
                let Some(emb) = st.embedding.as_mut() else {
                    return Err(RerunError::Shape { what: "roadmap logged before insertion", expected: 1, actual: 0 });
                };
                let mut new = Vec::with_capacity(count);
                for i in first_node..(first_node + count).min(n) {
                    let mut sum = [0.0f64; 3];
                    let mut m = 0usize;
                    for &j in roadmap.graph().neighbors(i) {
                        if let Some(q) = emb.positions.get(j as usize) {
                            for (a, &b) in sum.iter_mut().zip(q) {
                                *a += f64::from(b);
                            }
                            m += 1;
                        }
                    }
                    let at = if m > 0 {
                        sum.map(|a| (a / m as f64) as f32)
                    } else {
                        emb.positions.last().copied().unwrap_or([0.0; 3])
                    };
                    emb.positions.push(at);
                    new.push(at);
                }
                st.node_colors = colors.colors;
                st.colliding.resize(n, false);
                let relog = n as f64 >= st.relogged as f64 * LIVE_RELOG_GROWTH;
                if relog {
                    st.relogged = n;
                }
                (new, relog)
            };
            inserted.placed = new.len();
            self.put(
                paths::ROADMAP_INSERTED,
                &Points3D::new(new)
                    .with_colors([Rgba32::from_rgb(255, 255, 255)])
                    .with_radii([rerun::Radius::new_ui_points(5.0)]),
            )?;
            if relog {
                self.log_nodes(self.graph_logged())?;
                self.log_node_details(roadmap)?;
                inserted.relogged = true;
            }
        }
        self.put(paths::LIVE_NODES, &Scalars::single(n as f64))?;
        if images && count > 0 && n > 0 {
            let last = (first_node + count).min(n) - 1;
            self.log_node_images(roadmap, &[last])?;
            if let (Some(fs), Some(node)) = (frames.last(), roadmap.nodes().get(last)) {
                self.set_frame_time(last as u64, node.time_ns);
                let parts: Vec<(String, String)> = self.state().cameras.clone();
                for (camera, part) in &parts {
                    if let Some(view) = fs.view(camera) {
                        self.log_source(part, &view.image)?;
                    }
                }
                self.rec.reset_time();
            }
            inserted.images = true;
        }
        Ok(inserted)
    }

    /// Logs one value of a time series under `live/` at the wall clock.
    pub fn log_scalar(&self, entity: &str, value: f64) -> Result<(), RerunError> {
        self.put(entity, &Scalars::single(value))
    }

    /// Logs a path of roadmap nodes: the polyline on the embedding (`roadmap/path`, static),
    /// the start / goal / path classes on `roadmap/nodes`, and on the `path_step` timeline
    /// the cursor on the embedding and each camera's image of the node at that step
    /// (`path/<camera>/image`, and `cameras/<camera>/image` + `foreground`, so the camera
    /// views show the path with its masks). An empty path clears the polyline.
    pub fn log_path(&self, roadmap: &Roadmap, path: &[usize]) -> Result<(), RerunError> {
        if let Some((step, &node)) = path.iter().enumerate().find(|(_, &v)| v >= roadmap.len()) {
            return Err(RerunError::PathNode { step, node, nodes: roadmap.len() });
        }
        let (positions, parts, backgrounds) = {
            let mut st = self.state();
            st.path = path.to_vec();
            let Some(emb) = &st.embedding else {
                return Err(RerunError::Shape { what: "roadmap logged before its path", expected: 1, actual: 0 });
            };
            let positions: Vec<[f32; 3]> = path.iter().filter_map(|&i| emb.positions.get(i).copied()).collect();
            if positions.len() != path.len() {
                return Err(RerunError::Shape {
                    what: "roadmap logged last (its nodes) for this path",
                    expected: roadmap.len(),
                    actual: emb.positions.len(),
                });
            }
            (positions, st.cameras.iter().map(|(_, p)| p.clone()).collect::<Vec<_>>(), st.backgrounds.clone())
        };
        self.put(
            paths::ROADMAP_PATH,
            &LineStrips3D::new([positions.clone()])
                .with_colors([Rgba32::from_rgb(255, 170, 0)])
                .with_radii([rerun::Radius::new_ui_points(4.0)]),
        )?;
        if self.live {
            // The cloud now holds nodes placed since the last layout: their details too.
            self.log_node_details(roadmap)?;
        }
        let wall = self.live.then(wall_clock_ns);
        self.log_nodes(self.graph_logged())?;
        for (step, &node) in path.iter().enumerate() {
            self.rec.reset_time();
            self.rec.set_time_sequence(paths::PATH_STEP, step as i64);
            if let Some(t) = wall {
                self.rec.set_timestamp_nanos_since_epoch(paths::WALL_TIME, t);
            }
            let e = paths::ROADMAP_PATH_CURSOR;
            self.rec
                .log(
                    e,
                    &Points3D::new([positions[step]])
                        .with_radii([rerun::Radius::new_ui_points(7.0)])
                        .with_class_ids([node_class::PATH]),
                )
                .map_err(log_err(e))?;
            for (v, (view, part)) in roadmap.views().iter().zip(&parts).enumerate() {
                let Some(mask) = view.mask(node) else { continue };
                let img = composite(&view.foreground(node), &mask, backgrounds.get(v).and_then(Option::as_ref));
                let e = paths::path_image(part);
                self.rec.log(e.as_str(), &rgb_image(&img)).map_err(log_err(&e))?;
                // The camera views too, with the masks over the image, on this timeline.
                let e = paths::camera_image(part);
                self.rec.log(e.as_str(), &rgb_image(&img)).map_err(log_err(&e))?;
                let e = paths::camera_foreground(part);
                self.rec.log(e.as_str(), &mask_segmentation(&mask, mask_class::ROBOT)).map_err(log_err(&e))?;
            }
        }
        self.rec.reset_time();
        Ok(())
    }

    /// Logs a markdown document (e.g. build or plan statistics) at `entity`, static (live: at
    /// the wall clock).
    pub fn log_markdown(&self, entity: &str, markdown: &str) -> Result<(), RerunError> {
        self.put(entity, &TextDocument::from_markdown(markdown))
    }

    /// Logs `title` and a two-column table of `rows` as markdown at `entity`, static.
    pub fn log_table(&self, entity: &str, title: &str, rows: &[(String, String)]) -> Result<(), RerunError> {
        self.log_markdown(entity, &format!("# {title}\n\n{}", markdown_table(rows)))
    }

    /// Flushes everything to the sink and completes file outputs (an `.rrd` file gets its
    /// footer now; streaming sinks stay open until the stream is dropped). Log nothing after.
    pub fn finish(&self) -> Result<(), RerunError> {
        let flushed = self.rec.flush_blocking().map_err(RerunError::Flush);
        self.rec.finalize_deferred_sinks();
        flushed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_is_bounded_and_even() {
        assert_eq!(sample_indices(5, 10), vec![0, 1, 2, 3, 4]);
        assert_eq!(sample_indices(10, 4), vec![0, 2, 5, 7]);
        let known = (0..20_000u64).filter(|&i| frame_sampled(i, Some(20_000), 300)).count();
        assert_eq!(known, 299); // stride ceil(20000/300) = 67: 0, 67, ..., 19966
        let unknown = (0..20_000u64).filter(|&i| frame_sampled(i, None, 300)).count();
        assert!(unknown < 300 * 6, "{unknown}");
        assert!((0..300).all(|i| frame_sampled(i, None, 300)));
    }

    #[test]
    fn classes_mark_path_ends() {
        let st = State { colliding: vec![false, true, false, false], path: vec![0, 2, 3], ..State::default() };
        assert_eq!(
            RoadmapLogger::classes(&st),
            vec![node_class::START, node_class::COLLIDING, node_class::PATH, node_class::GOAL]
        );
    }
}
