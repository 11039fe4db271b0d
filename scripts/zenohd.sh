#!/usr/bin/env bash
# Installs the zenoh router the fleet test runs (zenohd 1.10.2, the version of the zenoh
# crate vrm links) into .tools/zenohd unless it is there; prints its path.
set -euo pipefail
cd "$(dirname "$0")/.."
root=.tools/zenohd
if ! [ -x "$root/bin/zenohd" ] || ! "$root/bin/zenohd" --version 2>/dev/null | grep -q "v1.10.2"; then
    cargo install zenohd --version 1.10.2 --locked --root "$root" >&2
fi
echo "$PWD/$root/bin/zenohd"
