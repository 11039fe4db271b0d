//! Every image schema × encoding decodes to known pixels (recordings built in memory with
//! `mcap::Writer`), and the Python-written fixtures decode to the pixels the script states.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

use crate::common::*;
use prost::Message as _;
use vrm_core::RgbImage;
use vrm_mcap::cdr;
use vrm_mcap::json::{base64_encode, JsonTime};
use vrm_mcap::schema::{protobuf as pb, ros2};
use vrm_mcap::{FrameSetReader, IngestOptions, SyncOptions};

const W: u32 = 5;
const H: u32 = 3;

fn truth(k: i64) -> RgbImage {
    pattern(W, H, k, 0)
}

/// Raw bytes of `img` in `encoding` with `pad` bytes of row padding; returns (data, step).
fn raw_bytes(img: &RgbImage, encoding: &str, pad: usize, big_endian: bool) -> (Vec<u8>, u32) {
    let mut out = Vec::new();
    let mut step = 0;
    for y in 0..img.height() {
        let start = out.len();
        for x in 0..img.width() {
            let [r, g, b] = img.get(x, y).unwrap();
            let grey = r; // grey images use the red channel as the grey level
            match encoding {
                "rgb8" => out.extend_from_slice(&[r, g, b]),
                "bgr8" | "8UC3" => out.extend_from_slice(&[b, g, r]),
                "rgba8" => out.extend_from_slice(&[r, g, b, 77]),
                "bgra8" | "8UC4" => out.extend_from_slice(&[b, g, r, 77]),
                "mono8" | "8UC1" => out.push(grey),
                "mono16" | "16UC1" => {
                    let v = u16::from(grey) << 8 | 0x5A;
                    out.extend_from_slice(&if big_endian { v.to_be_bytes() } else { v.to_le_bytes() });
                }
                _ => unreachable!(),
            }
        }
        out.extend(std::iter::repeat_n(0xEE, pad));
        step = out.len() - start;
    }
    (out, step as u32)
}

fn expected_rgb(img: &RgbImage, encoding: &str) -> RgbImage {
    if encoding.starts_with("mono") || encoding.starts_with("8UC1") || encoding.starts_with("16UC1") {
        let mut out = RgbImage::new(img.width(), img.height());
        for y in 0..img.height() {
            for x in 0..img.width() {
                let r = img.get(x, y).unwrap()[0];
                out.put(x, y, [r, r, r]);
            }
        }
        out
    } else {
        img.clone()
    }
}

fn topic(name: &str, schema: &str, schema_enc: &str, data: Vec<u8>, msg_enc: &str) -> RawTopic {
    RawTopic {
        topic: name.into(),
        schema_name: schema.into(),
        schema_encoding: schema_enc.into(),
        schema_data: data,
        message_encoding: msg_enc.into(),
    }
}

fn decode_all(bytes: &[u8]) -> Vec<RgbImage> {
    let (sets, stats) = read(bytes);
    assert!(stats.undecodable.is_empty(), "{:?}", stats.undecodable);
    sets.into_iter().map(|s| s.views.into_iter().next().unwrap().image).collect()
}

const ENCODINGS: [&str; 10] = ["rgb8", "bgr8", "rgba8", "bgra8", "mono8", "mono16", "8UC1", "8UC3", "8UC4", "16UC1"];

#[test]
fn foxglove_raw_image_protobuf_every_encoding() {
    for enc in ENCODINGS {
        for pad in [0, 3] {
            let msgs: Vec<_> = (0..3)
                .map(|k| {
                    let (data, step) = raw_bytes(&truth(k), enc, pad, false);
                    let m = pb::RawImage {
                        timestamp: Some(pb::Timestamp::from_ns(T0 + k * DT)),
                        frame_id: "cam".into(),
                        width: W,
                        height: H,
                        encoding: enc.into(),
                        step,
                        data,
                    };
                    (0, (T0 + k * DT) as u64, m.encode_to_vec())
                })
                .collect();
            let t = topic("/cam/image", pb::RAW_IMAGE_NAME, "protobuf", pb::raw_image_schema_data(), "protobuf");
            let imgs = decode_all(&raw_recording(&[t], &msgs, None));
            assert_eq!(imgs.len(), 3, "{enc}");
            for (k, img) in imgs.iter().enumerate() {
                assert_eq!(*img, expected_rgb(&truth(k as i64), enc), "{enc} pad {pad} frame {k}");
            }
        }
    }
}

#[test]
fn ros2_image_every_encoding_and_endianness() {
    for enc in ENCODINGS {
        for (pad, be) in [(0, false), (2, false), (4, true)] {
            let msgs: Vec<_> = (0..3)
                .map(|k| {
                    let (data, step) = raw_bytes(&truth(k), enc, pad, be);
                    let m = cdr::Image {
                        header: cdr::Header { stamp: cdr::Time::from_ns(T0 + k * DT).unwrap(), frame_id: "cam" },
                        height: H,
                        width: W,
                        encoding: enc,
                        is_bigendian: u8::from(be),
                        step,
                        data: &data,
                    };
                    // log time differs from the stamp: the stamp must be used
                    (0, (T0 + k * DT + 5_000_000) as u64, m.encode())
                })
                .collect();
            let t = topic("/cam/image", ros2::IMAGE_NAME, "ros2msg", ros2::image_definition().into_bytes(), "cdr");
            let bytes = raw_recording(&[t], &msgs, None);
            let (sets, _) = read(&bytes);
            assert_eq!(sets.len(), 3);
            for (k, s) in sets.iter().enumerate() {
                assert_eq!(s.time_ns, T0 + k as i64 * DT, "header stamp, not log time");
                assert_eq!(s.views[0].image, expected_rgb(&truth(k as i64), enc), "{enc} pad {pad} be {be} frame {k}");
            }
        }
    }
}

fn png(img: &RgbImage) -> Vec<u8> {
    vrm_mcap::writer::encode_png(img).unwrap()
}

fn jpeg(img: &RgbImage) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 100)
        .encode(img.as_raw(), img.width(), img.height(), image::ExtendedColorType::Rgb8)
        .unwrap();
    out
}

fn close(a: &RgbImage, b: &RgbImage, tol: u8) -> bool {
    a.width() == b.width()
        && a.height() == b.height()
        && a.as_raw().iter().zip(b.as_raw()).all(|(x, y)| x.abs_diff(*y) <= tol)
}

/// A smooth image (JPEG is lossy: compare a flat-ish image with a tolerance).
fn smooth(k: i64) -> RgbImage {
    RgbImage::filled(16, 16, [(40 + k * 30) as u8, 120, 200])
}

#[test]
fn compressed_images_every_schema() {
    type Enc = fn(&RgbImage) -> Vec<u8>;
    let cases: [(&str, Enc, u8, bool); 2] = [("png", png, 0, false), ("jpeg", jpeg, 4, true)];
    for (format, enc, tol, use_smooth) in cases {
        let img = |k: i64| if use_smooth { smooth(k) } else { truth(k) };
        let stamp = |k: i64| T0 + k * DT;
        // foxglove protobuf
        let fox_pb: Vec<_> = (0..3)
            .map(|k| {
                let m = pb::CompressedImage {
                    timestamp: Some(pb::Timestamp::from_ns(stamp(k))),
                    frame_id: "cam".into(),
                    data: enc(&img(k)),
                    format: format.into(),
                };
                (0, stamp(k) as u64, m.encode_to_vec())
            })
            .collect();
        // foxglove JSON
        let fox_json: Vec<_> = (0..3)
            .map(|k| {
                let v = serde_json::json!({
                    "timestamp": JsonTime::from_ns(stamp(k)),
                    "frame_id": "cam",
                    "format": format,
                    "data": base64_encode(&enc(&img(k))),
                });
                (0, stamp(k) as u64, v.to_string().into_bytes())
            })
            .collect();
        // ROS 2 CDR
        let ros: Vec<_> = (0..3)
            .map(|k| {
                let data = enc(&img(k));
                let m = cdr::CompressedImage {
                    header: cdr::Header { stamp: cdr::Time::from_ns(stamp(k)).unwrap(), frame_id: "cam" },
                    format,
                    data: &data,
                };
                (0, stamp(k) as u64, m.encode())
            })
            .collect();
        let recordings = [
            (
                topic(
                    "/cam/image",
                    pb::COMPRESSED_IMAGE_NAME,
                    "protobuf",
                    pb::compressed_image_schema_data(),
                    "protobuf",
                ),
                fox_pb,
            ),
            (topic("/cam/image", pb::COMPRESSED_IMAGE_NAME, "jsonschema", b"{}".to_vec(), "json"), fox_json),
            (
                topic(
                    "/cam/image/compressed",
                    ros2::COMPRESSED_IMAGE_NAME,
                    "ros2msg",
                    ros2::compressed_image_definition().into_bytes(),
                    "cdr",
                ),
                ros,
            ),
        ];
        for (t, msgs) in recordings {
            let label = format!("{format} {} {}", t.schema_name, t.message_encoding);
            let imgs = decode_all(&raw_recording(&[t], &msgs, None));
            assert_eq!(imgs.len(), 3, "{label}");
            for (k, got) in imgs.iter().enumerate() {
                assert!(close(got, &img(k as i64), tol), "{label} frame {k}: {:?}", &got.as_raw()[..6]);
            }
        }
    }
}

#[test]
fn foxglove_raw_image_json() {
    for enc in ["rgb8", "bgra8", "mono16"] {
        let msgs: Vec<_> = (0..2)
            .map(|k| {
                let (data, step) = raw_bytes(&truth(k), enc, 1, false);
                let v = serde_json::json!({
                    "timestamp": {"sec": (T0 + k * DT) / 1_000_000_000, "nsec": (T0 + k * DT) % 1_000_000_000},
                    "frame_id": "cam", "width": W, "height": H, "encoding": enc, "step": step,
                    "data": base64_encode(&data),
                });
                (0, (T0 + k * DT) as u64, v.to_string().into_bytes())
            })
            .collect();
        let t = topic("/cam/image", pb::RAW_IMAGE_NAME, "jsonschema", b"{}".to_vec(), "json");
        let imgs = decode_all(&raw_recording(&[t], &msgs, None));
        assert_eq!(imgs.len(), msgs.len(), "{enc}: every message decodes");
        for (k, img) in imgs.iter().enumerate() {
            assert_eq!(*img, expected_rgb(&truth(k as i64), enc), "{enc}");
        }
    }
}

#[test]
fn json_joint_states_are_attached() {
    let img_topic = topic("/cam/image", pb::RAW_IMAGE_NAME, "protobuf", pb::raw_image_schema_data(), "protobuf");
    let js_topic = topic("/joints", "sensor_msgs/msg/JointState", "jsonschema", b"{}".to_vec(), "json");
    let mut msgs = Vec::new();
    for k in 0..3i64 {
        let t = T0 + k * DT;
        let (data, step) = raw_bytes(&truth(k), "rgb8", 0, false);
        let m = pb::RawImage {
            timestamp: Some(pb::Timestamp::from_ns(t)),
            frame_id: "cam".into(),
            width: W,
            height: H,
            encoding: "rgb8".into(),
            step,
            data,
        };
        msgs.push((0, t as u64, m.encode_to_vec()));
        let j = serde_json::json!({"header": {"stamp": {"sec": t / 1_000_000_000, "nanosec": t % 1_000_000_000}, "frame_id": ""},
                                   "name": ["a", "b"], "position": [k as f64, 0.5]});
        msgs.push((1, t as u64 + 1000, j.to_string().into_bytes()));
    }
    let (sets, _) = read(&raw_recording(&[img_topic, js_topic], &msgs, None));
    assert_eq!(sets.len(), 3);
    for (k, s) in sets.iter().enumerate() {
        let j = s.joints.as_ref().unwrap();
        assert_eq!(j.names, ["a", "b"]);
        assert_eq!(j.positions, [k as f64, 0.5]);
    }
}

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// `tests/fixtures/*.mcap` were written by `python/make_fixtures.py` with the official Python
/// writers; `expected.json` holds the RGB pixels each image must decode to.
#[test]
fn python_written_fixtures_decode_to_known_pixels() {
    let expected: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fixtures().join("expected.json")).unwrap()).unwrap();
    let (w, h) = (expected["width"].as_u64().unwrap() as u32, expected["height"].as_u64().unwrap() as u32);
    let t0 = expected["t0"].as_i64().unwrap();
    let dt = expected["dt"].as_i64().unwrap();
    let mut checked = 0;
    for file in ["ros2.mcap", "foxglove.mcap"] {
        let topics: Vec<String> = expected["topics"]
            .as_object()
            .unwrap()
            .keys()
            .filter(|t| {
                (file == "ros2.mcap") != ["/raw/image", "/bgra/image", "/compressed/image"].contains(&t.as_str())
            })
            .cloned()
            .collect();
        let mut reader = FrameSetReader::open(
            fixtures().join(file),
            IngestOptions {
                sync: SyncOptions { cameras: Some(topics.clone()), ..SyncOptions::default() },
                ..IngestOptions::default()
            },
        )
        .unwrap();
        let sets: Vec<_> = reader.by_ref().collect::<Result<_, _>>().unwrap();
        assert_eq!(sets.len(), 3, "{file}: {:?}", reader.stats());
        for (k, s) in sets.iter().enumerate() {
            assert_eq!(s.time_ns, t0 + k as i64 * dt);
            for (topic, view) in topics.iter().zip(&s.views) {
                let want: Vec<u8> = expected["topics"][topic][k]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_u64().unwrap() as u8)
                    .collect();
                assert_eq!((view.image.width(), view.image.height()), (w, h));
                assert_eq!(view.image.as_raw(), want.as_slice(), "{file} {topic} frame {k}");
                checked += 1;
            }
            if file == "ros2.mcap" {
                let j = s.joints.as_ref().expect("joint state");
                let want = &expected["joints"][k];
                assert_eq!(j.names, ["j1", "j2", "j3"]);
                let pos: Vec<f64> = want["positions"].as_array().unwrap().iter().map(|p| p.as_f64().unwrap()).collect();
                assert_eq!(j.positions, pos);
            } else {
                assert!(s.joints.is_none());
            }
        }
    }
    assert_eq!(checked, 3 * 10);
}
