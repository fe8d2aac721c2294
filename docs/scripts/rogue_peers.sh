#!/usr/bin/env bash
# The loop beside rogue peers on its own services: RUNS rounds of
# `bench pair --rt --duration DUR --rate RATE`, three runs a round in an
# order rotated each round: calm; `elsewhere`, the same rogues on a
# prefix of their own (the same processes and system calls, away from the
# loop's services); and `with`, the rogues (`bench chaos-flood`) on the
# loop's prefix for DUR-4 s from 2 s in:
# forged samples as fast as a process can on sensor, torque, plant-state
# and telemetry, a publisher churned on sensor and a subscriber hoarding
# torque (ROGUES="service:mode ..." to choose; NICE=19 to run them at
# nice 19). Prints each run's round-trip p50/p99 and misses and what the
# loop set aside, then the medians side by side (docs/reliability.md §12,
# "Peers that cannot flood the loop"). Without root, set RT="". The data
# services are made with FLEXJOINT_LINK_SLOTS link slots as the
# environment says (unset: none, and the rogues are refused their
# publishers; 3 lets them publish).
set -uo pipefail
B=${B:-target/release/bench}
RUNS=${RUNS:-3}
RATE=${RATE:-1000}
DUR=${DUR:-10}
RT=${RT---rt}
NICE=${NICE:-0}
ROGUES=${ROGUES:-sensor:flood torque:flood plant-state:flood telemetry:flood sensor:churn torque:hoard}
out=$(mktemp -d)
H="$(dirname "$0")/observer_cost.py"
prefix="rogues-$$"

# One run; $1 = without|elsewhere|with (rogues), $2 = its index.
run() {
  local dir="$out/$1-$2"
  "$B" pair --prefix "$prefix" --rate "$RATE" --duration "$DUR" $RT --json --out "$dir" >/dev/null 2>&1 &
  local pair=$!
  if [ "$1" != without ]; then
    local on=$prefix
    [ "$1" = elsewhere ] && on="$prefix-elsewhere"
    sleep 2
    for r in $ROGUES; do
      nice -n "$NICE" "$B" chaos-flood --prefix "$on" --service "${r%%:*}" --mode "${r##*:}" --seconds $((DUR - 4)) >/dev/null 2>&1 &
    done
  fi
  wait
  local set_aside
  set_aside=$(python3 -c "
import json, sys
s = json.load(open('$dir/summary.json'))
p, c = s['plant'], s['controller']
print('aside:sensor=%d,torque=%d,telemetry=%d,cut=%d' % (c['foreign_sensors']['samples'], p['foreign_torques']['samples'],
      p['foreign_telemetry']['samples'], c['foreign_sensors']['drains_cut'] + p['foreign_torques']['drains_cut']))")
  python3 "$H" row "$dir/summary.json" "$1" "$2" "$set_aside"
}

orders=("without elsewhere with" "elsewhere with without" "with without elsewhere")
for i in $(seq 1 "$RUNS"); do
  for w in ${orders[$(((i - 1) % 3))]}; do run "$w" "$i"; done
done | tee "$out/runs.txt"

echo
echo "$RATE Hz, $DUR s runs, --rt '$RT', rogues: $ROGUES (nice $NICE); medians of $RUNS runs each"
python3 - "$out/runs.txt" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
print(f"{'':10} {'round trip p50 µs':>18} {'p99 µs':>10} {'misses':>8}   misses per run")
for w in ("without", "elsewhere", "with"):
    r = [x for x in rows if x[0] == w]
    med = lambda i, f=float: statistics.median(f(x[i]) for x in r)
    print(f"{w:10} {med(2):18.2f} {med(3):10.2f} {med(4, int):8.0f}   {', '.join(x[4] for x in r)}")
PY
echo "runs in $out"
