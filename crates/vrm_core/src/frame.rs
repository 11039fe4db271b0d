//! Frame sets: one image per camera at one instant, with optional joint state and
//! tracked points. The unit that flows from every source to the roadmap.

use serde::{Deserialize, Serialize};

use crate::image::RgbImage;

/// Joint positions at one instant (radians for revolute joints, metres for prismatic),
/// as in ROS 2 `sensor_msgs/msg/JointState`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Joint names, one per position.
    pub names: Vec<String>,
    /// Joint positions.
    pub positions: Vec<f64>,
}

/// A point fixed on a robot link, projected into one camera.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackedPoint {
    /// Index of the link the point is fixed to (0 = first moving link).
    pub link: u16,
    /// Image column of the projection, in pixels (pixel centres at `x + 0.5`).
    pub u: f32,
    /// Image row of the projection, in pixels (pixel centres at `y + 0.5`).
    pub v: f32,
    /// False when the point is occluded or outside the image.
    pub visible: bool,
}

/// One camera's contribution to a frame set.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// Camera name (the `<camera>` of the topic `/<camera>/image`).
    pub camera: String,
    /// Header stamp of the image, nanoseconds.
    pub stamp_ns: i64,
    /// The image.
    pub image: RgbImage,
    /// Tracked points seen by this camera, when the recording carries them.
    pub tracked_points: Option<Vec<TrackedPoint>>,
}

/// One image per camera at one instant, plus what else was recorded then.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameSet {
    /// The frame set's time (the first camera's header stamp), nanoseconds.
    pub time_ns: i64,
    /// Views in a fixed camera order.
    pub views: Vec<View>,
    /// Joint state nearest in time, when the recording carries joint states.
    pub joints: Option<JointState>,
}

impl FrameSet {
    /// The view of the named camera.
    #[must_use]
    pub fn view(&self, camera: &str) -> Option<&View> {
        self.views.iter().find(|v| v.camera == camera)
    }

    /// Camera names in view order.
    pub fn cameras(&self) -> impl Iterator<Item = &str> {
        self.views.iter().map(|v| v.camera.as_str())
    }
}
