#!/usr/bin/python3
"""RMSE against delay from a `telementor sweep` sweep.csv, as in Fig. 3.14d of the thesis:
one panel per axis (x, y, z; never combined, Eq. 3.51), one line per method, the shaded band
+-1 standard deviation over runs, the crossovers (where the best method changes) marked, one
legend for all panels, and a title naming the conditions (trajectory, jitter, loss, runs,
noise) from the summary.json beside the CSV.

usage: /usr/bin/python3 tools/plot_sweep.py DIR/sweep.csv DIR/rmse.png [--title TEXT] [--log-rmse]

Needs matplotlib (Debian: python3-matplotlib). Only the standard library otherwise.
"""
import argparse
import csv
import json
import math
import os
import sys
from collections import defaultdict


def load(path):
    data = defaultdict(list)  # (method, axis, delay) -> [rmse]
    methods = []
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        need = {"delay_ms", "method", "axis", "run", "rmse_mm"}
        if reader.fieldnames is None or not need.issubset(reader.fieldnames):
            sys.exit(f"{path}: expected columns {sorted(need)}, got {reader.fieldnames}")
        for line, row in enumerate(reader, start=2):
            try:
                key = (row["method"], row["axis"], float(row["delay_ms"]))
                data[key].append(float(row["rmse_mm"]))
            except ValueError as e:
                sys.exit(f"{path}:{line}: {e}")
            if row["method"] not in methods:
                methods.append(row["method"])
    return data, methods


def conditions(summary):
    """The sweep's conditions as a title line, from summary.json's config."""
    c = summary.get("config", {})
    parts = [f"trajectory {c.get('trajectory', '?')}", c.get("mode", "?"),
             f"jitter {c.get('jitter_ms', 0):g} ms", f"loss {c.get('loss_percent', 0):g}%"]
    if c.get("netem_extra"):
        parts.append(f"netem +'{c['netem_extra']}'")
    parts += [f"{c.get('runs', '?')} runs", f"noise +-{c.get('noise_mm', 0):g} mm",
              f"T_d^max = delay + jitter + {c.get('margin_ms', 0):g} ms"]
    return ", ".join(parts)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("png")
    ap.add_argument("--title", default="", help="first title line (default: none)")
    ap.add_argument("--log-rmse", action="store_true", help="logarithmic RMSE axis (one method far above the others)")
    a = ap.parse_args()
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        sys.exit("matplotlib is missing: apt-get install python3-matplotlib, and run with /usr/bin/python3")
    data, methods = load(a.csv)
    summary_path = os.path.join(os.path.dirname(os.path.abspath(a.csv)), "summary.json")
    summary = {}
    if os.path.exists(summary_path):
        with open(summary_path) as f:
            summary = json.load(f)
    runs = max((len(v) for v in data.values()), default=0)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.8), sharex=True)
    styles = {"none": ":", "first-order": "--", "kf4": "-", "adaptive": "-.", "auto": "-"}
    for panel, axis in zip(axes, "xyz"):
        for m in methods:
            delays = sorted(d for (mm, ax, d) in data if mm == m and ax == axis)
            if not delays:
                continue
            mean = [sum(data[(m, axis, d)]) / len(data[(m, axis, d)]) for d in delays]
            std = []
            for d, mu in zip(delays, mean):
                v = data[(m, axis, d)]
                std.append(math.sqrt(sum((x - mu) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else 0.0)
            lw = 2.2 if m == "auto" else 1.4
            (line,) = panel.plot(delays, mean, styles.get(m, "-"), lw=lw, marker="o", ms=3, label=m)
            panel.fill_between(delays, [u - s for u, s in zip(mean, std)], [u + s for u, s in zip(mean, std)],
                               color=line.get_color(), alpha=0.2)
        for k, c in enumerate(summary.get("crossovers_ms", {}).get(axis, [])):
            panel.axvline(c["delay_ms"], color="0.4", ls=":", lw=1.0)
            panel.annotate(f"{c['from']}->{c['to']}\n{c['delay_ms']:.0f} ms", xy=(c["delay_ms"], 1.0),
                           xycoords=("data", "axes fraction"), xytext=(3, -4 - 22 * k), textcoords="offset points",
                           fontsize=7, va="top", color="0.3")
        panel.set_title(f"{axis} axis")
        panel.set_xlabel("one-way delay (ms)")
        if a.log_rmse:
            panel.set_yscale("log")
        panel.grid(True, alpha=0.3, which="both" if a.log_rmse else "major")
    axes[0].set_ylabel("position RMSE (mm)" + (", log scale" if a.log_rmse else ""))
    handles, labels = axes[0].get_legend_handles_labels()
    band = f"band: +-1 sd over {runs} runs" if runs > 1 else "one run (no band)"
    fig.legend(handles, labels, loc="lower center", ncol=len(labels) + 1, title=f"method ({band}; dotted: crossover)",
               fontsize=9, title_fontsize=9)
    title = [t for t in (a.title, conditions(summary) if summary else "") if t]
    if title:
        fig.suptitle("\n".join(title), fontsize=10)
    fig.tight_layout(rect=(0, 0.12, 1, 0.93 if len(title) > 1 else 0.96))
    fig.savefig(a.png, dpi=120)
    print(f"wrote {a.png}")


if __name__ == "__main__":
    main()
