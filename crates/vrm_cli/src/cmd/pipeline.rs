//! What the commands that read recordings share on the command line: where the
//! background comes from, and link colours. The flow itself is `vrm_pipeline`'s.

use std::path::PathBuf;

use anyhow::Context as _;
use vrm_core::preprocess::LinkColor;
use vrm_mcap::IngestOptions;
use vrm_pipeline::{median_background, Background, McapSource};

/// Where the background model comes from.
#[derive(Debug, Clone)]
pub enum BackgroundSource {
    /// A recording of the empty scene (per-pixel median of its frame sets).
    Recording(PathBuf),
    /// The per-pixel median over the roadmap recording itself (same pass).
    Median,
}

impl std::str::FromStr for BackgroundSource {
    type Err = std::convert::Infallible;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(if s == "median" { Self::Median } else { Self::Recording(s.into()) })
    }
}

impl std::fmt::Display for BackgroundSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Recording(p) => write!(f, "recording {}", p.display()),
            Self::Median => f.write_str("median"),
        }
    }
}

impl BackgroundSource {
    /// The pipeline's background: a background recording is read here (its own file),
    /// the median is estimated in the build's one pass.
    pub fn resolve(&self, ingest: &IngestOptions) -> anyhow::Result<Background> {
        match self {
            Self::Median => Ok(Background::median()),
            Self::Recording(path) => {
                let mut source = McapSource::open(path, McapSource::query_options(ingest.clone()))?;
                let models =
                    median_background(&mut source).with_context(|| format!("the background {}", path.display()))?;
                Ok(Background::Models { models, description: self.to_string() })
            }
        }
    }
}

/// Parses `r,g,b;r,g,b;...` into link colours.
pub fn parse_link_colors(text: &str) -> anyhow::Result<Vec<LinkColor>> {
    text.split(';')
        .filter(|s| !s.trim().is_empty())
        .enumerate()
        .map(|(i, part)| {
            let values: Vec<u8> = part
                .split(',')
                .map(|v| v.trim().parse::<u8>())
                .collect::<Result<_, _>>()
                .with_context(|| format!("link colour {part:?}: expected r,g,b with values 0-255"))?;
            let rgb: [u8; 3] =
                values.try_into().map_err(|_| anyhow::anyhow!("link colour {part:?}: expected three values r,g,b"))?;
            Ok(LinkColor { name: format!("link{i}"), rgb })
        })
        .collect()
}
