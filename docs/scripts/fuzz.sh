#!/usr/bin/env bash
# Runs every fuzz target (fuzz/fuzz_targets) on its committed seed corpus
# for SECS seconds each, seeded, and prints one line a target: executions,
# coverage (libFuzzer's cov: edges) and the outcome (issue 40).
#   SECS=600 docs/scripts/fuzz.sh             # the long runs of docs/reliability.md
#   SECS=30 docs/scripts/fuzz.sh recording    # one target
# A crash leaves its input in fuzz/artifacts/<target>/ and fails the script.
# The corpus grown by a run goes to a scratch folder, not into the repo:
# only the seeds are committed.
set -euo pipefail
cd "$(dirname "$0")/../../fuzz"
SECS=${SECS:-30}
SEED=${SEED:-1}
# Fewer executions than this in a target's SECS fails it: a run that
# barely ran says nothing (.ci/run asks 1000 in 30 s).
MIN_EXECS=${MIN_EXECS:-0}
TOOLCHAIN=${TOOLCHAIN:-+nightly}
targets=("$@")
((${#targets[@]})) || mapfile -t targets < <(cargo $TOOLCHAIN fuzz list)
cargo $TOOLCHAIN fuzz build -O -a
grown=$(mktemp -d)
status=0
printf '%-14s %12s %10s %8s  %s\n' target executions exec/s cov outcome
for t in "${targets[@]}"; do
  mkdir -p "$grown/$t" "artifacts/$t"
  log="$grown/$t.log"
  # -malloc_limit_mb: an allocation the input merely claims is a crash;
  # -timeout: an input that takes longer than 10 s is a hang.
  if cargo $TOOLCHAIN fuzz run -O -a "$t" "$grown/$t" "corpus/$t" -- \
    -seed="$SEED" -max_total_time="$SECS" -max_len=262144 -malloc_limit_mb=512 \
    -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 >"$log" 2>&1; then
    outcome=ok
  else
    outcome="CRASH ($(ls -t "artifacts/$t" | head -1))"
    status=1
  fi
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*' || echo 0)
  if [[ $outcome == ok ]] && ((execs < MIN_EXECS)); then
    outcome="TOO FEW ($execs executions, fewer than $MIN_EXECS)"
    status=1
  fi
  printf '%-14s %12s %10s %8s  %s\n' "$t" "$execs" "$rate" "$cov" "$outcome"
done
echo "(logs and grown corpora in $grown)"
exit $status
