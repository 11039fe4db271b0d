//! ROS 2 message definitions (schema encoding `ros2msg`), concatenated the way rosbag2 writes
//! them: the top-level definition, then each dependency after a line of 80 `=` and a
//! `MSG: pkg/Name` line.

/// Schema name of ROS 2 raw images.
pub const IMAGE_NAME: &str = "sensor_msgs/msg/Image";
/// Schema name of ROS 2 compressed images.
pub const COMPRESSED_IMAGE_NAME: &str = "sensor_msgs/msg/CompressedImage";
/// Schema name of ROS 2 joint states.
pub const JOINT_STATE_NAME: &str = "sensor_msgs/msg/JointState";

const SEPARATOR: &str = "================================================================================";

const HEADER_MSG: &str = "\
# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data
# in a particular coordinate frame.

# Two-integer timestamp that is expressed as seconds and nanoseconds.
builtin_interfaces/Time stamp

# Transform frame with which this data is associated.
string frame_id
";

const TIME_MSG: &str = "\
# This message communicates ROS Time defined here:
# https://design.ros2.org/articles/clock_and_time.html

# The seconds component, valid over all int32 values.
int32 sec

# The nanoseconds component, valid in the range [0, 10e9).
uint32 nanosec
";

const IMAGE_MSG: &str = "\
# This message contains an uncompressed image
# (0, 0) is at top-left corner of image

std_msgs/Header header # Header timestamp should be acquisition time of image
                             # Header frame_id should be optical frame of camera

uint32 height                # image height, that is, number of rows
uint32 width                 # image width, that is, number of columns

# The legal values for encoding are in file include/sensor_msgs/image_encodings.hpp
string encoding       # Encoding of pixels -- channel meaning, ordering, size

uint8 is_bigendian    # is this data bigendian?
uint32 step           # Full row length in bytes
uint8[] data          # actual matrix data, size is (step * rows)
";

const COMPRESSED_IMAGE_MSG: &str = "\
# This message contains a compressed image.

std_msgs/Header header # Header timestamp should be acquisition time of image

string format                # Specifies the format of the data: jpeg, png, ...

uint8[] data                 # Compressed image buffer
";

const JOINT_STATE_MSG: &str = "\
# This is a message that holds data to describe the state of a set of torque controlled joints.

std_msgs/Header header

string[] name
float64[] position
float64[] velocity
float64[] effort
";

fn with_header(top: &str) -> String {
    format!(
        "{top}\n{SEPARATOR}\nMSG: std_msgs/Header\n{HEADER_MSG}\n{SEPARATOR}\nMSG: builtin_interfaces/Time\n{TIME_MSG}"
    )
}

/// Full definition of `sensor_msgs/msg/Image`.
#[must_use]
pub fn image_definition() -> String {
    with_header(IMAGE_MSG)
}

/// Full definition of `sensor_msgs/msg/CompressedImage`.
#[must_use]
pub fn compressed_image_definition() -> String {
    with_header(COMPRESSED_IMAGE_MSG)
}

/// Full definition of `sensor_msgs/msg/JointState`.
#[must_use]
pub fn joint_state_definition() -> String {
    with_header(JOINT_STATE_MSG)
}

#[cfg(test)]
mod tests {
    #[test]
    fn definitions_have_dependencies() {
        let d = super::image_definition();
        assert!(d.contains("\nMSG: std_msgs/Header\n"));
        assert!(d.contains("\nMSG: builtin_interfaces/Time\n"));
        assert_eq!(d.matches(super::SEPARATOR).count(), 2);
    }
}
