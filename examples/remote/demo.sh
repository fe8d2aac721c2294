#!/usr/bin/env bash
# A remote observer on one machine (docs/remote.md): two iceoryx2 domains,
# A (the loop's: iceoryx2's defaults) and B (this folder's domain-b/, the
# stand-in for another host), joined by iceoryx2's zenoh link over
# loopback. Starts the two tunnels, a logger-proc on each domain, then the
# loop on A (controller-proc + plant-proc, RATE Hz for DUR s), and compares
# the two CSVs: byte for byte, and row for row by seq when they differ.
# Every process it started is stopped on any exit. Exit 0 when the two
# CSVs hold the same rows, or when every difference is one B's logger
# counted lost (the guarantee on a loaded machine: below).
#
#   examples/remote/demo.sh                      # binaries from target/release
#   BIN=target/release RATE=1000 DUR=10 WAIT=hybrid examples/remote/demo.sh
set -uo pipefail
ex=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$ex/../.." && pwd)
BIN=$(cd "${BIN:-$root/target/release}" && pwd)
RATE=${RATE:-1000}
DUR=${DUR:-10}
POLL=${POLL:-"--reactive --poll 10"}
# The loop's wait, as bench pair's default (hybrid); WAIT=event leaves
# the CPU to the tunnels between samples. Alternated here, 4 runs each of
# 3 s, both gave identical CSVs every time (docs/remote.md).
WAIT=${WAIT:-hybrid}
prefix=${PREFIX:-remote-demo-$$}
work=$(mktemp -d /tmp/remote-demo.XXXXXX)

for b in plant-proc controller-proc logger-proc bench; do
  [ -x "$BIN/$b" ] || { echo "demo: no $BIN/$b (cargo build --release --workspace, or BIN=...)" >&2; exit 2; }
done
. "$ex/lib.sh"
need_tunnel demo
zenoh_configs "$work"
# shellcheck disable=SC2086 # POLL is two flags
tunnels "$work" "$prefix" "sensor torque plant-state telemetry" $POLL

# Domain B: a process run from domain-b/ reads domain-b/config/iceoryx2.toml.
(cd "$ex/domain-b" && exec "$BIN/logger-proc" --prefix "$prefix" --out "$work/remote.csv" --wait-for-loop 30 2>"$work/logger-b.err") &
logger_b=$!
pids+=("$logger_b")
# Domain A: no config file in $work.
(cd "$work" && exec "$BIN/logger-proc" --prefix "$prefix" --out "$work/local.csv" --wait-for-loop 30 2>"$work/logger-a.err") &
logger_a=$!
pids+=("$logger_a")
"$BIN/controller-proc" --prefix "$prefix" --rate "$RATE" --wait "$WAIT" --plant-timeout 5 2>"$work/controller.err" &
pids+=($!)
# The loggers subscribed, the links bridge the loop's services and carry a
# probe from A to B: only then the plant, whose first sample is not lost.
for l in a b; do
  wait_said "$work/logger-$l.err" "subscribed to" 30 || { echo "demo: the logger on ${l^^} did not subscribe ($work/logger-$l.err)" >&2; exit 1; }
done
"$BIN/bench" link-ready --prefix "$prefix" --remote-config "$ex/domain-b/config/iceoryx2.toml" --within 60 ||
  { echo "demo: the links did not carry the loop ($work/tunnel-*.log)" >&2; exit 1; }
echo "demo: loop on domain A, $RATE Hz for $DUR s; loggers on A and on B (files in $work)"
# In the background: a signal to this script then ends the wait at once.
"$BIN/plant-proc" --prefix "$prefix" --rate "$RATE" --wait "$WAIT" --duration "$DUR" 2>"$work/plant.err" &
plant=$!
pids+=("$plant")
# The live view on domain B (one snapshot of 2 s here; without --once it
# is the full screen, `q` quits).
echo "demo: bench top on domain B:"
(cd "$ex/domain-b" && "$BIN/bench" top --prefix "$prefix" --once --for-s 2 --timeout-s 15) ||
  echo "demo: bench top on domain B saw no loop" >&2
wait "$plant"
grep -h "cycles at" "$work/plant.err"
wait "$logger_a"
# B's logger ends at the END sample the link relays; give it a few seconds.
for _ in $(seq 50); do kill -0 "$logger_b" 2>/dev/null || break; sleep 0.1; done
kill -INT "$logger_b" 2>/dev/null
wait "$logger_b"
echo "logger on A: $(tail -n 1 "$work/logger-a.err")"
echo "logger on B: $(tail -n 1 "$work/logger-b.err")"

if cmp -s "$work/local.csv" "$work/remote.csv"; then
  echo "demo: the two CSVs are identical: $(($(wc -l <"$work/local.csv") - 1)) rows ($work/local.csv, $work/remote.csv)"
  exit 0
fi
# Not identical: what the design guarantees on any machine, however loaded
# (same_rows.py says what): exit 0 when it holds.
python3 "$ex/same_rows.py" "$work/local.csv" "$work/remote.csv"
