#!/usr/bin/env bash
# Installs what is missing, builds the Release tree and runs the main job on the built-in defaults.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)"
bin=build/release
echo "== telementor estimate-bench: velocity/acceleration estimation, thesis §3.6.1 =="
"$bin/tools/telementor" estimate-bench
