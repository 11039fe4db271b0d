//! vrm_zenoh's integration tests, in one test binary: each binary links zenoh (~25 s of
//! compiling and linking apiece), so the files below are modules of this one
//! (`autotests = false` in Cargo.toml). Run one file's tests with a filter:
//! `cargo test -p vrm_zenoh --test integration live::`.

mod common;

mod crash;
mod fleet;
mod live;
mod python_interop;
mod rmw_zenoh;
mod security;
