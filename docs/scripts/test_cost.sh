#!/usr/bin/env bash
# What the README's two commands cost on a fresh clone (docs/testing.md,
# "What it costs"): clones COMMIT (default HEAD) of this checkout into a
# temporary folder, builds as the main command does, then times the test
# build and the README's test command apart. Run it with nothing else on
# the machine; cargo's registry and pip's cache are used as they are.
# --tests-first skips the main build, as .ci/run does: the test command
# must then build every binary the suite runs by itself.
#   docs/scripts/test_cost.sh [--tests-first] [COMMIT]
set -euo pipefail
repo=$(git -C "$(dirname "$0")" rev-parse --show-toplevel)
main_build=1
if [[ "${1:-}" == --tests-first ]]; then
  main_build=0
  shift
fi
commit=${1:-HEAD}
dir=$(mktemp -d /tmp/test-cost.XXXXXX)
git clone -q "$repo" "$dir"
cd "$dir"
git checkout -q "$commit"
if ((main_build)); then
  t=$SECONDS
  cargo build --release --workspace >build.log 2>&1
  echo "main build: $((SECONDS - t)) s"
fi
t=$SECONDS
cargo test --workspace --release --no-fail-fast --no-run >test-build.log 2>&1
echo "test build: $((SECONDS - t)) s"
t=$SECONDS
rc=0
cargo test --workspace --release --no-fail-fast >test-run.log 2>&1 || rc=$?
echo "test run: $((SECONDS - t)) s (exit $rc; logs in $dir)"
grep -c '^     Running' test-run.log | sed 's/^/test binaries run: /'
