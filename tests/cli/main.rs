//! End-to-end tests: the `vrm` binary on simulated and bundled recordings.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is a panic

mod bench;
mod build;
mod common;
mod eval;
mod eval_paper;
mod ik;
mod ingest;
mod inspect;
mod look;
mod plan;
mod rigs;
mod ros2_e2e;
mod simulate;
mod video;
mod viewer;
