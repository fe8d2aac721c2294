#!/usr/bin/env bash
# Two builds of the workspace, alternated on one machine: bench pair,
# bench transports and bench sweep, 3 rounds each (docs/benchmarks.md, 10).
# BEFORE and AFTER are folders holding each build's bench, plant-proc,
# controller-proc and logger-proc (and the after build's flexjoint-echo);
# the results go under OUT.
#   BEFORE=/tmp/before AFTER=/tmp/after OUT=/tmp/ab docs/scripts/builds_ab.sh
set -u
: "${BEFORE:?folder of the old build}" "${AFTER:?folder of the new build}" "${OUT:=/tmp/ab}"
mkdir -p "$OUT"
run() { # name version args...
  local name=$1 v=$2; shift 2
  local dir=$BEFORE; [[ $v == after ]] && dir=$AFTER
  "$dir/bench" "$@" --out "$OUT/$name" > "$OUT/$name.txt" 2>&1
}
for i in 1 2 3; do for v in before after; do
  run "pair-$v-$i" $v pair --duration 5 --pingpong 2000 --prefix "ab-$v-$i"
done; done
for i in 1 2 3; do for v in before after; do
  run "tr-$v-$i" $v transports --trips 20000 --rounds 4
done; done
for i in 1 2 3; do for v in before after; do
  run "sw-$v-$i" $v sweep --rates 1000,5000 --waits spin,hybrid --duration 3
done; done
