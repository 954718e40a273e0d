#!/usr/bin/python3
"""Pictures of one telementoring session from the two sites' position logs (hrtc --position-log;
columns in the README, "Log files"), for `telementor pair --out` and `telementor report`:

  tracking.png      mentor and trainee per axis over time (the scored window shaded)
  path.png          the 2-D (x, y) path of both
  forces.png        the force sent at each site per axis, with the clamp line when known
  link.png          measured one-way delay and T_d^max (playout delay) over time, link-down
                    and handshaking intervals shaded, per site
  servo_period.png  histogram of the interval between logged ticks (the servo period when
                    log.every_n_ticks is 1)

usage: /usr/bin/python3 tools/plot_session.py --mentor M.csv --trainee T.csv --out DIR
           [--skip-from T] [--mentor-force-limit N] [--trainee-force-limit N]

Needs matplotlib (Debian: python3-matplotlib). Only the standard library otherwise.
"""
import argparse
import csv
import math
import os
import sys

STATUS = {0: "down", 1: "handshaking", 2: "up"}


def load(path):
    cols = {}
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            sys.exit(f"{path}: empty file")
        for need in ("t", "x", "y", "z"):
            if need not in header:
                sys.exit(f"{path}:1: no column '{need}' (header {','.join(header)})")
        for name in header:
            cols[name] = []
        for line, row in enumerate(reader, start=2):
            if not row:
                continue
            if len(row) != len(header):
                sys.exit(f"{path}:{line}: {len(row)} cells, the header has {len(header)}")
            try:
                for name, cell in zip(header, row):
                    cols[name].append(float(cell))
            except ValueError as e:
                sys.exit(f"{path}:{line}: {e}")
    t0 = cols["t"][0] if cols["t"] else 0.0
    return cols, t0


def intervals(t, status, value):
    """[(start, end)] where status == value."""
    out, start = [], None
    for ti, s in zip(t, status):
        if s == value and start is None:
            start = ti
        elif s != value and start is not None:
            out.append((start, ti))
            start = None
    if start is not None:
        out.append((start, t[-1]))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mentor", required=True)
    ap.add_argument("--trainee", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--skip-from", type=float, default=None, help="start of the scored window, log seconds")
    ap.add_argument("--mentor-force-limit", type=float, default=None)
    ap.add_argument("--trainee-force-limit", type=float, default=None)
    a = ap.parse_args()
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        sys.exit("matplotlib is missing: apt-get install python3-matplotlib, and run with /usr/bin/python3")

    m, m0 = load(a.mentor)
    tr, t0 = load(a.trainee)
    origin = min(m0, t0)  # times are shown from the earlier log's start
    sites = [("mentor", m, a.mentor_force_limit), ("trainee", tr, a.trainee_force_limit)]
    rel = {name: [x - origin for x in c["t"]] for name, c, _ in sites}
    os.makedirs(a.out, exist_ok=True)
    scored_from = None if a.skip_from is None else a.skip_from - origin
    scored_to = min(m["t"][-1], tr["t"][-1]) - origin

    # Mentor against trainee per axis over time.
    fig, axes = plt.subplots(3, 1, figsize=(11, 7.5), sharex=True)
    for panel, axis in zip(axes, "xyz"):
        for name, c, _ in sites:
            panel.plot(rel[name], c[axis], lw=1.0, label=name)
        if scored_from is not None:
            panel.axvspan(scored_from, scored_to, color="0.9", zorder=0, label="scored window" if axis == "x" else None)
        panel.set_ylabel(f"{axis} (mm)")
        panel.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="upper right", ncol=3)
    fig.suptitle("mentor and trainee stylus position per axis")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(os.path.join(a.out, "tracking.png"), dpi=110)
    plt.close(fig)

    # The 2-D path.
    fig, ax = plt.subplots(figsize=(6.5, 6))
    for name, c, _ in sites:
        ax.plot(c["x"], c["y"], lw=1.0, label=name)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title("the 2-D path of both (x, y)")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "path.png"), dpi=110)
    plt.close(fig)

    # Forces with the clamp line.
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    for panel, (name, c, limit) in zip(axes, sites):
        if "fx" not in c:
            panel.text(0.5, 0.5, "no force columns in this log", ha="center", transform=panel.transAxes)
            continue
        for axis in "xyz":
            panel.plot(rel[name], c["f" + axis], lw=0.8, label=f"f{axis}")
        norm = [math.sqrt(fx * fx + fy * fy + fz * fz) for fx, fy, fz in zip(c["fx"], c["fy"], c["fz"])]
        panel.plot(rel[name], norm, lw=0.8, color="k", alpha=0.6, label="|f|")
        if limit is not None:
            panel.axhline(limit, color="r", ls="--", lw=1.0, label=f"clamp {limit:g} N")
            panel.axhline(-limit, color="r", ls="--", lw=1.0)
        panel.set_ylabel(f"{name} force (N)")
        panel.grid(True, alpha=0.3)
        panel.legend(loc="upper right", ncol=5, fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("force sent to each device")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(os.path.join(a.out, "forces.png"), dpi=110)
    plt.close(fig)

    # Delay, T_d^max and down intervals.
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    for panel, (name, c, _) in zip(axes, sites):
        if "delay_ms" in c:
            panel.plot(rel[name], c["delay_ms"], lw=0.8, label="one-way delay (measured)")
        if "playout_ms" in c:
            panel.plot(rel[name], c["playout_ms"], lw=1.2, label="T_d^max (playout delay)")
        if "status" in c:
            for value, colour in ((0, "tab:red"), (1, "tab:orange")):
                for k, (s, e) in enumerate(intervals(rel[name], c["status"], value)):
                    panel.axvspan(s, e, color=colour, alpha=0.2, label=f"link {STATUS[value]}" if k == 0 else None)
        panel.set_ylabel(f"{name} (ms)")
        panel.grid(True, alpha=0.3)
        panel.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("the haptic link as each site received it")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(os.path.join(a.out, "link.png"), dpi=110)
    plt.close(fig)

    # Servo period histogram.
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for name, c, _ in sites:
        t = c["t"]
        periods = [(b - a_) * 1e6 for a_, b in zip(t, t[1:])]
        if periods:
            ax.hist(periods, bins=100, histtype="step", lw=1.2, label=f"{name} ({len(periods)} intervals)")
    ax.set_yscale("log")
    ax.set_xlabel("interval between logged ticks (us)")
    ax.set_ylabel("count")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title("servo period histogram")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "servo_period.png"), dpi=110)
    plt.close(fig)
    print(f"wrote tracking.png, path.png, forces.png, link.png, servo_period.png in {a.out}")


if __name__ == "__main__":
    main()
