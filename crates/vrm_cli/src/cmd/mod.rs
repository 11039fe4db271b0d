//! One module per subcommand. Each has an `Args` (clap) and a `run` returning `anyhow`.

pub mod bench;
pub mod build;
pub mod eval;
pub mod ik;
pub mod inspect;
pub mod pipeline;
pub mod plan;
pub mod serve;
pub mod simulate;
pub mod source;
pub mod view;

/// What every subcommand may need from the global options.
#[derive(Debug, Clone, Copy)]
pub struct Context {
    /// No progress bars, errors only.
    pub quiet: bool,
}
