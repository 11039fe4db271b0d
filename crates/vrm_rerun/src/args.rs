//! Output arguments: where a command's Rerun log goes.
//!
//! `vrm view` flattens Rerun's own [`RerunArgs`](rerun::clap::RerunArgs) (`--save out.rrd`,
//! `--spawn`, `--connect [URL]`, `--stdout`). Every other command (`build`, `plan`, `ik`,
//! `eval`) logs to Rerun only when asked, with one spelling: [`RerunOutput`]
//! (`--rerun-save FILE.rrd`, `--rerun-spawn`, `--rerun-connect [URL]`), added to a command as
//!
//! ```
//! #[derive(clap::Parser)]
//! struct Args {
//!     #[command(flatten)]
//!     rerun: vrm_rerun::RerunOutput,
//! }
//! use clap::Parser as _;
//! let args = Args::parse_from(["vrm-build", "--rerun-save", "build.rrd"]);
//! assert_eq!(args.rerun.rerun_save.as_deref(), Some(std::path::Path::new("build.rrd")));
//! assert!(args.rerun.is_enabled());
//! ```

use std::path::PathBuf;

use rerun::{RecordingStream, RecordingStreamBuilder};

use crate::color::ColorBy;
use crate::embed::EmbeddingMethod;
use crate::error::RerunError;
use crate::logger::LogOptions;

/// The application id of every vrm recording.
pub const APPLICATION_ID: &str = "vrm";

/// `--rerun-save FILE.rrd` | `--rerun-spawn` | `--rerun-connect [URL]` (at most one): log the
/// command's stages to Rerun. None given: no logging.
#[derive(Clone, Debug, Default, PartialEq, Eq, clap::Args)]
#[group(id = "rerun_output", multiple = false)]
pub struct RerunOutput {
    /// Log this command's stages (images, masks, roadmap, collisions, path) to this Rerun
    /// .rrd file; open it with `rerun FILE.rrd`.
    #[arg(long, value_name = "FILE.rrd", help_heading = "Rerun")]
    pub rerun_save: Option<PathBuf>,
    /// Log to a newly spawned Rerun viewer (the `rerun` binary on PATH).
    #[arg(long, help_heading = "Rerun")]
    pub rerun_spawn: bool,
    /// Log to a running Rerun viewer over gRPC (default rerun+http://127.0.0.1:9876/proxy).
    #[arg(
        long,
        value_name = "URL",
        num_args = 0..=1,
        default_missing_value = rerun::DEFAULT_CONNECT_URL,
        help_heading = "Rerun"
    )]
    pub rerun_connect: Option<String>,
}

impl RerunOutput {
    /// True when one of the flags was given.
    #[must_use]
    pub fn is_enabled(&self) -> bool {
        self.rerun_save.is_some() || self.rerun_spawn || self.rerun_connect.is_some()
    }

    /// Opens the stream the flags ask for (`None` when none was given), named
    /// `recording_name` in the viewer.
    pub fn open(&self, recording_name: &str) -> Result<Option<RecordingStream>, RerunError> {
        let builder = RecordingStreamBuilder::new(APPLICATION_ID).recording_name(recording_name);
        if let Some(path) = &self.rerun_save {
            return builder
                .save(path)
                .map(Some)
                .map_err(|source| RerunError::Open { output: path.display().to_string(), source });
        }
        if let Some(url) = &self.rerun_connect {
            return builder
                .connect_grpc_opts(url.clone())
                .map(Some)
                .map_err(|source| RerunError::Open { output: url.clone(), source });
        }
        if self.rerun_spawn {
            return builder
                .spawn()
                .map(Some)
                .map_err(|source| RerunError::Open { output: "spawned viewer".into(), source });
        }
        Ok(None)
    }
}

/// `--embedding isomap|pca` and `--color-by auto|time|joint[:NAME]`: how the roadmap is
/// drawn in the manifold view.
#[derive(Clone, Debug, Default, PartialEq, Eq, clap::Args)]
pub struct RerunStyle {
    /// How the roadmap is laid out in 3-D: `isomap` (by the roadmap's own geodesics,
    /// landmark Isomap) or `pca` (the first three principal components of the features).
    #[arg(long, default_value = "isomap", help_heading = "Rerun")]
    pub embedding: EmbeddingMethod,
    /// What the nodes are coloured by: `auto` (the first joint when joints are recorded, else
    /// time), `time`, `joint` (the first), `joint:NAME` or `joint:INDEX`.
    #[arg(long, default_value = "auto", help_heading = "Rerun")]
    pub color_by: ColorBy,
}

impl RerunStyle {
    /// `base` with this style.
    #[must_use]
    pub fn options(&self, base: LogOptions) -> LogOptions {
        LogOptions { embedding: self.embedding, color_by: self.color_by.clone(), ..base }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use clap::Parser as _;

    use super::*;

    #[derive(clap::Parser, Debug)]
    struct Cmd {
        #[command(flatten)]
        rerun: RerunOutput,
    }

    #[test]
    fn one_spelling_at_most_one_output() {
        let none = Cmd::try_parse_from(["x"]).unwrap();
        assert!(!none.rerun.is_enabled());
        let connect = Cmd::try_parse_from(["x", "--rerun-connect"]).unwrap();
        assert_eq!(connect.rerun.rerun_connect.as_deref(), Some(rerun::DEFAULT_CONNECT_URL));
        let url = Cmd::try_parse_from(["x", "--rerun-connect", "rerun+http://127.0.0.1:9000/proxy"]).unwrap();
        assert_eq!(url.rerun.rerun_connect.as_deref(), Some("rerun+http://127.0.0.1:9000/proxy"));
        assert!(Cmd::try_parse_from(["x", "--rerun-save", "a.rrd", "--rerun-spawn"]).is_err());
    }

    #[derive(clap::Parser, Debug)]
    struct Styled {
        #[command(flatten)]
        style: RerunStyle,
    }

    #[test]
    fn style_defaults_and_choices() {
        let d = Styled::try_parse_from(["x"]).unwrap();
        assert_eq!(d.style, RerunStyle::default());
        let s = Styled::try_parse_from(["x", "--embedding", "pca", "--color-by", "joint:elbow"]).unwrap();
        assert_eq!(s.style.embedding, EmbeddingMethod::Pca);
        assert_eq!(s.style.color_by, ColorBy::Joint("elbow".into()));
        assert!(Styled::try_parse_from(["x", "--embedding", "tsne"]).is_err());
    }
}
