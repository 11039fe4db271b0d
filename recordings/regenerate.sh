#!/usr/bin/env bash
# Regenerates every sample recording in this folder, byte for byte (the bytes depend only
# on the scenario, the seed, the options and the crate versions pinned in Cargo.lock).
# Usage: recordings/regenerate.sh [OUT_DIR]   (default: recordings/ itself)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:-$here}"
cd "$here/.."
vrm() { cargo run -q --locked -p vrm_cli -- -q "$@"; }

for spec in "planar2 2000 1" "crs_a465 2000 1"; do
  set -- $spec
  mkdir -p "$out/$1"
  vrm simulate "$1" --samples "$2" --seed "$3" \
    --out "$out/$1/roadmap.mcap" \
    --background "$out/$1/background.mcap" \
    --obstacles "$out/$1/obstacles.mcap" \
    --queries "$out/$1/queries.mcap" --query-count 6
done
