#!/usr/bin/env bash
# cargo-deny with deny.toml: licenses (the allow-list), advisories (the RustSec database),
# bans (two versions of one crate: warnings) and sources (crates.io only). Installs the
# pinned cargo-deny first when it is missing or another version (`cargo install --locked`:
# it compiles, several minutes on 2 cores; it needs Rust 1.95).
#
# The advisory check fetches the RustSec database from GitHub into
# $CARGO_HOME/advisory-dbs; `--offline` uses the copy there as it is, without fetching.
# Not part of .ci/run: the install does not fit CI's time budget, and the database is
# fetched from outside the package registries.
#
#   scripts/deny.sh                      # every check
#   scripts/deny.sh --offline            # without fetching the database
#   scripts/deny.sh licenses bans        # some checks
set -euo pipefail
cd "$(dirname "$0")/.."

version=0.22.3
if [ "$(cargo deny --version 2>/dev/null || true)" != "cargo-deny $version" ]; then
  echo "== cargo install --locked cargo-deny --version $version"
  cargo install --locked cargo-deny --version "$version"
fi

global=()
checks=()
for arg in "$@"; do
  case "$arg" in
    --offline | --frozen | --locked) global+=("$arg") ;;
    *) checks+=("$arg") ;;
  esac
done
cargo deny "${global[@]}" check "${checks[@]}"
