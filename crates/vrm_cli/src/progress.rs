//! Progress bars on stderr for anything that takes over a second (hidden when stderr is
//! not a terminal or with `--quiet`).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar counting `len` items of `what`.
pub fn bar(quiet: bool, len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len), target(quiet));
    bar.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} {msg} ({per_sec}, {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(what.to_string());
    bar
}

/// A bar counting bytes.
pub fn bytes(quiet: bool, len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len), target(quiet));
    bar.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:30}] {bytes}/{total_bytes} ({bytes_per_sec}, {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(what.to_string());
    bar
}

fn target(quiet: bool) -> ProgressDrawTarget {
    if quiet {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    }
}

/// A spinner for a stage of unknown length (ticks on its own until finished).
pub fn spinner(quiet: bool, what: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(None, target(quiet));
    bar.set_style(
        ProgressStyle::with_template("{prefix:>12} {spinner} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    bar.set_prefix(what.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    bar
}

/// Progress bars as a pipeline observer: a byte bar while the source is read (a count
/// bar when the source knows only its length in frame sets), a spinner for the graph.
pub struct ProgressObserver {
    quiet: bool,
    total: Option<u64>,
    expected: Option<u64>,
    bar: std::sync::Mutex<Option<ProgressBar>>,
}

impl ProgressObserver {
    /// Bars for a source of `total_bytes` bytes, or `expected` frame sets (either may be
    /// unknown); nothing with `quiet`.
    pub fn new(quiet: bool, total_bytes: Option<u64>, expected: Option<u64>) -> Self {
        Self { quiet, total: total_bytes, expected, bar: std::sync::Mutex::new(None) }
    }

    fn set(&self, bar: Option<ProgressBar>) {
        let mut slot = self.bar.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(old) = slot.take() {
            old.finish_and_clear();
        }
        *slot = bar;
    }
}

impl vrm_pipeline::Observer for ProgressObserver {
    fn stage_started(&self, stage: vrm_pipeline::Stage) {
        let what = match stage {
            vrm_pipeline::Stage::Background => "background",
            vrm_pipeline::Stage::Reading => "reading",
            vrm_pipeline::Stage::Graph => {
                self.set(Some(spinner(self.quiet, "k-NN graph")));
                return;
            }
        };
        let bar = match (self.total, self.expected) {
            (Some(total), _) => bytes(self.quiet, total, what),
            (None, Some(n)) => bar(self.quiet, n, what),
            (None, None) => spinner(self.quiet, what),
        };
        self.set(Some(bar));
    }

    fn stage_finished(&self, _stage: vrm_pipeline::Stage) {
        self.set(None);
    }

    fn frame_sets_preprocessed(&self, event: &vrm_pipeline::FrameSetsPreprocessed<'_>) {
        let slot = self.bar.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(bar) = slot.as_ref() {
            if self.total.is_some() {
                bar.set_position(event.progress.bytes_read);
            } else {
                bar.set_position(event.progress.frame_sets);
            }
        }
    }
}

/// The evaluation's progress ([`vrm_eval::Progress`]) as bars and spinners.
pub struct EvalProgress {
    quiet: bool,
}

impl EvalProgress {
    /// Bars on stderr; nothing with `quiet`.
    pub fn new(quiet: bool) -> Self {
        Self { quiet }
    }
}

impl vrm_eval::Progress for EvalProgress {
    fn build(&self, frame_sets: u64) -> vrm_pipeline::Observers {
        vrm_pipeline::Observers::new().with(std::sync::Arc::new(ProgressObserver::new(
            self.quiet,
            None,
            Some(frame_sets),
        )))
    }

    fn task(&self, label: &str, total: Option<u64>) -> Box<dyn vrm_eval::Task> {
        Box::new(Task(match total {
            Some(len) => bar(self.quiet, len, label),
            None => spinner(self.quiet, label),
        }))
    }
}

/// A bar or spinner cleared when the task ends.
struct Task(ProgressBar);

impl vrm_eval::Task for Task {
    fn advance(&self, steps: u64) {
        self.0.inc(steps);
    }
}

impl Drop for Task {
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}
