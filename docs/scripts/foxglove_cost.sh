#!/usr/bin/env bash
# What `bench foxglove` costs the loop: RUNS pairs of alternated runs of
# `bench pair --duration DUR --rate RATE`, one without and one with
# `bench foxglove` serving it to a WebSocket client subscribed to every
# channel (tests/viewers/foxglove_client.py, under PY: the tests' viewers
# venv by default), the order of each pair swapped every time; prints each
# run's round-trip p50/p99 (EVERY=N: bench foxglove --every N) and misses (and the 1-min load average, and
# bench foxglove's own CPU time and wake-ups per second), then the medians
# side by side (docs/benchmarks.md, "11. What bench foxglove costs the loop").
set -uo pipefail
B=${B:-target/release/bench}
# The bench that serves (FOX=another build: two servers compared on one loop build).
FOX=${FOX:-$B}
PY=${PY:-target/py-viewers/bin/python}
RUNS=${RUNS:-3}
RATE=${RATE:-1000}
DUR=${DUR:-10}
out=$(mktemp -d)
prefix="foxcost-$$"
port=${PORT:-18765}

# One run; $1 = with|without, $2 = its index.
run() {
  local dir="$out/$1-$2" fox=""
  "$B" pair --prefix "$prefix" --rate "$RATE" --duration "$DUR" --json --out "$dir" >/dev/null 2>&1 &
  local pair=$!
  if [ "$1" = with ]; then
    # Joins 1 s in (past the loop's start-up) with a client that reads to the end.
    sleep 1
    "$FOX" foxglove --prefix "$prefix" --port "$port" --every "${EVERY:-1}" --config "$dir/config.toml" >/dev/null 2>"$dir.fox.log" &
    fox=$!
    sleep 0.5
    # The client at nice 19 too, as anything beside a loop should run.
    nice -n 19 "$PY" tests/viewers/foxglove_client.py "ws://127.0.0.1:$port" --seconds $((DUR - 3)) --out "$dir.client.json" >/dev/null 2>&1 &
  fi
  local own="-"
  if [ -n "$fox" ]; then
    sleep $((DUR - 2))
    own=$(python3 - "$fox" <<'PY'
import os, sys
pid = sys.argv[1]
hz = os.sysconf("SC_CLK_TCK")
cpu, wake = 0, 0
for tid in os.listdir(f"/proc/{pid}/task"):  # every thread: reader, server, clients'
    st = open(f"/proc/{pid}/task/{tid}/stat").read().rsplit(")", 1)[1].split()
    cpu += int(st[11]) + int(st[12])
    wake += next(int(l.split()[1]) for l in open(f"/proc/{pid}/task/{tid}/status") if l.startswith("voluntary_ctxt_switches"))
st = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
life_s = float(open("/proc/uptime").read().split()[0]) - int(st[19]) / hz
print(f"{1e3 * cpu / hz / life_s:.2f}ms/s,{wake / life_s:.0f}/s")
PY
)
  fi
  wait "$pair"
  [ -n "$fox" ] && wait "$fox" 2>/dev/null
  python3 - "$dir/summary.json" "$1" "$2" "$own" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))["plant"]
rt = s["latency_ns"]["round_trip"]
load = open("/proc/loadavg").read().split()[0]
print(sys.argv[2], sys.argv[3], rt["p50"] / 1e3, rt["p99"] / 1e3, s["deadline_misses"], s["cycles"] - s["warmup_cycles"], load, sys.argv[4])
PY
}

for i in $(seq 1 "$RUNS"); do
  if [ $((i % 2)) -eq 1 ]; then order="without with"; else order="with without"; fi
  for w in $order; do run "$w" "$i"; done
done | tee "$out/runs.txt"

python3 - "$out/runs.txt" "$RATE" "$DUR" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
print(f"\n{sys.argv[2]} Hz, {sys.argv[3]} s runs, bench foxglove with one client: medians of {len(rows) // 2} runs each")
print(f"{'':26} {'round trip p50 µs':>18} {'p99 µs':>10} {'misses':>8}")
for w in ("without", "with"):
    r = [x for x in rows if x[0] == w]
    p50 = statistics.median(float(x[2]) for x in r)
    p99 = statistics.median(float(x[3]) for x in r)
    m = statistics.median(int(x[4]) for x in r)
    runs = ", ".join(f"{x[4]}" for x in r)
    print(f"{w + ' bench foxglove':26} {p50:18.2f} {p99:10.2f} {m:8.0f}   (misses per run: {runs}; loads {', '.join(x[6] for x in r)})")
own = [x[7] for x in rows if x[0] == "with"]
print("bench foxglove's own CPU and voluntary wake-ups per second (all its threads, up to 2 s before the end):", "; ".join(own))
PY
echo "runs in $out"
