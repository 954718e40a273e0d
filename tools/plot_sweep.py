#!/usr/bin/python3
"""RMSE against delay from a `telementor sweep` sweep.csv, as in Fig. 3.14d of the thesis:
one panel per axis (x, y, z; never combined, Eq. 3.51), one line per method, the shaded band
the standard deviation over runs.

usage: /usr/bin/python3 tools/plot_sweep.py DIR/sweep.csv DIR/rmse.png [--title TEXT]

Needs matplotlib (Debian: python3-matplotlib). Only the standard library otherwise.
"""
import argparse
import csv
import math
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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("png")
    ap.add_argument("--title", default="")
    a = ap.parse_args()
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        sys.exit("matplotlib is missing: apt-get install python3-matplotlib, and run with /usr/bin/python3")
    data, methods = load(a.csv)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), sharex=True)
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
        panel.set_title(f"{axis} axis")
        panel.set_xlabel("one-way delay (ms)")
        panel.grid(True, alpha=0.3)
    axes[0].set_ylabel("position RMSE (mm)")
    axes[0].legend()
    if a.title:
        fig.suptitle(a.title)
    fig.tight_layout()
    fig.savefig(a.png, dpi=120)
    print(f"wrote {a.png}")


if __name__ == "__main__":
    main()
