//! vrm_mcap's integration tests, in one test binary (each binary costs a link of the whole
//! dependency graph; `autotests = false` in Cargo.toml). Run one file's tests with a filter:
//! `cargo test -p vrm_mcap --test integration rigs::`.

mod common;

mod cdr_peer;
mod decoders;
mod python_reader;
mod rigs;
mod robustness;
mod ros2_serializer;
mod writer;
