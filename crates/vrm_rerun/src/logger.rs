//! [`RoadmapLogger`]: logging vrm_core's types (frame sets, masks, roadmaps, node statuses,
//! paths) to a Rerun [`RecordingStream`] under the entity paths of [`crate::paths`].

use std::sync::Mutex;

use rerun::{
    AnnotationContext, BarChart, GraphEdges, GraphNodes, Image, LineStrips3D, Points3D, RecordingStream, Rgba32,
    SegmentationImage, TextDocument,
};
use vrm_core::plan::NodeStatus;
use vrm_core::preprocess::{resize_area, ProcessedFrameSet};
use vrm_core::roadmap::Roadmap;
use vrm_core::{BitMask, FrameSet, RgbImage};

use crate::embed::Embedding;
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
}

impl Default for LogOptions {
    fn default() -> Self {
        Self { max_edges: 40_000, max_graph_nodes: 500, max_images: 300 }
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
}

/// Logs vrm's data to one Rerun recording. `&self` methods, safe to share between threads
/// (every method sets the timelines it logs on, on the calling thread).
pub struct RoadmapLogger {
    rec: RecordingStream,
    options: LogOptions,
    state: Mutex<State>,
}

impl std::fmt::Debug for RoadmapLogger {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RoadmapLogger").field("options", &self.options).finish_non_exhaustive()
    }
}

fn mask_segmentation(mask: &BitMask, class: u16) -> SegmentationImage {
    let (w, h) = (mask.width(), mask.height());
    let mut data = vec![0u8; w as usize * h as usize];
    let class = class as u8;
    for y in 0..h {
        for (wi, &word) in mask.row(y).iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                let x = wi as u32 * 64 + bits.trailing_zeros();
                bits &= bits - 1;
                if x < w {
                    data[y as usize * w as usize + x as usize] = class;
                }
            }
        }
    }
    SegmentationImage::new(data, rerun::components::ImageFormat::segmentation([w, h], rerun::ChannelDatatype::U8))
        .with_opacity(0.5)
        .with_draw_order(if class == mask_class::OBSTACLE as u8 { 2.0 } else { 1.0 })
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
        Self { rec, options, state: Mutex::new(State::default()) }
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
        let masks = AnnotationContext::new([
            (mask_class::NONE, "none", Rgba32::from_unmultiplied_rgba(0, 0, 0, 0)),
            (mask_class::ROBOT, "robot", Rgba32::from_rgb(0, 220, 90)),
            (mask_class::OBSTACLE, "obstacle", Rgba32::from_rgb(240, 30, 30)),
        ]);
        for parent in [paths::CAMERAS, paths::PATH] {
            self.rec.log_static(parent, &masks).map_err(log_err(parent))?;
        }
        let nodes =
            AnnotationContext::new(NODE_COLORS.map(|(id, label, [r, g, b])| (id, label, Rgba32::from_rgb(r, g, b))));
        self.rec.log_static(paths::ROADMAP, &nodes).map_err(log_err(paths::ROADMAP))
    }

    /// Sends the viewer layout for the declared cameras (see [`crate::blueprint`]).
    pub fn send_blueprint(&self, with_path: bool) -> Result<(), RerunError> {
        let parts: Vec<String> = self.state().cameras.iter().map(|(_, p)| p.clone()).collect();
        let bp = crate::blueprint::layout(&parts, with_path);
        bp.send(&self.rec, rerun::blueprint::BlueprintActivation { make_active: true, make_default: true })
            .map_err(RerunError::Blueprint)
    }

    fn set_frame_time(&self, index: u64, time_ns: i64) {
        self.rec.reset_time();
        self.rec.set_time_sequence(paths::FRAME, index as i64);
        self.rec.set_timestamp_nanos_since_epoch(paths::TIME, time_ns);
    }

    /// Logs frame set `index` of a recording at its own time: per camera the image (the raw
    /// image resized to the working resolution when `raw` is given, else the foreground)
    /// and the foreground mask. Cameras not declared by [`Self::log_cameras`] are skipped.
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
            let image = match raw.and_then(|r| r.view(&view.camera)) {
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
                self.rec.log_static(e.as_str(), &seg).map_err(log_err(&e))?;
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
        let embedding = Embedding::of_roadmap(roadmap);
        {
            let mut st = self.state();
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
        let e = paths::ROADMAP_EDGES;
        self.rec
            .log_static(
                e,
                &LineStrips3D::new(strips)
                    .with_colors([Rgba32::from_unmultiplied_rgba(150, 150, 150, 40)])
                    .with_radii([rerun::Radius::new_ui_points(0.3)]),
            )
            .map_err(log_err(e))?;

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
        let e = paths::ROADMAP_TRAJECTORY;
        self.rec
            .log_static(
                e,
                &LineStrips3D::new(runs)
                    .with_colors([Rgba32::from_rgb(60, 160, 220)])
                    .with_radii([rerun::Radius::new_ui_points(1.5)]),
            )
            .map_err(log_err(e))?;

        let graph = n <= self.options.max_graph_nodes;
        if graph {
            // The nodes (with their colours) follow in `log_nodes`.
            let e = paths::ROADMAP_GRAPH;
            let edges: Vec<(String, String)> =
                roadmap.graph().edges().map(|(a, b, _)| (a.to_string(), b.to_string())).collect();
            self.rec.log_static(e, &GraphEdges::new(edges).with_undirected_edges()).map_err(log_err(e))?;
        }

        // Scree.
        if let Some(dim) = roadmap.dimension() {
            let e = paths::DIMENSION_SCREE;
            let abscissa: Vec<f64> = (1..=dim.residual.len()).map(|d| d as f64).collect();
            self.rec
                .log_static(
                    e,
                    &BarChart::new(dim.residual.as_slice())
                        .with_abscissa(abscissa.as_slice())
                        .with_color(Rgba32::from_rgb(120, 120, 120)),
                )
                .map_err(log_err(e))?;
            if let Some(&r) = dim.estimated_dof.checked_sub(1).and_then(|d| dim.residual.get(d)) {
                let e = paths::DIMENSION_ESTIMATED_DOF;
                self.rec
                    .log_static(
                        e,
                        &BarChart::new([r].as_slice())
                            .with_abscissa([dim.estimated_dof as f64].as_slice())
                            .with_color(Rgba32::from_rgb(255, 140, 0)),
                    )
                    .map_err(log_err(e))?;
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
            ("metric".to_owned(), format!("{:?}, k = {}", roadmap.params().metric, roadmap.params().k)),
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
                    "first 3 principal components of the {}; variances {:.3e}, {:.3e}, {:.3e}",
                    embedding.source, embedding.variances[0], embedding.variances[1], embedding.variances[2]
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
        let e = paths::ROADMAP_INFO;
        self.rec.log_static(e, &TextDocument::from_markdown(md)).map_err(log_err(e))?;

        self.state().embedding = Some(embedding);
        self.log_nodes(graph)?;
        Ok(RoadmapLogged {
            nodes: n,
            edges: total_edges,
            edges_shown,
            thinned,
            graph,
            trajectory_steps,
            trajectory_runs,
        })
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
        let e = paths::ROADMAP_NODES;
        self.rec
            .log_static(
                e,
                &Points3D::new(emb.positions.iter().copied()).with_class_ids(classes.iter().copied()).with_radii(radii),
            )
            .map_err(log_err(e))?;
        if graph {
            let e = paths::ROADMAP_GRAPH;
            let ids: Vec<String> = (0..classes.len()).map(|i| i.to_string()).collect();
            let colors: Vec<Rgba32> = classes
                .iter()
                .map(|&c| {
                    let [r, g, b] = node_color(c);
                    Rgba32::from_rgb(r, g, b)
                })
                .collect();
            self.rec.log_static(e, &GraphNodes::new(ids).with_colors(colors)).map_err(log_err(e))?;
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
        let e = paths::ROADMAP_LOCATED;
        self.rec
            .log_static(
                e,
                &Points3D::new(positions)
                    .with_labels(labels)
                    .with_colors([Rgba32::from_rgb(200, 0, 200)])
                    .with_radii([rerun::Radius::new_ui_points(5.0)]),
            )
            .map_err(log_err(e))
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
    /// background and its foreground mask, on `frame` = node index and `time` = the node's
    /// recording time. Pass [`sample_indices`]`(n, max_images)` for a large roadmap.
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
        let e = paths::ROADMAP_PATH;
        self.rec
            .log_static(
                e,
                &LineStrips3D::new([positions.clone()])
                    .with_colors([Rgba32::from_rgb(255, 170, 0)])
                    .with_radii([rerun::Radius::new_ui_points(4.0)]),
            )
            .map_err(log_err(e))?;
        self.log_nodes(self.graph_logged())?;
        for (step, &node) in path.iter().enumerate() {
            self.rec.reset_time();
            self.rec.set_time_sequence(paths::PATH_STEP, step as i64);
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

    /// Logs a markdown document (e.g. build or plan statistics) at `entity`, static.
    pub fn log_markdown(&self, entity: &str, markdown: &str) -> Result<(), RerunError> {
        self.rec.log_static(entity, &TextDocument::from_markdown(markdown)).map_err(log_err(entity))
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
