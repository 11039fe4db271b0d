//! Rewrites a recording's images in another format, keeping stamps, joint states, tracked
//! points and metadata — e.g. a `vrm simulate` PNG recording as the JPEG stream of a real
//! ROS 2 camera rig:
//!
//! ```text
//! cargo run --release -p vrm_mcap --example transcode -- IN.mcap OUT.mcap ros2-jpeg [QUALITY] [--offset-ms CAMERA=MS]...
//! ```
//!
//! `--offset-ms side=6` shifts every stamp of camera `side` by 6 ms, as a real camera that is
//! not triggered with the others would be (e.g. to make one-shot captures with jittered stamps).
//!
//! Formats: `png`, `raw`, `ros2` (rgb8), `jpeg` (foxglove.CompressedImage), `ros2-jpeg`
//! (sensor_msgs/msg/CompressedImage); JPEG quality 1–100, default 90. Frame sets are read
//! with the sync's defaults (joints and tracked points not required).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::BufWriter;

use vrm_mcap::{FrameSetReader, ImageFormat, IngestOptions, RecordingWriter, WriterOptions, DEFAULT_JPEG_QUALITY};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut offsets = std::collections::BTreeMap::new();
    while let Some(i) = args.iter().position(|a| a == "--offset-ms") {
        let spec = args.get(i + 1).ok_or("--offset-ms needs CAMERA=MS")?.clone();
        let (cam, ms) = spec.split_once('=').ok_or("--offset-ms needs CAMERA=MS")?;
        offsets.insert(cam.to_owned(), (ms.parse::<f64>()? * 1e6).round() as i64);
        args.drain(i..i + 2);
    }
    if args.len() < 3 {
        return Err(
            "usage: transcode IN.mcap OUT.mcap png|raw|ros2|jpeg|ros2-jpeg [QUALITY] [--offset-ms CAMERA=MS]".into()
        );
    }
    let quality = args.get(3).map(|q| q.parse::<u8>()).transpose()?.unwrap_or(DEFAULT_JPEG_QUALITY);
    let image_format = match args[2].as_str() {
        "png" => ImageFormat::FoxgloveCompressedPng,
        "raw" => ImageFormat::FoxgloveRaw,
        "ros2" => ImageFormat::Ros2Image,
        "jpeg" => ImageFormat::FoxgloveCompressedJpeg(quality),
        "ros2-jpeg" => ImageFormat::Ros2CompressedJpeg(quality),
        other => return Err(format!("unknown format {other:?}").into()),
    };
    let mut options = IngestOptions::default();
    options.sync.require_joints = false;
    options.sync.require_tracked_points = false;
    let mut reader = FrameSetReader::open(&args[0], options)?;
    let out = std::fs::File::create(&args[1])?;
    let mut writer = RecordingWriter::new(BufWriter::new(out), WriterOptions { image_format, ..Default::default() })?;
    for (name, metadata) in reader.stream().metadata().to_vec() {
        writer.write_metadata(&name, metadata)?;
    }
    let mut batch = Vec::with_capacity(256);
    let mut count = 0usize;
    for fs in reader.by_ref() {
        let mut fs = fs?;
        for v in &mut fs.views {
            v.stamp_ns += offsets.get(&v.camera).copied().unwrap_or(0);
        }
        batch.push(fs);
        if batch.len() == 256 {
            writer.write_frame_sets(&batch)?;
            count += batch.len();
            batch.clear();
        }
    }
    writer.write_frame_sets(&batch)?;
    count += batch.len();
    writer.finish()?;
    eprintln!("{count} frame sets written to {} ({:?})", args[1], image_format);
    Ok(())
}
