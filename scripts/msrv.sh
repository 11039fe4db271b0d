#!/usr/bin/env bash
# The MSRV check: every crate that inherits the workspace's `rust-version` (Cargo.toml;
# README: "the core crates build with 1.89") is checked with exactly that toolchain:
# vrm_core, vrm_sim, vrm_mcap, vrm_pipeline and vrm_zenoh today. What is checked is their
# libraries, as a user who depends on them builds them; not their tests and benches, whose
# dev-dependencies promise nothing. vrm_rerun and vrm_cli declare 1.95 themselves (the
# rerun crate needs it), the toolchain the rest of the tooling uses: not checked here.
#
# The toolchain is installed with rustup when it is missing (`--profile minimal`); where
# rustup cannot reach its server, install it by hand first. A separate target directory
# (target/msrv, or $MSRV_TARGET_DIR) keeps the normal build's artifacts and lock out of the
# way. A cold run checks the crates' whole dependency tree (zenoh's among it): many
# minutes on 2 cores, so it is not part of .ci/run.
#
#   scripts/msrv.sh              # all of them
#   scripts/msrv.sh -p vrm_core  # only the crates named (each must promise the MSRV)
set -euo pipefail
cd "$(dirname "$0")/.."

msrv=$(sed -n 's/^rust-version = "\(.*\)"$/\1/p' Cargo.toml | head -n 1)
[ -n "$msrv" ] || { echo "msrv.sh: no rust-version in Cargo.toml's [workspace.package]" >&2; exit 1; }
# rustup names a release by its full version (1.89 -> 1.89.0).
case "$msrv" in
  *.*.*) toolchain="$msrv" ;;
  *) toolchain="$msrv.0" ;;
esac

promising=()
for manifest in crates/*/Cargo.toml; do
  if grep -q '^rust-version.workspace = true' "$manifest"; then
    promising+=("$(sed -n 's/^name = "\(.*\)"$/\1/p' "$manifest" | head -n 1)")
  fi
done

if [ "$#" -gt 0 ]; then
  packages=("$@")
else
  packages=()
  for crate in "${promising[@]}"; do
    packages+=(-p "$crate")
  done
fi

if ! rustup run "$toolchain" rustc --version >/dev/null 2>&1; then
  echo "== installing Rust $toolchain (minimal profile)"
  rustup toolchain install "$toolchain" --profile minimal
fi

echo "== cargo +$toolchain check ${packages[*]} (rust-version $msrv; crates that promise it: ${promising[*]})"
CARGO_TARGET_DIR="${MSRV_TARGET_DIR:-target/msrv}" \
  cargo "+$toolchain" check --locked "${packages[@]}"
echo "== MSRV $msrv: ok"
