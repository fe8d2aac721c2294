#!/usr/bin/env bash
# Instructions of the answer's path under each wait (issue 39): the
# controller runs under callgrind, the plant natively, one run a wait, and
# the iceoryx2 calls the cycle makes once a sample (the loan, the send, the
# release of the sample read, the reclaim of returned ones) are counted per
# call. The wait changes how warm that path is, not what it runs: if the
# counts differ, a latency difference could be code, not caches.
#   docs/scripts/cycle_instructions.sh            # spin, hybrid, naps
#   CYCLES=2000 docs/scripts/cycle_instructions.sh "--wait spin" "--wait hybrid"
# Each variant's flags go to both processes. Prints Ir per call and calls.
# (--allow-remote-plant: under valgrind the controller's check that the
# plant's owner is a process on this machine refuses it; the plant is
# local, started here.)
set -euo pipefail
T=${T:-target/release}
CYCLES=${CYCLES:-3000}
out=$(mktemp -d)
(($#)) || set -- "--wait spin" "--wait hybrid" "--wait hybrid --sleep-slice-us 150 --learn-margin"
v=0
for flags in "$@"; do
  v=$((v + 1))
  read -ra args <<<"$flags"
  prefix="cgi$$v$v"
  valgrind --tool=callgrind --callgrind-out-file="$out/v$v.cg" \
    "$T/controller-proc" --rate 1000 --duration "$((CYCLES / 1000 + 1))" --prefix "$prefix" \
    --core 1 --wait-for-plant 120 --plant-timeout 5 --allow-remote-plant "${args[@]}" >"$out/v$v.controller.log" 2>&1 &
  cpid=$!
  sleep 3
  "$T/plant-proc" --rate 1000 --duration "$((CYCLES / 1000))" --prefix "$prefix" --core 0 \
    --wait-for-controller 120 "${args[@]}" >"$out/v$v.plant.log" 2>&1 || true
  wait "$cpid" || true
  callgrind_annotate --inclusive=yes --threshold=100 "$out/v$v.cg" >"$out/v$v.txt" 2>/dev/null
  python3 - "$out/v$v.cg" "$flags" <<'PY'
import re, sys
from collections import defaultdict
# callgrind's own file: fn= blocks, their calls= lines with inclusive cost.
path, flags = sys.argv[1], sys.argv[2]
names, calls, incl = {}, defaultdict(int), defaultdict(int)
def name(tok):
    m = re.match(r"\((\d+)\)(?: (.*))?", tok)
    if not m:
        return tok
    if m.group(2):
        names[m.group(1)] = m.group(2)
    return names.get(m.group(1), tok)
lines = open(path, errors="replace").read().splitlines()
i, target = 0, None
while i < len(lines):
    l = lines[i]
    if l.startswith("cfn="):
        target = name(l[4:])
    elif l.startswith("fn=") or l.startswith("cfi=") or l.startswith("cob="):
        if l.startswith("fn="):
            name(l[3:])
    elif l.startswith("calls="):
        n = int(l.split("=")[1].split()[0])
        cost = lines[i + 1].split()
        calls[target] += n
        incl[target] += int(cost[1]) if len(cost) > 1 else 0
        i += 1
    i += 1
want = [
    ("loan (Sender::allocate)", "details::sender::Sender<Service,Resource>::allocate"),
    ("send (ZeroCopySender::try_send)", "ZeroCopySender>::try_send"),
    ("reclaim returned (retrieve_returned_chunks)", "Sender<Service,Resource>::retrieve_returned_chunks"),
    ("poll (Subscriber::receive)", "Subscriber<Service,Payload,UserHeader>::receive"),
    ("release of a read sample (release_offset)", "Receiver<Service,Resource>::release_offset"),
]
print(f"{flags or '(default)'}:")
for label, key in want:
    hits = [f for f in calls if f.endswith(key)]
    n = sum(calls[f] for f in hits)
    ir = sum(incl[f] for f in hits)
    print(f"  {label:44} {ir / n if n else float('nan'):10.1f} Ir/call {n:10d} calls")
# A poll that finds nothing and one that returns a sample differ: the
# runs differ in how many of each they make (spin polls all period), so
# polls are split by the releases (one a sample returned).
polls = [f for f in calls if f.endswith(want[3][1])]
rel = [f for f in calls if f.endswith(want[4][1])]
print(f"  polls {sum(calls[f] for f in polls)}, of them returning a sample {sum(calls[f] for f in rel)}")
PY
done
echo "(callgrind files and logs in $out)"
