#!/usr/bin/env python3
"""What an observer costs the loop: the pieces top_cost.sh and
foxglove_cost.sh share.

  observer_cost.py own PID              its CPU and voluntary wake-ups a second of its life, every thread
  observer_cost.py row SUMMARY WHO I OWN
                                        one run's line: who (with|without), index, round trip p50/p99 µs,
                                        misses, measured cycles, the 1-min load, OWN
  observer_cost.py table RUNS RATE DUR NAME
                                        the medians of the runs' lines, without and with NAME
"""

import json
import os
import statistics
import sys


def own(pid):
    hz = os.sysconf("SC_CLK_TCK")
    cpu = wake = 0
    for tid in os.listdir(f"/proc/{pid}/task"):
        st = open(f"/proc/{pid}/task/{tid}/stat").read().rsplit(")", 1)[1].split()
        cpu += int(st[11]) + int(st[12])  # utime + stime
        wake += next(int(l.split()[1]) for l in open(f"/proc/{pid}/task/{tid}/status")
                     if l.startswith("voluntary_ctxt_switches"))
    st = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    life_s = float(open("/proc/uptime").read().split()[0]) - int(st[19]) / hz
    print(f"{1e3 * cpu / hz / life_s:.2f}ms/s,{wake / life_s:.0f}/s")


def row(summary, who, index, own_figures):
    s = json.load(open(summary))["plant"]
    rt = s["latency_ns"]["round_trip"]
    load = open("/proc/loadavg").read().split()[0]  # other work on the machine, 1-min average
    print(who, index, rt["p50"] / 1e3, rt["p99"] / 1e3, s["deadline_misses"],
          s["cycles"] - s["warmup_cycles"], load, own_figures)


def table(runs, rate, dur, name):
    rows = [l.split() for l in open(runs)]
    print(f"\n{rate} Hz, {dur} s runs, {name}: medians of {len(rows) // 2} runs each")
    print(f"{'':30} {'round trip p50 µs':>18} {'p99 µs':>10} {'misses':>8}")
    for w in ("without", "with"):
        r = [x for x in rows if x[0] == w]
        p50 = statistics.median(float(x[2]) for x in r)
        p99 = statistics.median(float(x[3]) for x in r)
        m = statistics.median(int(x[4]) for x in r)
        runs_ = ", ".join(x[4] for x in r)
        print(f"{w:30} {p50:18.2f} {p99:10.2f} {m:8.0f}   (misses per run: {runs_}; loads {', '.join(x[6] for x in r)})")
    print("its own CPU and voluntary wake-ups per second (all its threads):",
          "; ".join(x[7] for x in rows if x[0] == "with"))


if __name__ == "__main__":
    {"own": own, "row": row, "table": table}[sys.argv[1]](*sys.argv[2:])
