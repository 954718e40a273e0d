#!/usr/bin/env python3
"""Stall campaign (issue 19 item 3): SIGSTOP one hrtc of a loopback pair and measure recovery.

For each stall length (default 0.2, 2 and 5 s) and repetition (default 3), runs a mentor and a
trainee hrtc on 127.0.0.1 (measured T_d^max, authenticated link, per-tick logs), stops the
trainee with SIGSTOP for that long, continues it, and reads both per-tick logs and stats:

  stalled down   the trainee counted its own stall (local_stalls >= 1) and its link left "up"
                 within 100 ms of the resume (after: how long its link thread took to say so;
                 until then the servo reads the stale snapshot and, seeing its own gap, applies
                 zero force), until a fresh handshake brought it back ("up again")
  peer down      fraction of the mentor's ticks during the stall (after its Case II bound,
                 M*T_s + T_d^max) whose link state was not "up"
  F during       largest guiding force either site applied from the stall's start (plus the
                 peer's Case II bound) to the stalled site's link being up again, N
  T_d before     the site's T_d^max (playout_ms) over the last second before the stop, ms
  back in        time from the resume until the site's link is up with T_d^max no more than
                 10 % (or one T_s, its step) above that, or no more than the measured delay
                 quantile plus its margin, for good (the issue's bound: 2 s). That quantile is
                 recomputed here from the per-tick log's own one-way delays (delay_ms) since
                 the resume, over the jitter buffer's window, with the shipped config's
                 percentile and margin, rounded up to T_s as the buffer rounds: a T_d^max that
                 follows a delay the network really has after the stall is back, one that
                 the stall itself (or the buffer's shrink hysteresis) holds up is not
  T_d +2 s       T_d^max 2 s after the resume, per site

Prints a Markdown table (the one in docs/faults.md) and exits 1 if any run misses a bound.
  tools/stall_campaign.py --build build/dev [--stalls 0.2,2,5] [--repeat 3]
The trainee's clock, servo and link all stop: nothing can be measured inside the stalled
process during the stall, so "down during the stall" is what the peer saw and what the
stalled site did first on waking.
"""
import argparse
import collections
import csv
import json
import math
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
UP = 2  # core::LinkState::up in the position log's status column
M_TS_S = 0.050  # Case II: M = 50 steps of 1 ms (configs/*.yaml)
T_S_S = 0.001  # the sample period T_s
STALL_GUARD_S = 0.25  # link::JitterBuffer::kStallDelayGuard: no delay measured after a stall


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def read_log(path: Path):
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            fx, fy, fz = float(r["fx"]), float(r["fy"]), float(r["fz"])
            rows.append((float(r["t"]), int(r["status"]), (fx * fx + fy * fy + fz * fz) ** 0.5, float(r["playout_ms"]),
                         float(r["delay_ms"])))
    return rows


def jitter_rule(configs: Path):
    """(percentile, margin ms, window samples) of the measured T_d^max rule in the shipped config."""
    rule = {}
    section = False
    for line in (configs / "trainee.yaml").read_text().splitlines():
        if not line.startswith(" "):
            section = line.startswith("jitter_buffer:")
            continue
        key, _, value = line.split("#")[0].strip().partition(":")
        if section and key in ("percentile", "margin_ms", "window"):
            rule[key] = float(value)
    return rule["percentile"], rule["margin_ms"], int(rule["window"])


def quantile(values, q: float) -> float:
    """Nearest-rank q-quantile (as core::DurationHistogram and the jitter buffer's window)."""
    v = sorted(values)
    return v[max(0, min(len(v) - 1, math.ceil(q * len(v)) - 1))]


def wait_up(path: Path, deadline: float) -> None:
    """Until the log shows the link up (readiness, not a fixed sleep)."""
    while time.monotonic() < deadline:
        if path.exists():
            with open(path) as f:
                for line in f.readlines()[-50:]:
                    parts = line.split(",")
                    if len(parts) > 7 and parts[7] == str(UP):
                        return
        time.sleep(0.05)
    raise RuntimeError(f"{path}: the link never came up")


def recovery(rows, pre_ms: float, resume: float, end: float, rule):
    """(seconds from resume until the link is up with T_d^max back for good, value at +2 s,
    the measured rule's value at +2 s)."""
    percentile, margin_ms, window = rule
    ts_ms = 1e3 * T_S_S
    last_bad = resume
    at2 = ref2 = None
    # One-way delays of received frames since the resume (and the buffer's guard), over the
    # window's span in time: the log may keep every n-th tick only.
    delays = collections.deque()
    for t, st, _, p, d in rows:
        if t < resume or t > end - 0.5:  # the run's own stop (bye, ramp down) is no stall
            continue
        if st == UP and d > 0 and t >= resume + STALL_GUARD_S:
            delays.append((t, d))
        while delays and delays[0][0] <= t - window * T_S_S:
            delays.popleft()
        ref = math.ceil((quantile([x for _, x in delays], percentile) + margin_ms) / ts_ms - 1e-9) * ts_ms if delays else 0.0
        if at2 is None and t >= resume + 2.0 and st == UP:
            at2, ref2 = p, ref
        # Above the band only: T_d^max below its pre-stall value is the measured quantile plus
        # margin (the other allowed end); T_d^max moves in whole T_s, so the band is
        # 10 % or one T_s, whichever is wider (10 % of 4 ms is less than one step).
        if st != UP or p > max(1.1 * pre_ms, pre_ms + ts_ms, ref):
            last_bad = t
    return last_bad - resume, at2, ref2


def start_pair(build: Path, work: Path, duration: float, seed: int, configs: Path = ROOT / "configs"):
    """Starts a mentor and a trainee hrtc on loopback (shipped configs, a fresh key, per-tick
    logs and stats JSON in `work`). Returns ({role: Popen}, {role: haptic port})."""
    hrtc = build / "hrtc" / "hrtc"
    key = work / "key"
    subprocess.run([str(build / "tools" / "telementor"), "keygen", "-o", str(key)], check=True, capture_output=True)
    pm, pt = free_udp_port(), free_udp_port()
    procs = {}
    for role, local, peer in (("mentor", pm, pt), ("trainee", pt, pm)):
        args = [str(hrtc), "--config", str(configs / f"{role}.yaml"), "--local", f"127.0.0.1:{local}",
                "--peer", f"127.0.0.1:{peer}", "--ve-listen", "", "--duration", f"{duration}s",
                "--position-log", str(work / f"{role}.csv"), "--stats-json", str(work / f"{role}.json"),
                "--set", f"network.key_file={key}", "--set", f"emulator.seed={seed}"]
        procs[role] = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return procs, {"mentor": pm, "trainee": pt}


def finish_pair(procs: dict, outs: dict) -> None:
    """Kills what still runs (continued first, were it stopped); raises if a site failed."""
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGCONT)
            p.kill()
            p.wait()
    for r, p in procs.items():
        if p.returncode != 0:
            raise RuntimeError(f"{r} exited {p.returncode}:\n{outs.get(r, '')}")


def one_run(build: Path, stall_s: float, seed: int, work: Path, pre_s: float, post_s: float) -> dict:
    duration = pre_s + stall_s + post_s
    procs, _ = start_pair(build, work, duration, seed)
    outs = {}
    t0 = time.monotonic()
    try:
        wait_up(work / "trainee.csv", t0 + pre_s)
        wait_up(work / "mentor.csv", t0 + pre_s)
        time.sleep(max(0.0, t0 + pre_s - time.monotonic()))  # let T_d^max settle on the measured delay
        stop = time.monotonic()
        procs["trainee"].send_signal(signal.SIGSTOP)
        time.sleep(stall_s)
        resume = time.monotonic()
        procs["trainee"].send_signal(signal.SIGCONT)
        outs = {r: p.communicate(timeout=duration + 20)[0] for r, p in procs.items()}
    finally:
        finish_pair(procs, outs)
    logs = {r: read_log(work / f"{r}.csv") for r in procs}
    stats = {r: json.loads((work / f"{r}.json").read_text()) for r in procs}
    end = min(rows[-1][0] for rows in logs.values())
    res = {"stall_s": stall_s, "seed": seed}
    tr = logs["trainee"]
    # The stalled site's own view: its first ticks after the gap may still read the last
    # snapshot ("up", stale: the controller saw its own gap and applies zero), then the link
    # thread's verdict (down, handshaking), then up again after the fresh handshake.
    after = [row for row in tr if row[0] >= resume - 0.001]
    not_up = next((t for t, st, *_ in after if st != UP), float("inf"))
    up_again = next((t for t, st, *_ in after if st == UP and t > not_up), float("inf"))
    res["local_stalls"] = stats["trainee"]["link"]["detail"]["local_stalls"]
    res["detected_ms"] = 1e3 * (not_up - resume)
    res["stalled_down"] = res["local_stalls"] >= 1 and not_up < resume + 0.1
    res["up_again_s"] = up_again - resume
    pre = {}
    for r, rows in logs.items():
        window = [p for t, st, _, p, _ in rows if stop - 1.0 <= t < stop and st == UP]
        pre[r] = statistics.median(window) if window else float("nan")
    bound = M_TS_S + pre["mentor"] / 1e3 + 0.002
    during = [row for row in logs["mentor"] if stop + bound <= row[0] < resume]
    res["peer_down_frac"] = (sum(1 for row in during if row[1] != UP) / len(during)) if during else 1.0
    res["force_stall_n"] = max([f for t, _, f, *_ in logs["mentor"] if stop + bound <= t < resume + res["up_again_s"]] +
                               [f for t, _, f, *_ in tr if resume <= t < up_again] + [0.0])
    rule = jitter_rule(ROOT / "configs")
    for r, rows in logs.items():
        back, at2, ref2 = recovery(rows, pre[r], resume, end, rule)
        res[f"{r}_pre_ms"], res[f"{r}_back_s"], res[f"{r}_at2_ms"], res[f"{r}_rule2_ms"] = pre[r], back, at2, ref2
    res["ok"] = (res["stalled_down"] and res["peer_down_frac"] == 1.0 and res["force_stall_n"] == 0.0 and
                 res["trainee_back_s"] <= 2.0 and res["mentor_back_s"] <= 2.0)
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=str(ROOT / "build" / "dev"), type=lambda p: str(Path(p).resolve()))
    ap.add_argument("--stalls", default="0.2,2,5", help="stall lengths, s, comma-separated")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pre", type=float, default=6.0, help="s from launch to the stop")
    ap.add_argument("--post", type=float, default=4.0, help="s from the resume to the end")
    ap.add_argument("--json", help="also write every run's figures here")
    ap.add_argument("--keep", help="keep each run's logs and stats under this directory")
    a = ap.parse_args()
    runs = []
    for stall in (float(x) for x in a.stalls.split(",")):
        for i in range(a.repeat):
            with tempfile.TemporaryDirectory(prefix="stall_") as d:
                work = Path(a.keep) / f"{stall:g}s_{i + 1}" if a.keep else Path(d)
                work.mkdir(parents=True, exist_ok=True)
                runs.append(one_run(Path(a.build), stall, 100 + i, work, a.pre, a.post))
            print(json.dumps(runs[-1]), file=sys.stderr, flush=True)
    fmt = lambda v, n=0: "never" if v == float("inf") else ("–" if v is None else f"{v:.{n}f}")
    print("| stall s | run | stalled site down (after ms) | up again s | peer not up | F during, N | T_d before ms (m/t) "
          "| up, T_d back s (m/t) | T_d +2 s ms (m/t) | quantile + margin +2 s ms (m/t) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for i, r in enumerate(runs):
        print(f"| {r['stall_s']:g} | {i % a.repeat + 1} | {'yes' if r['stalled_down'] else 'NO'} ({fmt(r['detected_ms'])}) "
              f"| {fmt(r['up_again_s'], 2)} | {100 * r['peer_down_frac']:.0f} % | {r['force_stall_n']:.3f} "
              f"| {fmt(r['mentor_pre_ms'])}/{fmt(r['trainee_pre_ms'])} | {fmt(r['mentor_back_s'], 2)}/{fmt(r['trainee_back_s'], 2)} "
              f"| {fmt(r['mentor_at2_ms'])}/{fmt(r['trainee_at2_ms'])} | {fmt(r['mentor_rule2_ms'])}/{fmt(r['trainee_rule2_ms'])} |")
    if a.json:
        Path(a.json).write_text(json.dumps(runs, indent=1))
    return 0 if all(r["ok"] for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
