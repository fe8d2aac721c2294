#!/usr/bin/env bash
# Alternated rounds of `bench pair` with each of VARIANTS (quoted flag sets,
# e.g. "--wait spin" "" for spin and the default), every round running
# each variant once in turn, so that the VM's drift hits them all alike.
# Prints each run's figures and the medians per variant (issue 39):
# round trip p50/p99, the legs' p50, compute p50/p99, misses, CPU per second
# of plant + controller, the same run's bare ping-pong at the loop's pace
# and the loop / ping-pong ratio.
#   ROUNDS=5 RATE=1000 DUR=10 docs/scripts/wait_rounds.sh "--wait spin" "--wait hybrid" ""
# A variant may start with environment assignments: "FJ_WARM=3 --wait hybrid".
set -euo pipefail
B=${B:-target/release/bench}
ROUNDS=${ROUNDS:-5}
RATE=${RATE:-1000}
DUR=${DUR:-10}
out=$(mktemp -d)
(($#)) || set -- "--wait spin" ""
for i in $(seq 1 "$ROUNDS"); do
  v=0
  for flags in "$@"; do
    v=$((v + 1))
    # A variant may start with environment assignments (NAME=value).
    read -ra words <<<"$flags"
    assigns=() args=()
    for w in "${words[@]}"; do
      if ((${#args[@]} == 0)) && [[ "$w" == *=* && "$w" != -* ]]; then assigns+=("$w"); else args+=("$w"); fi
    done
    env "${assigns[@]}" "$B" pair --rate "$RATE" --duration "$DUR" --pingpong 2000 --json "${args[@]}" \
      --out "$out/v$v-$i" 2>/dev/null >"$out/v$v-$i.json" || true
    python3 - "$out/v$v-$i.json" "$v" "$i" "${flags:-(default)}" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
p, c = s["plant"], s["controller"]
l, cl = p["latency_ns"], c["latency_ns"]
pp = s["pingpong"]["round_trip"]["p50"]
row = dict(
    v=int(sys.argv[2]), round=int(sys.argv[3]), flags=sys.argv[4], wait=p["wait"],
    rt50=l["round_trip"]["p50"] / 1e3, rt99=l["round_trip"]["p99"] / 1e3,
    p2c50=l["plant_to_controller"]["p50"] / 1e3, c2p50=l["controller_to_plant"]["p50"] / 1e3,
    compute50=cl["compute"]["p50"] / 1e3, compute99=cl["compute"]["p99"] / 1e3,
    misses=p["deadline_misses"],
    # The legs' parts (each process's own stamps; 0 where not measured).
    spub50=l.get("sensor_publish", {}).get("p50", 0) / 1e3,
    srecv50=cl.get("sensor_receive", {}).get("p50", 0) / 1e3,
    tpub50=cl.get("torque_publish", {}).get("p50", 0) / 1e3,
    trecv50=l.get("torque_receive", {}).get("p50", 0) / 1e3,
    cpu=p["cpu"]["cpu_per_s"] + c["cpu"]["cpu_per_s"], pp50=pp / 1e3,
    ratio=l["round_trip"]["p50"] / pp,
    plant_cpu=p["cpu"]["cpu_per_s"], controller_cpu=c["cpu"]["cpu_per_s"],
    causes={k: v for k, v in p["misses_by_cause"].items() if v},
    choice=s.get("wait_choice"),
)
print(json.dumps(row))
PY
  done
done | tee "$out/runs.jsonl"
python3 - "$out/runs.jsonl" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
keys = ["rt50", "rt99", "p2c50", "compute50", "compute99", "c2p50", "misses", "cpu", "pp50", "ratio"]
parts = ["p2c50", "spub50", "srecv50", "c2p50", "tpub50", "trecv50"]
print(f"{'variant':46}" + "".join(f"{k:>10}" for k in keys))
for v in sorted({r["v"] for r in rows}):
    rs = [r for r in rows if r["v"] == v]
    med = {k: statistics.median(r[k] for r in rs) for k in keys}
    print(f"{rs[0]['flags'][:46]:46}" + "".join(f"{med[k]:10.2f}" for k in keys))
print(f"({len(rows)} runs, medians per variant; runs in {sys.argv[1]})")
print("the legs and their parts (p50, µs; handover = leg - publish - receive, by medians):")
print(f"{'variant':46}" + "".join(f"{k:>10}" for k in parts) + f"{'s.hand':>10}{'t.hand':>10}")
for v in sorted({r["v"] for r in rows}):
    rs = [r for r in rows if r["v"] == v]
    med = {k: statistics.median(r.get(k, 0) for r in rs) for k in parts}
    hand = (med["p2c50"] - med["spub50"] - med["srecv50"], med["c2p50"] - med["tpub50"] - med["trecv50"])
    print(f"{rs[0]['flags'][:46]:46}" + "".join(f"{med[k]:10.2f}" for k in parts) + "".join(f"{h:10.2f}" for h in hand))
print("misses by cause, summed over the rounds:")
for v in sorted({r["v"] for r in rows}):
    rs = [r for r in rows if r["v"] == v]
    total = {}
    for r in rs:
        for k, n in r.get("causes", {}).items():
            total[k] = total.get(k, 0) + n
    print(f"  {rs[0]['flags'][:46]:46} {dict(sorted(total.items()))}")
PY
