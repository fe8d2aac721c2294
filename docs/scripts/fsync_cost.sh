#!/usr/bin/env bash
# What other processes' fsync(2) and shared-memory set-up cost the loop on
# this machine, with nothing of iceoryx2 in them: RUNS rounds of three
# `bench pair --rt` runs (RATE Hz, DUR s), alternated: calm; beside two
# Python loops that create, write one byte to, fsync and remove a file in
# /tmp as fast as they can; beside two that create, truncate to 64 KiB,
# map, touch, unmap and remove a file in /dev/shm as fast as they can
# (what an iceoryx2 port's set-up does, fsync of its port tag aside).
# Each for DUR-4 s from 2 s in. Prints each run's misses by cause and the
# loops' iterations, then the median misses (docs/reliability.md §12,
# "Peers that cannot flood the loop": a churned publisher's cost is its
# port tag's fsync). Without root, set RT="".
set -uo pipefail
B=${B:-target/release/bench}
RUNS=${RUNS:-3}
RATE=${RATE:-1000}
DUR=${DUR:-10}
RT=${RT---rt}
out=$(mktemp -d)
cat >"$out/fsync.py" <<'PY'
import os, sys, time
end, n, p = time.time() + float(sys.argv[1]), 0, f"/tmp/fsync-cost.{os.getpid()}"
while time.time() < end:
    fd = os.open(p, os.O_CREAT | os.O_WRONLY, 0o600)
    os.write(fd, b"x"); os.fsync(fd); os.close(fd); os.unlink(p)
    n += 1
print(n)
PY
cat >"$out/shm.py" <<'PY'
import mmap, os, sys, time
end, n, p = time.time() + float(sys.argv[1]), 0, f"/dev/shm/shm-cost.{os.getpid()}"
while time.time() < end:
    fd = os.open(p, os.O_CREAT | os.O_RDWR, 0o600)
    os.ftruncate(fd, 1 << 16)
    m = mmap.mmap(fd, 1 << 16); m[0] = 1; m.close()
    os.close(fd); os.unlink(p)
    n += 1
print(n)
PY

# One run; $1 = calm|fsync|shm, $2 = its index.
run() {
  local dir="$out/$1-$2"
  "$B" pair --prefix "fsync-cost-$$" --rate "$RATE" --duration "$DUR" $RT --json --out "$dir" >/dev/null 2>&1 &
  if [ "$1" != calm ]; then
    sleep 2
    python3 "$out/$1.py" $((DUR - 4)) >"$dir.a" &
    python3 "$out/$1.py" $((DUR - 4)) >"$dir.b" &
  fi
  wait
  python3 - "$dir/summary.json" "$1" "$2" "$dir" <<'PY'
import json, os, sys
p = json.load(open(sys.argv[1]))["plant"]
it = [open(f"{sys.argv[4]}.{x}").read().strip() for x in "ab" if os.path.exists(f"{sys.argv[4]}.{x}")]
causes = ",".join(f"{k}={v}" for k, v in p["misses_by_cause"].items() if v)
print(sys.argv[2], sys.argv[3], p["deadline_misses"], causes or "-", "+".join(it) or "-")
PY
}

orders=("calm fsync shm" "fsync shm calm" "shm calm fsync")
for i in $(seq 1 "$RUNS"); do
  for w in ${orders[$(((i - 1) % 3))]}; do run "$w" "$i"; done
done | tee "$out/runs.txt"
echo
echo "$RATE Hz, $DUR s runs, --rt '$RT'; median misses of $RUNS runs each"
python3 - "$out/runs.txt" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
for w in ("calm", "fsync", "shm"):
    r = [x for x in rows if x[0] == w]
    print(f"{w:6} {statistics.median(int(x[2]) for x in r):6.0f}   per run {', '.join(x[2] for x in r)}; loop iterations {', '.join(x[4] for x in r)}")
PY
echo "runs in $out"
