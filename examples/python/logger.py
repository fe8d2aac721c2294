#!/usr/bin/env python3
"""Records a running loop from Python: subscribes to sensor, torque,
plant-state and telemetry under --prefix (it never slows the loop: a logger
that falls behind loses the oldest samples of its own buffers, and counts
them), joins them by sequence number and prints a line per --every cycles
and one for the first miss of each run, naming its cause, or writes --csv
(its `cause` column: the cause's name on a miss, empty otherwise).
Plant-state may trail the other services by a cycle (plant-proc publishes
it once the miss cause is final), so rows are joined by seq, never by
arrival. Ends on Ctrl-C / SIGTERM, after --duration, or when the plant
sends its END sample; writes what it has in every case.

    target/release/bench pair --duration 30 --prefix demo &
    python3 examples/python/logger.py --prefix demo --csv loop.csv
"""

import argparse
import csv
import signal
import sys
import time

import flexjoint_wire as w

stop = False


def on_signal(_sig, _frame):
    global stop
    stop = True


def line(s):
    """One plant-state, printed; a miss says why (its cause in the flags)."""
    text = (f"seq {s.seq:>8}  t {s.sim_time:8.3f} s  y {s.x[2]: .5f} rad  "
            f"u {s.u: .4f} N·m  flags {s.flags}")
    if s.flags & w.MISS:
        text += f"  MISS ({w.miss_cause(s.flags) or 'cause not given'}, run {s.miss_run})"
    return text


def shown(every, s):
    """Every `every`-th cycle and the first miss of each run (0: none)."""
    return every > 0 and (s.seq % every == 0 or (s.flags & w.MISS and s.miss_run == 1))


def count_miss(causes, s):
    """Counts a measured missed cycle under its cause's name."""
    if s.flags & w.MISS and not s.flags & w.WARMUP:
        cause = w.miss_cause(s.flags) or "not_given"
        causes[cause] = causes.get(cause, 0) + 1


COLUMNS = (["seq", "t", "y", "yr", "u", "q1", "q1_dot", "q2", "q2_dot"]
           + [f"z_hat{i}" for i in range(1, 5)] + [f"theta{i}" for i in range(1, 5)]
           + ["eta", "s", "flags", "t_sample_ns", "t_recv_ns", "t_send_ns", "t_torque_ns", "cause"])


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--prefix", default="flexjoint")
    p.add_argument("--csv", help="one row per cycle (plant-state joined with telemetry)")
    p.add_argument("--every", type=int, default=500, help="print one line per this many cycles (0: none)")
    p.add_argument("--duration", type=float, default=0.0, help="s (0: until END or Ctrl-C)")
    p.add_argument("--wait-for-loop", type=float, default=10.0, help="s to wait for a plant to appear")
    a = p.parse_args()
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    node = w.node("logger-py")
    subs = {}
    for leaf, ctype, observation in (("sensor", w.SensorSample, False),
                                     ("torque", w.TorqueSample, False),
                                     ("plant-state", w.PlantState, True),
                                     ("telemetry", w.Telemetry, True)):
        svc = w.pubsub(node, a.prefix, leaf, ctype, observation)
        buffer = w.OBSERVER_BUFFER if observation else w.LOOP_MAX_BUFFER
        subs[leaf] = (svc, w.subscriber(svc, buffer), ctype)
    # A start barrier for whoever starts the loop after this (tests, scripts).
    print(f"logger.py: subscribed to {a.prefix}/{{sensor,torque,plant-state,telemetry}}",
          file=sys.stderr, flush=True)

    give_up = time.monotonic() + a.wait_for_loop
    while subs["sensor"][0].dynamic_config.number_of_publishers == 0:
        if stop or time.monotonic() > give_up:
            print(f"logger.py: error: no plant publishes on '{a.prefix}/sensor' "
                  f"after {a.wait_for_loop} s", file=sys.stderr)
            return 1
        time.sleep(0.01)

    received = {k: 0 for k in subs}
    missed = {k: 0 for k in subs}
    last_seq = {k: None for k in subs}
    telemetry = {}
    rows = []
    causes = {}
    ended = False
    end_at = time.monotonic() + a.duration if a.duration > 0 else None
    while not stop:
        for leaf, (_svc, sub, ctype) in subs.items():
            for s in w.latest(sub, ctype):
                if leaf == "sensor" and s.flags & w.END:
                    ended = True
                    continue
                received[leaf] += 1
                prev = last_seq[leaf]
                if prev is not None and s.seq > prev + 1:
                    missed[leaf] += s.seq - prev - 1
                last_seq[leaf] = s.seq
                if leaf == "telemetry":
                    telemetry[s.seq] = s
                elif leaf == "plant-state":
                    rows.append(s)
                    count_miss(causes, s)
                    if shown(a.every, s):
                        print(line(s), flush=True)
        if ended or (end_at is not None and time.monotonic() > end_at):
            break
        time.sleep(0.001)
    # The last plant-state and telemetry samples may trail the END sample.
    time.sleep(0.05)
    for leaf in ("plant-state", "telemetry"):
        _svc, sub, ctype = subs[leaf]
        for s in w.latest(sub, ctype):
            received[leaf] += 1
            if leaf == "telemetry":
                telemetry[s.seq] = s
            else:
                rows.append(s)
                count_miss(causes, s)
                if shown(a.every, s):
                    print(line(s), flush=True)

    if a.csv:
        nan = float("nan")
        with open(a.csv, "w", newline="") as f:
            out = csv.writer(f)
            out.writerow(COLUMNS)
            for s in rows:
                t = telemetry.get(s.seq)
                out.writerow([s.seq, repr(s.sim_time), repr(s.x[2]), repr(t.yr) if t else nan, repr(s.u),
                              *map(repr, s.x),
                              *(map(repr, t.z_hat) if t else [nan] * 4),
                              *(map(repr, t.theta) if t else [nan] * 4),
                              repr(t.eta) if t else nan, repr(t.s) if t else nan, s.flags,
                              s.t_sample_ns, t.t_recv_ns if t else 0, t.t_send_ns if t else 0,
                              s.t_torque_ns, w.miss_cause(s.flags) or ""])
    print(f"logger.py: received {received}; missed (sequence gaps) {missed}; "
          f"{len(rows)} rows{' in ' + a.csv if a.csv else ''}; "
          f"misses by cause {dict(sorted(causes.items()))}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
