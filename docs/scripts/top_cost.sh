#!/usr/bin/env bash
# What `bench top` costs the loop: RUNS pairs of alternated runs of
# `bench pair --duration DUR --rate RATE`, one without and one with
# `bench top` attached (its terminal screen, in a pseudo-terminal of
# script(1), MODE=tui; or its line-a-second output, MODE=lines), the order
# of each pair swapped every time; prints each run's round-trip p50/p99 and
# misses (and the machine's 1-min load average, and bench top's own CPU
# time and wake-ups per second), then the medians side by side
# (docs/benchmarks.md, "5. What bench top costs the loop").
set -uo pipefail
B=${B:-target/release/bench}
RUNS=${RUNS:-3}
RATE=${RATE:-1000}
DUR=${DUR:-10}
MODE=${MODE:-tui}
out=$(mktemp -d)
prefix="topcost-$$"

# One run; $1 = with|without, $2 = its index.
run() {
  local dir="$out/$1-$2" top=""
  # bench pair exits 1 when it misses a file, 0 or 1 on the budget: the
  # summary is what counts here.
  "$B" pair --prefix "$prefix" --rate "$RATE" --duration "$DUR" --json --out "$dir" >/dev/null 2>&1 &
  local pair=$!
  if [ "$1" = with ]; then
    # Joins the running loop (1 s in: past its start-up, so that the two
    # never race to create a service) and stays to its end.
    sleep 1
    if [ "$MODE" = tui ]; then
      script -qfc "stty cols 100 rows 30; exec $B top --prefix $prefix" /dev/null >/dev/null 2>&1 &
    else
      "$B" top --prefix "$prefix" >/dev/null 2>&1 &
    fi
    top=$!
  fi
  wait "$pair"
  local own="-"
  if [ -n "$top" ]; then
    # bench top's own CPU and wake-ups over its life (under script(1): its child).
    local tp
    tp=$(pgrep -P "$top" -x bench || echo "$top")
    own=$(python3 - "$tp" <<'PY'
import os, sys
pid = sys.argv[1]
st = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
hz = os.sysconf("SC_CLK_TCK")
cpu_s = (int(st[11]) + int(st[12])) / hz          # utime + stime
life_s = float(open("/proc/uptime").read().split()[0]) - int(st[19]) / hz
wake = next(int(l.split()[1]) for l in open(f"/proc/{pid}/status") if l.startswith("voluntary_ctxt_switches"))
print(f"{1e3 * cpu_s / life_s:.2f}ms/s,{wake / life_s:.1f}/s")
PY
)
    kill -INT "$top" 2>/dev/null
    wait "$top" 2>/dev/null
  fi
  python3 - "$dir/summary.json" "$1" "$2" "$own" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))["plant"]
rt = s["latency_ns"]["round_trip"]
load = open("/proc/loadavg").read().split()[0]  # other work on the machine, 1-min average
print(sys.argv[2], sys.argv[3], rt["p50"] / 1e3, rt["p99"] / 1e3, s["deadline_misses"], s["cycles"] - s["warmup_cycles"], load, sys.argv[4])
PY
}

for i in $(seq 1 "$RUNS"); do
  if [ $((i % 2)) -eq 1 ]; then order="without with"; else order="with without"; fi
  for w in $order; do run "$w" "$i"; done
done | tee "$out/runs.txt"

python3 - "$out/runs.txt" "$RATE" "$DUR" "$MODE" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
print(f"\n{sys.argv[2]} Hz, {sys.argv[3]} s runs, bench top as {sys.argv[4]}: medians of {len(rows) // 2} runs each")
print(f"{'':22} {'round trip p50 µs':>18} {'p99 µs':>10} {'misses':>8}")
for w in ("without", "with"):
    r = [x for x in rows if x[0] == w]
    p50 = statistics.median(float(x[2]) for x in r)
    p99 = statistics.median(float(x[3]) for x in r)
    m = statistics.median(int(x[4]) for x in r)
    runs = ", ".join(f"{x[4]}" for x in r)
    print(f"{w + ' bench top':22} {p50:18.2f} {p99:10.2f} {m:8.0f}   (misses per run: {runs})")
own = [x[7] for x in rows if x[0] == "with"]
print("bench top's own CPU and voluntary wake-ups per second of its life:", "; ".join(own))
PY
echo "runs in $out"
