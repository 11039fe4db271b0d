#!/usr/bin/env bash
# The test command: every test of the workspace, with the pinned Python readers that the
# interop tests run against our recordings and the zenoh router of the fleet test.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
VRM_PYTHON="$("$root/scripts/python-env.sh")"
export VRM_PYTHON
VRM_ZENOHD="$("$root/scripts/zenohd.sh")"
export VRM_ZENOHD
# --no-fail-fast: a failing test binary does not hide the results of the ones after it.
cargo test --workspace --locked --no-fail-fast "$@"
