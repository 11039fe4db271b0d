//! End-to-end tests: the `vrm` binary on simulated and bundled recordings.

mod common;
mod ingest;
mod inspect;
mod simulate;
