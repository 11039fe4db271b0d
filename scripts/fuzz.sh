#!/usr/bin/env bash
# The fuzz targets' long runs: every target of crates/vrm_fuzz under libFuzzer (cargo-fuzz,
# the nightly toolchain, the project in fuzz/), RUNS inputs each (default 1,000,000), seeded
# with vrm's own messages (the seeds of `cargo test -p vrm_fuzz --test short_run`, written to
# fuzz/corpus/<target>/). A run stops at the first input that panics, takes more than 10 s or
# more than 2 GB, and this script fails; libFuzzer keeps the input under fuzz/artifacts/.
# Installs the pinned cargo-fuzz and the nightly toolchain when they are missing. Not part of
# .ci/run (CI runs the short run in the tests); the figures are in docs/results.md.
#
#   scripts/fuzz.sh                    # every target, 1,000,000 inputs each
#   RUNS=100000 scripts/fuzz.sh joint_state plan_request
set -euo pipefail
cd "$(dirname "$0")/.."

runs="${RUNS:-1000000}"
cargo_fuzz=0.13.2
if [ "$(cargo fuzz --version 2>/dev/null || true)" != "cargo-fuzz $cargo_fuzz" ]; then
  echo "== cargo install --locked cargo-fuzz --version $cargo_fuzz"
  cargo install --locked cargo-fuzz --version "$cargo_fuzz"
fi
rustup run nightly rustc --version >/dev/null 2>&1 || rustup toolchain install nightly --profile minimal

targets=("$@")
if [ "${#targets[@]}" -eq 0 ]; then
  targets=(ros2_image ros2_compressed_image foxglove_raw_image foxglove_compressed_image joint_state plan_request recording)
fi

echo "== seeds: vrm's own messages (the short run's)"
VRM_FUZZ_SEEDS="$PWD/fuzz/corpus" cargo test --locked -q -p vrm_fuzz --test short_run >/dev/null

cd fuzz
for t in "${targets[@]}"; do
  echo "== $t: $runs inputs"
  started=$(date +%s)
  # -O: optimised; no sanitizer (the crates deny unsafe code but their dependencies' C-free
  # Rust is what runs: a panic is what is looked for, and ASan would slow it tenfold).
  log="artifacts/$t.log"
  mkdir -p artifacts
  status=0
  cargo +nightly fuzz run --sanitizer none -O "$t" "corpus/$t" -- \
    -runs="$runs" -timeout=10 -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 >"$log" 2>&1 || status=$?
  grep -E '^(Done|stat::number_of_executed_units|stat::peak_rss_mb|SUMMARY|thread .* panicked)' "$log" || true
  [ "$status" -eq 0 ] || { echo "fuzz.sh: $t failed (its log: fuzz/$log; the input under fuzz/artifacts/$t/)" >&2; exit 1; }
  echo "   $(( $(date +%s) - started )) s"
done
