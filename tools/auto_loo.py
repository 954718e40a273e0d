#!/usr/bin/env python3
"""Judges `auto`'s guards and settings by leave-one-out (issue 13, item 3).

The corpus: the three presets (hand3d, drawing, handwriting), every t,x,y,z recording in the
--recordings folders, and a generated family of short fast 3-D paths (minimum-jerk through random
via points, `telementor trajectory`, seeded: 1.5-3 s, 1 kHz, sensor noise +-0.01-0.1 mm added by
the sweep, peaks of several hundred to ~2500 mm/s), and the presets cut to --cut lengths (1.5 and
2 s: their start weighs as a short path's, target 1.10). For every trajectory the fixed methods
(none, first-order, kf4, adaptive) are swept once, then `auto` once per setting of the grid
(`telementor sweep --set predictor.auto.KEY=VALUE`); the score of a (trajectory, setting) is the
worst auto / best-fixed RMSE ratio over the delays and axes, as `telementor sweep` scores it (the
whole trajectory after its 0.25 s warm-up, so the start counts).

Leave-one-out: for each trajectory in turn, the setting chosen on all the others (least worst
score over them, each score divided by its family's target: 1.05 for presets and recordings, 1.10
for the short family and the cut presets; worst scores within --tie (0.01) of the least are a tie,
decided by the geometric mean of the ratios; with --rule real-first, settings that miss a preset's
or a recording's target rank after those that meet them all, and then those with more of the
others over their target after those with fewer) is scored on the one left out. Prints the grid's
best and the defaults' figures, the leave-one-out table (the chosen setting, the held-out worst
ratio and where, the held-out geometric mean), and the overall geometric mean of the held-out
ratios. --json writes everything.
Exit status 1 when a trajectory left out misses its target, 0 when none does.

  tools/auto_loo.py --build build/ci [--recordings tests/data/fmkit-leap ../shared/data/fmkit-leap]
                    [--family 12] [--seed 2026] [--delays 10ms:100ms:10ms] [--runs 1]
                    [--grid "settle_s=0.05,0.2;high_order_after_horizons=0,1,3"]
                    [--cut 1.5s,2s] [--rule minimax|real-first] [--tie 0.01] [--json FILE]
About 0.2-1 s of one core per sweep; the default grid (36 settings) over 29 trajectories
takes a few minutes on 2 cores.
"""
import argparse
import concurrent.futures as cf
import itertools
import json
import math
import os
import random
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FIXED = ["none", "first-order", "kf4", "adaptive"]
DEFAULT_GRID = "settle_s=0.05,0.1,0.2;high_order_after_horizons=0,1,3;forgetting_s=2,6;initial=first-order,kf4"
TARGET = {"preset": 1.05, "recording": 1.05, "short": 1.10, "cut": 1.10}


def parse_grid(text: str) -> list:
    axes = []
    for part in text.split(";"):
        key, _, values = part.partition("=")
        key = key.strip()
        if not key or not values:
            raise SystemExit(f"--grid: expected key=v1,v2;key=... , got '{part}'")
        axes.append([(key, v.strip()) for v in values.split(",")])
    return [dict(c) for c in itertools.product(*axes)]


# The link refuses samples past 1000 mm on an axis (link::ValidationLimits), and the sweep then
# fails: via points are reflected into +-WORKSPACE_MM, which leaves room for the path's overshoot
# between them. Reflection draws nothing, so a family that stays inside is unchanged.
WORKSPACE_MM = 900.0


def reflect(c: float) -> float:
    while abs(c) > WORKSPACE_MM:
        c = math.copysign(2.0 * WORKSPACE_MM, c) - c
    return c


def short_family(telementor: Path, n: int, seed: int, folder: Path) -> list:
    rng = random.Random(seed)
    out = []
    for i in range(n):
        duration = rng.uniform(1.5, 3.0)
        reach = rng.uniform(60.0, 450.0)  # mm between via points (at most)
        segments = max(2, round(duration / rng.uniform(0.3, 0.6)))
        times = [duration * k / segments for k in range(segments + 1)]
        points = [(0.0, 0.0, 0.0)]
        for _ in range(segments):
            x, y, z = points[-1]
            points.append(tuple(reflect(c + rng.uniform(-reach, reach)) for c in (x, y, z)))
        via = ";".join(f"{p[0]:.1f},{p[1]:.1f},{p[2]:.1f}@{t:.3f}" for p, t in zip(points, times))
        path = folder / f"short_{i:02d}.csv"
        noise = 10 ** rng.uniform(-2.0, -1.0)
        # The file is the truth; the sweep's sensor adds the noise, so that the sender's
        # estimator is told the noise it gets (its R comes from --noise-mm).
        subprocess.run([str(telementor), "trajectory", "--via", via, "--noise-mm", "0", "-o", str(path)],
                       check=True, stdout=subprocess.DEVNULL)
        out.append({"name": path.stem, "trajectory": str(path), "family": "short", "duration_s": round(duration, 2),
                    "noise_mm": round(noise, 4)})
    return out


def sweep(telementor: Path, item: dict, args, methods: list, setting: dict) -> dict:
    cmd = [str(telementor), "sweep", "--trajectory", item["trajectory"], "--delays", args.delays, "--methods",
           ",".join(methods), "--runs", str(args.runs), "--seed", str(args.seed), "--threads", "1", "--no-plot",
           "--json"]
    if item["family"] == "preset":
        cmd += ["--duration", args.preset_duration]
    elif item["family"] == "cut":
        cmd += ["--duration", item["duration"]]
    if "noise_mm" in item:
        cmd += ["--noise-mm", str(item["noise_mm"])]
    for key, value in setting.items():
        cmd += ["--set", f"predictor.auto.{key}={value}"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}\n{r.stderr.strip()}")
    return json.loads(r.stdout)


def ratios(fixed: dict, auto: dict) -> list:
    """(ratio, axis, delay_ms) for every delay and axis."""
    out = []
    for axis in "xyz":
        for d, delay in enumerate(fixed["delays_ms"]):
            best = min(fixed["methods"][m]["rmse_mm"][axis][d] for m in FIXED)
            a = auto["methods"]["auto"]["rmse_mm"][axis][d]
            if best <= 0.0:
                raise SystemExit("a fixed method with zero RMSE: the ratio would mean nothing")
            out.append((a / best, axis, delay))
    return out


def geo_mean(values) -> float:
    values = list(values)
    return math.exp(sum(math.log(v) for v in values) / len(values))


def label(setting: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in setting.items()) or "(the defaults: no --set)"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", default="build/ci", help="build tree with tools/telementor")
    ap.add_argument("--recordings", nargs="*", default=[str(ROOT / "tests/data/fmkit-leap")],
                    help="folders of t,x,y,z CSV recordings")
    ap.add_argument("--family", type=int, default=12, help="generated short fast trajectories")
    ap.add_argument("--seed", type=int, default=2026, help="seed of the family and of the sweeps")
    ap.add_argument("--delays", default="10ms:100ms:10ms")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--preset-duration", default="20s")
    ap.add_argument("--cut", default="1.5s,2s",
                    help="the presets cut to these lengths join the corpus too (target 1.10, as the short "
                         "family: the start weighs as much there); empty: none")
    ap.add_argument("--grid", default=DEFAULT_GRID, help="key=v1,v2;key=... over predictor.auto.*")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--rule", choices=["minimax", "real-first"], default="minimax",
                    help="how a fold chooses: minimax = least worst score/target over the others; "
                         "real-first = first meet the target on every preset and recording, then the fewest "
                         "over their target, then minimax")
    ap.add_argument("--tie", type=float, default=0.01,
                    help="worst/target figures within this of the fold's least are a tie, decided by the "
                         "geometric mean: a third-decimal difference on one trajectory must not pick the "
                         "setting (it flipped 26 folds once); 0: plain order")
    ap.add_argument("--json", help="write every score here")
    ap.add_argument("--keep", help="write the generated family here (default: a temporary folder)")
    args = ap.parse_args()

    telementor = ROOT / args.build / "tools/telementor"  # an absolute --build stays itself
    if not telementor.exists():
        raise SystemExit(f"{telementor}: not built (cmake --build {args.build} --target telementor)")
    # The defaults are scored as the sweep runs them without --set, not as a copy of their
    # values here (which could drift from AutoSelectConfig's).
    default = {}
    grid = parse_grid(args.grid) + [default]

    with tempfile.TemporaryDirectory(prefix="auto_loo_") as tmp:
        items = [{"name": p, "trajectory": p, "family": "preset"} for p in ("hand3d", "drawing", "handwriting")]
        seen = set()
        for folder in args.recordings:
            csvs = sorted(Path(folder).glob("*.csv"))
            if not csvs:
                raise SystemExit(f"--recordings {folder}: no folder with t,x,y,z .csv files there")
            for f in csvs:
                if f.name in seen:
                    continue
                seen.add(f.name)
                items.append({"name": f.stem.replace("fmkit_leap_", ""), "trajectory": str(f), "family": "recording"})
        family_dir = Path(args.keep) if args.keep else Path(tmp)
        family_dir.mkdir(parents=True, exist_ok=True)
        items += short_family(telementor, args.family, args.seed, family_dir)
        for length in filter(None, (c.strip() for c in args.cut.split(","))):
            items += [{"name": f"{p}_{length}", "trajectory": p, "family": "cut", "duration": length}
                      for p in ("hand3d", "drawing", "handwriting")]

        with cf.ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            fixed_jobs = {i: pool.submit(sweep, telementor, it, args, FIXED, {}) for i, it in enumerate(items)}
            auto_jobs = {(i, s): pool.submit(sweep, telementor, it, args, ["auto"], setting)
                         for i, it in enumerate(items) for s, setting in enumerate(grid)}
            fixed = {i: j.result() for i, j in fixed_jobs.items()}
            score = {}
            for (i, s), j in auto_jobs.items():
                score[(i, s)] = ratios(fixed[i], j.result())
            for i, it in enumerate(items):
                d = fixed[i]["delays_ms"]
                best = [min(fixed[i]["methods"][m]["rmse_mm"][a][k] for m in FIXED) for a in "xyz" for k in range(len(d))]
                it["best_fixed_rmse_mm_max"] = round(max(best), 4)

    worst = {k: max(v) for k, v in score.items()}
    n, g = len(items), len(grid)

    def objective(s: int, exclude: int) -> tuple:
        """(rank..., worst/target, geometric mean): the ranks order first, then choose() ties the
        worst figures within --tie and lets the geometric mean decide."""
        others = [i for i in range(n) if i != exclude]
        scaled = [worst[(i, s)][0] / TARGET[items[i]["family"]] for i in others]
        overall = (max(scaled), geo_mean(r for i in others for r, _, _ in score[(i, s)]))
        if args.rule == "minimax":
            return overall
        # real-first: a setting that buys a short synthetic path's ratio with a real hand's is
        # no gain to a user of the hrtc, so misses on presets and recordings rank first, then
        # how many of the others miss their target, and only then by how much the worst misses.
        real = [worst[(i, s)][0] / TARGET[items[i]["family"]] for i in others
                if items[i]["family"] not in ("short", "cut")]
        return (max([1.0] + real), sum(1 for x in scaled if x > 1.0)) + overall

    def choose(exclude: int) -> int:
        keys = {s: objective(s, exclude) for s in range(g)}
        rank = min(k[:-2] for k in keys.values())
        tied = [s for s in range(g) if keys[s][:-2] == rank]
        least = min(keys[s][-2] for s in tied)
        return min((s for s in tied if keys[s][-2] <= least + args.tie), key=lambda s: (keys[s][-1], keys[s][-2]))

    d_index = grid.index(default)
    best_all = choose(-1)
    print(f"corpus: {n} trajectories ({sum(it['family'] == 'preset' for it in items)} presets, "
          f"{sum(it['family'] == 'recording' for it in items)} recordings, "
          f"{sum(it['family'] == 'short' for it in items)} short generated, "
          f"{sum(it['family'] == 'cut' for it in items)} presets cut short), {g} settings, delays {args.delays}, "
          f"{args.runs} run(s)")
    for name, s in (("defaults", d_index), ("best on all", best_all)):
        o = objective(s, -1)
        print(f"{name:12s} {label(grid[s])}: worst/target {o[-2]:.3f}, geometric mean {o[-1]:.3f}")

    print()
    print("| left out | family | chosen on the others | held-out worst | where | held-out geo-mean | defaults' worst |")
    print("|---|---|---|---|---|---|---|")
    rows, held = [], []
    for h in range(n):
        s = choose(h)
        w = worst[(h, s)]
        gm = geo_mean(r for r, _, _ in score[(h, s)])
        held += [r for r, _, _ in score[(h, s)]]
        ok = "" if w[0] <= TARGET[items[h]["family"]] else " **over**"
        print(f"| {items[h]['name']} | {items[h]['family']} | {label(grid[s])} | {w[0]:.3f}{ok} | "
              f"{w[1]} @ {w[2]:g} ms | {gm:.3f} | {worst[(h, d_index)][0]:.3f} |")
        rows.append({"left_out": items[h], "chosen": grid[s], "worst": w[0], "axis": w[1], "delay_ms": w[2],
                     "geo_mean": gm, "defaults_worst": worst[(h, d_index)][0]})
    over = sum(1 for r in rows if r["worst"] > TARGET[r["left_out"]["family"]])
    print()
    print(f"held out: geometric mean {geo_mean(held):.3f} over {len(held)} ratios; "
          f"{over} of {n} trajectories over their target")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "grid": grid, "defaults": default, "best_on_all": grid[best_all], "items": items, "loo": rows,
            "worst": {f"{items[i]['name']}|{label(grid[s])}": worst[(i, s)][0] for i in range(n) for s in range(g)},
            "held_out_geo_mean": geo_mean(held)}, indent=1))
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
