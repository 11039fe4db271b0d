//! Real camera rigs, simulated: one-shot captures with jittered stamps, cameras at different
//! rates, files still being written, and large JPEG frames decoded at the scale they are used.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::io::Cursor;
use std::sync::mpsc;
use std::time::Duration;

use crate::common::{frame_sets, read_with, write, T0};
use vrm_core::preprocess::{resize_mask, BackgroundModel, BackgroundSet, MaskResize, PreprocessConfig, Preprocessor};
use vrm_core::{FrameSet, JointState, RgbImage, TrackedPoint, View};
use vrm_mcap::{
    inspect_reader, DecodeOptions, FollowOptions, FrameSetReader, ImageFormat, ImageSizes, IngestOptions,
    InspectOptions, ReadMode, ReadOptions, RecordingWriter, SyncOptions, ToleranceSource, WriterOptions,
};

fn jpeg(format: ImageFormat) -> WriterOptions {
    WriterOptions { image_format: format, ..WriterOptions::default() }
}

/// A one-shot capture: one image per camera, camera `c` stamped `offsets[c]` ms after `t`.
fn one_shot(t: i64, offsets_ms: &[i64], joints: bool) -> FrameSet {
    FrameSet {
        time_ns: t,
        views: offsets_ms
            .iter()
            .enumerate()
            .map(|(c, &ms)| View {
                camera: format!("cam{c}"),
                stamp_ns: t + ms * 1_000_000,
                image: crate::common::pattern(64, 48, t % 7, c),
                tracked_points: None,
            })
            .collect(),
        joints: joints.then(|| JointState { names: vec!["j0".into()], positions: vec![0.5] }),
    }
}

#[test]
fn one_shot_obstacle_start_and_goal_captures_sync_to_one_set() {
    // The second (and third) camera's stamps 1..8 ms off the first's, as real cameras are.
    let cases: &[(&str, &[i64])] =
        &[("obstacles", &[0, 8]), ("start", &[0, 1]), ("goal", &[3, 0]), ("three cameras", &[0, 5, -2])];
    for (i, (role, offsets)) in cases.iter().enumerate() {
        for format in [ImageFormat::Ros2CompressedJpeg(90), ImageFormat::FoxgloveCompressedPng] {
            let t = T0 + i as i64 * 1_000_000_000;
            let set = one_shot(t, offsets, *role != "obstacles");
            let bytes = write(std::slice::from_ref(&set), jpeg(format));
            let (sets, stats) = read_with(&bytes, IngestOptions::default()).unwrap();
            assert_eq!(sets.len(), 1, "{role} {format:?}: {stats:?}");
            assert_eq!(stats.sync.tolerance_ns, 50_000_000, "{role}");
            assert_eq!(stats.sync.tolerance_source, ToleranceSource::Fallback);
            let got: Vec<i64> = sets[0].views.iter().map(|v| v.stamp_ns).collect();
            let want: Vec<i64> = set.views.iter().map(|v| v.stamp_ns).collect();
            assert_eq!(got, want, "{role}");
            assert_eq!(sets[0].time_ns, want[0], "anchored on the first camera");
            assert_eq!(sets[0].joints, set.joints);
            // inspect reports the same, with the tolerance used
            let ins =
                inspect_reader(Cursor::new(bytes.clone()), "one.mcap", &InspectOptions::default(), &mut |_, _| {})
                    .unwrap();
            assert_eq!(ins.sync.complete_sets, 1);
            assert_eq!((ins.sync.tolerance_ns, ins.sync.tolerance_source), (50_000_000, ToleranceSource::Fallback));
            // A caller that knows a tighter tolerance (a roadmap's) passes it as the fallback.
            let tight = IngestOptions {
                sync: SyncOptions { fallback_tolerance_ns: 500_000, ..SyncOptions::default() },
                ..IngestOptions::default()
            };
            let err = read_with(&bytes, tight).unwrap_err().to_string();
            assert!(err.contains("no complete frame set") && err.contains("tolerance 0.500 ms"), "{err}");
        }
    }
    // 60 ms apart is not one capture.
    let bytes = write(&[one_shot(T0, &[0, 60], false)], jpeg(ImageFormat::FoxgloveCompressedPng));
    let err = read_with(&bytes, IngestOptions::default()).unwrap_err().to_string();
    assert!(err.contains("missing camera cam1"), "{err}");
}

#[test]
fn thirty_and_twenty_hz_cameras_pair_nearest_on_the_slow_one() {
    // "fast" at 30 Hz from +2 ms, "slow" at 20 Hz, two seconds, joint states at 100 Hz.
    let fast: Vec<i64> = (0..60).map(|j| T0 + 2_000_000 + j * 100_000_000 / 3).collect();
    let slow: Vec<i64> = (0..40).map(|k| T0 + k * 50_000_000).collect();
    let mut sets = Vec::new();
    let view = |camera: &str, stamp: i64, c: usize| View {
        camera: camera.into(),
        stamp_ns: stamp,
        image: crate::common::pattern(8, 6, (stamp / 1_000_000) % 200, c),
        tracked_points: None,
    };
    let mut events: Vec<(i64, usize)> = fast.iter().map(|&t| (t, 0)).chain(slow.iter().map(|&t| (t, 1))).collect();
    events.extend((0..200).map(|i| (T0 + i * 10_000_000, 2)));
    events.sort();
    for (t, what) in events {
        // A "frame set" per message, so each camera's images keep their own stamps.
        sets.push(match what {
            0 => FrameSet { time_ns: t, views: vec![view("fast", t, 0)], joints: None },
            1 => FrameSet { time_ns: t, views: vec![view("slow", t, 1)], joints: None },
            _ => FrameSet {
                time_ns: t,
                views: vec![],
                joints: Some(JointState { names: vec!["j".into()], positions: vec![(t - T0) as f64 * 1e-9] }),
            },
        });
    }
    let bytes = write(&sets, jpeg(ImageFormat::FoxgloveCompressedPng));
    let (got, stats) = read_with(&bytes, IngestOptions::default()).unwrap();
    // Hand-computed (see sync's unit test): per 100 ms two sets, slow 0 ms + fast 2 ms and
    // slow 50 ms + fast 35.33 ms; fast 68.67 ms is unpaired.
    assert_eq!(stats.sync.anchor, "slow");
    assert_eq!(stats.sync.tolerance_ns, 25_000_000);
    assert_eq!(got.len(), 40);
    assert_eq!(stats.sync.unpaired, BTreeMap::from([("fast".to_owned(), 20)]));
    assert_eq!(stats.sync.dropped_sets, 0);
    for (k, fs) in got.iter().enumerate() {
        let k = k as i64;
        assert_eq!(fs.time_ns, slow[k as usize]);
        let names: Vec<&str> = fs.views.iter().map(|v| v.camera.as_str()).collect();
        assert_eq!(names, ["fast", "slow"]);
        assert_eq!(fs.views[0].stamp_ns, fast[(3 * (k / 2) + k % 2) as usize], "set {k}");
        // the joint state nearest to the anchor's stamp (joints every 10 ms, on the 50 ms grid)
        assert_eq!(fs.joints.as_ref().unwrap().positions[0], (slow[k as usize] - T0) as f64 * 1e-9);
    }
    let ins = inspect_reader(Cursor::new(bytes), "rates.mcap", &InspectOptions::default(), &mut |_, _| {}).unwrap();
    assert_eq!(ins.sync.complete_sets, 40);
    assert_eq!(ins.sync.anchor, "slow");
    assert_eq!(ins.sync.frame_interval_ns.get("slow"), Some(&50_000_000));
}

#[test]
fn a_camera_first_seen_after_the_warm_up_is_found_when_reading_linearly() {
    // Camera "late" starts after 300 messages (150 frame sets of "early" + joints); the file is
    // read linearly, as one without a summary is.
    let mut sets = frame_sets(160, &["early", "late"], 4, 4, true, false);
    for s in &mut sets[..150] {
        s.views.truncate(1);
    }
    let bytes = write(&sets, WriterOptions { chunk_size: 2048, ..WriterOptions::default() });
    let linear = IngestOptions {
        read: ReadOptions { force_linear: true, ..ReadOptions::default() },
        ..IngestOptions::default()
    };
    let (got, stats) = read_with(&bytes, linear).unwrap();
    assert_eq!(stats.mode, Some(ReadMode::Linear));
    assert_eq!(stats.sync.cameras, ["early", "late"]);
    assert!(stats.ignored_image_topics.is_empty(), "{:?}", stats.ignored_image_topics);
    assert_eq!(got, sets[150..]);
    assert_eq!(stats.sync.dropped_by_reason.get("missing camera late"), Some(&150));
}

/// Writes `sets` to `file` in parts, flushing after each and waiting (bounded) until `ready(i)`
/// says the reader has consumed enough of part `i`; true when every wait was satisfied.
/// Without `flush`, each pause leaves a chunk half written (its length still the writer's
/// placeholder) at the end of the file.
fn write_in_parts<W: std::io::Write + std::io::Seek>(
    file: W,
    sets: Vec<FrameSet>,
    parts: usize,
    options: WriterOptions,
    flush: bool,
    progress: &mpsc::Receiver<usize>,
    needed: impl Fn(usize) -> usize,
) -> bool {
    let mut w = RecordingWriter::new(file, options).unwrap();
    let per = sets.len().div_ceil(parts);
    let mut ok = true;
    for (i, part) in sets.chunks(per).enumerate() {
        w.write_frame_sets(part).unwrap();
        if flush {
            w.flush().unwrap();
        }
        if i + 1 < parts {
            // Guard against a reader that does not follow: give up after a minute (then the
            // test fails on `ok`), never wait on time otherwise.
            loop {
                match progress.recv_timeout(Duration::from_secs(60)) {
                    Ok(n) if n >= needed(i) => break,
                    Ok(_) => {}
                    Err(_) => {
                        ok = false;
                        break;
                    }
                }
            }
        }
    }
    w.finish().unwrap();
    ok
}

fn follow() -> ReadOptions {
    ReadOptions {
        follow: Some(FollowOptions { poll_interval: Duration::from_millis(2), quiet_period: Duration::from_secs(60) }),
        ..ReadOptions::default()
    }
}

#[test]
fn a_file_grown_while_the_follow_reader_reads_it_is_read_whole() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("growing.mcap");
    let sets = frame_sets(90, &["a", "b"], 8, 8, true, true);
    let file = std::fs::File::create(&path).unwrap();
    let (tx, rx) = mpsc::channel();
    let to_write = sets.clone();
    // Part i holds sets 30i..30i+30; the writer adds part i+1 only once the reader has
    // delivered 15 sets of part i: the reader must be reading a file that is still growing.
    // Unbuffered and not flushed: every pause leaves a chunk in progress at the end of the file.
    let options = WriterOptions { chunk_size: 4096, ..WriterOptions::default() };
    let writer = std::thread::spawn(move || write_in_parts(file, to_write, 3, options, false, &rx, |i| 30 * i + 15));
    let mut reader = FrameSetReader::open(&path, IngestOptions { read: follow(), ..IngestOptions::default() }).unwrap();
    let mut got = Vec::new();
    for fs in reader.by_ref() {
        got.push(fs.unwrap());
        let _ = tx.send(got.len());
    }
    assert!(writer.join().unwrap(), "the reader did not deliver sets while the file was growing");
    assert_eq!(got.len(), 90);
    assert_eq!(got, sets);
    let stats = reader.stats();
    assert_eq!(stats.mode, Some(ReadMode::Linear));
    assert!(stats.diagnostics.is_empty(), "{:?}", stats.diagnostics);
    assert_eq!(stats.sync.tolerance_source, ToleranceSource::Measured);
}

#[test]
fn a_file_grown_while_inspect_follows_it_is_read_whole() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("growing.mcap");
    let sets = frame_sets(300, &["a", "b"], 4, 4, true, false);
    let file = std::fs::File::create(&path).unwrap();
    let (tx, rx) = mpsc::channel();
    let to_write = sets.clone();
    // 3 parts of 100 sets (300 messages each); inspect reports progress every 256 messages:
    // the writer waits for the first report before part 2 and the second before part 3.
    let options = WriterOptions { chunk_size: 8192, ..WriterOptions::default() };
    let file = std::io::BufWriter::new(file);
    let writer = std::thread::spawn(move || write_in_parts(file, to_write, 3, options, true, &rx, |i| i + 1));
    let options = InspectOptions { read: follow(), ..InspectOptions::default() };
    let mut calls = 0usize;
    let ins = vrm_mcap::inspect(&path, &options, &mut |_, _| {
        calls += 1;
        let _ = tx.send(calls);
    })
    .unwrap();
    assert!(writer.join().unwrap(), "inspect did not read while the file was growing");
    assert_eq!(ins.sync.complete_sets, 300);
    assert_eq!(ins.cameras.iter().map(|c| c.frames).collect::<Vec<_>>(), [300, 300]);
    assert_eq!(ins.topics.iter().map(|t| t.message_count).sum::<u64>(), 900);
    assert!(ins.diagnostics.is_empty(), "{:?}", ins.diagnostics);
}

#[test]
fn following_a_file_that_stops_growing_ends_after_the_quiet_period() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("stalled.mcap");
    let sets = frame_sets(20, &["a"], 4, 4, false, false);
    let mut w = RecordingWriter::new(std::fs::File::create(&path).unwrap(), WriterOptions::default()).unwrap();
    w.write_frame_sets(&sets).unwrap();
    w.flush().unwrap();
    // The writer never finishes (no footer): the follower stops after the quiet period.
    let read = ReadOptions {
        follow: Some(FollowOptions {
            poll_interval: Duration::from_millis(1),
            quiet_period: Duration::from_millis(50),
        }),
        ..ReadOptions::default()
    };
    let mut reader = FrameSetReader::open(&path, IngestOptions { read, ..IngestOptions::default() }).unwrap();
    let got: Vec<FrameSet> = reader.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(got, sets);
    drop(w);
}

/// Tracked points in the decoded image's pixels; sizes per camera.
#[test]
fn jpeg_is_decoded_at_the_dct_scale_of_the_working_size() {
    let (w, h) = (640u32, 480u32);
    let points = vec![TrackedPoint { link: 0, u: 320.0, v: 100.0, visible: true }];
    let sets: Vec<FrameSet> = (0..4i64)
        .map(|k| FrameSet {
            time_ns: T0 + k * 100_000_000,
            views: ["jpg"]
                .iter()
                .map(|c| View {
                    camera: (*c).into(),
                    stamp_ns: T0 + k * 100_000_000,
                    image: crate::common::pattern(w, h, k, 0),
                    tracked_points: Some(points.clone()),
                })
                .collect(),
            joints: None,
        })
        .collect();
    for format in [ImageFormat::FoxgloveCompressedJpeg(90), ImageFormat::Ros2CompressedJpeg(90)] {
        let bytes = write(&sets, jpeg(format));
        for (working, decoded) in [
            ((100, 100), (160, 120)),
            ((320, 240), (320, 240)),
            ((80, 60), (80, 60)),
            ((10, 10), (80, 60)),
            ((321, 10), (640, 480)),
        ] {
            let options =
                IngestOptions { decode: DecodeOptions::working_size(working.0, working.1), ..Default::default() };
            let (got, stats) = read_with(&bytes, options).unwrap();
            assert_eq!(stats.image_sizes.get("jpg"), Some(&ImageSizes { source: (w, h), decoded }), "{working:?}");
            let img = &got[0].views[0].image;
            assert_eq!((img.width(), img.height()), decoded);
            let p = got[0].views[0].tracked_points.as_ref().unwrap()[0];
            let s = decoded.0 as f32 / w as f32;
            assert_eq!((p.u, p.v), (320.0 * s, 100.0 * s), "{working:?}");
        }
        // Full decode by default; per-camera sizes override the common one.
        let (got, _) = read_with(&bytes, IngestOptions::default()).unwrap();
        assert_eq!(
            (got[0].views[0].image.width(), got[0].views[0].tracked_points.as_ref().unwrap()[0].u),
            (640, 320.0)
        );
        let mut decode = DecodeOptions::working_size(100, 100);
        decode.camera_working_size.insert("jpg".into(), (320, 240));
        let (got, _) = read_with(&bytes, IngestOptions { decode, ..Default::default() }).unwrap();
        assert_eq!(got[0].views[0].image.width(), 320);
        // The pipeline's call, and the opt-out.
        let (got, _) = read_with(&bytes, IngestOptions::default().at_working_size(100, 100)).unwrap();
        assert_eq!(got[0].views[0].image.width(), 160);
        let mut full = IngestOptions::default().at_working_size(100, 100);
        full.decode.full_decode = true;
        let (got, _) = read_with(&bytes, full).unwrap();
        assert_eq!(got[0].views[0].image.width(), 640);
    }
    // PNG is decoded in full whatever the working size.
    let bytes = write(&sets, jpeg(ImageFormat::FoxgloveCompressedPng));
    let options = IngestOptions { decode: DecodeOptions::working_size(100, 100), ..Default::default() };
    let (got, stats) = read_with(&bytes, options).unwrap();
    assert_eq!(got, sets);
    assert_eq!(stats.image_sizes.get("jpg"), Some(&ImageSizes { source: (w, h), decoded: (w, h) }));
}

/// Mean mask IoU against the simulator's truth (planar3 at 640×480, JPEG q90, working size
/// 100×100) with `decode`; with `average_to`, every decoded image is first area-averaged to that
/// size (the baseline a DCT-scaled decode replaces). Also returns the decoded size.
fn mean_iou(decode: DecodeOptions, average_to: Option<(u32, u32)>) -> (f64, (u32, u32)) {
    mean_iou_at(decode, average_to, &PreprocessConfig::fixed(100, 100), (100, 100))
}

/// [`mean_iou`] preprocessed with `config`, against the truth averaged (majority) to `working`.
fn mean_iou_at(
    decode: DecodeOptions,
    average_to: Option<(u32, u32)>,
    config: &PreprocessConfig,
    working: (u32, u32),
) -> (f64, (u32, u32)) {
    let mut scenario = vrm_sim::Scenario::resolve("planar3").unwrap();
    scenario.set_resolution(640, 480);
    let sim = vrm_sim::Simulator::new(scenario).unwrap();
    let names = sim.joint_names();
    let frames: Vec<vrm_sim::SimFrame> = sim.frames(24, 7).collect();
    let sets: Vec<FrameSet> =
        frames.iter().map(|f| f.to_frame_set(T0 + f.index as i64 * 100_000_000, &names)).collect();
    let background = FrameSet {
        time_ns: T0,
        views: sim
            .render_background()
            .into_iter()
            .map(|v| View { camera: v.camera, stamp_ns: T0, image: v.image, tracked_points: None })
            .collect(),
        joints: None,
    };
    let format = jpeg(ImageFormat::FoxgloveCompressedJpeg(90));
    let options = IngestOptions { decode, ..Default::default() };
    let average = |img: &RgbImage| match average_to {
        Some((w, h)) => vrm_core::preprocess::resize_area(img, w, h),
        None => img.clone(),
    };
    let (bg, _) = read_with(&write(&[background], format.clone()), options.clone()).unwrap();
    let mut models = BackgroundSet::new();
    for v in &bg[0].views {
        models.insert(v.camera.clone(), BackgroundModel::from_image(average(&v.image)));
    }
    let pre = Preprocessor::new(config.clone(), models).unwrap();
    let (read, stats) = read_with(&write(&sets, format), options).unwrap();
    assert_eq!(read.len(), frames.len());
    let mut total = 0.0;
    let mut n = 0.0;
    for (fs, frame) in read.iter().zip(&frames) {
        for (view, truth) in fs.views.iter().zip(&frame.views) {
            let mask = pre.foreground_mask(&view.camera, &average(&view.image)).unwrap();
            assert_eq!((mask.width(), mask.height()), working);
            let truth = resize_mask(&truth.robot_mask, working.0, working.1, MaskResize::Majority);
            total += mask.iou(&truth);
            n += 1.0;
        }
    }
    (total / n, stats.image_sizes.values().next().unwrap().decoded)
}

#[test]
fn masks_from_dct_scaled_jpeg_against_the_truth() {
    let (full, full_size) = mean_iou(DecodeOptions::default(), None);
    let (averaged, _) = mean_iou(DecodeOptions::default(), Some((160, 120)));
    let (quarter, quarter_size) = mean_iou(DecodeOptions::working_size(100, 100), None);
    let (half, half_size) = mean_iou(DecodeOptions { oversampling: 2, ..DecodeOptions::working_size(100, 100) }, None);
    eprintln!(
        "mask IoU vs truth, 640x480 JPEG q90 used at 100x100: full decode {full:.4}; full decode averaged to \
         160x120 {averaged:.4}; DCT-scaled to {quarter_size:?} {quarter:.4}; DCT-scaled to {half_size:?} {half:.4}"
    );
    assert_eq!((full_size, quarter_size, half_size), ((640, 480), (160, 120), (320, 240)));
    assert!(full > 0.8, "full decoding: IoU {full}");
    // Decoding at 1/2 (oversampling 2) is as accurate as decoding in full.
    assert!(half >= full - 0.01, "{half} vs {full}");
    // Decoding at 1/4 is as accurate as the exact area average to the same size, and loses
    // only what the second resize to the working size loses.
    assert!((quarter - averaged).abs() <= 0.01, "{quarter} vs {averaged}");
    assert!(quarter >= full - 0.03, "{quarter} vs {full}");
}

/// The default working size (each camera native, capped at a long side of 128): a 640×480
/// JPEG camera is worked at 128×96 (4:3 kept), decoded in full (the factor 5 has no DCT scale)
/// and averaged to exactly that size while reading; its masks match the truth at 128×96 as
/// well as those of a full decode preprocessed later.
#[test]
fn native_working_size_of_a_640x480_jpeg_camera() {
    let config = PreprocessConfig::default();
    let native = IngestOptions::default().for_preprocess(&config).decode;
    let (full, full_size) = mean_iou_at(DecodeOptions::default(), None, &config, (128, 96));
    let (scaled, scaled_size) = mean_iou_at(native, None, &config, (128, 96));
    eprintln!("mask IoU vs truth at 128x96, 640x480 JPEG q90: full decode {full:.4}; native decode {scaled:.4}");
    assert_eq!((full_size, scaled_size), ((640, 480), (128, 96)));
    assert!(full > 0.8, "full decoding: IoU {full}");
    assert!((scaled - full).abs() <= 0.005, "{scaled} vs {full}");
}

/// Native decoding of one camera, tracked points at the decoded size, and a camera whose
/// images are not the expected size: an error naming the camera and both sizes.
#[test]
fn native_decode_and_the_camera_size_check() {
    let (w, h) = (640u32, 480u32);
    let points = vec![TrackedPoint { link: 0, u: 320.0, v: 100.0, visible: true }];
    let sets: Vec<FrameSet> = (0..3i64)
        .map(|k| FrameSet {
            time_ns: T0 + k * 100_000_000,
            views: vec![View {
                camera: "jpg".into(),
                stamp_ns: T0 + k * 100_000_000,
                image: crate::common::pattern(w, h, k, 0),
                tracked_points: Some(points.clone()),
            }],
            joints: None,
        })
        .collect();
    let native = IngestOptions::default().for_preprocess(&PreprocessConfig::default());
    let bytes = write(&sets, jpeg(ImageFormat::FoxgloveCompressedJpeg(90)));
    let (got, stats) = read_with(&bytes, native.clone()).unwrap();
    assert_eq!(stats.image_sizes.get("jpg"), Some(&ImageSizes { source: (w, h), decoded: (128, 96) }));
    let view = &got[0].views[0];
    assert_eq!((view.image.width(), view.image.height()), (128, 96));
    assert_eq!(view.tracked_points.as_ref().unwrap()[0].u, 64.0);
    // The decoded image is the exact area average of the full decode.
    let full = read_with(&bytes, IngestOptions::default()).unwrap().0;
    assert_eq!(view.image, vrm_core::preprocess::resize_area(&full[0].views[0].image, 128, 96));
    // PNG stays at its own size (the preprocessing averages it down).
    let png = write(&sets, jpeg(ImageFormat::FoxgloveCompressedPng));
    let (got, _) = read_with(&png, native.clone()).unwrap();
    assert_eq!(got, sets);
    // The expected size passes; another is an error naming the camera and both sizes.
    let mut checked = native;
    checked.decode.camera_source_size.insert("jpg".into(), (640, 480));
    assert!(read_with(&bytes, checked.clone()).is_ok());
    checked.decode.camera_source_size.insert("jpg".into(), (320, 240));
    let err = read_with(&bytes, checked).unwrap_err().to_string();
    assert!(err.contains("camera `jpg` image is 640x480, but the camera is 320x240 (worked at 106x80)"), "{err}");
}

#[test]
fn jpeg_scale_rule() {
    use vrm_core::preprocess::WorkingSize;
    use vrm_mcap::decode::{jpeg_scale_denominator, jpeg_scaled_size as size, JpegTarget};
    let t = |width, height, oversampling| {
        Some(JpegTarget { working_size: WorkingSize::Fixed { width, height }, oversampling })
    };
    let d = |w, h, target| jpeg_scale_denominator(w, h, target);
    assert_eq!(d(640, 480, None), 1);
    // Native: the largest scale dividing the downscaling factor.
    let native = Some(JpegTarget { working_size: WorkingSize::Native { max_side: 128 }, oversampling: 1 });
    assert_eq!([d(640, 480, native), d(1280, 720, native), d(1024, 768, native), d(100, 100, native)], [1, 2, 8, 1]);
    assert_eq!([d(512, 384, native), d(1920, 1080, native)], [4, 1]);
    assert_eq!(d(640, 480, t(100, 100, 1)), 4);
    assert_eq!(d(640, 480, t(100, 100, 2)), 2);
    assert_eq!(d(640, 480, t(100, 100, 4)), 1);
    assert_eq!(d(640, 480, t(320, 240, 1)), 2);
    assert_eq!(d(640, 480, t(160, 120, 2)), 4, "exact sizes need no oversampling");
    assert_eq!(d(640, 480, t(321, 240, 1)), 1);
    assert_eq!(d(640, 480, t(1, 1, 1)), 8);
    assert_eq!(d(645, 485, t(81, 61, 1)), 8);
    assert_eq!(size(645, 485, 8), (81, 61));
    assert_eq!(size(645, 485, 2), (323, 243));
    // An odd size decodes at the scale too (sizes rounded up), colour and grey JPEG alike.
    let img = RgbImage::filled(645, 485, [90, 120, 200]);
    let data = vrm_mcap::writer::encode_jpeg(&img, 90).unwrap();
    let out = vrm_mcap::decode::decode_compressed_scaled("jpeg", &data, t(100, 100, 1)).unwrap();
    assert_eq!((out.image.width(), out.image.height(), out.source_size), (162, 122, (645, 485)));
    assert!(out.image.as_raw().chunks(3).all(|p| p.iter().zip([90u8, 120, 200]).all(|(a, b)| a.abs_diff(b) <= 3)));
    let mut grey = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut grey, 90)
        .encode(&vec![77u8; 645 * 485], 645, 485, image::ExtendedColorType::L8)
        .unwrap();
    let out = vrm_mcap::decode::decode_compressed_scaled("jpeg", &grey, t(100, 100, 1)).unwrap();
    assert_eq!((out.image.width(), out.image.height()), (162, 122));
    assert!(out.image.as_raw().iter().all(|&v| v.abs_diff(77) <= 2));
}
