//! `vrm`: build Visual Roadmaps from multi-camera robot recordings and plan on them.
//!
//! One module per subcommand under [`cmd`]; this file parses arguments, sets up logging,
//! runs the subcommand and turns its error into a message and an exit status.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
mod output;
mod progress;

/// Visual Roadmaps: configuration spaces and motion planning from a robot's own images.
#[derive(Debug, Parser)]
#[command(name = "vrm", version, about, long_about = None)]
struct Cli {
    /// More log output (-v: debug, -vv: trace). `RUST_LOG` overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Only errors on stderr; no progress bars.
    #[arg(short, long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate one of the paper's robots and write MCAP recordings with ground truth.
    Simulate(cmd::simulate::Args),
    /// Describe a recording (topics, schemas, cameras, frame sets, joints, time span) or a roadmap file.
    Inspect(cmd::inspect::Args),
    /// Build a Visual Roadmap (k-NN graph over the frame sets) from a recording.
    Build(cmd::build::Args),
    /// Visual inverse kinematics: locate query images on a roadmap (nearest nodes, weights, joints).
    Ik(cmd::ik::Args),
    /// Plan a collision-free motion between a start and a goal image around obstacles.
    Plan(cmd::plan::Args),
    /// Measure the method against a simulator's ground truth (plans on random start/goal pairs).
    Eval(cmd::eval::Args),
    /// Measure throughput of the pipeline's stages on this machine.
    Bench(cmd::bench::Args),
    /// Show a recording or a roadmap in Rerun: masks, the manifold, collisions, paths, the scree plot.
    View(cmd::view::Args),
    /// The live service over zenoh: learn from camera streams, watch obstacles, answer plan requests, publish paths.
    Serve(cmd::serve::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose, cli.quiet);
    let ctx = cmd::Context { quiet: cli.quiet };
    let result = match cli.command {
        Command::Simulate(args) => cmd::simulate::run(&ctx, &args),
        Command::Inspect(args) => cmd::inspect::run(&ctx, &args),
        Command::Build(args) => cmd::build::run(&ctx, &args),
        Command::Ik(args) => cmd::ik::run(&ctx, &args),
        Command::Plan(args) => cmd::plan::run(&ctx, &args),
        Command::Eval(args) => cmd::eval::run(&ctx, &args),
        Command::Bench(args) => cmd::bench::run(&ctx, &args),
        Command::View(args) => cmd::view::run(&ctx, &args),
        Command::Serve(args) => cmd::serve::run(&ctx, &args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) if output::is_broken_pipe(&err) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}

fn init_logging(verbose: u8, quiet: bool) {
    use tracing_subscriber::EnvFilter;
    let default = match (quiet, verbose) {
        (true, _) => "error",
        (false, 0) => "warn",
        (false, 1) => "debug",
        (false, _) => "trace",
    };
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(default));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_target(false).init();
}
