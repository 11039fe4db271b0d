#!/usr/bin/env bash
# The test command: every test of the workspace, with the pinned Python readers that the
# interop tests run against our recordings.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
VRM_PYTHON="$("$root/scripts/python-env.sh")"
export VRM_PYTHON
cargo test --workspace --locked "$@"
