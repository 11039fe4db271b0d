#!/usr/bin/env bash
# Creates (or reuses) the Python virtual environment with the independent MCAP readers
# that the interop tests use, pinned in python/requirements.txt, and prints its python.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
venv="${VRM_VENV:-$root/.venv}"
req="$root/python/requirements.txt"
stamp="$venv/.requirements.sha256"
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  python3 -m venv "$venv" >&2
  # No wheel cache: the venv is built once, and the cache would double its 1 GB on disk.
  "$venv/bin/pip" install --quiet --disable-pip-version-check --no-cache-dir -r "$req" >&2
  echo "$want" > "$stamp"
fi
echo "$venv/bin/python"
