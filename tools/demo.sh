#!/usr/bin/env bash
# Installs what is missing, builds the Release tree and runs the main job on the built-in defaults:
#   1. a paired mentor/trainee session on 127.0.0.1 (two hrtc processes, their VE stations,
#      each with its web page, and an observer's page: the URLs are printed at the start),
#      its logs, report.md and pictures written to out/session/,
#   2. the default delay sweep (offline, simulated time), written to out/sweep/
#      (sweep.csv, summary.json and rmse.png),
#   3. the uniform-hardness study of Chapter 4 (simulated users, Table 4.4, Fig. 4.10), written
#      to out/hardness/ (trials.csv, taps.csv, summary.json, hardness.png, taps.png),
#   4. a 2 s live 6-DOF session (telementor render-session), its log out/hardness/live.csv.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/install-deps.sh
. tools/ccache-env.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)"
bin=build/release/tools/telementor

echo "== telementor pair: a scripted mentor/trainee session on 127.0.0.1, written to out/session/ =="
"$bin" pair --web --out out/session  # prints each VE station's page URL and an observer's, open one in a browser

echo
echo "== telementor sweep: prediction RMSE against delay (Fig. 3.14d), written to out/sweep/ =="
"$bin" sweep --out out/sweep

echo
echo "== telementor hardness: Case I against Case II per method (Table 4.4, Fig. 4.10), written to out/hardness/ =="
"$bin" hardness --config configs/stick_on_ball.yaml --out out/hardness

echo
echo "== telementor render-session: 2 s live at 1 kHz, none then direct at 1 s, written to out/hardness/live.csv =="
"$bin" render-session --duration 2s --switch 1s:direct --no-stdin --out out/hardness/live.csv --plot out/hardness/live.png

echo
echo "== where the results are =="
echo "session report:   $PWD/out/session/report.md"
echo "session pictures: $PWD/out/session/{tracking,path,forces,link,servo_period}.png"
echo "sweep:            $PWD/out/sweep/sweep.csv, summary.json, rmse.png"
echo "hardness study:   $PWD/out/hardness/ (trials.csv, summary.json, hardness.png, taps.png)"
echo "live session:     $PWD/out/hardness/live.csv, live.png"
echo "(again from the logs: $bin report out/session)"
