#!/usr/bin/env bash
# What `logger-proc --rosbag2` costs: RUNS pairs of alternated runs of
# `bench pair --duration DUR --rate RATE` with a logger, one without and one
# with it writing the loop as a ROS 2 bag (`--rosbag2`), the order of each
# pair swapped every time. Per run: the loop's round trip p50/p99 and
# misses, each loop process's CPU per second, the logger's own CPU and
# wake-ups per second (all its threads, read from /proc before it ends)
# and the samples it missed because its buffers overflowed; then the
# medians side by side (docs/benchmarks.md, "15. What a ROS 2 bag costs the loop").
set -uo pipefail
B=${B:-target/release/bench}
RUNS=${RUNS:-5}
RATE=${RATE:-1000}
DUR=${DUR:-10}
out=$(mktemp -d)
H="$(dirname "$0")/observer_cost.py"
prefix="bagcost-$$"

# One run; $1 = with|without, $2 = its index.
run() {
  local dir="$out/$1-$2" bag=()
  [ "$1" = with ] && bag=(--rosbag2 "$dir.bag")
  "$B" pair --prefix "$prefix" --rate "$RATE" --duration "$DUR" --logger "${bag[@]}" --json --out "$dir" >/dev/null 2>&1 &
  local pair=$!
  if [ -n "${IDLE:-}${NICE:-}" ]; then
    # The logger under SCHED_IDLE (IDLE=1) or at nice NICE, with or without
    # the bag, whatever logger-proc set itself to.
    sleep 0.5
    local l
    l=$(pgrep -f "logger-proc --prefix $prefix" | head -1)
    if [ -n "${IDLE:-}" ]; then chrt -i -p 0 "$l"; else renice -n "$NICE" -p "$l"; fi >/dev/null 2>&1
  fi
  sleep $((DUR - 1))
  local logger own
  logger=$(pgrep -f "logger-proc --prefix $prefix" | head -1)
  own=$([ -n "$logger" ] && python3 "$H" own "$logger" || echo "-")
  wait "$pair"
  python3 - "$dir" "$1" "$2" "$own" <<'PY'
import json, sys
d, who, i, own = sys.argv[1:]
s = json.load(open(f"{d}/summary.json"))
p, rt = s["plant"], s["plant"]["latency_ns"]["round_trip"]
lg = json.load(open(f"{d}/logger.csv.json"))
full = sum(lg[k]["missed_while_full"] for k in ("sensor", "torque", "plant_state", "telemetry"))
print(who, i, rt["p50"] / 1e3, rt["p99"] / 1e3, p["deadline_misses"], f"{p['cpu']['cpu_per_s']:.3f}",
      f"{s['controller']['cpu']['cpu_per_s']:.3f}", full, own, open("/proc/loadavg").read().split()[0])
PY
}

for i in $(seq 1 "$RUNS"); do
  if [ $((i % 2)) -eq 1 ]; then order="without with"; else order="with without"; fi
  for w in $order; do run "$w" "$i"; done
done | tee "$out/runs.txt"

python3 - "$out/runs.txt" "$RATE" "$DUR" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
print(f"\n{sys.argv[2]} Hz, {sys.argv[3]} s runs, a logger without and with --rosbag2: medians of {len(rows) // 2} runs each")
print(f"{'':10} {'rt p50 µs':>10} {'p99 µs':>8} {'misses':>7} {'plant CPU/s':>12} {'ctrl CPU/s':>11} {'logger lost':>12}  logger's own CPU, wake-ups")
for w in ("without", "with"):
    r = [x for x in rows if x[0] == w]
    med = lambda i, f=float: statistics.median(f(x[i]) for x in r)
    print(f"{w:10} {med(2):10.2f} {med(3):8.2f} {med(4):7.0f} {med(5):12.3f} {med(6):11.3f} {med(7):12.0f}  "
          f"{', '.join(x[8] for x in r)}   (misses per run: {', '.join(x[4] for x in r)})")
PY
echo "runs in $out"
