#!/usr/bin/env bash
# What iceoryx2's zenoh link does to the loop's samples and what it costs
# the loop, on one machine (docs/benchmarks.md, "7. The loop seen from
# another domain"). For each sitting and rate, one run of DUR s
# per mode of MODES, in an order that turns every sitting and rate:
#   none      no tunnel; `bench link` on domain A itself (the baseline:
#             shared memory, the same observer polling as below)
#   poll      the two tunnels with `--poll 10`; `bench link` on domain B
#   reactive  the two tunnels with `--reactive --poll 10`; `bench link` on B
#   pollN, reactiveN  the same with `--poll N` (not by default)
# Each run: tunnels (examples/remote/zenoh-{a,b}.json5 on free loopback
# ports, tunnel A from examples/remote/domain-a, tunnel B and bench link
# from examples/remote/domain-b), controller-proc (core 1), bench link,
# then plant-proc (core 0) for DUR s; the plant's END ends bench link.
# Prints one row per run (the link's one-way delay and loss on sensor, the
# loop's misses and round trip from plant.json, the tunnels' CPU) and
# writes them to $OUT/runs.tsv.
#
#   docs/scripts/remote_link.sh                       # 1000 and 10000 Hz, 10 s, 1 sitting
#   SITTINGS=2 RATES="1000 10000" DUR=10 BIN=target/release docs/scripts/remote_link.sh
#   MODES="none reactive reactive1" RATES=10000 docs/scripts/remote_link.sh
#   SERVICES="sensor plant-state" MODES=reactive100 docs/scripts/remote_link.sh
set -uo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
BIN=$(cd "${BIN:-$here/target/release}" && pwd)
RATES=${RATES:-"1000 10000"}
DUR=${DUR:-10}
SITTINGS=${SITTINGS:-1}
POLL_US=${POLL_US:-500}
MODES=${MODES:-"none poll reactive"}
# What the tunnels bridge: the loop's four data services by default.
SERVICES=${SERVICES:-"sensor torque plant-state telemetry"}
OUT=${OUT:-$(mktemp -d /tmp/remote_link.XXXXXX)}
ex="$here/examples/remote"
mkdir -p "$OUT"

for b in plant-proc controller-proc bench; do
  [ -x "$BIN/$b" ] || { echo "remote_link.sh: no $BIN/$b (cargo build --release --workspace, or BIN=...)" >&2; exit 2; }
done
. "$ex/lib.sh"
need_tunnel remote_link.sh

# CPU seconds a live process used so far (utime + stime).
cpu_s() {
  python3 -c '
import os, sys
st = open(f"/proc/{sys.argv[1]}/stat").read().rsplit(")", 1)[1].split()
print((int(st[11]) + int(st[12])) / os.sysconf("SC_CLK_TCK"))' "$1" 2>/dev/null || echo nan
}

# One run: $1 sitting, $2 rate, $3 none|poll|reactive.
run() {
  local s=$1 rate=$2 mode=$3 dir="$OUT/s$1-$2-$3" p="rl$$-$1-$2-$3"
  local obs="$ex/domain-b" ta="" tb="" flags load
  load=$(cut -d' ' -f1 /proc/loadavg) # other work on the machine, before this run
  mkdir -p "$dir"
  if [ "$mode" != none ]; then
    case $mode in
      poll) flags=(--poll 10) ;;
      reactive) flags=(--reactive --poll 10) ;;
      poll[0-9]*) flags=(--poll "${mode#poll}") ;;
      reactive[0-9]*) flags=(--reactive --poll "${mode#reactive}") ;;
      *) echo "remote_link.sh: MODES: unknown mode '$mode' (none, poll, reactive, pollN, reactiveN)" >&2; exit 2 ;;
    esac
    zenoh_configs "$dir"
    tunnels "$dir" "$p" "$SERVICES" "${flags[@]}"
    ta=${pids[-2]} tb=${pids[-1]}
  else
    obs="$dir" # domain A: no config file there
  fi
  "$BIN/controller-proc" --prefix "$p" --core 1 --rate "$rate" --plant-timeout 5 --out "$dir" 2>"$dir/controller.err" &
  local c=$!
  (cd "$obs" && exec "$BIN/bench" link --prefix "$p" --duration 0 --poll-us "$POLL_US" --wait-for-loop 30 --json >"$dir/link.json" 2>"$dir/link.err") &
  local l=$!
  pids+=("$c" "$l")
  wait_said "$dir/link.err" "subscribed to" 30 || echo "remote_link.sh: $dir: bench link did not subscribe" >&2
  if [ -n "$ta" ]; then
    # The links bridge the services and carry a probe: no start-up loss.
    "$BIN/bench" link-ready --prefix "$p" --remote-config "$ex/domain-b/config/iceoryx2.toml" \
      --services "$(echo $SERVICES | tr ' ' ,)" --within 60 2>>"$dir/link.err" ||
      echo "remote_link.sh: $dir: the links did not carry the loop" >&2
  fi
  local ca0=0 cb0=0
  [ -n "$ta" ] && { ca0=$(cpu_s "$ta"); cb0=$(cpu_s "$tb"); }
  # In the background: a signal to this script then ends the wait at once.
  "$BIN/plant-proc" --prefix "$p" --core 0 --rate "$rate" --duration "$DUR" --out "$dir" 2>"$dir/plant.err" &
  local plant=$!
  pids+=("$plant")
  wait "$plant"
  local ca=nan cb=nan
  [ -n "$ta" ] && { ca=$(cpu_s "$ta"); cb=$(cpu_s "$tb"); }
  wait "$c" "$l"
  [ -n "$ta" ] && { kill "$ta" "$tb" 2>/dev/null; wait "$ta" "$tb" 2>/dev/null; }
  pids=()
  python3 - "$dir" "$s" "$rate" "$mode" "$DUR" "$ca0" "$ca" "$cb0" "$cb" "$load" <<'PY'
import json, sys
d, s, rate, mode, dur = sys.argv[1:6]
ca0, ca, cb0, cb = map(float, sys.argv[6:10])
load1 = sys.argv[10]
def load(f):
    try:
        return json.load(open(f"{d}/{f}"))
    except (OSError, ValueError):
        return None
link, plant = load("link.json"), load("plant.json")
def us(v): return "-" if v is None else f"{v / 1e3:.1f}"
row = [s, rate, mode]
for svc in ("sensor", "plant_state"):
    f = (link or {}).get(svc) or {}
    dl = f.get("delay_ns") or {}
    row += [us(dl.get("p50")), us(dl.get("p99")), us(dl.get("max")),
            str(f.get("received", "-")), str(f.get("lost", "-")),
            "-" if "lost_pct" not in f else f"{f['lost_pct']:.2f}",
            "-" if f.get("rate_hz") is None else f"{f['rate_hz']:.0f}",
            "-" if f.get("bytes_per_s") is None else f"{f['bytes_per_s']:.0f}"]
if plant:
    rt = plant["latency_ns"]["round_trip"]
    measured = plant["cycles"] - plant["warmup_cycles"]
    row += [str(plant["deadline_misses"]), str(measured), us(rt["p50"]), us(rt["p99"]), us(rt["max"])]
    for leg in ("plant_to_controller", "controller_to_plant"):
        l = plant["latency_ns"].get(leg) or {}
        row += [us(l.get("p50")), us(l.get("p99"))]
else:
    row += ["-"] * 9
cpu = "-" if ca != ca else f"{1e3 * ((ca - ca0) + (cb - cb0)) / float(dur):.0f}"
row.append(cpu)  # both tunnels, ms of CPU per second of loop
row.append(load1)
print("\t".join(row))
PY
}

header="sitting\trate\tmode\tsensor_p50_us\tsensor_p99_us\tsensor_max_us\tsensor_rx\tsensor_lost\tsensor_loss_pct\tsensor_hz\tsensor_Bps\tstate_p50_us\tstate_p99_us\tstate_max_us\tstate_rx\tstate_lost\tstate_loss_pct\tstate_hz\tstate_Bps\tmisses\tmeasured\trt_p50_us\trt_p99_us\trt_max_us\tp2c_p50_us\tp2c_p99_us\tc2p_p50_us\tc2p_p99_us\ttunnels_cpu_ms_per_s\tload1"
echo -e "$header" | tee "$OUT/runs.tsv"
# The order turns from one rate and sitting to the next: rotated by one
# every two, reversed every other.
read -ra modes <<<"$MODES"
n=${#modes[@]}
i=0
for s in $(seq 1 "$SITTINGS"); do
  for rate in $RATES; do
    order=()
    for k in $(seq 0 $((n - 1))); do order+=("${modes[$(((k + i / 2) % n))]}"); done
    if [ $((i % 2)) -eq 1 ]; then
      rev=()
      for ((k = n - 1; k >= 0; k--)); do rev+=("${order[$k]}"); done
      order=("${rev[@]}")
    fi
    for mode in "${order[@]}"; do
      run "$s" "$rate" "$mode" | tee -a "$OUT/runs.tsv"
    done
    i=$((i + 1))
  done
done
echo "remote_link.sh: every run's files under $OUT" >&2
