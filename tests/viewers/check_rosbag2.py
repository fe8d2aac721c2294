"""Reads a ROS 2 bag of `bench export --rosbag2` or `logger-proc --rosbag2`
with two independent readers and checks every message against the
recording it came from, read independently (fjr.py):

  check_rosbag2.py RECORDING.fjr BAG [--cut] [--live] [--layout LAYOUT.json]

- rosbags (Ternaris): opens the bag folder by its metadata.yaml, builds
  the types from the schemas in the file, deserialises the CDR;
- mcap-ros2-support (the MCAP project's ROS 2 decoder) over `mcap`'s
  reader: the summary's index for a whole bag, the streaming reader for a
  cut one (--cut: its writer was killed; no metadata.yaml, no footer).

The expected messages are computed here from the recording's rows, by
the mapping docs/viewers.md gives (not by the exporter's code): counts per
topic, header stamps (the sample's time on the wall clock), every value,
the miss causes. A cut bag must hold, per topic, a prefix of them. With
--live the recording is the loop's own (`bench pair --record`) and the bag
a logger's beside it: each message is matched to the recording's by its
seq, its stamp or its log time, and a message it lacks must be of a seq
the bag marks lost (or past its cut). For a
whole bag metadata.yaml is checked too: version 8, its counts and span
against the file, the QoS as Humble's integer string, each type's
REP 2011 hash as rosbags computes it (for the standard types also from
its own Jazzy store, not from the bag). With --layout, every message path
the Foxglove layout plots exists in the bag's types. Prints one JSON line
of what it checked; exits non-zero naming the first difference."""

import json
import math
import sys
import tomllib
from pathlib import Path

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

import fjr

REJECTED, SATURATED, STEAL = 1 << 4, 1 << 5, 1 << 6
NS = "/flexjoint/"
TOPICS = ["measured_joint_states", "reference", "tracking_error", "torque_command", "joint_states",
          "cycle", "estimated_joint_states", "observer_controller", "incidents"]
STANDARD = {"sensor_msgs/msg/JointState", "std_msgs/msg/Float64"}


def fail(why):
    sys.exit(f"check_rosbag2: {why}")


def scenario(meta):
    if not meta.get("scenario_toml"):
        return None
    return tomllib.loads(meta["scenario_toml"])


def reference(cfg):
    if cfg is None:
        return None
    r = cfg["reference"]
    if r["kind"] == "cosine":
        return lambda t: r["offset"] + r["amplitude"] * math.cos(r["omega"] * t)
    if r["kind"] == "step":
        return lambda t: r["initial"] if t < r["at"] else r["final"]
    fail(f"no independent reference for kind {r['kind']}")


def wall_clock(meta):
    unix0, mono0 = int(meta["started_unix_ns"]), int(meta["started_monotonic_ns"])
    return lambda t: unix0 + t - mono0


def stamp(ns):
    return (ns // 1_000_000_000, ns % 1_000_000_000)


def joints(names, position, velocity, effort, at):
    return {"stamp": stamp(at), "name": names, "position": position, "velocity": velocity, "effort": effort}


def expected(rows, meta, anchor):
    """The messages of each topic, in order, from the rows, on the wall
    clock of `anchor` (the writer's pair of clock readings)."""
    cfg = scenario(meta)
    yr = reference(cfg)
    model = cfg["model"] if cfg else None
    wall = wall_clock(anchor)
    period = round(1e9 / meta["rate_hz"]) if meta["rate_hz"] > 0 else 0
    out = {t: [] for t in TOPICS}
    safe, last = False, None
    for i, r in enumerate(rows):
        own = fjr.has(r, fjr.SAMPLE)
        if own:
            last = (r["seq"], r["t_sample_ns"])
        # A lost sample's time: on the schedule from the last one seen.
        t = r["t_sample_ns"] if own else (last[1] + (r["seq"] - last[0]) * period if last else 0)
        at = wall(t)
        if i == 0:
            out["incidents"].append(incident(r["seq"], "episode_start", ""))
        if fjr.has(r, fjr.LOST):
            out["incidents"].append(incident(r["seq"], "lost", ""))
        seq = r["seq"]
        if own:
            out["measured_joint_states"].append(keyed(joints(["motor"], [r["y"]], [], [], at), seq, stamp(at)))
            if yr:
                ref = yr(r["sim_time"])
                out["reference"].append(keyed({"data": ref}, seq, at))
                out["tracking_error"].append(keyed({"data": r["y"] - ref}, seq, at))
        if fjr.has(r, fjr.TORQUE):
            sent = wall(t + r["recv_ns"] + r["compute_ns"]) if own else at
            out["torque_command"].append(keyed({"data": r["u"]}, seq, sent))
        if fjr.has(r, fjr.STATE):
            f = r["state_flags"]
            now_safe = bool(f & fjr.SAFE)
            if now_safe != safe:
                out["incidents"].append(incident(r["seq"], "safe_enter" if now_safe else "safe_exit", ""))
                safe = now_safe
            if f & fjr.MISS:
                out["incidents"].append(incident(r["seq"], "miss", fjr.cause(r)))
            out["joint_states"].append(keyed(joints(["link", "motor"], [r["x"][0], r["x"][2]], [r["x"][1], r["x"][3]],
                                                    [math.nan, r["u_applied"]], at), seq, stamp(at)))
            out["cycle"].append(keyed(cycle(r, at), seq, seq))
        if fjr.has(r, fjr.TELEMETRY):
            z = r["z_hat"]
            if model:
                km, bm = model["km"], model["bm"]
                est = joints(["link", "motor"], [(z[2] + bm * z[1] + km * z[0]) / km, z[0]],
                             [(z[3] + bm * z[2] + km * z[1]) / km, z[1]], [math.nan, r["u"]], at)
            else:
                est = joints(["motor"], [z[0]], [z[1]], [r["u"]], at)
            out["estimated_joint_states"].append(keyed(est, seq, stamp(at)))
            out["observer_controller"].append(keyed({"stamp": stamp(at), "seq": seq, "z_hat": z, "theta": r["theta"],
                                                     "eta": r["eta"], "s": r["s"]}, seq, seq))
    if rows:
        out["incidents"].append(incident(rows[-1]["seq"], "episode_end", ""))
    return out


def keyed(msg, seq, key):
    """A message with what matches it to a bag's (--live): its seq, its stamp or its log time."""
    msg["_seq"], msg["_key"] = seq, key
    return msg


def incident(seq, kind, cause):
    return keyed({"seq": seq, "kind": kind, "cause": cause}, seq, (seq, kind, cause))


def key_of(topic, msg, log_time):
    if topic in ("cycle", "observer_controller"):
        return msg.seq
    if topic == "incidents":
        return (msg.seq, msg.kind, msg.cause)
    if topic.endswith("joint_states"):
        return (msg.header.stamp.sec, msg.header.stamp.nanosec)
    return log_time


def cycle(r, at):
    """A Cycle from a row with its plant's state: the stages hang on the sample."""
    own, f, t = fjr.has(r, fjr.SAMPLE), r["state_flags"], r["t_sample_ns"]
    due = t - r["wake_ns"] if own and fjr.has(r, fjr.PLANT_WAKE) else None
    recv = t + r["recv_ns"] if own and fjr.has(r, fjr.TORQUE) else None
    send = recv + r["compute_ns"] if recv is not None else None
    torque = t + r["torque_ns"] if own and r["torque_ns"] > 0 else None

    def leg(a, b):
        return (b - a) / 1e3 if a is not None and b is not None and b >= a else math.nan

    return {"stamp": stamp(at), "seq": r["seq"], "t_due_ns": due or 0, "t_sample_ns": t, "t_recv_ns": recv or 0,
            "t_send_ns": send or 0, "t_torque_ns": torque or 0,
            "wake_us": leg(due, t if own else None), "sensor_us": leg(t if own else None, recv),
            "compute_us": leg(recv, send), "torque_us": leg(send, torque),
            "round_trip_us": leg(t if own else None, torque),
            "miss": bool(f & fjr.MISS), "cause": fjr.cause(r) or "", "miss_run": r["miss_run"],
            "coasted": r["coasted"] if fjr.has(r, fjr.TORQUE) else 0, "safe": bool(f & fjr.SAFE),
            "rejected": bool(f & REJECTED), "saturated": bool(f & SATURATED), "steal": bool(f & STEAL),
            "warmup": bool(f & fjr.WARMUP)}


def value(got, key):
    """A field of a decoded message (rosbags' or mcap_ros2's objects), as plain values."""
    if key == "stamp":
        s = got.header.stamp
        return (s.sec, s.nanosec)
    v = getattr(got, key)
    if hasattr(v, "tolist"):
        v = v.tolist()
    return list(v) if isinstance(v, (list, tuple)) else v


def equal(a, b, tol):
    if isinstance(b, list):
        return isinstance(a, list) and len(a) == len(b) and all(equal(x, y, tol) for x, y in zip(a, b))
    if isinstance(b, float):
        if math.isnan(b):
            return isinstance(a, float) and math.isnan(a)
        return isinstance(a, float) and (a == b or abs(a - b) <= tol * max(1.0, abs(b)))
    return a == b


def compare(reader, topic, want, got, prefix):
    if len(got) != len(want) and not (prefix and len(got) <= len(want)):
        fail(f"{reader}: {NS}{topic}: {len(got)} messages, the recording gives {len(want)}")
    # yr and y - yr, and the link's estimate, are computed here too: the
    # cosine and the divisions may differ in the last bits.
    tol = 1e-12 if topic in ("reference", "tracking_error", "estimated_joint_states") else 0.0
    for i, (w, g) in enumerate(zip(want, got)):
        same(reader, topic, i, w, g, tol)


def same(reader, topic, i, w, g, tol):
    for k, v in w.items():
        if k.startswith("_"):
            continue
        gv = value(g, k)
        if not equal(gv, v, tol):
            fail(f"{reader}: {NS}{topic} message {i}: {k} is {gv!r}, the recording's {v!r}")


# What only the plant's own stream knows, not the wire a logger reads:
# when the plant was due to wake.
PLANTS_OWN = ("t_due_ns", "wake_us")


def compare_live(reader, topic, want, got, times):
    """A logger's bag against the loop's own recording: every message it
    holds equal to the recording's of its key (but for what only the
    plant's stream knows); every one it lacks of a seq it marks lost, or
    past the last seq it holds."""
    tol = 1e-12 if topic in ("reference", "tracking_error", "estimated_joint_states") else 0.0
    by_key = {w["_key"]: {k: v for k, v in w.items() if k not in PLANTS_OWN} for w in want}
    seen = set()
    for i, (g, t) in enumerate(zip(got, times)):
        k = key_of(topic, g, t)
        if k not in by_key:
            fail(f"{reader}: {NS}{topic} message {i}: {k!r} is of no row of the recording")
        same(reader, topic, i, by_key[k], g, tol)
        seen.add(k)
    return [w for w in want if w["_key"] not in seen]


def check_live(reader, want, got, times):
    lost = {m.seq for m in got.get(NS + "incidents", []) if m.kind == "lost"}
    last = max((m.seq for m in got.get(NS + "cycle", [])), default=-1)
    kinds = {"episode_start", "lost", "episode_end"}
    for topic in TOPICS:
        w = [m for m in want[topic] if not (topic == "incidents" and m["kind"] in kinds)]
        g = [m for m in got.get(NS + topic, []) if not (topic == "incidents" and m.kind in kinds)]
        ts = [t for m, t in zip(got.get(NS + topic, []), times.get(NS + topic, []))
              if not (topic == "incidents" and m.kind in kinds)]
        for m in compare_live(reader, topic, w, g, ts):
            if m["_seq"] not in lost and m["_seq"] <= last:
                fail(f"{reader}: {NS}{topic}: no message for seq {m['_seq']}, which the bag does not mark lost")
    return len(lost)


def read_rosbags(bag):
    by_topic, times, conns = {}, {}, {}
    with AnyReader([Path(bag)]) as r:
        for c in r.connections:
            conns[c.topic] = c
        for c, t, raw in r.messages():
            by_topic.setdefault(c.topic, []).append(r.deserialize(raw, c.msgtype))
            times.setdefault(c.topic, []).append(t)
        hashes = {c.msgtype: r.typestore.hash_rihs01(c.msgtype) for c in r.connections}
    return by_topic, times, conns, hashes


def read_mcap_ros2(path, cut):
    """(messages by topic, log times by topic, channels, schemas, header, metadata, footer)."""
    decoders = DecoderFactory()
    by_topic, times, channels, schemas, metadata = {}, {}, {}, {}, {}
    header, footer = None, False
    with open(path, "rb") as f:
        if not cut:
            reader = make_reader(f, decoder_factories=[decoders])
            header = reader.get_header()
            summary = reader.get_summary()
            channels = dict(summary.channels)
            schemas = dict(summary.schemas)
            for m in reader.iter_metadata():
                metadata[m.name] = m.metadata
            for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
                by_topic.setdefault(channel.topic, []).append(decoded)
                times.setdefault(channel.topic, []).append(message.log_time)
            footer = True
        else:
            decode = {}
            try:
                for rec in StreamReader(f, skip_magic=False).records:
                    if isinstance(rec, Header):
                        header = rec
                    elif isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
                    elif isinstance(rec, Metadata):
                        metadata[rec.name] = rec.metadata
                    elif isinstance(rec, Footer):
                        footer = True
                    elif isinstance(rec, Message):
                        c = channels[rec.channel_id]
                        if c.id not in decode:
                            decode[c.id] = decoders.decoder_for(c.message_encoding, schemas[c.schema_id])
                        by_topic.setdefault(c.topic, []).append(decode[c.id](rec.data))
                        times.setdefault(c.topic, []).append(rec.log_time)
            except Exception:  # the cut: a chunk or record stops short
                pass
    return by_topic, times, channels, schemas, header, metadata, footer


def check_file(header, channels, schemas, metadata):
    if header is None or header.profile != "ros2":
        fail(f"the MCAP header's profile is {header and header.profile!r}, not ros2")
    for c in channels.values():
        s = schemas[c.schema_id]
        if c.message_encoding != "cdr" or s.encoding != "ros2msg":
            fail(f"{c.topic}: {c.message_encoding} messages of a {s.encoding} schema, not cdr and ros2msg")
        qos = YAML(typ="safe").load(c.metadata.get("offered_qos_profiles", ""))
        if not (isinstance(qos, list) and qos and all(isinstance(q["reliability"], int) for q in qos)):
            fail(f"{c.topic}: offered_qos_profiles {c.metadata.get('offered_qos_profiles')!r} is not a list of integer policies")
    if "recording" not in metadata:
        fail("no `recording` metadata with the clocks' anchor")


def check_metadata(bag, counts, times, conns, hashes, channels, metadata):
    """metadata.yaml against the file, in the version both Humble and Jazzy read."""
    info = YAML(typ="safe").load((Path(bag) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    name = Path(bag).name
    want_keys = ["version", "storage_identifier", "duration", "starting_time", "message_count",
                 "topics_with_message_count", "compression_format", "compression_mode", "relative_file_paths",
                 "files", "custom_data", "ros_distro"]
    if list(info) != want_keys:
        fail(f"metadata.yaml keys {list(info)}, rosbag2's version 8 writes {want_keys}")
    if info["version"] != 8 or info["storage_identifier"] != "mcap":
        fail(f"metadata.yaml: version {info['version']} of {info['storage_identifier']}, not 8 of mcap")
    if info["relative_file_paths"] != [f"{name}_0.mcap"] or info["compression_mode"] != "":
        fail(f"metadata.yaml: files {info['relative_file_paths']} (compression {info['compression_mode']!r})")
    all_times = [t for ts in times.values() for t in ts]
    first, last = min(all_times), max(all_times)
    total = sum(counts.values())
    f = info["files"][0]
    for what, got, want in [("message_count", info["message_count"], total),
                            ("starting_time", info["starting_time"]["nanoseconds_since_epoch"], first),
                            ("duration", info["duration"]["nanoseconds"], last - first),
                            ("files[0].message_count", f["message_count"], total),
                            ("files[0].starting_time", f["starting_time"]["nanoseconds_since_epoch"], first),
                            ("files[0].duration", f["duration"]["nanoseconds"], last - first)]:
        if got != want:
            fail(f"metadata.yaml: {what} is {got}, the file's {want}")
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    for t in info["topics_with_message_count"]:
        m = t["topic_metadata"]
        if t["message_count"] != counts.get(m["name"], 0):
            fail(f"metadata.yaml: {m['name']} counts {t['message_count']}, the file holds {counts.get(m['name'], 0)}")
        if m["serialization_format"] != "cdr" or m["type"] != conns[m["name"]].msgtype:
            fail(f"metadata.yaml: {m['name']} is {m['type']} in {m['serialization_format']}")
        qos = m["offered_qos_profiles"]
        # Humble reads the QoS as a string of integers (version 9's list of names it refuses).
        if not isinstance(qos, str) or YAML(typ="safe").load(qos)[0]["history"] not in (1, 2):
            fail(f"metadata.yaml: {m['name']}: offered_qos_profiles {qos!r} is not Humble's integer string")
        channel = next(c for c in channels.values() if c.topic == m["name"])
        if qos != channel.metadata["offered_qos_profiles"]:
            fail(f"{m['name']}: the QoS of metadata.yaml and of the MCAP channel differ")
        h = m["type_description_hash"]
        if h != hashes[m["type"]] or h != channel.metadata.get("topic_type_hash"):
            fail(f"{m['name']}: type hash {h}, rosbags computes {hashes[m['type']]}")
        if m["type"] in STANDARD and h != jazzy.hash_rihs01(m["type"]):
            fail(f"{m['name']}: type hash {h}, ROS 2 Jazzy's {m['type']} is {jazzy.hash_rihs01(m['type'])}")
    if not isinstance(info["custom_data"], dict) or "flexjoint.prefix" not in info["custom_data"]:
        fail(f"metadata.yaml: custom_data {info['custom_data']!r} lacks the loop's prefix")
    inner = YAML(typ="safe").load(metadata["rosbag2"]["serialized_metadata"])
    if inner != info:
        fail("the MCAP file's rosbag2 metadata differs from metadata.yaml")


def check_layout(path, types):
    """Every message path of the layout: its topic in the bag, its field in the topic's type."""
    names = fjr.layout_paths(path)
    for name, topic, field in names:
        if topic not in types:
            fail(f"{path}: names topic {topic}, not in the bag")
        obj = types[topic]
        for part in filter(None, field.replace("]", "").replace("[", ".").split(".")):
            if part.isdigit():
                if not isinstance(obj, list) or int(part) >= len(obj):
                    fail(f"{path}: {name}: no element {part} in {obj!r}")
                obj = obj[int(part)]
            elif not hasattr(obj, part):
                fail(f"{path}: {name}: {topic} has no field {part}")
            else:
                obj = getattr(obj, part)
                obj = obj.tolist() if hasattr(obj, "tolist") else obj
    return len(names)


def main():
    args = sys.argv[1:]
    cut = "--cut" in args
    layout = args[args.index("--layout") + 1] if "--layout" in args else None
    live = "--live" in args
    rec_path, bag = args[0], args[1]
    meta, rows = fjr.read(rec_path)
    storage = Path(bag) / f"{Path(bag).name}_0.mcap"
    if cut and (Path(bag) / "metadata.yaml").exists():
        fail(f"{bag}: a cut bag has no metadata.yaml, this one has")
    by_topic, times, channels, schemas, header, metadata, footer = read_mcap_ros2(storage, cut)
    check_file(header, channels, schemas, metadata)
    # A logger's bag has its own anchor; an export keeps the recording's.
    anchor = metadata["recording"]
    if not live and wall_clock(anchor)(0) != wall_clock(meta)(0):
        fail(f"the bag's clock anchor ({anchor['started_unix_ns']} at {anchor['started_monotonic_ns']}) is not the recording's")
    want = expected(rows, meta, anchor)
    if cut and footer:
        fail(f"{storage}: a footer: the file is not cut")
    readers = [("mcap-ros2-support", by_topic, times)]
    if not cut:
        rb, rb_times, conns, hashes = read_rosbags(bag)
        readers.append(("rosbags", rb, rb_times))
        counts = {t: len(v) for t, v in rb.items()}
        check_metadata(bag, counts, rb_times, conns, hashes, channels, metadata)
    lost = 0
    for reader, got, got_times in readers:
        if live:
            lost = check_live(reader, want, got, got_times)
            continue
        for topic in TOPICS:
            compare(reader, topic, want[topic], got.get(NS + topic, []), cut)
    for topic, ts in times.items():
        if any(b < a for a, b in zip(ts, ts[1:])):
            fail(f"{topic}: log times not monotonic")
    # log_time is the stage's wall-clock time: the sample's for the encoder.
    for msg, t in zip(by_topic.get(NS + "measured_joint_states", []), times.get(NS + "measured_joint_states", [])):
        s = msg.header.stamp
        if t != s.sec * 1_000_000_000 + s.nanosec:
            fail(f"measured_joint_states: log_time {t} is not its stamp {s}")
    named = check_layout(layout, {t: v[0] for t, v in by_topic.items() if v}) if layout else 0
    causes = sorted({m.cause for m in by_topic.get(NS + "cycle", []) if m.miss})
    lost_seqs = len({m.seq for m in by_topic.get(NS + "incidents", []) if m.kind == "lost"})
    print(json.dumps({"rows": len(rows), "footer": footer, "layout_names": named, "miss_causes": causes,
                      "lost": lost_seqs,
                      "messages": {t[len(NS):]: len(v) for t, v in by_topic.items()}}))


main()
