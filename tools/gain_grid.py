#!/usr/bin/env python3
"""Does TDPA let the guiding gains stay higher at long delays? (issue 16's gain question)

Scales the gain schedule's rows from --from-ms on by each --factors value (K_p and K_d alike,
never above the schedule's 0 ms row), writes the scaled mentor.yaml / trainee.yaml into a
directory per factor, and runs `telementor passivity-grid --configs DIR` (the simulated pair)
over the given delays, with jitter, loss and predictors as passivity-grid's defaults. Prints
one row per factor: runs failing the grid's criteria (clamped tick, sustained oscillation,
observer below the bound), the most clamped ticks of a site, runs with a sustained
oscillation, and per delay the geometric mean over the settings of each run's summed
x / y / z tracking RMSE over the same setting at the first factor.

  tools/gain_grid.py --build build/release --factors 1,1.2,1.5,2 [--from-ms 60]
                     [--delays 50ms,100ms,150ms,250ms,500ms] [--passivity tdpa|off] [--out DIR]
The first factor is the reference (use 1). About 1 minute per factor for 100 runs.
"""
import argparse
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ROW = re.compile(r"(\s*- \{delay_ms: )(\d+)(,\s*kp_n_mm: )([0-9.eE+-]+)(,\s*kd_n_s_mm: )([0-9.eE+-]+)(\}.*)")


def scaled_configs(src: Path, dst: Path, factor: float, from_ms: float) -> None:
    dst.mkdir(parents=True, exist_ok=True)
    for item in src.iterdir():
        target = dst / item.name
        if item.is_dir():
            shutil.copytree(item, target, dirs_exist_ok=True)
        else:
            shutil.copy(item, target)
    for site in ("mentor", "trainee"):
        lines, rows = [], []
        for line in (src / f"{site}.yaml").read_text().splitlines():
            m = ROW.match(line)
            if m:
                rows.append((float(m.group(2)), float(m.group(4)), float(m.group(6))))
            lines.append((line, m))
        if not rows:
            raise SystemExit(f"{src / (site + '.yaml')}: no controller.gain_schedule rows found")
        kp0, kd0 = min(rows)[1], min(rows)[2]
        out = []
        for line, m in lines:
            if m:
                delay, kp, kd = float(m.group(2)), float(m.group(4)), float(m.group(6))
                if delay >= from_ms:
                    kp, kd = min(kp * factor, kp0), min(kd * factor, kd0)
                line = f"{m.group(1)}{m.group(2)}{m.group(3)}{kp:.6g}{m.group(5)}{kd:.6g}{m.group(7)}"
            out.append(line)
        (dst / f"{site}.yaml").write_text("\n".join(out) + "\n")


def grid(telementor: Path, configs: Path, delays: str, passivity: str) -> list:
    args = [str(telementor), "passivity-grid", "--configs", str(configs), "--delays", delays, "--passivity", passivity,
            "--json"]
    p = subprocess.run(args, capture_output=True, text=True)
    if p.returncode not in (0, 1):  # 1: some run failed the criteria, which is data here
        raise SystemExit(f"{' '.join(args)} exited {p.returncode}:\n{p.stderr[-2000:]}")
    return json.loads(p.stdout)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=str(ROOT / "build" / "release"), type=lambda p: Path(p).resolve())
    ap.add_argument("--configs", default=str(ROOT / "configs"), type=Path)
    ap.add_argument("--factors", default="1,1.2,1.5,2")
    ap.add_argument("--from-ms", type=float, default=60.0, help="scale the rows at and beyond this T_d^max, ms")
    ap.add_argument("--delays", default="50ms,100ms,150ms,250ms,500ms")
    ap.add_argument("--passivity", default="tdpa", choices=["tdpa", "off"])
    ap.add_argument("--out", help="keep the scaled configs here (default: a temporary directory)")
    a = ap.parse_args()
    factors = [float(f) for f in a.factors.split(",")]
    telementor = a.build / "tools" / "telementor"
    if not telementor.is_file():
        raise SystemExit(f"{telementor}: not built")
    work = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="gain_grid_"))
    key = lambda r: (r["delay_ms"], r["jitter_ms"], r["loss_pct"], r["predictor"])
    print(f"passivity {a.passivity}, rows from {a.from_ms:g} ms scaled, delays {a.delays}")
    print("| factor | runs failing | most clamped ticks | sustained oscillations | RMSE ratio per delay |")
    print("|---|---|---|---|---|")
    reference = None
    for f in factors:
        d = work / f"factor_{f:g}"
        scaled_configs(a.configs, d, f, a.from_ms)
        runs = {key(r): r for r in grid(telementor, d, a.delays, a.passivity)}
        reference = reference or runs
        per_delay: dict = {}
        for k, r in runs.items():
            per_delay.setdefault(k[0], []).append(math.log(sum(r["tracking_rmse_mm"]) / sum(reference[k]["tracking_rmse_mm"])))
        ratios = " / ".join(f"{math.exp(sum(v) / len(v)):.3f}" for _, v in sorted(per_delay.items()))
        fails = sum(1 for r in runs.values() if not r["ok"])
        clamped = max(max(r["mentor"]["clamped"], r["trainee"]["clamped"]) for r in runs.values())
        osc = sum(1 for r in runs.values()
                  if r["mentor"]["stats"]["oscillation"]["detected"] or r["trainee"]["stats"]["oscillation"]["detected"])
        shown_fails = str(fails) if a.passivity == "tdpa" else "–"
        print(f"| {f:g} | {shown_fails} / {len(runs)} | {clamped} | {osc} | {ratios} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
