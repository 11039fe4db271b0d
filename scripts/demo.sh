#!/usr/bin/env bash
# The demo on the bundled recordings: what the CRS A465 and planar recordings hold, how
# their cameras sync into frame sets, the Visual Roadmap built from them, a plan around
# the bundled obstacles between two bundled query images, and visual IK.
set -euo pipefail
cd "$(dirname "$0")/.."
# Not quiet: on a fresh clone the first build compiles the whole dependency tree (rerun and
# zenoh among it) and would otherwise print nothing for many minutes.
if [ ! -x target/debug/vrm ]; then
  echo "== cargo build -p vrm_cli: the first build compiles about 580 crates and takes many"
  echo "   minutes (about 20 on a 2-core machine); later runs reuse target/"
else
  echo "== cargo build -p vrm_cli (up to date unless the sources changed)"
fi
cargo build --locked -p vrm_cli
echo
vrm=target/debug/vrm
for rec in recordings/crs_a465/roadmap.mcap recordings/crs_a465/obstacles.mcap \
           recordings/crs_a465/queries.mcap recordings/planar2/roadmap.mcap; do
  echo "== vrm inspect $rec"
  "$vrm" inspect "$rec"
  echo
done
out="${TMPDIR:-/tmp}/vrm-demo"
mkdir -p "$out"
echo "== vrm build recordings/crs_a465/roadmap.mcap (two views, joint manifold)"
"$vrm" build recordings/crs_a465/roadmap.mcap --metric rp-l2 --k 10 \
  --background recordings/crs_a465/background.mcap --out "$out/crs_a465.vrm"
echo
echo "== vrm build recordings/planar2/roadmap.mcap (the torus)"
"$vrm" build recordings/planar2/roadmap.mcap --metric img-l2 --k 10 --out "$out/planar2.vrm"
echo
"$vrm" inspect "$out/crs_a465.vrm"
echo
echo "== vrm plan: around the bundled obstacles between two bundled query images (CRS A465)"
"$vrm" plan "$out/crs_a465.vrm" --obstacles recordings/crs_a465/obstacles.mcap \
  --start recordings/crs_a465/queries.mcap --start-index 0 \
  --goal recordings/crs_a465/queries.mcap --goal-index 1 --local-planner lts \
  --limited-joints waist,shoulder,elbow --out-path "$out/crs_a465-path.mcap"
echo
echo "== vrm view: the same plan with the masks, the manifold and the scree, saved for the Rerun viewer"
"$vrm" view "$out/crs_a465.vrm" --obstacles recordings/crs_a465/obstacles.mcap \
  --start recordings/crs_a465/queries.mcap --start-index 0 \
  --goal recordings/crs_a465/queries.mcap --goal-index 1 --local-planner lts \
  --limited-joints waist,shoulder,elbow --save "$out/crs_a465.rrd"
echo "(open it with: .venv/bin/rerun $out/crs_a465.rrd)"
echo
echo "== vrm ik: locate the bundled query images on the planar roadmap (true joints known)"
"$vrm" ik "$out/planar2.vrm" recordings/planar2/queries.mcap
echo
echo "== vrm eval plan: 20 random start/goal images on planar2, judged by the true geometry"
"$vrm" eval plan planar2 --samples 3000 --pairs 20 --local-planners none,lts,itp,jnst,vitp,gold
echo
echo "== vrm bench (rendering, decode + sync + masks, obstacle checks and plan queries on this machine)"
"$vrm" bench --frames 2000 --repeat 2 --nodes 5000 --queries 5
