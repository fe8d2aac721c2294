#!/usr/bin/env bash
# The figures behind the default wait strategy: at 1 kHz with the PM QoS
# request held, RUNS alternated 10 s runs of spin and hybrid; prints each
# run's miss rate and both medians. Hybrid becomes the default if its median
# miss rate is at most spin's + 0.1 percentage point.
set -euo pipefail
B=${B:-target/release/bench}
RUNS=${RUNS:-5}
RATE=${RATE:-1000}
DUR=${DUR:-10}
out=$(mktemp -d)
for i in $(seq 1 "$RUNS"); do
  for w in spin hybrid; do
    "$B" pair --wait "$w" --rate "$RATE" --duration "$DUR" --cpu-latency "${LATENCY:-0}" --json \
      --out "$out/$w-$i" 2>/dev/null \
      | python3 -c "import json,sys; s=json.load(sys.stdin); p=s['plant']; print('$w', $i, 100*p['deadline_misses']/max(1,p['cycles']-p['warmup_cycles']), p['cpu']['cpu_per_s'] + s['controller']['cpu']['cpu_per_s'])"
  done
done | tee "$out/runs.txt"
python3 - "$out/runs.txt" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
for w in ("spin", "hybrid"):
    m = [float(r[2]) for r in rows if r[0] == w]
    c = [float(r[3]) for r in rows if r[0] == w]
    print(f"{w:7} median misses {statistics.median(m):.3f} %  (runs: {', '.join(f'{x:.3f}' for x in m)})  CPU {statistics.median(c):.2f} s/s")
ms = statistics.median([float(r[2]) for r in rows if r[0] == "spin"])
mh = statistics.median([float(r[2]) for r in rows if r[0] == "hybrid"])
print("hybrid qualifies as the default" if mh <= ms + 0.1 else "spin stays the default", f"(hybrid {mh:.3f} % vs spin {ms:.3f} % + 0.1)")
PY
