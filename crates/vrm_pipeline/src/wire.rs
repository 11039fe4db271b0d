//! The wire types: plan requests and responses and IK results, as `vrm plan --json`,
//! `vrm ik --json` and the live service (zenoh) exchange them. The JSON of
//! [`PlanResponse`] and [`IkResult`] is docs/wire.md (more fields may be added; these
//! keep their names and meaning); a golden test pins each.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use vrm_core::ik::JointsSource;
use vrm_core::plan::PlanStatus;
use vrm_core::{FrameSet, View};

use crate::error::PipelineError;

/// Joint names and positions (radians).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Joints {
    /// Names, as in the recording's joint states.
    pub names: Vec<String>,
    /// Positions, radians.
    pub positions: Vec<f64>,
}

/// One roadmap node of a path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathNode {
    /// The node.
    pub node: usize,
    /// The time of its frame set in the recording, nanoseconds.
    pub time_ns: i64,
    /// Its recorded joints; `null` when the recording had no joint states.
    pub joints: Option<Joints>,
}

/// The answer to a plan request (docs/wire.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanResponse {
    /// `found`, `no_path`, `start_in_collision`, `goal_in_collision`,
    /// `start_not_attached`, `goal_not_attached` or `timeout`.
    pub status: PlanStatus,
    /// The local planner that checked the edges.
    pub local_planner: String,
    /// ITP's stroke radius, pixels.
    pub sweep_radius_px: f32,
    /// Sum of the edge weights along the path (0 without a path).
    pub cost: f64,
    /// Roadmap nodes from the start's neighbour to the goal's.
    pub path: Vec<PathNode>,
    /// Roadmap nodes that collide with the current obstacles.
    pub colliding_nodes: usize,
    /// Roadmap edges the local planner checked.
    pub edges_validated: usize,
    /// Of those, the ones it rejected.
    pub edges_rejected: usize,
    /// Time per stage, milliseconds (`featurise`, `attach`, `search`, `validate`, ...).
    pub timings_ms: BTreeMap<String, f64>,
    /// The request's id, echoed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
    /// Which obstacle state answered (it counts obstacle updates, from 0).
    #[serde(default)]
    pub obstacles_version: u64,
    /// The roadmap's node count when it answered (a learning service grows it): with
    /// `obstacles_version`, the state the answer is the answer of.
    #[serde(default)]
    pub nodes: usize,
    /// Nodes the search settled over its rounds (a node settled again after a repair
    /// counts again).
    #[serde(default)]
    pub nodes_settled: usize,
    /// Whether the search was A* towards the goal on the roadmap's landmark distances
    /// (a warmed service), else a plain Dijkstra: the same path cost either way.
    #[serde(default)]
    pub search_guided: bool,
}

/// A neighbour of a located pose and its interpolation weight.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Neighbor {
    /// The roadmap node.
    pub node: usize,
    /// Its weight on the local chart (the weights sum to 1).
    pub weight: f64,
}

/// Visual inverse kinematics of one query frame set (docs/wire.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IkResult {
    /// The query's index in its recording.
    pub query: usize,
    /// The query frame set's time, nanoseconds.
    pub time_ns: i64,
    /// Its nearest nodes and their weights.
    pub neighbors: Vec<Neighbor>,
    /// The estimated joints; `null` when the roadmap has no joints.
    pub joints: Option<Joints>,
    /// When the query carries its true joints: the largest joint error, degrees.
    pub max_error_deg: Option<f64>,
    /// How the joints were estimated: `chart` (the local chart of the images in the
    /// joints) or `neighbors` (the nearest nodes' weighted mean); absent without joints.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints_from: Option<JointsSource>,
}

/// The pixel format of a [`WireImage`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImageEncoding {
    /// Packed RGB, 3 bytes a pixel, rows without padding (`width` and `height` given).
    Rgb8,
    /// A PNG file.
    Png,
    /// A JPEG file.
    Jpeg,
}

/// One camera's image in a request: base64 in JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WireImage {
    /// The camera, as the roadmap names it (e.g. `front`).
    pub camera: String,
    /// Its stamp, nanoseconds.
    #[serde(default)]
    pub stamp_ns: i64,
    /// The pixel format.
    pub encoding: ImageEncoding,
    /// Width in pixels (`rgb8`; ignored for files, which carry their own).
    #[serde(default)]
    pub width: u32,
    /// Height in pixels (`rgb8`).
    #[serde(default)]
    pub height: u32,
    /// The bytes.
    #[serde(with = "base64_bytes")]
    pub data: Vec<u8>,
}

impl WireImage {
    /// A packed RGB image.
    #[must_use]
    pub fn rgb8(camera: impl Into<String>, stamp_ns: i64, image: &vrm_core::RgbImage) -> Self {
        Self {
            camera: camera.into(),
            stamp_ns,
            encoding: ImageEncoding::Rgb8,
            width: image.width(),
            height: image.height(),
            data: image.as_raw().to_vec(),
        }
    }

    /// Decodes the pixels.
    pub fn decode(&self) -> Result<vrm_core::RgbImage, PipelineError> {
        let err = |source| PipelineError::WireImage { camera: self.camera.clone(), source };
        match self.encoding {
            ImageEncoding::Rgb8 => {
                // Step 0: rows are packed (`raw_to_rgb` computes their length without overflow).
                vrm_mcap::decode::raw_to_rgb(self.width, self.height, "rgb8", 0, false, &self.data).map_err(err)
            }
            ImageEncoding::Png => vrm_mcap::decode::decode_compressed("png", &self.data).map_err(err),
            ImageEncoding::Jpeg => vrm_mcap::decode::decode_compressed("jpeg", &self.data).map_err(err),
        }
    }
}

/// A start or goal on the wire.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PoseSpec {
    /// A roadmap node.
    Node {
        /// The node.
        node: usize,
    },
    /// Images of the pose, one per roadmap camera.
    Images {
        /// The images.
        images: Vec<WireImage>,
    },
    /// Joint positions (radians, in the roadmap's joint order): the pose is the roadmap
    /// node nearest in joint space (a colliding one gives `start_in_collision` /
    /// `goal_in_collision`).
    Joints {
        /// The positions.
        positions: Vec<f64>,
    },
}

/// A plan request on the wire.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanRequest {
    /// Where the path starts.
    pub start: PoseSpec,
    /// Where it ends.
    pub goal: PoseSpec,
    /// The local planner (`none`, `lts`, `itp`, `jnst`, `vitp`, `jseg`, or `auto`: the
    /// safest the roadmap supports); the service's default when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub local_planner: Option<String>,
    /// A deadline, milliseconds from receipt; past it the status is `timeout`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timeout_ms: Option<f64>,
    /// An id echoed in the response.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
}

/// A start or goal in memory.
#[derive(Clone, Debug, PartialEq)]
pub enum Pose {
    /// A frame set of the pose (one image per roadmap camera).
    Images(FrameSet),
    /// A roadmap node.
    Node(usize),
    /// Joint positions: the roadmap node nearest in joint space.
    Joints(Vec<f64>),
}

/// A plan request in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanQuery {
    /// Where the path starts.
    pub start: Pose,
    /// Where it ends.
    pub goal: Pose,
    /// The local planner; the service's default when `None`.
    pub local_planner: Option<String>,
    /// Past this instant the answer is `timeout`.
    pub deadline: Option<std::time::Instant>,
    /// An id echoed in the response.
    pub id: Option<String>,
}

impl PlanQuery {
    /// A query between two poses with the service's defaults.
    #[must_use]
    pub fn new(start: Pose, goal: Pose) -> Self {
        Self { start, goal, local_planner: None, deadline: None, id: None }
    }
}

impl PoseSpec {
    /// The pose in memory (images decoded).
    pub fn into_pose(self) -> Result<Pose, PipelineError> {
        Ok(match self {
            Self::Node { node } => Pose::Node(node),
            Self::Joints { positions } => Pose::Joints(positions),
            Self::Images { images } => {
                if images.is_empty() {
                    return Err(PipelineError::Invalid("a pose given as images needs at least one image".into()));
                }
                let time_ns = images.iter().map(|i| i.stamp_ns).min().unwrap_or(0);
                let views = images
                    .iter()
                    .map(|i| {
                        Ok(View {
                            camera: i.camera.clone(),
                            stamp_ns: i.stamp_ns,
                            image: i.decode()?,
                            tracked_points: None,
                        })
                    })
                    .collect::<Result<_, PipelineError>>()?;
                Pose::Images(FrameSet { time_ns, views, joints: None })
            }
        })
    }
}

impl PlanRequest {
    /// The query in memory; the deadline counts from `received`.
    pub fn into_query(self, received: std::time::Instant) -> Result<PlanQuery, PipelineError> {
        let deadline = match self.timeout_ms {
            None => None,
            // A timeout past what a `Duration` or an `Instant` holds is no deadline.
            Some(ms) if ms.is_finite() && ms >= 0.0 => {
                std::time::Duration::try_from_secs_f64(ms / 1e3).ok().and_then(|d| received.checked_add(d))
            }
            Some(ms) => {
                return Err(PipelineError::Invalid(format!("timeout_ms must be a non-negative number, got {ms}")))
            }
        };
        Ok(PlanQuery {
            start: self.start.into_pose()?,
            goal: self.goal.into_pose()?,
            local_planner: self.local_planner,
            deadline,
            id: self.id,
        })
    }
}

/// Base64 for byte fields: written standard and padded, read as `vrm_mcap`'s JSON
/// messages are (standard or URL-safe, padding optional, whitespace ignored).
mod base64_bytes {
    use serde::{Deserialize, Deserializer, Serializer};
    use vrm_mcap::json::{base64_decode, base64_encode};

    pub fn serialize<S: Serializer>(bytes: &[u8], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&base64_encode(bytes))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        let text = String::deserialize(d)?;
        base64_decode(&text).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    //! Golden JSON: the contract of docs/wire.md cannot drift without failing here.
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn plan_response_golden() {
        let response = PlanResponse {
            status: PlanStatus::Found,
            local_planner: "lts".into(),
            sweep_radius_px: 1.5,
            cost: 12.75,
            path: vec![
                PathNode {
                    node: 1742,
                    time_ns: 1_700_000_000_123_456_789,
                    joints: Some(Joints { names: vec!["j1".into(), "j2".into()], positions: vec![0.125, -1.5] }),
                },
                PathNode { node: 3, time_ns: 5, joints: None },
            ],
            colliding_nodes: 7,
            edges_validated: 4,
            edges_rejected: 1,
            timings_ms: BTreeMap::from([("attach".into(), 0.5), ("search".into(), 1.25)]),
            id: None,
            obstacles_version: 2,
            nodes: 2000,
            nodes_settled: 37,
            search_guided: true,
        };
        let golden = r#"{"status":"found","local_planner":"lts","sweep_radius_px":1.5,"cost":12.75,"path":[{"node":1742,"time_ns":1700000000123456789,"joints":{"names":["j1","j2"],"positions":[0.125,-1.5]}},{"node":3,"time_ns":5,"joints":null}],"colliding_nodes":7,"edges_validated":4,"edges_rejected":1,"timings_ms":{"attach":0.5,"search":1.25},"obstacles_version":2,"nodes":2000,"nodes_settled":37,"search_guided":true}"#;
        assert_eq!(serde_json::to_string(&response).unwrap(), golden);
        assert_eq!(serde_json::from_str::<PlanResponse>(golden).unwrap(), response);
        for (status, name) in [
            (PlanStatus::NoPath, "no_path"),
            (PlanStatus::StartInCollision, "start_in_collision"),
            (PlanStatus::GoalInCollision, "goal_in_collision"),
            (PlanStatus::StartNotAttached, "start_not_attached"),
            (PlanStatus::GoalNotAttached, "goal_not_attached"),
            (PlanStatus::Timeout, "timeout"),
        ] {
            assert_eq!(serde_json::to_value(status).unwrap(), name);
            assert_eq!(status.as_str(), name);
        }
    }

    #[test]
    fn ik_result_golden() {
        let result = IkResult {
            query: 0,
            time_ns: 1_700_000_000_123_456_789,
            neighbors: vec![Neighbor { node: 17, weight: 0.625 }, Neighbor { node: 912, weight: 0.375 }],
            joints: Some(Joints { names: vec!["j1".into(), "j2".into()], positions: vec![0.5, 1.125] }),
            max_error_deg: None,
            joints_from: Some(JointsSource::Chart),
        };
        let golden = r#"{"query":0,"time_ns":1700000000123456789,"neighbors":[{"node":17,"weight":0.625},{"node":912,"weight":0.375}],"joints":{"names":["j1","j2"],"positions":[0.5,1.125]},"max_error_deg":null,"joints_from":"chart"}"#;
        assert_eq!(serde_json::to_string(&result).unwrap(), golden);
        assert_eq!(serde_json::from_str::<IkResult>(golden).unwrap(), result);
        // Results of earlier versions (no `joints_from`) still decode; `neighbors` is the
        // other source's name.
        let earlier = golden.replace(r#","joints_from":"chart""#, "");
        assert_eq!(
            serde_json::from_str::<IkResult>(&earlier).unwrap(),
            IkResult { joints_from: None, ..result.clone() }
        );
        let averaged = IkResult { joints_from: Some(JointsSource::Neighbors), ..result };
        assert!(serde_json::to_string(&averaged).unwrap().ends_with(r#""joints_from":"neighbors"}"#));
    }

    #[test]
    fn plan_request_golden_and_decoding() {
        let request = PlanRequest {
            start: PoseSpec::Images {
                images: vec![WireImage {
                    camera: "top".into(),
                    stamp_ns: 7,
                    encoding: ImageEncoding::Rgb8,
                    width: 2,
                    height: 1,
                    data: vec![1, 2, 3, 4, 5, 6],
                }],
            },
            goal: PoseSpec::Node { node: 9 },
            local_planner: Some("itp".into()),
            timeout_ms: Some(50.0),
            id: Some("r1".into()),
        };
        let golden = r#"{"start":{"kind":"images","images":[{"camera":"top","stamp_ns":7,"encoding":"rgb8","width":2,"height":1,"data":"AQIDBAUG"}]},"goal":{"kind":"node","node":9},"local_planner":"itp","timeout_ms":50.0,"id":"r1"}"#;
        assert_eq!(serde_json::to_string(&request).unwrap(), golden);
        assert_eq!(serde_json::from_str::<PlanRequest>(golden).unwrap(), request);
        // Optional fields may be left out; joints are a pose too.
        let minimal: PlanRequest = serde_json::from_str(
            r#"{"start":{"kind":"joints","positions":[0.5,1.0]},"goal":{"kind":"node","node":2}}"#,
        )
        .unwrap();
        assert_eq!(minimal.start, PoseSpec::Joints { positions: vec![0.5, 1.0] });
        assert_eq!((minimal.local_planner, minimal.timeout_ms, minimal.id), (None, None, None));

        let received = std::time::Instant::now();
        let query = request.into_query(received).unwrap();
        let Pose::Images(fs) = &query.start else { panic!("start is images") };
        assert_eq!(fs.views[0].image.get(1, 0), Some([4, 5, 6]));
        assert_eq!(query.goal, Pose::Node(9));
        assert_eq!(query.deadline, Some(received + std::time::Duration::from_millis(50)));
    }

    #[test]
    fn bad_wire_images_and_timeouts_are_errors_naming_the_field() {
        let short = WireImage {
            camera: "front".into(),
            stamp_ns: 0,
            encoding: ImageEncoding::Rgb8,
            width: 4,
            height: 4,
            data: vec![0; 5],
        };
        let err = short.decode().unwrap_err();
        assert!(err.to_string().contains("front"), "{err}");
        let png = WireImage { encoding: ImageEncoding::Png, ..short };
        assert!(png.decode().is_err());
        let request = PlanRequest {
            start: PoseSpec::Node { node: 0 },
            goal: PoseSpec::Node { node: 1 },
            local_planner: None,
            timeout_ms: Some(-1.0),
            id: None,
        };
        let err = request.into_query(std::time::Instant::now()).unwrap_err().to_string();
        assert!(err.contains("timeout_ms"), "{err}");
        let bad: Result<PlanRequest, _> = serde_json::from_str(
            r#"{"start":{"kind":"images","images":[{"camera":"a","encoding":"rgb8","data":"***"}]},"goal":{"kind":"node","node":1}}"#,
        );
        assert!(bad.is_err());
    }

    /// Inputs the fuzz targets found panicking: a timeout past what a `Duration` holds is
    /// no deadline, and an rgb8 image whose row does not fit `u32` is an error.
    #[test]
    fn huge_timeouts_and_widths_are_answered_not_panicked_on() {
        let request: PlanRequest = serde_json::from_str(
            r#"{"start":{"kind":"node","node":1},"goal":{"kind":"node","node":2},"timeout_ms":1e300}"#,
        )
        .unwrap();
        assert_eq!(request.into_query(std::time::Instant::now()).unwrap().deadline, None);
        let wide = WireImage {
            camera: "front".into(),
            stamp_ns: 0,
            encoding: ImageEncoding::Rgb8,
            width: 1 << 31,
            height: 1,
            data: vec![0; 6],
        };
        let err = wide.decode().unwrap_err().to_string();
        assert!(err.contains("front"), "{err}");
    }
}
