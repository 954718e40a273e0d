#!/usr/bin/env python3
"""The passivity grid on real processes (issue 16): `telementor pair` over delays x jitter x loss x predictors.

`telementor passivity-grid` runs the same grid on the simulated pair, in simulated time. This
runs each setting as a real two-hrtc session on 127.0.0.1 (the netem emulator in each site's
egress, authenticated link, the shipped configs, real threads and a real clock), reads the
`pair --json` report, and prints one Markdown row per run:

  clamped      each site's ticks at its device's force limit (device.clamped)
  oscillation  the detector's verdict per site (band RMS above 2.5 Hz and its frequency)
  observer     the lowest passivity-observer reserve per site, mJ (bound: --observer-bound)
  up           each site's share of ticks with the link up
  RMSE         the trainee's tracking error against the mentor, x / y / z, mm

Exits 1 if a TDPA run clamped, oscillated or took its observer below the bound.
  tools/pair_grid.py --build build/release [--delays 0ms,50ms,...] [--jitters 0ms,20ms]
                     [--losses 0%,5%] [--predictors none,first-order,kf4,adaptive,auto]
                     [--passivity tdpa|off] [--duration 20s] [--json out.json]
Each run takes its duration plus a few seconds of start-up: the full grid (6 x 2 x 2 x 5 = 120
runs of 20 s) took 42 minutes on this VM. Run it on an otherwise idle machine: both sites' servos
share its cores with whatever else runs.
"""
import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(build: Path, delay: str, jitter: str, loss: str, predictor: str, passivity: str, duration: str) -> dict:
    args = [str(build / "tools" / "telementor"), "pair", "--delay", delay, "--jitter", jitter, "--loss", loss,
            "--predictor", predictor, "--duration", duration, "--no-ve", "--json",
            "--mentor-set", f"controller.passivity={passivity}", "--trainee-set", f"controller.passivity={passivity}"]
    p = subprocess.run(args, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} exited {p.returncode}:\n{p.stderr[-2000:]}")
    return json.loads(p.stdout)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=str(ROOT / "build" / "release"), type=lambda p: Path(p).resolve())
    ap.add_argument("--delays", default="0ms,50ms,100ms,150ms,250ms,500ms")
    ap.add_argument("--jitters", default="0ms,20ms")
    ap.add_argument("--losses", default="0%,5%")
    ap.add_argument("--predictors", default="none,first-order,kf4,adaptive,auto")
    ap.add_argument("--passivity", default="tdpa", choices=["tdpa", "off"])
    ap.add_argument("--duration", default="20s")
    ap.add_argument("--observer-bound", type=float, default=-1.0, help="lowest observer reserve a run may reach, mJ")
    ap.add_argument("--json", help="also write every run's figures here")
    a = ap.parse_args()
    rows, ok_all = [], True
    print(f"telementor pair, {a.duration} each, passivity {a.passivity}, build {a.build}")
    print("| delay | jitter | loss | predictor | RMSE x / y / z (mm) | clamped m / t | oscillation m / t (band RMS N @ Hz) "
          "| observer min m / t (mJ) | up m / t | ok |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for delay in a.delays.split(","):
        for jitter in a.jitters.split(","):
            for loss in a.losses.split(","):
                for predictor in a.predictors.split(","):
                    d = run(a.build, delay, jitter, loss, predictor, a.passivity, a.duration)
                    sites = [d["mentor"], d["trainee"]]
                    clamped = [s["device"]["clamped"] for s in sites]
                    osc = [s["oscillation"] for s in sites]
                    obs = [s["passivity"]["observer_min_mj"] for s in sites]
                    up = [d["link_up_share"][r] for r in ("mentor", "trainee")]
                    ok = all(c == 0 for c in clamped) and not any(o["detected"] for o in osc) and all(
                        x is not None and x >= a.observer_bound for x in obs)
                    ok_all &= ok
                    r = d["tracking_rmse_mm"]
                    fo = lambda o: f"{'YES ' if o['detected'] else ''}{o['band_rms_n']:.2f}@{o['dominant_hz']:.1f}"
                    print(f"| {delay} | {jitter} | {loss} | {predictor} | {r['x']:.2f} / {r['y']:.2f} / {r['z']:.2f} "
                          f"| {clamped[0]} / {clamped[1]} | {fo(osc[0])} / {fo(osc[1])} | {obs[0]:.3f} / {obs[1]:.3f} "
                          f"| {100 * up[0]:.0f} / {100 * up[1]:.0f} % | {'yes' if ok else 'NO'} |", flush=True)
                    rows.append({"delay": delay, "jitter": jitter, "loss": loss, "predictor": predictor,
                                 "passivity": a.passivity, "ok": ok, "tracking_rmse_mm": r, "clamped": clamped,
                                 "oscillation": osc, "observer_min_mj": obs, "link_up_share": up})
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    if a.passivity == "tdpa":
        print("every TDPA run: no clamped tick, no sustained oscillation, observer >= "
              f"{a.observer_bound:.3f} mJ" if ok_all else "FAILED: a TDPA run clamped, oscillated or took its observer "
              f"below {a.observer_bound:.3f} mJ")
    return 0 if ok_all or a.passivity == "off" else 1


if __name__ == "__main__":
    sys.exit(main())
