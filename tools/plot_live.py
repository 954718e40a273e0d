#!/usr/bin/python3
"""Figure of a `telementor render-session` log: the force and the torque felt at the holding
point over the whole session (norms, N and N·mm), the method in force shaded behind them,
Case I and Case II taps marked.

usage: /usr/bin/python3 tools/plot_live.py LIVE.csv OUT.png

Needs matplotlib (Debian: python3-matplotlib). Only the standard library otherwise.
"""
import argparse
import csv
import math
import sys

COLOURS = {"none": "#dddddd", "direct": "#cfe3ff", "fixed-origin": "#ffe2c4", "variable-stiffness": "#d6f5d6"}
WANTED = ("t_s", "method", "case", "contact", "hp_force_x_n", "hp_force_y_n", "hp_force_z_n",
          "hp_torque_x_nm", "hp_torque_y_nm", "hp_torque_z_nm", "tap")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("png")
    args = ap.parse_args()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, method, case, contact, force, torque, tap = [], [], [], [], [], [], []
    with open(args.log, newline="") as f:
        rows = csv.DictReader(f)
        missing = [k for k in WANTED if k not in (rows.fieldnames or [])]
        if missing:
            sys.exit(f"{args.log}: missing columns {', '.join(missing)}")
        for line, r in enumerate(rows, start=2):
            try:
                t.append(float(r["t_s"]))
                force.append(math.sqrt(sum(float(r[f"hp_force_{a}_n"]) ** 2 for a in "xyz")))
                torque.append(1e3 * math.sqrt(sum(float(r[f"hp_torque_{a}_nm"]) ** 2 for a in "xyz")))
                method.append(r["method"])
                case.append(int(r["case"]))
                contact.append(r["contact"] == "1")
                tap.append(int(r["tap"]))
            except ValueError as e:
                sys.exit(f"{args.log}:{line}: {e}")
    if not t:
        sys.exit(f"{args.log}: no rows")

    fig, (af, at) = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    # The method in force, as shaded spans.
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or method[i] != method[start]:
            for ax in (af, at):
                ax.axvspan(t[start], t[i - 1], color=COLOURS.get(method[start], "#eeeeee"), lw=0)
            start = i
    af.plot(t, force, color="black", lw=0.7)
    at.plot(t, torque, color="black", lw=0.7)
    # First contact of each tap: Case I up-triangle, Case II down-triangle.
    seen = set()
    for i in range(len(t)):
        if contact[i] and case[i] and tap[i] not in seen:
            seen.add(tap[i])
            mk = "^" if case[i] == 1 else "v"
            af.plot(t[i], force[i], mk, color="tab:red" if case[i] == 1 else "tab:blue", ms=5)
    af.set_ylabel("|force| at holding point (N)")
    at.set_ylabel("|torque| about it (N·mm)")
    at.set_xlabel("session time (s)")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in COLOURS.values()]
    handles += [plt.Line2D([], [], marker="^", ls="", color="tab:red"), plt.Line2D([], [], marker="v", ls="", color="tab:blue")]
    af.legend(handles, list(COLOURS) + ["Case I contact", "Case II contact"], ncol=3, fontsize=8, loc="upper right")
    af.set_title("live session: felt wrench at the holding point, method in force shaded")
    for ax in (af, at):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.png, dpi=110)


if __name__ == "__main__":
    main()
