#!/usr/bin/env bash
# The release profile, chosen by measurement (docs/benchmarks.md section 9):
# a clone of this checkout with three candidate profiles beside `release`,
# each built cold (timed), then RUNS 10 s loops of each, alternated, with
# the medians of the round trip and the compute p50. Keep the machine
# otherwise idle. Writes into $WORK (default a fresh /tmp folder).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
RUNS=${RUNS:-10}
WORK=${WORK:-$(mktemp -d /tmp/release-profiles.XXXXXX)}
git clone -q "$root" "$WORK/src"
cd "$WORK/src"
cat >>Cargo.toml <<'T'

[profile.prof-fat]
inherits = "release"
lto = "fat"
codegen-units = 1
debug = 1

[profile.prof-thin]
inherits = "release"
lto = "thin"
codegen-units = 16
debug = "line-tables-only"

[profile.prof-nolto]
inherits = "release"
lto = false
codegen-units = 16
debug = "line-tables-only"
T
for p in fat thin nolto; do
  s=$SECONDS
  cargo build --quiet --profile "prof-$p" --workspace
  echo "cold build prof-$p: $((SECONDS - s)) s"
done
for i in $(seq "$RUNS"); do
  for p in fat thin nolto; do
    out="$WORK/runs/$p-$i"
    mkdir -p "$out"
    "target/prof-$p/bench" pair --duration 10 --json --out "$out" --prefix "prof-$p" >"$out/stdout.json" 2>"$out/stderr.txt"
  done
done
python3 - "$WORK/runs" "$RUNS" <<'PY'
import json, statistics as st, sys
runs, n = sys.argv[1], int(sys.argv[2])
for p in ["fat", "thin", "nolto"]:
    v = [json.load(open(f"{runs}/{p}-{i}/stdout.json")) for i in range(1, n + 1)]
    legs = lambda j: {**j["plant"]["latency_ns"], **(j["controller"] or {}).get("latency_ns", {})}
    col = lambda leg, q: [legs(j)[leg][q] / 1e3 for j in v]
    rt, c, p99 = col("round_trip", "p50"), col("compute", "p50"), col("round_trip", "p99")
    m = [j["plant"]["deadline_misses"] for j in v]
    print(f"{p:6} round trip p50 {st.median(rt):.2f} ({min(rt):.2f}-{max(rt):.2f}) µs, "
          f"compute p50 {st.median(c):.2f} ({min(c):.2f}-{max(c):.2f}) µs, "
          f"round trip p99 {st.median(p99):.1f} µs, misses {st.median(m):.0f} ({min(m)}-{max(m)}) of {v[0]['plant']['cycles'] - v[0]['plant']['warmup_cycles']}")
PY
