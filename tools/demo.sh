#!/usr/bin/env bash
# Installs what is missing, builds the Release tree and runs the main job on the built-in defaults:
#   1. a paired mentor/trainee session on 127.0.0.1 (two hrtc processes, their VE stations),
#      its logs, report.md and pictures written to out/session/,
#   2. the default delay sweep (offline, simulated time), written to out/sweep/
#      (sweep.csv, summary.json and rmse.png).
set -euo pipefail
cd "$(dirname "$0")/.."
tools/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)"
bin=build/release/tools/telementor

echo "== telementor pair: a scripted mentor/trainee session on 127.0.0.1, written to out/session/ =="
"$bin" pair --out out/session

echo
echo "== telementor sweep: prediction RMSE against delay (Fig. 3.14d), written to out/sweep/ =="
"$bin" sweep --out out/sweep

echo
echo "== where the results are =="
echo "session report:   $PWD/out/session/report.md"
echo "session pictures: $PWD/out/session/{tracking,path,forces,link,servo_period}.png"
echo "sweep:            $PWD/out/sweep/sweep.csv, summary.json, rmse.png"
echo "(again from the logs: $bin report out/session)"
