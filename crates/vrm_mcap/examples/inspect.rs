//! Prints the inspection of recordings as JSON (what `vrm inspect --json` shows).
//!
//! `cargo run -p vrm_mcap --example inspect -- recordings/planar2/roadmap.mcap`
#![allow(missing_docs, clippy::print_stdout, clippy::print_stderr)]

use std::process::ExitCode;

use vrm_mcap::{inspect, InspectOptions};

fn main() -> ExitCode {
    let mut code = ExitCode::SUCCESS;
    for path in std::env::args().skip(1) {
        match inspect(&path, &InspectOptions::default(), &mut |_, _| {}) {
            Ok(ins) => match serde_json::to_string_pretty(&ins) {
                Ok(s) => println!("{s}"),
                Err(e) => eprintln!("{path}: {e}"),
            },
            Err(e) => {
                eprintln!("error: {e}");
                code = ExitCode::FAILURE;
            }
        }
    }
    code
}
