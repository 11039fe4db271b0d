//! `vrm serve --config vrm.toml`: the live service over zenoh (see `vrm_zenoh`): camera and
//! joint-state streams in, the roadmap kept current (learn mode: journaled, inserted,
//! checkpointed), obstacles watched, plan requests answered, paths published. Runs until
//! Ctrl-C (SIGINT) or SIGTERM, then writes a final checkpoint and prints the status.

use std::path::PathBuf;

use std::sync::Arc;

use anyhow::Context as _;
use vrm_pipeline::Observers;
use vrm_rerun::{LiveOptions, LogOptions, RerunObserver};
use vrm_zenoh::{ServeConfig, VrmService};

use crate::cmd::Context;

/// Arguments of `vrm serve`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The service's configuration (TOML): robot, cameras (key and payload format each),
    /// joint states, the roadmap file or learn mode, the zenoh configuration file. Relative
    /// paths in it are relative to its directory.
    #[arg(long)]
    pub config: PathBuf,
    /// Print the final status as JSON on stdout when stopped.
    #[arg(long)]
    pub json: bool,
    /// With a Rerun output: log at most one inserted frame set's images per this many seconds.
    #[arg(long, default_value_t = 1.0, value_name = "S", help_heading = "Rerun")]
    pub rerun_image_interval: f64,
    /// Log the live service to Rerun: frame sets as they are inserted, the roadmap as it
    /// grows, obstacle changes and the colliding nodes, each plan with its path, on the
    /// `wall_time` timeline.
    #[command(flatten)]
    pub rerun: vrm_rerun::RerunOutput,
    #[command(flatten)]
    pub style: vrm_rerun::RerunStyle,
}

/// Reads and checks a `vrm.toml`.
pub fn load_config(path: &std::path::Path) -> anyhow::Result<ServeConfig> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut config: ServeConfig =
        toml::from_str(&text).with_context(|| format!("{}: not a vrm serve configuration", path.display()))?;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
    config.resolve_paths(dir);
    config.validate().with_context(|| format!("{}", path.display()))?;
    Ok(config)
}

/// Runs `vrm serve`.
pub fn run(ctx: &Context, args: &Args) -> anyhow::Result<()> {
    let config = load_config(&args.config)?;
    let robot = config.robot.clone();
    anyhow::ensure!(
        args.rerun_image_interval.is_finite() && args.rerun_image_interval >= 0.0,
        "--rerun-image-interval must be a number of seconds ≥ 0, not {}",
        args.rerun_image_interval
    );
    let rerun = match args.rerun.open(&format!("vrm serve {robot}"))? {
        Some(rec) => {
            let live = LiveOptions { image_interval: std::time::Duration::from_secs_f64(args.rerun_image_interval) };
            Some(Arc::new(RerunObserver::live(rec, args.style.options(LogOptions::default()), live)))
        }
        None => None,
    };
    let mut observers = Observers::new();
    if let Some(r) = &rerun {
        observers.push(r.clone());
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("vrm-serve")
        .build()
        .context("starting the async runtime")?;
    let ros = (config.ros.middleware == vrm_zenoh::config::RosMiddleware::RmwZenoh).then_some(config.ros.domain_id);
    let status = runtime.block_on(async move {
        let service = VrmService::start_observed(config, observers)
            .await
            .with_context(|| format!("starting the service of {robot}"))?;
        if !ctx.quiet {
            let s = service.status();
            eprintln!(
                "vrm serve: robot {robot}, {} ({} nodes); plan queries on vrm/{robot}/plan, paths on vrm/{robot}/path; Ctrl-C stops",
                s.mode, s.nodes
            );
            if !s.local_planner.is_empty() {
                eprintln!("vrm serve: local planner {} ({})", s.local_planner, s.local_planner_reason);
            }
            if let Some(domain) = ros {
                let keys = service.keys();
                eprintln!(
                    "vrm serve: ROS 2 node {} on rmw_zenoh, domain {domain}: trajectories on {}, plan requests on {} answered on {} (std_msgs/msg/String JSON)",
                    keys.ros_node_name(),
                    keys.ros_joint_trajectory_topic(),
                    keys.ros_plan_request_topic(),
                    keys.ros_plan_response_topic()
                );
            } else {
                let keys = service.keys();
                eprintln!(
                    "vrm serve: behind zenoh-bridge-ros2dds: trajectories on the ROS 2 topic {}, plan requests on {} answered on {} (std_msgs/msg/String JSON)",
                    keys.ros_bridged_joint_trajectory_topic(),
                    keys.ros_plan_request_topic(),
                    keys.ros_plan_response_topic()
                );
            }
        }
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
            .context("installing the SIGTERM handler")?;
        tokio::select! {
            r = tokio::signal::ctrl_c() => r.context("waiting for Ctrl-C")?,
            _ = term.recv() => {}
        }
        service.close().await.context("stopping the service")
    });
    // The Rerun output is completed even when the service failed.
    let finished = rerun.as_ref().map_or(Ok(()), |r| r.finish().context("writing the Rerun output"));
    let status = status?;
    finished?;
    if args.json {
        crate::output::print_json(&status)?;
    } else if !ctx.quiet {
        eprintln!(
            "stopped: {} nodes, {} frame sets inserted, {} plans answered, {} dropped",
            status.nodes,
            status.count("frame_sets_inserted"),
            status.count("plans_answered"),
            status.dropped_total()
        );
    }
    Ok(())
}
