"""Decodes a trace of `bench export --perfetto` with Perfetto's own
generated protos (`perfetto_trace_pb2` of the `perfetto` package) and
checks it against the recording, read independently (fjr.py):

  check_perfetto.py RECORDING.fjr TRACE [--causes a,b,...]

The slices (wake, sensor leg, compute, torque leg) are on the plant's and
the controller's tracks, one per cycle that has the stage, at exactly the
recording's CLOCK_MONOTONIC times; every miss is an instant named by its
cause at its seq; the counter tracks hold y, yr, u, theta1 and eta. With
--causes, each cause named appears as at least one instant. Prints one
JSON line of what it found; exits non-zero naming the first difference."""

import json
import math
import sys
import tomllib

from perfetto.protos.perfetto.trace.perfetto_trace_pb2 import Trace, TrackEvent

import fjr

MONOTONIC = 3


def fail(why):
    sys.exit(f"check_perfetto: {why}")


def expected_slices(rows):
    want = {"wake": [], "sensor leg": [], "compute": [], "torque leg": []}
    for r in rows:
        if not fjr.has(r, fjr.SAMPLE):
            continue
        t = r["t_sample_ns"]
        if fjr.has(r, fjr.PLANT_WAKE):
            want["wake"].append((r["seq"], max(t - r["wake_ns"], 0), t))
        if fjr.has(r, fjr.TORQUE):
            recv = t + r["recv_ns"]
            send = recv + r["compute_ns"]
            want["sensor leg"].append((r["seq"], t, recv))
            want["compute"].append((r["seq"], recv, send))
            if fjr.has(r, fjr.STATE) and r["torque_ns"] and t + r["torque_ns"] >= send:
                want["torque leg"].append((r["seq"], send, t + r["torque_ns"]))
    return want


def expected_misses(rows, meta):
    spec = tomllib.loads(meta["spec_toml"]) if meta.get("spec_toml") else None
    period = round(1e9 / meta["rate_hz"])
    budget = None
    if spec is not None:
        budget = round(spec["budget_us"] * 1e3) if "budget_us" in spec else period // 2
    out = []
    for r in rows:
        c = fjr.cause(r)
        if c is None or not fjr.has(r, fjr.SAMPLE):
            continue
        t = r["t_sample_ns"]
        at = t
        if budget is not None and fjr.has(r, fjr.PLANT_WAKE):
            at = max(t - r["wake_ns"] + budget, t)
        out.append((r["seq"], c, at))
    return out


def main():
    args = sys.argv[1:]
    causes = args[args.index("--causes") + 1].split(",") if "--causes" in args else []
    meta, rows = fjr.read(args[0])
    trace = Trace()
    trace.ParseFromString(open(args[1], "rb").read())
    tracks, slices, instants, counters, open_slices = {}, {}, [], {}, {}
    for p in trace.packet:
        if p.HasField("track_descriptor"):
            d = p.track_descriptor
            tracks[d.uuid] = d.name or d.process.process_name or d.thread.thread_name
            continue
        if not p.HasField("track_event"):
            continue
        if p.timestamp_clock_id != MONOTONIC:
            fail(f"an event on clock {p.timestamp_clock_id}, not CLOCK_MONOTONIC")
        e = p.track_event
        seq = next((a.uint_value for a in e.debug_annotations if a.name == "seq"), None)
        if e.type == TrackEvent.TYPE_SLICE_BEGIN:
            open_slices.setdefault(e.track_uuid, []).append((e.name, seq, p.timestamp))
        elif e.type == TrackEvent.TYPE_SLICE_END:
            name, s, begin = open_slices[e.track_uuid].pop()
            slices.setdefault(name, []).append((s, begin, p.timestamp, tracks[e.track_uuid]))
        elif e.type == TrackEvent.TYPE_INSTANT:
            if "miss" in e.categories:
                instants.append((seq, e.name, p.timestamp))
        elif e.type == TrackEvent.TYPE_COUNTER:
            counters.setdefault(tracks[e.track_uuid], []).append(e.double_counter_value)
    want = expected_slices(rows)
    track_of = {"wake": "plant cycle", "torque leg": "plant cycle", "sensor leg": "controller cycle", "compute": "controller cycle"}
    for name, w in want.items():
        got = sorted(slices.get(name, []))
        if len(got) != len(w):
            fail(f"{len(got)} '{name}' slices, the recording gives {len(w)}")
        for (s, b, e, track), (ws, wb, we) in zip(got, w):
            if (s, b, e) != (ws, wb, we):
                fail(f"'{name}' of seq {s}: {b}..{e}, the recording's {wb}..{we} (seq {ws})")
            if track != track_of[name]:
                fail(f"'{name}' of seq {s} on track {track}, not {track_of[name]}")
    misses = expected_misses(rows, meta)
    if sorted(instants) != misses:
        fail(f"miss instants {sorted(instants)[:5]}... differ from the recording's {misses[:5]}...")
    for c in causes:
        if not any(name == c for _, name, _ in instants):
            fail(f"no instant named {c} (instants: {sorted({n for _, n, _ in instants})})")
    ys = [r["y"] for r in rows if fjr.has(r, fjr.SAMPLE) and math.isfinite(r["y"])]
    if counters.get("y (motor angle)") != ys:
        fail("the y counter track is not the recording's y")
    us = [r["u"] for r in rows if fjr.has(r, fjr.TORQUE) and math.isfinite(r["u"])]
    if counters.get("u (torque)") != us:
        fail("the u counter track is not the recording's u")
    for name in ("yr (reference)", "theta1", "eta"):
        if not counters.get(name):
            fail(f"no values on counter track {name}")
    print(json.dumps({"slices": {k: len(v) for k, v in slices.items()},
                      "misses": {c: sum(1 for _, n, _ in instants if n == c) for c in sorted({n for _, n, _ in instants})},
                      "counters": {k: len(v) for k, v in counters.items()}}))


main()
