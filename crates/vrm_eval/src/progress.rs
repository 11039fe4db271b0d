//! How an evaluation reports its progress: a front end's bars and spinners, or nothing.

use vrm_pipeline::Observers;

/// What an evaluation tells a front end while it runs. Every method has a silent default
/// ([`Silent`] is the implementation that keeps them all).
pub trait Progress: Sync {
    /// The observers of one roadmap build of `frame_sets` simulated frame sets.
    fn build(&self, _frame_sets: u64) -> Observers {
        Observers::new()
    }

    /// A task named `label` of `total` steps (`None`: of unknown length), which ends when
    /// the returned handle is dropped.
    fn task(&self, _label: &str, _total: Option<u64>) -> Box<dyn Task> {
        Box::new(Silent)
    }
}

/// One running task of a [`Progress`].
pub trait Task {
    /// `steps` more steps done.
    fn advance(&self, _steps: u64) {}
}

/// No progress shown.
#[derive(Clone, Copy, Debug, Default)]
pub struct Silent;

impl Progress for Silent {}

impl Task for Silent {}
