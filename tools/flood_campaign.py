#!/usr/bin/env python3
"""Flood campaign (issue 19 item 4): forged datagrams at a live hrtc pair, with the peer's address.

Runs a mentor and a trainee hrtc on 127.0.0.1 (configs/mentor.yaml and trainee.yaml:
authenticated link, measured T_d^max, per-tick logs), waits until both links are up, then
floods the trainee's haptic port for --flood seconds at --rate datagrams/s from one local
sender (build/dev/tools/flood: a raw socket that forges the MENTOR's source address, so the
trainee's connected socket lets every datagram in; each has a well-formed header with the
session, key id and a fresh sequence number, so it passes every cheap check and costs one
MAC verification). Per run it reports, honestly and from the hrtcs' own books:

  flood        datagrams the sender got out and its achieved rate (it may fall short: it
               shares the 2 cores), and the kernel's drops at the trainee's socket
               (udp.ring_overflow: SO_RXQ_OVFL, forged and genuine alike)
  genuine loss the trainee's lost + late samples (its jitter buffer's exact books) over the
               samples the mentor sent while the flood lasted (5 s at 1 kHz = 5000)
  up           share of each site's ticks in the flood window with its link up
  starving     the mentor's ticks with the trainee saying it starves (controller eased off)
  limit ticks  the mentor's ticks at the force limit (|F| >= 99 % of force_limit_n) in the
               flood window and 1 s after it; the trainee's too
  where        CPU of the trainee's threads over the flood window, in cores (the link thread
               is named tm-link; the busiest other thread is the servo), the flooder's own
               CPU, and the trainee's recvmmsg batches and MAC rejections

Prints a Markdown table (the one in docs/faults.md) and exits 1 if a run misses the issue's
bounds (genuine loss <= 0.1 %, both links up throughout, the mentor never at the limit).
  sudo tools/flood_campaign.py --build build/dev [--rate 250000] [--flood 5] [--repeat 3]
Needs root (the raw socket).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stall_campaign import ROOT, UP, finish_pair, read_log, start_pair, wait_up  # noqa: E402  (one launcher for both campaigns)

CLK_TCK = os.sysconf("SC_CLK_TCK")


def thread_cpu(pid: int) -> dict:
    """{tid: (name, cpu seconds)} of a process's threads."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            stat = (task / "stat").read_text()
            name = (task / "comm").read_text().strip()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        out[int(task.name)] = (name, (int(fields[11]) + int(fields[12])) / CLK_TCK)
    return out


def one_run(a, seed: int, work: Path) -> dict:
    build = Path(a.build)
    duration = a.pre + a.flood + a.post
    procs, port = start_pair(build, work, duration, seed, Path(a.configs))
    pm, pt = port["mentor"], port["trainee"]
    outs = {}
    t0 = time.monotonic()
    res = {"seed": seed, "rate": a.rate}
    try:
        wait_up(work / "trainee.csv", t0 + a.pre)
        wait_up(work / "mentor.csv", t0 + a.pre)
        time.sleep(max(0.0, t0 + a.pre - time.monotonic()))
        cpu0 = thread_cpu(procs["trainee"].pid)
        f0 = time.monotonic()
        # The sender may run SCHED_FIFO below the hrtcs' priorities (servo 80, link 70): on a
        # shared machine other jobs would otherwise keep it under the rate.
        chrt = ["chrt", "-f", str(a.flooder_priority)] if a.flooder_priority > 0 else []
        fl = subprocess.run(chrt + [a.flooder or str(build / "tools" / "flood"), "--to", f"127.0.0.1:{pt}", "--from", f"127.0.0.1:{pm}",
                             "--rate", str(a.rate), "--duration", f"{a.flood}s", "--sender", "mentor",
                             "--session-id", "1", "--key-id", "1"], capture_output=True, text=True, timeout=a.flood + 30)
        f1 = time.monotonic()
        cpu1 = thread_cpu(procs["trainee"].pid)
        if fl.returncode != 0:
            raise RuntimeError(f"flood exited {fl.returncode}: {fl.stderr}")
        res["flooder"] = json.loads(fl.stdout)
        outs = {r: p.communicate(timeout=duration + 20)[0] for r, p in procs.items()}
    finally:
        finish_pair(procs, outs)
    logs = {r: read_log(work / f"{r}.csv") for r in procs}
    stats = {r: json.loads((work / f"{r}.json").read_text()) for r in procs}
    # The logs' t is CLOCK_MONOTONIC, s: Python's time.monotonic() on Linux.
    w0, w1 = f0, f1
    flood_s = f1 - f0
    res["flood_s"] = flood_s
    for r, rows in logs.items():
        window = [row for row in rows if w0 <= row[0] < w1]
        res[f"{r}_up"] = sum(1 for row in window if row[1] == UP) / len(window) if window else 0.0
        limit = 0.99 * 3.3
        res[f"{r}_limit_ticks"] = sum(1 for row in rows if w0 <= row[0] < w1 + 1.0 and row[2] >= limit)
        res[f"{r}_max_force_n"] = max([row[2] for row in rows if w0 <= row[0] < w1 + 1.0] + [0.0])
    tr = stats["trainee"]["link"]["detail"]
    s = tr["samples"]
    res["trainee_lost"], res["trainee_late"] = s["lost"], s["late"]
    res["genuine_loss"] = (s["lost"] + s["late"]) / (1000.0 * flood_s)
    res["ring_overflow"] = tr["udp"]["ring_overflow"]
    res["udp_received"] = tr["udp"]["received"]
    res["receive_batches"] = tr["udp"].get("receive_batches", 0)
    res["bad_mac"] = tr["security"].get("dropped_by_reason", {}).get("bad_mac", 0)
    res["trainee_down_events"] = tr["down_events"]
    res["trainee_starving_sent"] = tr.get("starving_samples_sent", 0)
    res["mentor_peer_starving_ticks"] = stats["mentor"]["link"].get("peer_starving_ticks", 0)
    res["mentor_clamped"] = stats["mentor"]["device"]["clamped"]
    threads = []
    for tid, (name, c1) in cpu1.items():
        c0 = cpu0.get(tid, (name, 0.0))[1]
        threads.append((name, tid, (c1 - c0) / flood_s))
    threads.sort(key=lambda x: -x[2])
    res["trainee_threads_cores"] = [(n, round(c, 3)) for n, _, c in threads if c >= 0.005]
    res["flooder_cores"] = res["flooder"]["cpu_s"] / max(flood_s, 1e-9)
    res["loadavg"] = os.getloadavg()[0]
    res["ok"] = (res["genuine_loss"] <= 0.001 and res["trainee_up"] == 1.0 and res["mentor_up"] == 1.0
                 and res["mentor_limit_ticks"] == 0)
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=str(ROOT / "build" / "dev"), type=lambda p: str(Path(p).resolve()))
    ap.add_argument("--rate", type=float, default=250000, help="forged datagrams per second")
    ap.add_argument("--flood", type=float, default=5.0, help="flood length, s")
    ap.add_argument("--pre", type=float, default=5.0, help="s from launch to the flood")
    ap.add_argument("--post", type=float, default=3.0, help="s after the flood")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--configs", default=str(ROOT / "configs"), help="mentor.yaml and trainee.yaml from here")
    ap.add_argument("--flooder", help="the sender (default: BUILD/tools/flood; to flood an older build's hrtcs)")
    ap.add_argument("--flooder-priority", type=int, default=0,
                    help="run the sender SCHED_FIFO at this priority (0: normal); below the hrtcs' 70/80")
    ap.add_argument("--json", help="also write every run's figures here")
    ap.add_argument("--keep", help="keep each run's logs and stats under this directory")
    a = ap.parse_args()
    if os.geteuid() != 0:
        print("flood_campaign: needs root (the flooder's raw socket forges the peer's address)", file=sys.stderr)
        return 2
    runs = []
    for i in range(a.repeat):
        with tempfile.TemporaryDirectory(prefix="flood_") as d:
            work = Path(a.keep) / f"run_{i + 1}" if a.keep else Path(d)
            work.mkdir(parents=True, exist_ok=True)
            runs.append(one_run(a, 200 + i, work))
        print(json.dumps(runs[-1]), file=sys.stderr, flush=True)
    print("| run | sent (rate/s) | kernel drops | genuine lost+late (loss) | up m/t | mentor eased ticks "
          "| limit ticks m/t (max N) | trainee CPU, cores | flooder CPU | load |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for i, r in enumerate(runs):
        f = r["flooder"]
        cpu = ", ".join(f"{n} {c:.2f}" for n, c in r["trainee_threads_cores"][:3])
        print(f"| {i + 1} | {f['attempted']} ({f['rate_per_s']:.0f}) | {r['ring_overflow']} "
              f"| {r['trainee_lost']}+{r['trainee_late']} ({100 * r['genuine_loss']:.2f} %) "
              f"| {100 * r['mentor_up']:.1f}/{100 * r['trainee_up']:.1f} % | {r['mentor_peer_starving_ticks']} "
              f"| {r['mentor_limit_ticks']}/{r['trainee_limit_ticks']} ({r['mentor_max_force_n']:.2f}/{r['trainee_max_force_n']:.2f}) "
              f"| {cpu} | {r['flooder_cores']:.2f} | {r['loadavg']:.1f} |")
    if a.json:
        Path(a.json).write_text(json.dumps(runs, indent=1))
    return 0 if all(r["ok"] for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
