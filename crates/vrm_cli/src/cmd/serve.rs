//! `vrm serve --config vrm.toml`: the live service over zenoh (see `vrm_zenoh`): camera and
//! joint-state streams in, the roadmap kept current (learn mode: journaled, inserted,
//! checkpointed), obstacles watched, plan requests answered, paths published. Runs until
//! Ctrl-C (SIGINT) or SIGTERM, then writes a final checkpoint and prints the status.

use std::path::PathBuf;

use anyhow::Context as _;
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
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("vrm-serve")
        .build()
        .context("starting the async runtime")?;
    let status = runtime.block_on(async move {
        let service = VrmService::start(config).await.with_context(|| format!("starting the service of {robot}"))?;
        if !ctx.quiet {
            let s = service.status();
            eprintln!(
                "vrm serve: robot {robot}, {} ({} nodes); plan queries on vrm/{robot}/plan, paths on vrm/{robot}/path; Ctrl-C stops",
                s.mode, s.nodes
            );
            if !s.local_planner.is_empty() {
                eprintln!("vrm serve: local planner {} ({})", s.local_planner, s.local_planner_reason);
            }
        }
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
            .context("installing the SIGTERM handler")?;
        tokio::select! {
            r = tokio::signal::ctrl_c() => r.context("waiting for Ctrl-C")?,
            _ = term.recv() => {}
        }
        service.close().await.context("stopping the service")
    })?;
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
