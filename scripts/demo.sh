#!/usr/bin/env bash
# The demo on the bundled recordings: what the CRS A465 and planar recordings hold and
# how their cameras sync into frame sets. (Building the roadmap and planning on it join
# here as `vrm build` and `vrm plan` land.)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build -q --locked -p vrm_cli
vrm=target/debug/vrm
for rec in recordings/crs_a465/roadmap.mcap recordings/crs_a465/obstacles.mcap \
           recordings/crs_a465/queries.mcap recordings/planar2/roadmap.mcap; do
  echo "== vrm inspect $rec"
  "$vrm" inspect "$rec"
  echo
done
echo "== vrm bench (throughput of rendering and of decode + sync + masks on this machine)"
"$vrm" bench --frames 2000 --repeat 2
