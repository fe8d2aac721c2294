"""A reader of flexjoint recordings (.fjr) written from the documented
layout (common/recording/src/format.rs and row.rs), independent of the
Rust reader: the viewers' tests compare what an export holds with what
this reads."""

import json
import struct

MAGIC = b"\x89FJR\r\n\x1a\n"
END_MAGIC = b"FJR-END\n"
ROW_SIZE = 208
ROW = struct.Struct("<Q6IQ6I" + "d" * 18)

SAMPLE, STATE, ANSWERED, TORQUE, TELEMETRY, LOST, PLANT_WAKE, PLANT_SAW_ANSWER, PLANT_SAW_LATE = (
    1 << i for i in range(9)
)
MISS, SAFE, WARMUP = 1 << 2, 1 << 3, 1 << 1
CAUSES = {1: "plant_woke_late", 2: "sensor_late", 3: "compute_long", 4: "torque_late", 5: "no_answer", 6: "bad_answer"}


def read(path):
    """(meta, rows): the header's JSON and every row as a dict."""
    data = open(path, "rb").read()
    assert data[:8] == MAGIC, f"{path}: not a recording"
    version, row_size, meta_len, _ = struct.unpack_from("<4I", data, 8)
    assert (version, row_size) == (1, ROW_SIZE), (version, row_size)
    meta = json.loads(data[24 : 24 + meta_len])
    rows_at = (24 + meta_len + 7) // 8 * 8
    assert data[-40:-32] == END_MAGIC, f"{path}: no trailer"
    n, first, _answered, _lost = struct.unpack_from("<4Q", data, len(data) - 32)
    rows = []
    for i in range(n):
        v = ROW.unpack_from(data, rows_at + i * ROW_SIZE)
        f = v[14:]
        rows.append(
            {
                "seq": v[0],
                "parts": v[1],
                "sample_flags": v[2],
                "state_flags": v[3],
                "miss_run": v[4],
                "torque_flags": v[5],
                "coasted": v[6],
                "t_sample_ns": v[7],
                "wake_ns": v[8],
                "recv_ns": v[9],
                "compute_ns": v[10],
                "torque_ns": v[11],
                "answer_ns": v[12],
                "sim_time": f[0],
                "y": f[1],
                "x": list(f[2:6]),
                "u_applied": f[6],
                "u": f[7],
                "z_hat": list(f[8:12]),
                "theta": list(f[12:16]),
                "eta": f[16],
                "s": f[17],
            }
        )
        assert rows[-1]["seq"] == first + i
    return meta, rows


def has(row, bits):
    return row["parts"] & bits == bits


def cause(row):
    """A missed row's cause by name, else None."""
    if not (has(row, STATE) and row["state_flags"] & MISS):
        return None
    return CAUSES.get((row["state_flags"] >> 8) & 0xF, "unknown")


def same(a, b):
    """Two recorded values equal, a NaN or infinity in JSON's null."""
    import math

    if isinstance(b, float) and not math.isfinite(b):
        return a is None
    return a == b


def layout_paths(path):
    """Every message path a Foxglove layout (docs/foxglove/) plots, as
    (topic, field) pairs: the exports' tests check each against what the
    file holds."""
    layout = json.load(open(path))
    names = []
    for cfg in layout["configById"].values():
        names += [p["value"] for p in cfg.get("paths", [])]
        if "topicPath" in cfg:
            names.append(cfg["topicPath"])
    return [(name, *name.partition(".")[::2]) for name in names]
