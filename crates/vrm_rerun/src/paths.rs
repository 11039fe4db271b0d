//! Every entity path and timeline this crate logs to (the table is in the [crate docs](crate)).

/// Sequence timeline: the frame-set index in the recording (for roadmap nodes: the node index,
/// nodes being in recording order).
pub const FRAME: &str = "frame";
/// Timestamp timeline: the recording's own time of the frame set (nanoseconds since the epoch).
pub const TIME: &str = "time";
/// Sequence timeline: the step along a planned path.
pub const PATH_STEP: &str = "path_step";
/// Sequence timeline: the roadmap node whose images are shown (sampled nodes; a node's id is
/// in its details on [`ROADMAP_NODES`]).
pub const NODE: &str = "node";
/// Timestamp timeline of the live service: the wall-clock time of each event.
pub const WALL_TIME: &str = "wall_time";

/// Parent of every camera's entities; carries the mask classes' annotation context.
pub const CAMERAS: &str = "cameras";
/// Parent of the roadmap's entities; carries the node classes' annotation context.
pub const ROADMAP: &str = "roadmap";
/// Points3D: every node at its embedding position, class = free / colliding / start / goal / path.
pub const ROADMAP_NODES: &str = "roadmap/nodes";
/// LineStrips3D: the graph's edges (thinned on large roadmaps, see [`ROADMAP_INFO`]).
pub const ROADMAP_EDGES: &str = "roadmap/edges";
/// LineStrips3D: the recorded motion through the embedding, consecutive frame sets joined
/// where they are graph neighbours (one strip a run of them).
pub const ROADMAP_TRAJECTORY: &str = "roadmap/trajectory";
/// LineStrips3D: the planned path through the embedding.
pub const ROADMAP_PATH: &str = "roadmap/path";
/// Points3D on [`PATH_STEP`]: the node at the current path step.
pub const ROADMAP_PATH_CURSOR: &str = "roadmap/path_cursor";
/// Points3D on [`NODE`]: the node whose images the camera views show.
pub const ROADMAP_NODE_CURSOR: &str = "roadmap/node_cursor";
/// Points3D on [`WALL_TIME`] (live service): the nodes of the last inserted batch, at the
/// mean position of their neighbours.
pub const ROADMAP_INSERTED: &str = "roadmap/inserted";
/// Points3D: poses located by visual IK, at the weighted mean of their neighbours.
pub const ROADMAP_LOCATED: &str = "roadmap/located";
/// GraphNodes + GraphEdges: the graph itself, for small roadmaps only.
pub const ROADMAP_GRAPH: &str = "roadmap/graph";
/// TextDocument (markdown): sizes, metric, embedding, and whether edges were thinned.
pub const ROADMAP_INFO: &str = "roadmap/info";
/// Parent of the scree plot.
pub const DIMENSION: &str = "dimension";
/// BarChart: residual variance of local PCA for d = 1, 2, ...
pub const DIMENSION_SCREE: &str = "dimension/scree";
/// BarChart: one bar, the residual at the estimated number of degrees of freedom.
pub const DIMENSION_ESTIMATED_DOF: &str = "dimension/estimated_dof";
/// TextDocument (markdown): build statistics.
pub const STATS_BUILD: &str = "stats/build";
/// TextDocument (markdown): plan statistics (status, cost, path, timings).
pub const STATS_PLAN: &str = "stats/plan";
/// TextDocument (markdown): located poses (visual IK).
pub const STATS_IK: &str = "stats/ik";
/// Parent of the path's per-camera image sequences.
pub const PATH: &str = "path";
/// Parent of the cameras' source images (EncodedImage, JPEG, at the recorded resolution).
pub const SOURCES: &str = "sources";
/// Parent of the live service's time series (Scalars on [`WALL_TIME`]).
pub const LIVE: &str = "live";
/// Scalars: roadmap nodes.
pub const LIVE_NODES: &str = "live/nodes";
/// Scalars: frame sets inserted per second (over windows of at least a second).
pub const LIVE_INSERT_RATE: &str = "live/inserted_per_s";
/// Scalars: nodes colliding with the current obstacles.
pub const LIVE_COLLIDING: &str = "live/colliding";
/// Scalars: plan round trip inside the service, ms.
pub const LIVE_PLAN_MS: &str = "live/plan_ms";
/// TextDocument (markdown): the live service's counters.
pub const STATS_LIVE: &str = "stats/live";

/// A camera name as one entity-path part: characters other than ASCII letters, digits,
/// `-` and `_` become `_` (`cam/left` → `cam_left`).
#[must_use]
pub fn camera_part(camera: &str) -> String {
    let s: String =
        camera.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect();
    if s.is_empty() {
        "camera".to_owned()
    } else {
        s
    }
}

/// Entity-path parts for `cameras`, unique even when two names map to the same part
/// (the later ones get `_2`, `_3`, ...).
#[must_use]
pub fn camera_parts(cameras: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::with_capacity(cameras.len());
    for c in cameras {
        let base = camera_part(c);
        let mut part = base.clone();
        let mut n = 2;
        while out.contains(&part) {
            part = format!("{base}_{n}");
            n += 1;
        }
        out.push(part);
    }
    out
}

/// `sources/<camera>`: the camera's source image as recorded (full resolution, JPEG).
#[must_use]
pub fn source_image(part: &str) -> String {
    format!("{SOURCES}/{part}")
}

/// `cameras/<camera>`: the origin of a camera's 2-D view.
#[must_use]
pub fn camera(part: &str) -> String {
    format!("{CAMERAS}/{part}")
}

/// `cameras/<camera>/image`: the camera image at the working resolution (a roadmap node's
/// image is its foreground over the camera's background).
#[must_use]
pub fn camera_image(part: &str) -> String {
    format!("{CAMERAS}/{part}/image")
}

/// `cameras/<camera>/foreground`: SegmentationImage, class 1 = robot.
#[must_use]
pub fn camera_foreground(part: &str) -> String {
    format!("{CAMERAS}/{part}/foreground")
}

/// `cameras/<camera>/obstacle`: SegmentationImage, class 2 = obstacle (static).
#[must_use]
pub fn camera_obstacle(part: &str) -> String {
    format!("{CAMERAS}/{part}/obstacle")
}

/// `path/<camera>`: the origin of a camera's path view.
#[must_use]
pub fn path_camera(part: &str) -> String {
    format!("{PATH}/{part}")
}

/// `path/<camera>/image`: the path's images on [`PATH_STEP`].
#[must_use]
pub fn path_image(part: &str) -> String {
    format!("{PATH}/{part}/image")
}

/// `path/<camera>/obstacle`: the obstacle mask over the path's images (static).
#[must_use]
pub fn path_obstacle(part: &str) -> String {
    format!("{PATH}/{part}/obstacle")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_parts_are_clean_and_unique() {
        let names = ["cam/left".to_owned(), "cam_left".to_owned(), "front".to_owned(), String::new()];
        assert_eq!(camera_parts(&names), ["cam_left", "cam_left_2", "front", "camera"]);
    }
}
