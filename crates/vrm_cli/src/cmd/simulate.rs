//! `vrm simulate`: render one of the paper's robots into MCAP recordings with ground truth.
//!
//! Writes the roadmap recording (`--out`), and optionally the empty scene (`--background`),
//! the obstacle scene (`--obstacles`) and start/goal query frame sets (`--queries`). Every
//! file is written atomically and is byte-identical for the same scenario, seed and options.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context as _};
use vrm_core::FrameSet;
use vrm_mcap::writer::{ImageFormat, RecordingWriter, WriterOptions};
use vrm_sim::{Scenario, SimFrame, Simulator};

use crate::cmd::Context;
use crate::output::{print_json, print_line, AtomicFile};
use crate::progress;

/// Start of every simulated recording's clock (ns since the Unix epoch).
const EPOCH_NS: i64 = 1_700_000_000_000_000_000;
/// Frame sets rendered per parallel batch.
const BATCH: usize = 256;

/// Arguments of `vrm simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A builtin scenario (planar2, planar3, scara, mobile, crs_a465) or a scenario TOML file.
    pub scenario: String,
    /// Number of random poses in the roadmap recording.
    #[arg(long, default_value_t = 2000)]
    pub samples: usize,
    /// Seed of the poses (and of the pixel noise, when the scenario has any).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The roadmap recording to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the empty scene (background, one noise-free frame set) here.
    #[arg(long)]
    pub background: Option<PathBuf>,
    /// Also write the scenario's obstacle scene (obstacles, no robot) here.
    #[arg(long)]
    pub obstacles: Option<PathBuf>,
    /// Also write collision-free start/goal query frame sets here.
    #[arg(long)]
    pub queries: Option<PathBuf>,
    /// Number of query frame sets (consecutive pairs are start and goal).
    #[arg(long, default_value_t = 4)]
    pub query_count: usize,
    /// Image message type on `/<camera>/image`. Default: `ros2-jpeg` at the scenario's
    /// JPEG quality when its look declares one (cameras that deliver JPEG), else `png`.
    #[arg(long, value_enum)]
    pub image_format: Option<ImageFormatArg>,
    /// JPEG quality (1-100) of `--image-format jpeg` and `ros2-jpeg`. Default: the
    /// scenario's, else 90.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub jpeg_quality: Option<u8>,
    /// How the scene looks: `realistic` (shading, cast shadows, a checker floor, one link
    /// colour with joint covers, no markers, JPEG 85: as `industrial_2cam`) or `flat` (the
    /// flat-shaded, shadowless rendering with markers). Default: the scenario's own.
    #[arg(long, value_enum)]
    pub look: Option<LookArg>,
    /// Override the scenario's pixel noise (standard deviation, in 8-bit levels).
    #[arg(long)]
    pub noise: Option<f64>,
    /// Override every camera's resolution, as WIDTHxHEIGHT (default: the scenario's).
    #[arg(long, value_parser = parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    #[command(flatten)]
    pub motion: MotionArgs,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The image message types the simulator can write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ImageFormatArg {
    /// `foxglove.CompressedImage` (protobuf), PNG.
    Png,
    /// `foxglove.RawImage` (protobuf), rgb8.
    Raw,
    /// ROS 2 `sensor_msgs/msg/Image` (CDR), rgb8.
    Ros2,
    /// `foxglove.CompressedImage` (protobuf), JPEG at `--jpeg-quality`.
    Jpeg,
    /// ROS 2 `sensor_msgs/msg/CompressedImage` (CDR), JPEG at `--jpeg-quality`.
    Ros2Jpeg,
}

/// How the recording's poses follow one another (`vrm simulate`, `vrm eval`).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct MotionArgs {
    /// `random` (independent poses) or `video` (frames along a continuous motion between
    /// random poses, as a video of the robot moving). Default: the scenario's own.
    #[arg(long, value_enum)]
    pub motion: Option<MotionArg>,
    /// Video: the largest revolute joint change between two frames, degrees (default 4).
    #[arg(long)]
    pub joint_step_deg: Option<f64>,
    /// Video: frames the robot holds each pose it reaches (default 0).
    #[arg(long)]
    pub pause_frames: Option<usize>,
    /// Video: cycle through this many poses, as a robot running a program (default 0: a
    /// new random pose each time).
    #[arg(long)]
    pub program_poses: Option<usize>,
    /// Frames per second of the recording (its stamps); default: the scenario's frame
    /// interval (10 fps unless it says otherwise).
    #[arg(long)]
    pub fps: Option<f64>,
}

/// `--motion`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionArg {
    /// Independent random poses.
    Random,
    /// A continuous motion ([`vrm_sim::MotionSpec::Video`]).
    Video,
}

impl MotionArgs {
    /// True when any option is given (the scenario is edited).
    pub fn any(&self) -> bool {
        self.motion.is_some()
            || self.joint_step_deg.is_some()
            || self.pause_frames.is_some()
            || self.program_poses.is_some()
            || self.fps.is_some()
    }

    /// Applies the options to `scenario`; the video options need a video (given here or
    /// by the scenario).
    pub fn apply(&self, scenario: &mut Scenario) -> anyhow::Result<()> {
        match self.motion {
            Some(MotionArg::Random) => scenario.motion = vrm_sim::MotionSpec::Random,
            Some(MotionArg::Video) if !scenario.motion.is_video() => {
                scenario.motion = vrm_sim::MotionSpec::video(vrm_sim::motion::DEFAULT_JOINT_STEP_DEG);
            }
            _ => {}
        }
        let video_options =
            self.joint_step_deg.is_some() || self.pause_frames.is_some() || self.program_poses.is_some();
        match &mut scenario.motion {
            vrm_sim::MotionSpec::Video { joint_step_deg, pause_frames, program_poses, .. } => {
                if let Some(step) = self.joint_step_deg {
                    if !(step.is_finite() && step > 0.0) {
                        bail!("--joint-step-deg must be a positive number of degrees, got {step}");
                    }
                    *joint_step_deg = step;
                }
                if let Some(p) = self.pause_frames {
                    *pause_frames = p;
                }
                if let Some(p) = self.program_poses {
                    *program_poses = p;
                }
            }
            vrm_sim::MotionSpec::Random if video_options => {
                bail!("--joint-step-deg, --pause-frames and --program-poses describe a video: add --motion video");
            }
            vrm_sim::MotionSpec::Random => {}
        }
        if let Some(fps) = self.fps {
            if !(fps.is_finite() && fps > 0.0) {
                bail!("--fps must be a positive number of frames per second, got {fps}");
            }
            scenario.frame_interval_ms = 1000.0 / fps;
        }
        Ok(())
    }
}

/// `--look`: a look for any scenario.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LookArg {
    /// [`vrm_sim::LookSpec::realistic`].
    Realistic,
    /// No look: flat shading, no shadows, markers.
    Flat,
}

impl LookArg {
    /// Sets `scenario`'s look.
    pub fn apply(self, scenario: &mut Scenario) {
        scenario.look = match self {
            LookArg::Realistic => Some(vrm_sim::LookSpec::realistic()),
            LookArg::Flat => None,
        };
    }
}

impl ImageFormatArg {
    /// The writer's image format (JPEG at `quality`).
    pub fn format(self, quality: u8) -> ImageFormat {
        match self {
            ImageFormatArg::Png => ImageFormat::FoxgloveCompressedPng,
            ImageFormatArg::Raw => ImageFormat::FoxgloveRaw,
            ImageFormatArg::Ros2 => ImageFormat::Ros2Image,
            ImageFormatArg::Jpeg => ImageFormat::FoxgloveCompressedJpeg(quality),
            ImageFormatArg::Ros2Jpeg => ImageFormat::Ros2CompressedJpeg(quality),
        }
    }
}

#[derive(Debug, serde::Serialize)]
struct FileSummary {
    role: &'static str,
    path: String,
    frame_sets: usize,
    bytes: u64,
}

#[derive(Debug, serde::Serialize)]
struct Summary {
    scenario: String,
    seed: u64,
    cameras: Vec<String>,
    joints: Vec<String>,
    files: Vec<FileSummary>,
    elapsed_ms: f64,
}

/// Runs `vrm simulate`.
pub fn run(ctx: &Context, args: &Args) -> anyhow::Result<()> {
    if args.samples == 0 {
        bail!("--samples must be at least 1 (a roadmap needs poses)");
    }
    let mut scenario = Scenario::resolve(&args.scenario)?;
    if let Some(sigma) = args.noise {
        if !(sigma.is_finite() && sigma >= 0.0) {
            bail!("--noise must be a finite standard deviation >= 0, got {sigma}");
        }
        scenario.noise_sigma = sigma;
    }
    if let Some((w, h)) = args.resolution {
        scenario.set_resolution(w, h);
    }
    if let Some(look) = args.look {
        look.apply(&mut scenario);
    }
    args.motion.apply(&mut scenario)?;
    // The metadata carries the scenario as simulated: the source text, or the edited one.
    let scenario_toml = if args.noise.is_some() || args.resolution.is_some() || args.look.is_some() || args.motion.any()
    {
        scenario.to_toml()?
    } else {
        scenario.toml_text().to_string()
    };
    let name = scenario.name.clone();
    let sim = Simulator::new(scenario).with_context(|| format!("setting up scenario {}", args.scenario))?;
    let started = Instant::now();
    let joint_names = sim.joint_names();
    let scenario_quality = sim.scenario().jpeg_quality();
    let quality = args.jpeg_quality.or(scenario_quality).unwrap_or(vrm_mcap::writer::DEFAULT_JPEG_QUALITY);
    let image_format = args.image_format.unwrap_or(if scenario_quality.is_some() {
        ImageFormatArg::Ros2Jpeg
    } else {
        ImageFormatArg::Png
    });
    let options = WriterOptions { image_format: image_format.format(quality), ..WriterOptions::default() };
    let mut files = Vec::new();

    let bar = progress::bar(ctx.quiet, args.samples as u64, "rendering");
    let mut frames = sim.frames(args.samples, args.seed);
    let meta = |role: &str| metadata(&sim, args, &scenario_toml, role);
    let written = write_recording(&args.out, options.clone(), &meta("roadmap"), |writer| {
        let mut count = 0;
        loop {
            let batch: Vec<SimFrame> = frames.by_ref().take(BATCH).collect();
            if batch.is_empty() {
                break;
            }
            let sets: Vec<FrameSet> =
                batch.iter().map(|f| f.to_frame_set(sim.frame_time_ns(EPOCH_NS, f.index), &joint_names)).collect();
            writer.write_frame_sets(&sets)?;
            count += sets.len();
            bar.inc(sets.len() as u64);
        }
        Ok(count)
    })?;
    bar.finish_and_clear();
    files.push(summary("roadmap", &args.out, written)?);

    if let Some(path) = &args.background {
        let n = write_recording(path, options.clone(), &meta("background"), |writer| {
            writer.write_frame_sets(&[static_frame_set(sim.render_background())])?;
            Ok(1)
        })?;
        files.push(summary("background", path, n)?);
    }
    if let Some(path) = &args.obstacles {
        let mut meta = meta("obstacles");
        meta.insert(
            "obstacles".into(),
            serde_json::to_string(&sim.scenario().obstacles).context("describing the obstacles")?,
        );
        let n = write_recording(path, options.clone(), &meta, |writer| {
            writer.write_frame_sets(&[static_frame_set(sim.render_obstacles())])?;
            Ok(1)
        })?;
        files.push(summary("obstacles", path, n)?);
    }
    if let Some(path) = &args.queries {
        if args.query_count == 0 {
            bail!("--query-count must be at least 1 when --queries is given");
        }
        let queries = sim
            .queries(args.query_count, args.seed)
            .with_context(|| format!("sampling {} collision-free query poses", args.query_count))?;
        let n = write_recording(path, options.clone(), &meta("queries"), |writer| {
            let sets: Vec<FrameSet> =
                queries.iter().map(|f| f.to_frame_set(sim.frame_time_ns(EPOCH_NS, f.index), &joint_names)).collect();
            writer.write_frame_sets(&sets)?;
            Ok(sets.len())
        })?;
        files.push(summary("queries", path, n)?);
    }

    let result = Summary {
        scenario: name,
        seed: args.seed,
        cameras: sim.camera_names(),
        joints: joint_names.clone(),
        files,
        elapsed_ms: started.elapsed().as_secs_f64() * 1e3,
    };
    if args.json {
        print_json(&result)
    } else {
        for f in &result.files {
            print_line(&format!("{:>10}  {:>6} frame sets  {:>9} bytes  {}", f.role, f.frame_sets, f.bytes, f.path))?;
        }
        print_line(&format!(
            "scenario {} (seed {}), cameras [{}], joints [{}], {:.1} s",
            result.scenario,
            result.seed,
            result.cameras.join(", "),
            result.joints.join(", "),
            result.elapsed_ms / 1e3
        ))
    }
}

pub fn parse_resolution(text: &str) -> Result<(u32, u32), String> {
    let (w, h) =
        text.split_once(['x', 'X']).ok_or_else(|| format!("expected WIDTHxHEIGHT, e.g. 100x100, got {text:?}"))?;
    let parse = |s: &str| s.trim().parse::<u32>().ok().filter(|&v| (1..=8192).contains(&v));
    match (parse(w), parse(h)) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => Err(format!("width and height must be whole numbers from 1 to 8192, got {text:?}")),
    }
}

/// A frame set of a static scene (no robot, so no joints): background or obstacles.
fn static_frame_set(views: Vec<vrm_sim::RenderedView>) -> FrameSet {
    FrameSet {
        time_ns: EPOCH_NS,
        views: views
            .into_iter()
            .map(|v| vrm_core::View { camera: v.camera, stamp_ns: EPOCH_NS, image: v.image, tracked_points: None })
            .collect(),
        joints: None,
    }
}

fn metadata(sim: &Simulator, args: &Args, scenario_toml: &str, role: &str) -> BTreeMap<String, String> {
    let mut meta = BTreeMap::from([
        ("role".to_string(), role.to_string()),
        ("scenario".to_string(), sim.scenario().name.clone()),
        ("scenario_toml".to_string(), scenario_toml.to_string()),
        ("seed".to_string(), args.seed.to_string()),
        ("generator".to_string(), format!("vrm {}", env!("CARGO_PKG_VERSION"))),
        ("joints".to_string(), sim.joint_names().join(",")),
        ("cameras".to_string(), sim.camera_names().join(",")),
    ]);
    // Ground truth a user would otherwise configure: the robot's colours (moving links in
    // link order, then static parts), for link segmentation and background estimation. A
    // scenario with a look is a recording as a camera makes it: one link colour, nothing
    // declared.
    if sim.scenario().look.is_none() {
        if let Ok(colors) = serde_json::to_string(&sim.link_colors()) {
            meta.insert("link_colors".to_string(), colors);
        }
        if let Ok(colors) = serde_json::to_string(&sim.robot_colors()) {
            meta.insert("robot_colors".to_string(), colors);
        }
    }
    if role == "roadmap" {
        meta.insert("samples".to_string(), args.samples.to_string());
    }
    meta
}

fn write_recording(
    path: &Path,
    options: WriterOptions,
    metadata: &BTreeMap<String, String>,
    fill: impl FnOnce(&mut RecordingWriter<&mut std::io::BufWriter<tempfile::NamedTempFile>>) -> anyhow::Result<usize>,
) -> anyhow::Result<usize> {
    let mut file = AtomicFile::create(path)?;
    let count = {
        let mut writer = RecordingWriter::new(file.writer(), options)
            .with_context(|| format!("starting recording {}", path.display()))?;
        writer.write_metadata("vrm.recording", metadata.clone())?;
        let count = fill(&mut writer).with_context(|| format!("writing {}", path.display()))?;
        writer.finish().with_context(|| format!("finishing {}", path.display()))?;
        count
    };
    file.commit()?;
    Ok(count)
}

fn summary(role: &'static str, path: &Path, frame_sets: usize) -> anyhow::Result<FileSummary> {
    let bytes = std::fs::metadata(path).with_context(|| format!("reading the size of {}", path.display()))?.len();
    Ok(FileSummary { role, path: path.display().to_string(), frame_sets, bytes })
}
