#!/usr/bin/env bash
# Misses by cause: one 60 s run of `bench pair` at 1 kHz and one at 10 kHz
# (release build, default flags: hybrid wait, budget T/2, CPU latency
# request), then the table of docs/benchmarks.md §5 from each summary.json.
#   DURATION=60 RATES="1000 10000" bash docs/scripts/miss_causes.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
DURATION=${DURATION:-60}
RATES=${RATES:-"1000 10000"}
OUT=${OUT:-runs/miss-causes-$(date +%Y%m%d-%H%M%S)}
mkdir -p "$OUT"
cargo build --release --workspace -q
for rate in $RATES; do
  target/release/bench pair --rate "$rate" --duration "$DURATION" \
    --prefix "causes-$rate-$$" --out "$OUT/$rate" --json > "$OUT/$rate.json" || true
done
python3 - "$OUT" $RATES <<'PY'
import json, sys
out, rates = sys.argv[1], sys.argv[2:]
causes = ["plant_woke_late", "sensor_late", "compute_long", "torque_late", "no_answer", "bad_answer"]
print("| rate | measured cycles | misses | " + " | ".join(causes) + " | in a steal second | round trip p99.9 (in time / all cycles) µs |")
print("|---" * (len(causes) + 5) + "|")
for r in rates:
    s = json.load(open(f"{out}/{r}.json"))["plant"]
    c = s["misses_by_cause"]
    rt, al = s["latency_ns"]["round_trip"], s["latency_ns"]["round_trip_all_cycles"]
    print(f"| {int(float(r))} Hz | {s['cycles'] - s['warmup_cycles']} | {s['deadline_misses']} | "
          + " | ".join(str(c[k]) for k in causes)
          + f" | {s['misses_with_steal']} | {rt['p999']/1e3:.1f} / {al['p999']/1e3:.1f} |")
PY
