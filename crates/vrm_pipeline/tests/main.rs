//! vrm_pipeline's integration tests, in one test binary (each binary costs a link of the
//! whole dependency graph; `autotests = false` in Cargo.toml). Run one file's tests with a
//! filter: `cargo test -p vrm_pipeline --test integration working_size::`.

mod pipeline;
mod working_size;
