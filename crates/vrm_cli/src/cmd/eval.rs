//! `vrm eval`: measures the method against the simulator's ground truth. The
//! experiments are `vrm_eval`'s; this module parses their options, prints their reports
//! and writes their files (tables, CSV, plots, OMPL logs, mask pictures, `.rrd`).

use anyhow::Context as _;
use vrm_core::features::Metric;
use vrm_core::plan::Validation;
use vrm_eval::plan::{Evaluation, Options, Report};
use vrm_sim::Scenario;

use crate::cmd::plan::{local_planner_help, local_planner_long_help, SweepArgs};
use crate::cmd::Context;
use crate::output::{print_json, print_line};
use crate::progress::EvalProgress;

mod density;
mod plot;
mod table3;
mod torus;

/// Arguments of `vrm eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

/// What to evaluate.
#[derive(Debug, clap::Subcommand)]
pub enum What {
    /// Plans between random start and goal images on a simulated scenario with obstacles,
    /// judged by a joint-space planner and the gold-standard edge check on the true geometry.
    Plan(Box<PlanArgs>),
    /// The paper's Table III: bad edges left by each local planner under each metric
    /// (planar 3-link arm, gold standard at 1°), beside the paper's values.
    Table3(table3::Table3Args),
    /// The unsafe-edge fraction against the number of samples, per metric and local
    /// planner (the paper's empirical-analysis figure): CSV and PNG plots.
    Density(density::DensityArgs),
    /// The 2-link arm's torus (the paper's Fig. 1): graph vs torus geodesics (Spearman),
    /// the DOF and scree plot, a 3-D Isomap embedding (CSV, PLY, PNG, .rrd).
    Torus(torus::TorusArgs),
}

/// Arguments of `vrm eval plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// A built-in scenario (planar2, planar3, scara, mobile, crs_a465) or a scenario file.
    pub scenario: String,
    /// Roadmap nodes (simulated frame sets).
    #[arg(long, default_value_t = 5000)]
    pub samples: usize,
    /// Random start/goal pairs.
    #[arg(long, default_value_t = 50)]
    pub pairs: usize,
    /// Seed of the roadmap's frames; the pairs use a stream derived from it.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The roadmap's metric.
    #[arg(long, default_value = "rp-l2")]
    pub metric: Metric,
    /// Neighbours per node, and nodes the start and goal are attached to.
    #[arg(long, default_value_t = 10)]
    pub k: usize,
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "none,lts,itp,jnst,vitp,gold",
        help = local_planner_help("Local planners to compare", &vrm_eval::plan::EXTRA),
        long_help = local_planner_long_help("Local planners to compare", &vrm_eval::plan::EXTRA)
    )]
    pub local_planners: Vec<String>,
    /// The scene's look (as `vrm simulate --look`); default: the scenario's own.
    #[arg(long, value_enum)]
    pub look: Option<crate::cmd::simulate::LookArg>,
    #[command(flatten)]
    pub motion: crate::cmd::simulate::MotionArgs,
    /// Foreground without the shadow test (pixels of the background's colour, darker, stay
    /// foreground): the comparison for the shadow test's effect.
    #[arg(long)]
    pub no_shadow_test: bool,
    /// Cell size of the reference planner's joint-space grid, degrees.
    #[arg(long, default_value_t = 3.0)]
    pub grid_deg: f64,
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Do not tell the image local planners which joints have limits (by default they
    /// are told, as a URDF's limit tags would: see `vrm plan --limited-joints`).
    #[arg(long)]
    pub no_joint_limits: bool,
    /// Validate every edge before searching instead of lazily.
    #[arg(long)]
    pub eager: bool,
    /// The cameras as a user's recording has them: every image (frames, background,
    /// obstacles, queries) through a JPEG encode at this quality and the decode `vrm build`
    /// does, as for `vrm simulate --image-format jpeg --jpeg-quality Q`. Default: the
    /// scenario's look's JPEG quality when it declares one, else the rendered pixels (what PNG
    /// and raw recordings carry).
    #[arg(long, value_name = "Q", value_parser = clap::value_parser!(u8).range(1..=100))]
    pub jpeg_quality: Option<u8>,
    /// Override the scenario's pixel noise (standard deviation, in 8-bit levels).
    #[arg(long, value_name = "SIGMA")]
    pub noise: Option<f64>,
    /// Override every camera's resolution, WIDTHxHEIGHT (e.g. 128x96 for 4:3, or 640x480,
    /// which the default preprocessing works at 128x96).
    #[arg(long, value_parser = crate::cmd::simulate::parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    /// Run the evaluation once per camera format and print one matrix: a comma-separated
    /// list of `rendered` (the scenario's own cameras, as PNG), `jpegQ` (JPEG at quality
    /// Q), `WxH` (every camera at that size), `noiseS` (pixel noise σ = S), `random` or
    /// `video` / `videoD` (the recording's motion, D degrees a frame), joined by `+` (e.g.
    /// `rendered,jpeg75+128x96,jpeg90+640x480,noise3,video4`); each row on top of the
    /// options above.
    #[arg(long, value_delimiter = ',', value_parser = parse_format)]
    pub formats: Vec<Format>,
    /// Nearest nodes of each query pose for the visual IK figures (as `vrm ik --k`).
    #[arg(long, default_value_t = 6)]
    pub ik_k: usize,
    /// The blurs the DOF estimate reads the scree at (σ as fractions of each view's longer
    /// side; the report lists every one's scree). Default: the build's.
    #[arg(long, value_delimiter = ',')]
    pub dimension_blurs: Option<Vec<f64>>,
    /// A blur counts in the DOF estimate up to this many neighbour shifts (0: every blur
    /// counts), to recalibrate the rule on the reported screes. Default: the build's.
    #[arg(long, value_name = "SHIFTS")]
    pub dimension_blur_cap: Option<f64>,
    /// The DOF estimate's neighbourhoods on a video (as `vrm build --dimension-window`).
    #[arg(long, default_value = "auto", value_parser = crate::cmd::build::parse_dimension_window)]
    pub dimension_window: vrm_core::roadmap::DimensionWindow,
    /// Print the report as one JSON object (with every pair's outcome).
    #[arg(long)]
    pub json: bool,
    /// Also write the runs as an OMPL benchmark log (one planner per local planner, one
    /// run per pair), for `ompl_benchmark_statistics` and Planner Arena.
    #[arg(long, value_name = "FILE")]
    pub ompl_log: Option<std::path::PathBuf>,
    /// Also write PNG pictures of the masks into this directory: the first query poses'
    /// renders beside vrm's foreground against the true robot mask and its cast shadow,
    /// and the obstacle images beside the obstacle masks against the true obstacles.
    #[arg(long, value_name = "DIR")]
    pub mask_pictures: Option<std::path::PathBuf>,
    #[command(flatten)]
    pub rerun: vrm_rerun::RerunOutput,
}

/// One camera format of `--formats`: overrides of the codec, the resolution and the noise.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Format {
    /// As given.
    pub name: String,
    /// JPEG quality.
    pub jpeg_quality: Option<u8>,
    /// Every camera's resolution.
    pub resolution: Option<(u32, u32)>,
    /// Pixel noise.
    pub noise: Option<f64>,
    /// Independent poses or a video.
    pub motion: Option<crate::cmd::simulate::MotionArg>,
    /// A video's largest joint change between frames, degrees.
    pub joint_step_deg: Option<f64>,
}

/// Parses one `--formats` item (see [`PlanArgs::formats`]).
fn parse_format(text: &str) -> Result<Format, String> {
    let mut f = Format { name: text.to_string(), ..Format::default() };
    for part in text.split('+') {
        if part == "rendered" || part == "png" {
        } else if let Some(q) = part.strip_prefix("jpeg") {
            let q: u8 = q.parse().map_err(|_| format!("{part:?}: jpeg needs a quality 1-100, e.g. jpeg75"))?;
            if !(1..=100).contains(&q) {
                return Err(format!("{part:?}: JPEG quality must be 1-100"));
            }
            f.jpeg_quality = Some(q);
        } else if let Some(sigma) = part.strip_prefix("noise") {
            let sigma: f64 = sigma.parse().map_err(|_| format!("{part:?}: noise needs a σ, e.g. noise3"))?;
            if !(sigma.is_finite() && sigma >= 0.0) {
                return Err(format!("{part:?}: noise σ must be finite and >= 0"));
            }
            f.noise = Some(sigma);
        } else if part == "random" {
            f.motion = Some(crate::cmd::simulate::MotionArg::Random);
        } else if let Some(step) = part.strip_prefix("video") {
            f.motion = Some(crate::cmd::simulate::MotionArg::Video);
            if !step.is_empty() {
                let step: f64 = step
                    .parse()
                    .map_err(|_| format!("{part:?}: video takes degrees a frame, e.g. video4 (or video alone)"))?;
                if !(step.is_finite() && step > 0.0) {
                    return Err(format!("{part:?}: a video's degrees a frame must be positive"));
                }
                f.joint_step_deg = Some(step);
            }
        } else if part.contains('x') {
            f.resolution = Some(crate::cmd::simulate::parse_resolution(part)?);
        } else {
            return Err(format!(
                "{part:?}: not a format (rendered, jpegQ, WxH, noiseS, random, video or videoD, joined by +)"
            ));
        }
    }
    Ok(f)
}

/// Runs `vrm eval`.
pub fn run(ctx: &Context, args: &Args) -> anyhow::Result<()> {
    match &args.what {
        What::Plan(a) => run_plan(ctx, a),
        What::Table3(a) => table3::run(ctx, a),
        What::Density(a) => density::run(ctx, a),
        What::Torus(a) => torus::run(ctx, a),
    }
}

fn run_plan(ctx: &Context, args: &PlanArgs) -> anyhow::Result<()> {
    if args.formats.is_empty() {
        let evaluation = evaluate(ctx, args, None)?;
        if let Some(path) = &args.ompl_log {
            write_ompl_log(path, &options(args, None)?, &evaluation)?;
        }
        if let Some(rerun) = vrm_rerun::RerunObserver::from_output(&args.rerun, "vrm eval plan", false)? {
            let (roadmap, checker) = (evaluation.state.roadmap(), evaluation.state.checker());
            rerun.log_roadmap(roadmap, true)?;
            rerun.logger().log_obstacles(checker.obstacles().masks())?;
            rerun.logger().log_statuses(checker.statuses())?;
            rerun.finish()?;
        }
        if args.json {
            return print_json(&evaluation.report);
        }
        return print_text(&evaluation.report);
    }
    anyhow::ensure!(
        args.ompl_log.is_none() && !args.rerun.is_enabled(),
        "--ompl-log and the Rerun outputs log one run: give them without --formats"
    );
    let mut reports = Vec::with_capacity(args.formats.len());
    for f in &args.formats {
        let row = PlanArgs {
            jpeg_quality: f.jpeg_quality.or(args.jpeg_quality),
            resolution: f.resolution.or(args.resolution),
            noise: f.noise.or(args.noise),
            formats: Vec::new(),
            local_planners: args.local_planners.clone(),
            scenario: args.scenario.clone(),
            ompl_log: None,
            mask_pictures: args.mask_pictures.as_ref().map(|d| d.join(&f.name)),
            rerun: vrm_rerun::RerunOutput::default(),
            sweep: args.sweep.clone(),
            dimension_blurs: args.dimension_blurs.clone(),
            motion: match f.motion {
                Some(motion) => crate::cmd::simulate::MotionArgs {
                    motion: Some(motion),
                    joint_step_deg: f.joint_step_deg.or(args.motion.joint_step_deg),
                    ..args.motion.clone()
                },
                None => args.motion.clone(),
            },
            ..*args
        };
        let report = evaluate(ctx, &row, Some(&f.name))?.report;
        if !args.json {
            print_line(&format!("== format {} ==", f.name))?;
            print_text(&report)?;
        }
        reports.push(report);
    }
    if args.json {
        return print_json(&reports);
    }
    print_matrix(&reports)
}

/// The number of query poses whose mask pictures `--mask-pictures` writes.
const MASK_PICTURES: usize = 4;

/// The evaluation's options from the command line: the scenario with its overrides.
fn options(args: &PlanArgs, format: Option<&str>) -> anyhow::Result<Options> {
    let mut scenario = Scenario::resolve(&args.scenario)?;
    if let Some(sigma) = args.noise {
        anyhow::ensure!(
            sigma.is_finite() && sigma >= 0.0,
            "--noise must be a finite standard deviation >= 0, got {sigma}"
        );
        scenario.noise_sigma = sigma;
    }
    if let Some((w, h)) = args.resolution {
        scenario.set_resolution(w, h);
    }
    if let Some(look) = args.look {
        look.apply(&mut scenario);
    }
    args.motion.apply(&mut scenario)?;
    Ok(Options {
        scenario_given: args.scenario.clone(),
        format: format.map(str::to_string),
        samples: args.samples,
        pairs: args.pairs,
        seed: args.seed,
        metric: args.metric,
        k: args.k,
        local_planners: args.local_planners.clone(),
        jpeg_quality: args.jpeg_quality,
        shadow_test: !args.no_shadow_test,
        grid_deg: args.grid_deg,
        sweep: args.sweep.settings()?,
        joint_limits: !args.no_joint_limits,
        validation: if args.eager { Validation::Eager } else { Validation::Lazy },
        ik_k: args.ik_k,
        dimension_blurs: args.dimension_blurs.clone(),
        dimension_blur_cap: args.dimension_blur_cap,
        dimension_window: args.dimension_window,
        mask_pictures: if args.mask_pictures.is_some() { MASK_PICTURES } else { 0 },
        ..Options::new(scenario)
    })
}

/// Runs one evaluation and writes its mask pictures.
fn evaluate(ctx: &Context, args: &PlanArgs, format: Option<&str>) -> anyhow::Result<Evaluation> {
    let options = options(args, format)?;
    let evaluation = vrm_eval::plan::evaluate(&options, &EvalProgress::new(ctx.quiet)).map_err(with_flags)?;
    if let Some(dir) = &args.mask_pictures {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        for (name, image) in &evaluation.pictures {
            plot::write_png(&dir.join(name), (image.width(), image.height()), image.as_raw())?;
        }
    }
    Ok(evaluation)
}

/// Writes the runs as an OMPL benchmark log at `path`, and `<path>.pairs.json` beside it.
fn write_ompl_log(path: &std::path::Path, options: &Options, evaluation: &Evaluation) -> anyhow::Result<()> {
    let (log, pairs) = vrm_eval::ompl::plan_log(options, evaluation);
    write_file(path, log.as_bytes())?;
    let mut sidecar = path.as_os_str().to_owned();
    sidecar.push(".pairs.json");
    write_file(std::path::Path::new(&sidecar), serde_json::to_string_pretty(&pairs)?.as_bytes())
}

/// An evaluation's error as the command line says it: an option out of range by its flag
/// (the options' fields are the flags' names with `_` for `-`).
pub fn with_flags(e: vrm_eval::EvalError) -> anyhow::Error {
    match e {
        vrm_eval::EvalError::Option { option, reason } => {
            anyhow::anyhow!("--{}: {reason}", option.replace('_', "-"))
        }
        other => other.into(),
    }
}

/// Writes `bytes` to `path` atomically.
pub fn write_file(path: &std::path::Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut file = crate::output::AtomicFile::create(path)?;
    file.writer().write_all(bytes).with_context(|| format!("writing {}", path.display()))?;
    file.commit()
}

/// The `--formats` matrix: one row per format.
fn print_matrix(reports: &[Report]) -> anyhow::Result<()> {
    print_line("== matrix ==")?;
    let names: Vec<&str> =
        reports.first().map(|r| r.planners.iter().map(|p| p.local_planner.as_str()).collect()).unwrap_or_default();
    let mut header = format!(
        "{:<22} {:>5} {:>6} {:>8} {:>13} {:>9} {:>8} {:>8}",
        "format", "DOF", "MLE", "temporal", "false col/sil", "queries", "IK med", "solvable"
    );
    for n in &names {
        header.push_str(&format!(" {:>15}", format!("{n} found/free")));
    }
    print_line(&header)?;
    for r in reports {
        let dof = format!("{}/{}", r.estimated_dof.map_or("-".to_string(), |d| d.to_string()), r.dof);
        let ik = r.ik.as_ref().map_or("-".to_string(), |ik| format!("{:.1}°", ik.median_max_error_deg));
        let mle = r.dof_mle.map_or("-".to_string(), |m| format!("{m:.2}"));
        let temporal = r.temporal_neighbours.map_or("-".to_string(), |t| format!("{:.1}%", 100.0 * t));
        let mut line = format!(
            "{:<22} {:>5} {:>6} {:>8} {:>13} {:>9} {:>8} {:>8}",
            r.format.as_deref().unwrap_or(""),
            dof,
            mle,
            temporal,
            format!("{:.1}/{:.1}%", 100.0 * r.false_collision_rate, 100.0 * r.silhouette_false_collision_rate),
            format!("{}/{}", r.query_false_collisions, r.query_silhouette_collisions),
            ik,
            r.solvable
        );
        for p in &r.planners {
            line.push_str(&format!(" {:>15}", format!("{}/{}", p.found_solvable, p.collision_free)));
        }
        print_line(&line)?;
    }
    Ok(())
}

fn print_text(r: &Report) -> anyhow::Result<()> {
    print_line(&format!(
        "{}: {} nodes ({} k={}, cameras [{}]), {} collide with the obstacles ({} missed in truth, false-collision rate {:.1} %)",
        r.scenario,
        r.samples,
        r.metric,
        r.k,
        r.cameras.join(", "),
        r.colliding_nodes,
        r.missed_collisions,
        100.0 * r.false_collision_rate
    ))?;
    print_line(&format!(
        "free poses called colliding: nodes {:.1} % (true silhouettes {:.1} %), starts and goals {} of {} (true silhouettes {})",
        100.0 * r.false_collision_rate,
        100.0 * r.silhouette_false_collision_rate,
        r.query_false_collisions,
        r.query_poses,
        r.query_silhouette_collisions
    ))?;
    print_line(&format!(
        "  of the starts and goals, colliding with the true obstacles {}, the true robot colliding with vrm's obstacles {}",
        r.query_collisions_true_obstacles, r.query_collisions_true_robot
    ))?;
    let list = |v: &[f64]| v.iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>().join(", ");
    print_line(&format!(
        "obstacle masks: IoU with the true obstacle masks {}; true obstacle covered {}; pixels outside it {} of its area",
        list(&r.obstacle_iou),
        list(&r.obstacle_recall),
        list(&r.obstacle_excess)
    ))?;
    for c in &r.camera_masks {
        print_line(&format!(
            "foreground of {} on {} query images: IoU with the true robot mask mean {:.3}, min {:.3}; shadow pixels called robot {}",
            c.camera,
            c.images,
            c.iou_mean,
            c.iou_min,
            c.shadow_called_foreground.map_or("- (no shadow)".to_string(), |f| format!("{:.1} % of {}", 100.0 * f, c.shadow_pixels))
        ))?;
    }
    let sizes = |v: &[[u32; 2]]| v.iter().map(|[w, h]| format!("{w}x{h}")).collect::<Vec<_>>().join(", ");
    print_line(&format!(
        "images {} (noise σ {}), cameras {} worked at {} (foreground threshold {}); estimated DOF {} (the scenario has {})",
        r.images,
        r.noise_sigma,
        sizes(&r.camera_sizes),
        sizes(&r.working_sizes),
        r.foreground_thresholds.iter().map(u16::to_string).collect::<Vec<_>>().join(", "),
        r.estimated_dof.map_or("-".to_string(), |d| d.to_string()),
        r.dof
    ))?;
    let scree: Vec<String> = r.residual_variance.iter().take(6).map(|v| format!("{v:.3}")).collect();
    print_line(&format!(
        "DOF estimators: scree r(d) {} (threshold {}{}), elbow {}, maximum likelihood {}",
        scree.join(" "),
        vrm_core::dimension::DEFAULT_DOF_THRESHOLD,
        r.dimension_blur.map_or_else(String::new, |b| format!(", read at blur {b}")),
        r.dof_elbow.map_or("-".to_string(), |d| d.to_string()),
        r.dof_mle.map_or("-".to_string(), |m| format!("{m:.2}"))
    ))?;
    if let Some(share) = r.temporal_neighbours {
        print_line(&format!(
            "k-NN lists: {:.1} % of the entries are a node's {} frames before or after it{}",
            100.0 * share,
            r.k,
            r.dimension_left_out_frames.map_or_else(String::new, |f| format!(
                "; the DOF estimate's neighbourhoods left out {f:.0} frames around each node"
            ))
        ))?;
    }
    print_line(&format!(
        "reference grid {:?} cells, {} components; {} of {} random pairs solvable in truth; stroke radius {:.2} px",
        r.grid_cells, r.grid_components, r.solvable, r.pairs, r.sweep_radius_px
    ))?;
    if let Some(ik) = &r.ik {
        print_line(&format!(
            "visual IK (k={}) on {} query poses: largest joint error median {:.2}°, 90 % {:.2}°, max {:.2}°",
            ik.k, ik.poses, ik.median_max_error_deg, ik.p90_max_error_deg, ik.max_error_deg
        ))?;
    }
    print_line("local planner   success (solvable)   found unsolvable   collision-free paths   mean plan")?;
    for p in &r.planners {
        let name = match &p.resolved {
            Some(r) => format!("{} ({r})", p.local_planner),
            None => p.local_planner.clone(),
        };
        print_line(&format!(
            "{:<15} {:>3}/{:<3} = {:>5.1} %   {:>16}   {:>3}/{:<3} = {:>5.1} %   {:>7.1} ms",
            name,
            p.found_solvable,
            r.solvable,
            100.0 * p.success_rate,
            p.found_unsolvable,
            p.collision_free,
            p.found,
            100.0 * p.collision_free_rate,
            p.mean_plan_ms
        ))?;
    }
    Ok(())
}
