#!/usr/bin/python3
"""Figures of a `telementor hardness` run: hardness.png, the mean rating per stiffness level
and method as in Fig. 4.10 of the thesis (A = E = 1, B = D = 2, C = 3), and taps.png, the
force and torque felt at the holding point during one Case I and one Case II tap per method.

usage: /usr/bin/python3 tools/plot_hardness.py DIR/summary.json DIR/taps.csv OUTDIR

Needs matplotlib (Debian: python3-matplotlib). Only the standard library otherwise.
"""
import argparse
import csv
import json
import sys
from collections import defaultdict


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("summary")
    ap.add_argument("taps")
    ap.add_argument("outdir")
    args = ap.parse_args()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(args.summary) as f:
        s = json.load(f)
    for key in ("mean_rating", "stiffness_n_mm"):
        if key not in s:
            sys.exit(f"{args.summary}: no '{key}'")
    k = s["stiffness_n_mm"]
    fig, ax = plt.subplots(figsize=(6, 4))
    for method, means in s["mean_rating"].items():
        ax.plot(k, means, marker="o", label=method)
    ax.set_xlabel("stiffness (N/mm)")
    ax.set_ylabel("mean rating (A=E=1, B=D=2, C=3)")
    ax.set_ylim(0.8, 3.2)
    ax.set_title(f"simulated study, {s.get('users', '?')} users (cf. Fig. 4.10)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(f"{args.outdir}/hardness.png", dpi=120)

    data = defaultdict(lambda: ([], [], [], []))
    methods = []
    with open(args.taps, newline="") as f:
        reader = csv.DictReader(f)
        need = {"method", "case", "t_s", "force_n", "torque_nm", "contact_force_n"}
        if reader.fieldnames is None or not need.issubset(reader.fieldnames):
            sys.exit(f"{args.taps}: expected columns {sorted(need)}, got {reader.fieldnames}")
        for line, row in enumerate(reader, start=2):
            try:
                d = data[(row["method"], int(row["case"]))]
                d[0].append(float(row["t_s"]) * 1e3)
                d[1].append(float(row["force_n"]))
                d[2].append(float(row["torque_nm"]) * 1e3)
                d[3].append(float(row["contact_force_n"]))
            except ValueError as e:
                sys.exit(f"{args.taps}:{line}: {e}")
            if row["method"] not in methods:
                methods.append(row["method"])
    fig, axes = plt.subplots(2, len(methods), figsize=(3.2 * len(methods), 5.5), sharex=True, squeeze=False)
    for col, method in enumerate(methods):
        for case, style in ((1, "-"), (2, "--")):
            t, force, torque, contact = data[(method, case)]
            axes[0][col].plot(t, force, style, label=f"Case {'I' if case == 1 else 'II'} felt")
            axes[0][col].plot(t, contact, style, alpha=0.4, label=f"Case {'I' if case == 1 else 'II'} k·d")
            axes[1][col].plot(t, torque, style, label=f"Case {'I' if case == 1 else 'II'}")
        axes[0][col].set_title(method)
        axes[1][col].set_xlabel("time from contact (ms)")
        for r in (0, 1):
            axes[r][col].axvline(0.0, color="grey", lw=0.5)
            axes[r][col].grid(True, alpha=0.3)
    axes[0][0].set_ylabel("force along the normal (N)")
    axes[1][0].set_ylabel("torque about the holding point,\nexpected direction (mN·m)")
    axes[0][0].legend(fontsize=7)
    axes[1][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(f"{args.outdir}/taps.png", dpi=110)


if __name__ == "__main__":
    main()
