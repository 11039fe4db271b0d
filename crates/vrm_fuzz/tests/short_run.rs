//! The fuzz targets' short run, on the stable toolchain: each target gets vrm's own messages
//! (written by `vrm_mcap`'s writer in every image format, read back as raw messages; plan
//! requests as the wire types serialize them), which must decode, and thousands of
//! deterministic mutations of them (bit flips, bytes set to edge values, length fields
//! rewritten, truncations, repeats, splices), which must not panic. The long runs are
//! libFuzzer's (`fuzz/`, `scripts/fuzz.sh`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::io::Cursor;

use vrm_core::{FrameSet, JointState, RgbImage, TrackedPoint, View};
use vrm_mcap::{ImageFormat, MessageKind, MessageStream, ReadOptions, RecordingWriter, WriterOptions};
use vrm_pipeline::{PlanRequest, PoseSpec, WireImage};

/// Mutants per seed.
const MUTANTS: usize = 4000;

/// A small deterministic generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn image(w: u32, h: u32, k: u32) -> RgbImage {
    let mut img = RgbImage::filled(w, h, [20, 30, 40]);
    for y in 0..h {
        for x in 0..w {
            if (x + y + k).is_multiple_of(3) {
                img.put(x, y, [200, (x * 20) as u8, (y * 30) as u8]);
            }
        }
    }
    img
}

fn frame_sets() -> Vec<FrameSet> {
    (0..2u32)
        .map(|k| {
            let t = 1_700_000_000_000_000_000 + i64::from(k) * 33_000_000;
            FrameSet {
                time_ns: t,
                views: ["left", "right"]
                    .iter()
                    .map(|c| View {
                        camera: (*c).into(),
                        stamp_ns: t,
                        image: image(16, 12, k),
                        tracked_points: Some(vec![TrackedPoint { link: 1, u: 3.5, v: 4.25, visible: true }]),
                    })
                    .collect(),
                joints: Some(JointState {
                    names: vec!["j1".into(), "j2".into()],
                    positions: vec![0.5, -1.0 - f64::from(k)],
                }),
            }
        })
        .collect()
}

/// Every target's seeds: the raw messages of a recording in each image format, the
/// recordings themselves, and plan requests.
fn seeds() -> BTreeMap<&'static str, Vec<Vec<u8>>> {
    let mut seeds: BTreeMap<&'static str, Vec<Vec<u8>>> = BTreeMap::new();
    for format in [
        ImageFormat::FoxgloveCompressedPng,
        ImageFormat::FoxgloveRaw,
        ImageFormat::Ros2Image,
        ImageFormat::FoxgloveCompressedJpeg(80),
        ImageFormat::Ros2CompressedJpeg(80),
    ] {
        let options = WriterOptions { image_format: format, ..WriterOptions::default() };
        let mut writer = RecordingWriter::new(Cursor::new(Vec::new()), options).unwrap();
        writer.write_frame_sets(&frame_sets()).unwrap();
        let bytes = writer.finish().unwrap().into_inner();
        let stream = MessageStream::new(Cursor::new(bytes.clone()), "seed", ReadOptions::default()).unwrap();
        for message in stream {
            let message = message.unwrap();
            let target = match message.channel.kind {
                Some(MessageKind::Ros2Image) => "ros2_image",
                Some(MessageKind::Ros2CompressedImage) => "ros2_compressed_image",
                Some(MessageKind::FoxgloveRawImageProtobuf) => "foxglove_raw_image",
                Some(MessageKind::FoxgloveCompressedImageProtobuf) => "foxglove_compressed_image",
                Some(MessageKind::Ros2JointState) => "joint_state",
                _ => continue,
            };
            seeds.entry(target).or_default().push(message.data);
        }
        seeds.entry("recording").or_default().push(bytes);
    }
    let img = image(16, 12, 0);
    let requests = [
        PlanRequest {
            start: PoseSpec::Node { node: 3 },
            goal: PoseSpec::Images {
                images: vec![WireImage::rgb8("left", 5, &img), WireImage::rgb8("right", 5, &img)],
            },
            local_planner: Some("lts".into()),
            timeout_ms: Some(250.0),
            id: Some("seed".into()),
        },
        PlanRequest {
            start: PoseSpec::Images { images: vec![WireImage::rgb8("left", 0, &img)] },
            goal: PoseSpec::Node { node: 0 },
            local_planner: None,
            timeout_ms: None,
            id: None,
        },
    ];
    for r in &requests {
        seeds.entry("plan_request").or_default().push(serde_json::to_vec(r).unwrap());
    }
    seeds
}

/// A mutant of `seed` (`other` for splices).
fn mutate(rng: &mut Rng, seed: &[u8], other: &[u8]) -> Vec<u8> {
    let mut m = seed.to_vec();
    let rounds = 1 + rng.below(4);
    for _ in 0..rounds {
        if m.is_empty() {
            m.push(rng.next() as u8);
            continue;
        }
        let at = rng.below(m.len());
        match rng.below(8) {
            0 => m[at] ^= 1 << rng.below(8),
            1 => m[at] = [0x00, 0xff, 0x7f, 0x80][rng.below(4)],
            2 => m[at] = rng.next() as u8,
            3 => {
                // A length or size field: an aligned u32 rewritten with an edge value.
                let at = at & !3;
                if at + 4 <= m.len() {
                    let len = m.len() as u32;
                    let v = [0, 1, 0x7fff_ffff, 0xffff_ffff, len, len.wrapping_add(1), 1 << 20][rng.below(7)];
                    m[at..at + 4].copy_from_slice(&v.to_le_bytes());
                }
            }
            4 => m.truncate(at),
            5 => {
                let end = (at + 1 + rng.below(16)).min(m.len());
                let piece = m[at..end].to_vec();
                m.splice(at..at, piece);
            }
            6 if !other.is_empty() => {
                let from = rng.below(other.len());
                let end = (from + 1 + rng.below(64)).min(other.len());
                let piece = other[from..end].to_vec();
                let to = (at + piece.len()).min(m.len());
                m.splice(at..to, piece);
            }
            _ => {
                // Text inputs: the number around `at` made an edge one (a size past u32, a
                // time past a Duration, a negative count), else a digit made another.
                let number = |b: u8| b.is_ascii_digit() || matches!(b, b'.' | b'e' | b'E' | b'-' | b'+');
                // The numbers of a JSON object: a digit after `:`, `[` or `,`.
                let starts: Vec<usize> =
                    (1..m.len()).filter(|&i| m[i].is_ascii_digit() && matches!(m[i - 1], b':' | b'[' | b',')).collect();
                if !starts.is_empty() && rng.below(2) == 0 {
                    let a = starts[rng.below(starts.len())];
                    let mut b = a;
                    while b < m.len() && number(m[b]) {
                        b += 1;
                    }
                    let edge: &[u8] =
                        [&b"1e300"[..], b"-1", b"0", b"2147483648", b"4294967296", b"18446744073709551616", b"1e-300"]
                            [rng.below(7)];
                    m.splice(a..b, edge.iter().copied());
                } else if m[at].is_ascii_digit() {
                    m[at] = b'0' + rng.below(10) as u8;
                } else {
                    m[at] = rng.next() as u8;
                }
            }
        }
    }
    m
}

#[test]
fn every_target_decodes_vrms_messages_and_survives_their_mutants() {
    let seeds = seeds();
    // `VRM_FUZZ_SEEDS=DIR`: the seeds also written as libFuzzer's corpus, DIR/<target>/seed-N
    // (scripts/fuzz.sh).
    if let Some(dir) = std::env::var_os("VRM_FUZZ_SEEDS") {
        for (name, list) in &seeds {
            let dir = std::path::Path::new(&dir).join(name);
            std::fs::create_dir_all(&dir).unwrap();
            for (i, s) in list.iter().enumerate() {
                std::fs::write(dir.join(format!("seed-{i}")), s).unwrap();
            }
        }
    }
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut report = Vec::new();
    let mut panics = Vec::new();
    for (name, target) in vrm_fuzz::TARGETS {
        let seeds = seeds.get(name).unwrap_or_else(|| panic!("{name}: no seeds"));
        assert!(!seeds.is_empty(), "{name}: no seeds");
        for (i, s) in seeds.iter().enumerate() {
            assert!(target(s), "{name}: seed {i} ({} bytes) does not decode", s.len());
        }
        let (mut inputs, mut decoded) = (0usize, 0usize);
        for (i, s) in seeds.iter().enumerate() {
            let other = &seeds[(i + 1) % seeds.len()];
            for _ in 0..MUTANTS {
                let input = mutate(&mut rng, s, other);
                inputs += 1;
                match std::panic::catch_unwind(|| target(&input)) {
                    Ok(ok) => decoded += usize::from(ok),
                    Err(_) => panics.push(format!("{name}: {}", hex(&input))),
                }
            }
        }
        // Every target's mutants include inputs that decode and inputs that do not: the
        // mutations reach past the first check.
        assert!(decoded > 0 && decoded < inputs, "{name}: {decoded} of {inputs} mutants decoded");
        report.push(format!("{name}: {inputs} inputs, {decoded} decoded"));
    }
    assert!(panics.is_empty(), "{} inputs panicked; the first: {:?}", panics.len(), &panics[..panics.len().min(3)]);
    println!("{}", report.join("\n"));
}

fn hex(data: &[u8]) -> String {
    let shown: String = data.iter().take(96).map(|b| format!("{b:02x}")).collect();
    if data.len() > 96 {
        format!("{shown}… ({} bytes)", data.len())
    } else {
        shown
    }
}
