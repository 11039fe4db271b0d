//! vrm's CDR messages read by an independent decoder: rerun's `re_cdr` (serde), on the
//! messages vrm writes and on messages with row padding, empty sequences and big values.
#![allow(clippy::unwrap_used)]

use serde::Deserialize;
use vrm_mcap::cdr::{CompressedImage, Header, Image, JointState, Time};

#[derive(Deserialize, Debug, PartialEq)]
struct PeerTime {
    sec: i32,
    nanosec: u32,
}

#[derive(Deserialize, Debug, PartialEq)]
struct PeerHeader {
    stamp: PeerTime,
    frame_id: String,
}

#[derive(Deserialize, Debug, PartialEq)]
struct PeerImage {
    header: PeerHeader,
    height: u32,
    width: u32,
    encoding: String,
    is_bigendian: u8,
    step: u32,
    data: Vec<u8>,
}

#[derive(Deserialize, Debug, PartialEq)]
struct PeerCompressedImage {
    header: PeerHeader,
    format: String,
    data: Vec<u8>,
}

#[derive(Deserialize, Debug, PartialEq)]
struct PeerJointState {
    header: PeerHeader,
    name: Vec<String>,
    position: Vec<f64>,
    velocity: Vec<f64>,
    effort: Vec<f64>,
}

/// The body after the encapsulation header, which must say little-endian CDR.
fn body(msg: &[u8]) -> &[u8] {
    assert_eq!(&msg[..4], &[0, 1, 0, 0], "vrm writes little-endian CDR");
    &msg[4..]
}

fn peer<'a, T: Deserialize<'a>>(msg: &'a [u8]) -> T {
    let (value, consumed) = re_cdr::from_bytes::<T, re_cdr::LittleEndian>(body(msg)).unwrap();
    assert_eq!(consumed, msg.len() - 4, "the peer reads the whole message");
    value
}

fn header(frame_id: &str) -> Header<'_> {
    Header { stamp: Time { sec: 1_700_000_123, nanosec: 999_999_999 }, frame_id }
}

#[test]
fn images_with_row_padding_read_the_same_by_the_peer() {
    // 5 × 3 rgb8 with 16 bytes per row (one padding byte), and an odd-length frame id so
    // the fields after it need alignment.
    let data: Vec<u8> = (0..48u8).collect();
    let msg = Image {
        header: header("cam_a"),
        height: 3,
        width: 5,
        encoding: "rgb8",
        is_bigendian: 0,
        step: 16,
        data: &data,
    }
    .encode();
    let read: PeerImage = peer(&msg);
    assert_eq!(
        read,
        PeerImage {
            header: PeerHeader {
                stamp: PeerTime { sec: 1_700_000_123, nanosec: 999_999_999 },
                frame_id: "cam_a".into()
            },
            height: 3,
            width: 5,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 16,
            data,
        }
    );
    assert_eq!(Image::decode(&msg).unwrap().data.len(), 48);
}

#[test]
fn compressed_images_and_joint_states_read_the_same_by_the_peer() {
    let jpeg = [0xff, 0xd8, 0xff, 0xe0, 1, 2, 3];
    let msg = CompressedImage { header: header("top"), format: "jpeg", data: &jpeg }.encode();
    let read: PeerCompressedImage = peer(&msg);
    assert_eq!((read.format.as_str(), read.data.as_slice(), read.header.frame_id.as_str()), ("jpeg", &jpeg[..], "top"));

    let names = ["waist", "shoulder", "elbow"];
    let msg = JointState {
        header: header(""),
        name: names.to_vec(),
        position: vec![0.5, -1.25, std::f64::consts::PI],
        velocity: Vec::new(),
        effort: vec![f64::MAX, -0.0, 1e-300],
    }
    .encode();
    let read: PeerJointState = peer(&msg);
    assert_eq!(read.name, names);
    assert_eq!(read.position, [0.5, -1.25, std::f64::consts::PI]);
    assert!(read.velocity.is_empty());
    assert_eq!(read.effort, [f64::MAX, -0.0, 1e-300]);
    assert_eq!(read.header.frame_id, "");
}
