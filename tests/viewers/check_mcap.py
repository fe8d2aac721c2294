"""Reads an MCAP file of `bench export --mcap` or `logger-proc --mcap` with
Foxglove's own reader (the `mcap` package) and checks it against the
recording it came from, read independently (fjr.py):

  check_mcap.py RECORDING.fjr FILE.mcap [--live] [--cut] [--layout LAYOUT.json]

Every message's values equal the row's; each channel has one message per
row holding that part; log times are monotonic per channel and are the
wall clock of the message's stage. With --live the file was written by
logger-proc beside the loop: a seq it lacks must be one it marks lost.
With --cut its writer was killed: it is read as a stream up to where it
stops, and what it holds is checked the same way. With --layout, every topic
and field the Foxglove layout names exists in the file. Prints one JSON
line of what it checked; exits non-zero naming the first difference."""

import json
import math
import sys
import tomllib

from mcap.exceptions import McapError
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Footer, Message, Metadata

import fjr


def fail(why):
    sys.exit(f"check_mcap: {why}")


def reference(meta):
    """yr(t) from the recording's scenario, as the controller computes it."""
    if not meta.get("scenario_toml"):
        return None
    r = tomllib.loads(meta["scenario_toml"])["reference"]
    if r["kind"] == "cosine":
        return lambda t: r["offset"] + r["amplitude"] * math.cos(r["omega"] * t)
    if r["kind"] == "step":
        return lambda t: r["initial"] if t < r["at"] else r["final"]
    fail(f"no independent reference for kind {r['kind']}")


def read_stream(path, cut):
    """(channels by id, messages, footer seen, metadata by name, where a cut
    file stopped): records in file order."""
    channels, messages, footer, metadata, stopped = {}, [], False, {}, None
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False).records:
                if isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    messages.append(rec)
                elif isinstance(rec, Footer):
                    footer = True
                elif isinstance(rec, Metadata):
                    metadata[rec.name] = rec.metadata
        except (McapError, EOFError, Exception) as e:  # the cut: a record or chunk stops short
            if not cut:
                fail(f"{path}: unreadable: {e!r}")
            stopped = repr(e)
    return channels, messages, footer, metadata, stopped


def expected(rows, meta, yr):
    """The messages each row should give, by topic, in order."""
    out = {t: [] for t in ("/sensor", "/torque", "/plant_state", "/telemetry", "/incidents")}
    safe = False
    for i, r in enumerate(rows):
        t = r["t_sample_ns"]
        if i == 0:
            out["/incidents"].append({"seq": r["seq"], "kind": "episode_start", "cause": None})
        if fjr.has(r, fjr.LOST):
            out["/incidents"].append({"seq": r["seq"], "kind": "lost", "cause": None})
        if fjr.has(r, fjr.SAMPLE):
            ref = yr(r["sim_time"]) if yr else None
            out["/sensor"].append(
                {"seq": r["seq"], "t_sample_ns": t, "sim_time": r["sim_time"], "y": r["y"], "yr": ref,
                 "warmup": bool(r["sample_flags"] & fjr.WARMUP)}
            )
        if fjr.has(r, fjr.TORQUE):
            # The torque's stamps are kept relative to the sample's: unknown without it.
            own = fjr.has(r, fjr.SAMPLE)
            recv = t + r["recv_ns"] if own else None
            out["/torque"].append(
                {"seq": r["seq"], "u": r["u"], "t_recv_ns": recv,
                 "t_send_ns": recv + r["compute_ns"] if own else None, "coasted": r["coasted"]}
            )
        if fjr.has(r, fjr.STATE):
            f = r["state_flags"]
            now_safe = bool(f & fjr.SAFE)
            if now_safe != safe:
                out["/incidents"].append({"seq": r["seq"], "kind": "safe_enter" if now_safe else "safe_exit", "cause": None})
                safe = now_safe
            if f & fjr.MISS:
                out["/incidents"].append({"seq": r["seq"], "kind": "miss", "cause": fjr.cause(r)})
            rt = r["torque_ns"] / 1e3 if r["torque_ns"] else None
            out["/plant_state"].append(
                {"seq": r["seq"], "q1": r["x"][0], "q1_dot": r["x"][1], "q2": r["x"][2], "q2_dot": r["x"][3],
                 "u_applied": r["u_applied"], "miss": bool(f & fjr.MISS), "cause": fjr.cause(r),
                 "safe": now_safe, "miss_run": r["miss_run"], "round_trip": rt}
            )
        if fjr.has(r, fjr.TELEMETRY):
            out["/telemetry"].append(
                {"seq": r["seq"], "z_hat": r["z_hat"], "theta": r["theta"], "eta": r["eta"], "s": r["s"]}
            )
    if rows:
        out["/incidents"].append({"seq": rows[-1]["seq"], "kind": "episode_end", "cause": None})
    return out


def compare(topic, i, want, got):
    for k, v in want.items():
        g = got["latency_us"]["round_trip"] if k == "round_trip" else got.get(k, "absent")
        if k == "yr" and v is not None and g is not None:
            ok = abs(g - v) <= 1e-12
        elif isinstance(v, list):
            ok = len(g) == len(v) and all(fjr.same(a, b) for a, b in zip(g, v))
        else:
            ok = fjr.same(g, v)
        if not ok:
            fail(f"{topic} message {i} (seq {want['seq']}): {k} is {g!r}, the recording's {v!r}")


def check_incidents(want, got, lost, partial):
    key = lambda m: (m["seq"], m["kind"], m["cause"])
    if not partial:
        if [key(m) for m in got] != [key(m) for m in want]:
            fail(f"/incidents: {[key(m) for m in got][:8]}... differ from the recording's {[key(m) for m in want][:8]}...")
        return
    misses_want = {key(m) for m in want if m["kind"] == "miss"}
    misses_got = [key(m) for m in got if m["kind"] == "miss"]
    last = max((m["seq"] for m in got), default=-1)
    for m in misses_got:
        if m not in misses_want:
            fail(f"/incidents: miss {m} is not in the recording")
    for m in misses_want:
        if m not in misses_got and m[0] not in lost and m[0] <= last:
            fail(f"/incidents: the recording's miss {m} is not in the file, nor its seq marked lost")


def check_layout(path, fields):
    names = fjr.layout_paths(path)
    for name, topic, field in names:
        if topic not in fields:
            fail(f"{path}: names topic {topic}, not in the file")
        if field and field not in fields[topic]:
            fail(f"{path}: names {name}: {topic} has no field {field} (it has {sorted(fields[topic])})")
    return len(names)


def flatten(obj, prefix=""):
    keys = set()
    for k, v in obj.items():
        keys.add(prefix + k)
        if isinstance(v, dict):
            keys |= flatten(v, prefix + k + ".")
    return keys


def main():
    args = sys.argv[1:]
    cut = "--cut" in args
    live = "--live" in args
    layout = args[args.index("--layout") + 1] if "--layout" in args else None
    rec_path, mcap_path = args[0], args[1]
    meta, rows = fjr.read(rec_path)
    channels, messages, footer, metadata, stopped = read_stream(mcap_path, cut)
    if not cut and not footer:
        fail(f"{mcap_path}: no footer: the file is not whole")
    by_topic, last_time, fields = {}, {}, {}
    for m in messages:
        topic = channels[m.channel_id].topic
        if m.log_time < last_time.get(topic, 0):
            fail(f"{topic}: log_time {m.log_time} after {last_time[topic]}: not monotonic")
        last_time[topic] = m.log_time
        msg = json.loads(m.data)
        fields.setdefault(topic, set()).update(flatten(msg))
        by_topic.setdefault(topic, []).append((m.log_time, msg))
    want = expected(rows, meta, reference(meta))
    # A live file (--live, --cut) may lack what its logger lost: each seq
    # it lacks must be one it marks lost; a cut one ends early.
    partial = cut or live
    lost = {g["seq"] for _, g in by_topic.get("/incidents", []) if g["kind"] == "lost"}
    for topic, msgs in want.items():
        got = [g for _, g in by_topic.get(topic, [])]
        if topic == "/incidents":
            check_incidents(msgs, got, lost, partial)
            continue
        if not partial and len(got) != len(msgs):
            fail(f"{topic}: {len(got)} messages, the recording gives {len(msgs)}")
        by_seq = {w["seq"]: w for w in msgs}
        last_seq = got[-1]["seq"] if got else -1
        for i, g in enumerate(got):
            if g["seq"] not in by_seq:
                fail(f"{topic}: message {i} has seq {g['seq']}, which the recording has no {topic} for")
            compare(topic, i, by_seq[g["seq"]], g)
        seen = {g["seq"] for g in got}
        for w in msgs:
            if w["seq"] not in seen and not (w["seq"] in lost or (cut and w["seq"] > last_seq)):
                fail(f"{topic}: no message for seq {w['seq']}, which the file does not mark lost")
    # log_time is the wall clock of the stage (the sample's, for /sensor)
    # by the writer's own pair of clock readings, kept in its metadata.
    anchor = metadata.get("recording", {})
    if "started_monotonic_ns" in anchor:
        unix0, mono0 = int(anchor["started_unix_ns"]), int(anchor["started_monotonic_ns"])
        for t, g in by_topic.get("/sensor", []):
            if t != unix0 + g["t_sample_ns"] - mono0:
                fail(f"/sensor seq {g['seq']}: log_time {t}, its stamp on the wall clock is {unix0 + g['t_sample_ns'] - mono0}")
    else:
        fail(f"{mcap_path}: no recording metadata with the clocks' anchor")
    named = check_layout(layout, fields) if layout else 0
    print(json.dumps({"rows": len(rows), "footer": footer, "layout_names": named, "stopped": stopped,
                      "messages": {t: len(v) for t, v in by_topic.items()}}))


main()
