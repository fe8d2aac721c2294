"""Compares what a Foxglove WebSocket client received from `bench
foxglove` (foxglove_client.py's file) with what logger-proc logged of the
same loop (its CSV, joined by seq):

  check_live.py CLIENT.json LOGGER.csv --window N

For a window of at least N consecutive seqs the client has every
plant-state and telemetry message, and every value it received (on any
seq both have) equals the logger's; log times are monotonic per channel.
Prints one JSON line; exits non-zero naming the first difference."""

import csv
import json
import math
import sys


def fail(why):
    sys.exit(f"check_live: {why}")


def num(text):
    return float(text)


def same(a, b):
    if isinstance(b, float) and not math.isfinite(b):
        return a is None
    return a == b


def main():
    args = sys.argv[1:]
    got = json.load(open(args[0]))
    window = int(args[args.index("--window") + 1])
    logged = {int(r["seq"]): r for r in csv.DictReader(open(args[1]))}
    for topic, msgs in got.items():
        times = [t for t, _ in msgs]
        if times != sorted(times):
            fail(f"{topic}: log times not monotonic")
    checks = 0
    for _, m in got.get("/plant_state", []):
        r = logged.get(m["seq"])
        if r is None:
            continue
        for k in ("q1", "q1_dot", "q2", "q2_dot"):
            if not same(m[k], num(r[k])):
                fail(f"/plant_state seq {m['seq']}: {k} {m[k]!r}, logged {r[k]}")
        if not same(m["u_applied"], num(r["u"])) or m["miss_run"] != int(r["miss_run"]):
            fail(f"/plant_state seq {m['seq']}: u_applied {m['u_applied']!r} / miss_run {m['miss_run']}, logged {r['u']} / {r['miss_run']}")
        checks += 1
    for _, m in got.get("/telemetry", []):
        r = logged.get(m["seq"])
        if r is None or r["eta"] in ("NaN", ""):
            continue
        want = [num(r[f"z_hat{i}"]) for i in range(1, 5)], [num(r[f"theta{i}"]) for i in range(1, 5)]
        if not (all(map(same, m["z_hat"], want[0])) and all(map(same, m["theta"], want[1]))
                and same(m["eta"], num(r["eta"])) and same(m["s"], num(r["s"]))):
            fail(f"/telemetry seq {m['seq']}: {m}, logged {r}")
        checks += 1
    for _, m in got.get("/sensor", []):
        r = logged.get(m["seq"])
        if r is not None and (m["t_sample_ns"] != int(r["t_sample_ns"]) or not same(m["sim_time"], num(r["t"]))):
            fail(f"/sensor seq {m['seq']}: {m}, logged {r}")
    sensed = {m["seq"] for _, m in got.get("/sensor", [])}
    for _, m in got.get("/torque", []):
        r = logged.get(m["seq"])
        if m["t_recv_ns"] is None:
            # Stamps unknown: only where the server lost the seq's sensor sample.
            if m["seq"] in sensed or m["t_send_ns"] is not None or m["t_sample_ns"] is not None:
                fail(f"/torque seq {m['seq']}: stamps unknown though its sample was served: {m}")
            continue
        if r is not None and int(r["t_recv_ns"]) and (m["t_recv_ns"], m["t_send_ns"]) != (int(r["t_recv_ns"]), int(r["t_send_ns"])):
            fail(f"/torque seq {m['seq']}: {m}, logged {r}")
    # The longest run of consecutive seqs logged whose every message the
    # client has: plant-state, and telemetry wherever the logger has it (a
    # cycle the controller did not answer has none in either).
    state = {m["seq"] for _, m in got.get("/plant_state", [])}
    tele = {m["seq"] for _, m in got.get("/telemetry", [])}
    whole = lambda s: s in state and s in logged and (s in tele) == (logged[s]["eta"] not in ("NaN", ""))
    best = run = 0
    for s in range(min(state, default=0), max(state, default=-1) + 1):
        run = run + 1 if whole(s) else 0
        best = max(best, run)
    if best < window:
        fail(f"the longest window of consecutive seqs received and logged is {best}, not {window}")
    print(json.dumps({"window": best, "values_checked": checks, "messages": {t: len(v) for t, v in got.items()}}))


main()
