//! Every key expression `vrm serve` uses, built in this one module, each with its payload
//! (the whole contract, with every JSON field and error reply: docs/wire.md).
//!
//! | key expression | direction | payload |
//! |---|---|---|
//! | a camera's key (see [`ros2_topic_key`]) | subscribed | one image per sample, in the camera's [`ImagePayloadFormat`] |
//! | the joint-state key (see [`ros2_topic_key`]) | subscribed | ROS 2 `sensor_msgs/msg/JointState`, CDR with the 4-byte encapsulation header |
//! | `vrm/<robot>/obstacles/<camera>` ([`Keys::obstacles`]) | subscribed | an image of the scene with the obstacles, in the camera's payload format |
//! | `vrm/<robot>/plan` ([`Keys::plan`]) | queryable | query payload: a `PlanRequest` as JSON; reply: the `PlanResponse` as JSON (docs/wire.md); errors as `reply_err` with a UTF-8 message |
//! | `vrm/<robot>/path` ([`Keys::path`]) | published | the `PlanResponse` JSON of every answered plan whose status is `found` |
//! | `vrm/<robot>/path/joint_trajectory` ([`Keys::joint_trajectory`]) | published | the same path as ROS 2 `trajectory_msgs/msg/JointTrajectory` CDR ([`crate::trajectory`]), when the roadmap has joints |
//! | `vrm/<robot>/plan_request`, `vrm/<robot>/plan_response` (the bridge's keys of [`Keys::ros_plan_request_topic`] and [`Keys::ros_plan_response_topic`]) | subscribed; published | behind zenoh-bridge-ros2dds, the plan as ROS 2 `std_msgs/msg/String` CDR: a `PlanRequest` JSON, its answer |
//! | `vrm/<robot>/status` ([`Keys::status`]) | published; queryable | a [`crate::Status`] as JSON (counts, drops, roadmap size) |
//! | `vrm/<robot>/alive` ([`Keys::liveliness`]) | liveliness token | none: present while the service runs |
//!
//! Camera input comes either from a ROS 2 robot behind `zenoh-bridge-ros2dds` (which routes a
//! ROS topic `/a/b` on the key `a/b`, under the bridge's optional namespace prefix), or from any
//! zenoh publisher sending foxglove protobuf messages.

use serde::{Deserialize, Serialize};
use zenoh::key_expr::KeyExpr;

use vrm_mcap::MessageKind;

/// A key expression or one of its parts that zenoh does not accept.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    /// A name used as one chunk of a key (robot, camera) is empty or holds `/` or a wildcard.
    #[error("{what} {name:?} cannot be one chunk of a zenoh key: it must be non-empty without `/ * $ ? # [ ] {{ }}` or spaces")]
    Chunk {
        /// What the name is (`robot name`, `camera name`).
        what: &'static str,
        /// The name.
        name: String,
    },
    /// A whole key expression zenoh refuses.
    #[error("{key:?} is not a valid zenoh key expression")]
    Invalid {
        /// The key.
        key: String,
        /// zenoh's reason.
        #[source]
        source: zenoh::Error,
    },
}

fn key(text: String) -> Result<KeyExpr<'static>, KeyError> {
    KeyExpr::try_from(text.clone()).map_err(|source| KeyError::Invalid { key: text, source })
}

fn chunk(what: &'static str, name: &str) -> Result<(), KeyError> {
    let bad = name.is_empty() || name.chars().any(|c| "/*$?#[]{}".contains(c) || c.is_whitespace());
    if bad {
        return Err(KeyError::Chunk { what, name: name.to_owned() });
    }
    Ok(())
}

/// The key `zenoh-bridge-ros2dds` routes a ROS 2 topic on: the topic without its leading `/`
/// (and without a trailing one), under `namespace` when the bridge is configured with one
/// (`namespace = "robot1"`: `/camera/image_raw` → `robot1/camera/image_raw`).
///
/// ```
/// # use vrm_zenoh::keys::ros2_topic_key;
/// assert_eq!(ros2_topic_key(None, "/top/image_raw")?.as_str(), "top/image_raw");
/// assert_eq!(ros2_topic_key(Some("/bot1/"), "/joint_states")?.as_str(), "bot1/joint_states");
/// # Ok::<(), vrm_zenoh::keys::KeyError>(())
/// ```
pub fn ros2_topic_key(namespace: Option<&str>, topic: &str) -> Result<KeyExpr<'static>, KeyError> {
    let topic = topic.trim_matches('/');
    let text = match namespace.map(|n| n.trim_matches('/')).filter(|n| !n.is_empty()) {
        Some(ns) => format!("{ns}/{topic}"),
        None => topic.to_owned(),
    };
    key(text)
}

/// A ROS 2 message type as rmw_zenoh names it in keys: its DDS type name and its type hash
/// (`RIHS01_` and the SHA-256 of its type description, as rosidl computes it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RosType {
    /// `sensor_msgs/msg/Image`.
    pub name: &'static str,
    /// `sensor_msgs::msg::dds_::Image_`.
    pub dds_name: &'static str,
    /// `RIHS01_d31d…`.
    pub hash: &'static str,
}

/// The ROS 2 types vrm reads and writes over rmw_zenoh. The hashes are those of ROS 2
/// Kilted's interface packages (the `type_hashes` rosidl writes beside each `.msg`; checked
/// against them in tests/python_interop.rs); they have not changed since Iron.
pub mod ros_types {
    use super::RosType;

    /// `sensor_msgs/msg/Image`.
    pub const IMAGE: RosType = RosType {
        name: "sensor_msgs/msg/Image",
        dds_name: "sensor_msgs::msg::dds_::Image_",
        hash: "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47",
    };
    /// `sensor_msgs/msg/CompressedImage`.
    pub const COMPRESSED_IMAGE: RosType = RosType {
        name: "sensor_msgs/msg/CompressedImage",
        dds_name: "sensor_msgs::msg::dds_::CompressedImage_",
        hash: "RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a",
    };
    /// `sensor_msgs/msg/JointState`.
    pub const JOINT_STATE: RosType = RosType {
        name: "sensor_msgs/msg/JointState",
        dds_name: "sensor_msgs::msg::dds_::JointState_",
        hash: "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
    };
    /// `trajectory_msgs/msg/JointTrajectory`.
    pub const JOINT_TRAJECTORY: RosType = RosType {
        name: "trajectory_msgs/msg/JointTrajectory",
        dds_name: "trajectory_msgs::msg::dds_::JointTrajectory_",
        hash: "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e",
    };
    /// `std_msgs/msg/String`.
    pub const STRING: RosType = RosType {
        name: "std_msgs/msg/String",
        dds_name: "std_msgs::msg::dds_::String_",
        hash: "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    };

    /// Every one of them.
    pub const ALL: [RosType; 5] = [IMAGE, COMPRESSED_IMAGE, JOINT_STATE, JOINT_TRAJECTORY, STRING];
}

/// A ROS 2 topic's fully qualified name: `namespace` and `topic` joined, with one leading `/`.
#[must_use]
pub fn ros_topic_name(namespace: Option<&str>, topic: &str) -> String {
    let topic = topic.trim_matches('/');
    match namespace.map(|n| n.trim_matches('/')).filter(|n| !n.is_empty()) {
        Some(ns) => format!("/{ns}/{topic}"),
        None => format!("/{topic}"),
    }
}

/// The key rmw_zenoh publishes a topic's samples on: `<domain>/<topic without its leading
/// slash>/<DDS type name>/<type hash>`; `any_hash` puts `*` for the hash (what vrm
/// subscribes to, so that a publisher whose interface package hashes the type differently
/// still matches).
///
/// ```
/// # use vrm_zenoh::keys::{rmw_zenoh_topic_key, ros_types};
/// let k = rmw_zenoh_topic_key(0, "/top/image", &ros_types::IMAGE, false)?;
/// assert_eq!(k.as_str(), format!("0/top/image/sensor_msgs::msg::dds_::Image_/{}", ros_types::IMAGE.hash));
/// # Ok::<(), vrm_zenoh::keys::KeyError>(())
/// ```
pub fn rmw_zenoh_topic_key(
    domain: u32,
    topic: &str,
    ty: &RosType,
    any_hash: bool,
) -> Result<KeyExpr<'static>, KeyError> {
    let hash = if any_hash { "*" } else { ty.hash };
    key(format!("{domain}/{}/{}/{hash}", topic.trim_matches('/'), ty.dds_name))
}

/// What an rmw_zenoh liveliness token announces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RosEntity {
    /// A node (`NN`).
    Node,
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscription,
}

/// The rmw_zenoh liveliness token of a node or of one of its publishers or subscriptions:
/// `@ros2_lv/<domain>/<session id>/<node id>/<entity id>/<NN|MP|MS>/<enclave>/<namespace>/<node>`
/// and, for a publisher or subscription, `/<topic>/<DDS type>/<type hash>/<QoS>`, each name
/// with its `/` written `%` (the empty namespace and the root enclave are `%`). `qos` is
/// rmw_zenoh's QoS string; every field empty (`::,:,:,:,,`) is ROS 2's default profile
/// (reliable, volatile, keep last 10).
pub fn rmw_zenoh_liveliness_key(
    domain: u32,
    zid: &str,
    node_id: u32,
    entity_id: u32,
    entity: RosEntity,
    node: &str,
    topic: Option<(&str, &RosType, &str)>,
) -> Result<KeyExpr<'static>, KeyError> {
    let mangle = |s: &str| s.replace('/', "%");
    let kind = match entity {
        RosEntity::Node => "NN",
        RosEntity::Publisher => "MP",
        RosEntity::Subscription => "MS",
    };
    let mut text = format!("@ros2_lv/{domain}/{zid}/{node_id}/{entity_id}/{kind}/%/%/{}", mangle(node));
    if let Some((name, ty, qos)) = topic {
        text.push_str(&format!("/{}/{}/{}/{qos}", mangle(name), ty.dds_name, ty.hash));
    }
    key(text)
}

/// rmw_zenoh's QoS string of ROS 2's default profile (every field at its default).
pub const RMW_ZENOH_DEFAULT_QOS: &str = "::,:,:,:,,";

/// A key given verbatim in the configuration (checked).
pub fn verbatim(text: &str) -> Result<KeyExpr<'static>, KeyError> {
    key(text.to_owned())
}

/// The keys of one robot's service, under `vrm/<robot>/`.
#[derive(Clone, Debug)]
pub struct Keys {
    robot: String,
}

impl Keys {
    /// The keys of robot `robot` (one chunk: no `/`, no wildcards).
    pub fn new(robot: &str) -> Result<Self, KeyError> {
        chunk("robot name", robot)?;
        Ok(Self { robot: robot.to_owned() })
    }

    /// The robot name.
    #[must_use]
    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// The ROS 2 topic the path's JointTrajectory is published on with rmw_zenoh:
    /// `/vrm/<robot>/joint_trajectory`.
    #[must_use]
    pub fn ros_joint_trajectory_topic(&self) -> String {
        format!("/vrm/{}/joint_trajectory", self.robot)
    }

    /// The ROS 2 topic the path's JointTrajectory reaches behind zenoh-bridge-ros2dds:
    /// `/vrm/<robot>/path/joint_trajectory`, the topic of [`Self::joint_trajectory`]'s key (under
    /// the bridge's namespace when it has one).
    #[must_use]
    pub fn ros_bridged_joint_trajectory_topic(&self) -> String {
        format!("/vrm/{}/path/joint_trajectory", self.robot)
    }

    /// The ROS 2 topic a node publishes plan requests on, on rmw_zenoh or behind the bridge
    /// (`std_msgs/msg/String`, the request's JSON): `/vrm/<robot>/plan_request`.
    #[must_use]
    pub fn ros_plan_request_topic(&self) -> String {
        format!("/vrm/{}/plan_request", self.robot)
    }

    /// The ROS 2 topic every answer to those is published on (`std_msgs/msg/String`, the
    /// response's JSON, or `{"error": …, "id": …}`): `/vrm/<robot>/plan_response`.
    #[must_use]
    pub fn ros_plan_response_topic(&self) -> String {
        format!("/vrm/{}/plan_response", self.robot)
    }

    /// The ROS 2 node name the service's rmw_zenoh entities belong to: `vrm_<robot>`.
    #[must_use]
    pub fn ros_node_name(&self) -> String {
        format!("vrm_{}", self.robot)
    }

    /// `vrm/<robot>/obstacles/<camera>`: an obstacle image of one camera, in that camera's
    /// payload format. Each new image replaces the camera's obstacle; the obstacle masks are
    /// recomputed (incrementally) once every roadmap camera has one.
    pub fn obstacles(&self, camera: &str) -> Result<KeyExpr<'static>, KeyError> {
        chunk("camera name", camera)?;
        key(format!("vrm/{}/obstacles/{camera}", self.robot))
    }

    /// `vrm/<robot>/obstacles/*`: what the service subscribes to.
    pub fn obstacles_all(&self) -> Result<KeyExpr<'static>, KeyError> {
        key(format!("vrm/{}/obstacles/*", self.robot))
    }

    /// The camera name of an obstacle sample's key, when it is `vrm/<robot>/obstacles/<camera>`.
    #[must_use]
    pub fn obstacle_camera<'k>(&self, key: &'k str) -> Option<&'k str> {
        let rest = key.strip_prefix("vrm/")?.strip_prefix(self.robot.as_str())?.strip_prefix("/obstacles/")?;
        (!rest.is_empty() && !rest.contains('/')).then_some(rest)
    }

    /// `vrm/<robot>/plan`: the plan queryable. The query's payload is a `PlanRequest` as JSON;
    /// the reply is the `PlanResponse` as JSON; a request that cannot be parsed or answered gets
    /// `reply_err` with a UTF-8 message naming the fault.
    pub fn plan(&self) -> Result<KeyExpr<'static>, KeyError> {
        key(format!("vrm/{}/plan", self.robot))
    }

    /// `vrm/<robot>/path`: every found path, as the `PlanResponse` JSON (docs/wire.md).
    pub fn path(&self) -> Result<KeyExpr<'static>, KeyError> {
        key(format!("vrm/{}/path", self.robot))
    }

    /// `vrm/<robot>/path/joint_trajectory`: every found path of a roadmap with joints, as ROS 2
    /// `trajectory_msgs/msg/JointTrajectory` CDR (see [`crate::trajectory`]); a ROS 2 controller
    /// takes it through `zenoh-bridge-ros2dds` as the topic `/vrm/<robot>/path/joint_trajectory`.
    pub fn joint_trajectory(&self) -> Result<KeyExpr<'static>, KeyError> {
        ros2_topic_key(None, &self.ros_bridged_joint_trajectory_topic())
    }

    /// `vrm/<robot>/status`: a [`crate::Status`] JSON, published periodically and the reply
    /// to a query on the key.
    pub fn status(&self) -> Result<KeyExpr<'static>, KeyError> {
        key(format!("vrm/{}/status", self.robot))
    }

    /// `vrm/<robot>/alive`: the liveliness token of the running service.
    pub fn liveliness(&self) -> Result<KeyExpr<'static>, KeyError> {
        key(format!("vrm/{}/alive", self.robot))
    }
}

/// How a camera's images (and obstacle images) are encoded on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImagePayloadFormat {
    /// ROS 2 `sensor_msgs/msg/Image`, CDR with the 4-byte encapsulation header (what
    /// `zenoh-bridge-ros2dds` forwards). Pixel encodings as `vrm_mcap::decode` reads them.
    Ros2Image,
    /// ROS 2 `sensor_msgs/msg/CompressedImage` (png / jpeg), CDR with the encapsulation header.
    Ros2CompressedImage,
    /// `foxglove.RawImage`, protobuf.
    FoxgloveRawImage,
    /// `foxglove.CompressedImage` (png / jpeg), protobuf.
    FoxgloveCompressedImage,
}

impl ImagePayloadFormat {
    /// The ROS 2 message type of this format (`None` for the foxglove ones).
    #[must_use]
    pub fn ros_type(self) -> Option<&'static RosType> {
        match self {
            Self::Ros2Image => Some(&ros_types::IMAGE),
            Self::Ros2CompressedImage => Some(&ros_types::COMPRESSED_IMAGE),
            Self::FoxgloveRawImage | Self::FoxgloveCompressedImage => None,
        }
    }

    /// The decoder of `vrm_mcap` for this format.
    #[must_use]
    pub fn message_kind(self) -> MessageKind {
        match self {
            Self::Ros2Image => MessageKind::Ros2Image,
            Self::Ros2CompressedImage => MessageKind::Ros2CompressedImage,
            Self::FoxgloveRawImage => MessageKind::FoxgloveRawImageProtobuf,
            Self::FoxgloveCompressedImage => MessageKind::FoxgloveCompressedImageProtobuf,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn service_keys() {
        let k = Keys::new("arm1").unwrap();
        assert_eq!(k.plan().unwrap().as_str(), "vrm/arm1/plan");
        assert_eq!(k.path().unwrap().as_str(), "vrm/arm1/path");
        assert_eq!(k.joint_trajectory().unwrap().as_str(), "vrm/arm1/path/joint_trajectory");
        assert_eq!(
            ros2_topic_key(Some("bot1"), &k.ros_bridged_joint_trajectory_topic()).unwrap().as_str(),
            "bot1/vrm/arm1/path/joint_trajectory"
        );
        assert_eq!(k.status().unwrap().as_str(), "vrm/arm1/status");
        assert_eq!(k.liveliness().unwrap().as_str(), "vrm/arm1/alive");
        assert_eq!(k.obstacles("top").unwrap().as_str(), "vrm/arm1/obstacles/top");
        assert_eq!(k.obstacle_camera("vrm/arm1/obstacles/top"), Some("top"));
        assert_eq!(k.obstacle_camera("vrm/arm2/obstacles/top"), None);
        assert_eq!(k.obstacle_camera("vrm/arm1/obstacles/top/x"), None);
        // The subscription matches every camera's obstacle key and nothing else of the robot.
        let all = k.obstacles_all().unwrap();
        assert!(all.intersects(&k.obstacles("side").unwrap()));
        assert!(!all.intersects(&k.plan().unwrap()));
    }

    #[test]
    fn bad_names_are_refused() {
        for bad in ["", "a/b", "a*", "r 1", "$x"] {
            assert!(matches!(Keys::new(bad), Err(KeyError::Chunk { .. })), "{bad:?}");
        }
        let k = Keys::new("r").unwrap();
        assert!(k.obstacles("a/b").is_err());
        assert!(verbatim("a//b").is_err());
    }

    #[test]
    fn ros2_bridge_mapping() {
        assert_eq!(ros2_topic_key(None, "/camera/image_raw").unwrap().as_str(), "camera/image_raw");
        assert_eq!(ros2_topic_key(Some(""), "camera/image_raw/").unwrap().as_str(), "camera/image_raw");
        assert_eq!(ros2_topic_key(Some("ns"), "/joint_states").unwrap().as_str(), "ns/joint_states");
        assert!(ros2_topic_key(None, "/").is_err());
    }
}
