//! vrm's CDR decoders (`vrm_mcap::cdr`) against rerun's CDR crate (`re_cdr`, serde) on the
//! messages a camera and a robot publish: a 640×480 rgb8 `sensor_msgs/msg/Image` and a
//! 7-joint `sensor_msgs/msg/JointState`. Both borrow the image's pixels from the message;
//! the figures say whether keeping vrm's own decoder costs speed (docs/performance.md).
//!
//! `cargo bench -p vrm_mcap --bench cdr`
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use divan::black_box;
use serde::Deserialize;
use vrm_mcap::cdr::{Header, Image, JointState, Time};

fn main() {
    divan::main();
}

#[derive(Deserialize)]
struct SerdeTime {
    _sec: i32,
    _nanosec: u32,
}

#[derive(Deserialize)]
struct SerdeHeader<'a> {
    _stamp: SerdeTime,
    #[serde(borrow)]
    _frame_id: &'a str,
}

#[derive(Deserialize)]
struct SerdeImage<'a> {
    #[serde(borrow)]
    _header: SerdeHeader<'a>,
    _height: u32,
    _width: u32,
    #[serde(borrow)]
    _encoding: &'a str,
    _is_bigendian: u8,
    _step: u32,
    #[serde(borrow, with = "serde_bytes_borrowed")]
    data: &'a [u8],
}

#[derive(Deserialize)]
struct SerdeJointState<'a> {
    #[serde(borrow)]
    _header: SerdeHeader<'a>,
    #[serde(borrow)]
    _name: Vec<&'a str>,
    position: Vec<f64>,
    _velocity: Vec<f64>,
    _effort: Vec<f64>,
}

/// `&[u8]` through `deserialize_bytes` (what a CDR `sequence<uint8>` is), borrowed.
mod serde_bytes_borrowed {
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<&'de [u8], D::Error> {
        <&[u8] as serde::Deserialize>::deserialize(d)
    }
}

fn header() -> Header<'static> {
    Header { stamp: Time { sec: 1_700_000_000, nanosec: 123_456_789 }, frame_id: "camera_top" }
}

fn image_message() -> Vec<u8> {
    let data: Vec<u8> = (0..640 * 480 * 3).map(|i| (i * 7 % 251) as u8).collect();
    Image { header: header(), height: 480, width: 640, encoding: "rgb8", is_bigendian: 0, step: 1920, data: &data }
        .encode()
}

fn joint_message() -> Vec<u8> {
    let names = ["joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6", "joint_7"];
    JointState {
        header: header(),
        name: names.to_vec(),
        position: (0..7).map(|i| f64::from(i) * 0.1).collect(),
        velocity: Vec::new(),
        effort: Vec::new(),
    }
    .encode()
}

#[divan::bench]
fn image_vrm(bencher: divan::Bencher) {
    let msg = image_message();
    bencher.bench(|| Image::decode(black_box(&msg)).unwrap().data.len());
}

#[divan::bench]
fn image_re_cdr(bencher: divan::Bencher) {
    let msg = image_message();
    // re_cdr reads the body after the 4-byte encapsulation header (little-endian here).
    bencher.bench(|| {
        re_cdr::from_bytes::<SerdeImage<'_>, re_cdr::LittleEndian>(black_box(&msg[4..])).unwrap().0.data.len()
    });
}

#[divan::bench]
fn joint_state_vrm(bencher: divan::Bencher) {
    let msg = joint_message();
    bencher.bench(|| JointState::decode(black_box(&msg)).unwrap().position.len());
}

#[divan::bench]
fn joint_state_re_cdr(bencher: divan::Bencher) {
    let msg = joint_message();
    bencher.bench(|| {
        re_cdr::from_bytes::<SerdeJointState<'_>, re_cdr::LittleEndian>(black_box(&msg[4..])).unwrap().0.position.len()
    });
}
