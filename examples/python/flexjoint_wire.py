"""The loop's wire contract (docs/wire-contract.md) for Python peers.

ctypes structures laid out exactly as the Rust `#[repr(C)]` types, with the
same `type_name()`, and the services opened with the same QoS, on the
official iceoryx2 bindings (`pip install iceoryx2==0.10.0`, the version of
the Rust crate). Timestamps are CLOCK_MONOTONIC nanoseconds.
"""

import ctypes
import os
import time

import iceoryx2 as iox2

ICEORYX2_VERSION = "0.10.0"

# flags (docs/wire-contract.md, "Flags")
END, WARMUP, MISS, SAFE, REJECTED, SATURATED, STEAL = 1, 2, 4, 8, 16, 32, 64

# Plant-state flags bits 8..11: why a cycle missed (docs/wire-contract.md,
# "Miss causes"); 0 when it did not.
CAUSE_SHIFT = 8
CAUSE_MASK = 0xF << CAUSE_SHIFT
PLANT_WOKE_LATE, SENSOR_LATE, COMPUTE_LONG, TORQUE_LATE, NO_ANSWER, BAD_ANSWER = 1, 2, 3, 4, 5, 6
CAUSE_NAMES = {
    PLANT_WOKE_LATE: "plant_woke_late",
    SENSOR_LATE: "sensor_late",
    COMPUTE_LONG: "compute_long",
    TORQUE_LATE: "torque_late",
    NO_ANSWER: "no_answer",
    BAD_ANSWER: "bad_answer",
}


def cause_bits(code: int) -> int:
    """A cause code placed in plant-state's flags."""
    return (code << CAUSE_SHIFT) & CAUSE_MASK


def miss_cause(flags: int):
    """The cause's name a plant-state's flags carry, `None` when there is none
    (no miss, or a plant that cannot tell), `unknown(<code>)` for a code this
    module does not know (a newer plant)."""
    code = (flags & CAUSE_MASK) >> CAUSE_SHIFT
    if code == 0:
        return None
    return CAUSE_NAMES.get(code, f"unknown({code})")

# QoS every peer opens the services with (docs/wire-contract.md, "QoS").
# Publishers: the loop's own one, and room for the relays of as many
# iceoryx2 links as FLEXJOINT_LINK_SLOTS says (0 to 3; unset, none: no
# other process can publish there). One plant and one controller per
# prefix is the claim's job.
LINK_SLOTS_VAR = "FLEXJOINT_LINK_SLOTS"
MAX_LINK_SLOTS = 3


def link_slots() -> int:
    """The relay slots FLEXJOINT_LINK_SLOTS asks for, or exit naming it."""
    text = os.environ.get(LINK_SLOTS_VAR)
    if text is None:
        return 0
    try:
        n = int(text.strip())
    except ValueError:
        n = -1
    if not 0 <= n <= MAX_LINK_SLOTS:
        raise SystemExit(
            f"error: {LINK_SLOTS_VAR}='{text}': must be a number of iceoryx2 "
            f"link relays from 0 to {MAX_LINK_SLOTS}"
        )
    return n


MAX_PUBLISHERS = 1 + link_slots()
MAX_SUBSCRIBERS = 8
MAX_NODES = 16
LOOP_MAX_BUFFER = 64
OBSERVER_BUFFER = 1024


class Owner(ctypes.Structure):
    """`<prefix>/owner/plant|controller`: its one publisher is the claim."""
    _fields_ = [("pid", ctypes.c_uint64)]

    @staticmethod
    def type_name() -> str:
        return "flexjoint::Owner"


class SensorSample(ctypes.Structure):
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t_sample_ns", ctypes.c_uint64),
        ("sim_time", ctypes.c_double),
        ("y", ctypes.c_double),
        ("flags", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "flexjoint::SensorSample"


class TorqueSample(ctypes.Structure):
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t_sample_ns", ctypes.c_uint64),
        ("t_recv_ns", ctypes.c_uint64),
        ("t_send_ns", ctypes.c_uint64),
        ("u", ctypes.c_double),
        ("flags", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "flexjoint::TorqueSample"


class PlantState(ctypes.Structure):
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t_sample_ns", ctypes.c_uint64),
        ("t_torque_ns", ctypes.c_uint64),
        ("sim_time", ctypes.c_double),
        ("x", ctypes.c_double * 4),
        ("u", ctypes.c_double),
        ("flags", ctypes.c_uint32),
        ("miss_run", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "flexjoint::PlantState"


class Telemetry(ctypes.Structure):
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t_recv_ns", ctypes.c_uint64),
        ("t_send_ns", ctypes.c_uint64),
        ("z_hat", ctypes.c_double * 4),
        ("theta", ctypes.c_double * 4),
        ("eta", ctypes.c_double),
        ("s", ctypes.c_double),
        ("yr", ctypes.c_double),
        ("u", ctypes.c_double),
        ("compute_ns", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        return "flexjoint::Telemetry"


# What the Rust side asserts too: a mismatch here would be refused by
# iceoryx2 at open time, better to say so first.
for _t, _size in ((SensorSample, 40), (TorqueSample, 48), (PlantState, 80), (Telemetry, 128)):
    assert ctypes.sizeof(_t) == _size and ctypes.alignment(_t) == 8, _t.__name__


def now_ns() -> int:
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def node(name: str):
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    return (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(name))
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )


def pubsub(node, prefix: str, leaf: str, payload, observation: bool):
    """Opens (or creates) `<prefix>/<leaf>` with the loop's QoS."""
    name = f"{prefix}/{leaf}"
    try:
        return (
            node.service_builder(iox2.ServiceName.new(name))
            .publish_subscribe(payload)
            .max_publishers(MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .history_size(0)
            .subscriber_max_buffer_size(OBSERVER_BUFFER if observation else LOOP_MAX_BUFFER)
            .subscriber_max_borrowed_samples(2)
            .enable_safe_overflow(True)
            .open_or_create()
        )
    except Exception as e:  # iceoryx2 raises its own error types
        raise SystemExit(
            f"error: service '{name}' ({payload.type_name()}): cannot open or create: {e!r}"
        )


def publisher(service, name: str):
    try:
        return service.publisher_builder().max_loaned_samples(2).create()
    except Exception as e:
        raise SystemExit(
            f"error: service '{name}': cannot create the publisher "
            f"(is another process already publishing it?): {e!r}"
        )


def owner_service(node, prefix: str, role: str):
    """`<prefix>/owner/<role>` (role: plant or controller)."""
    name = f"{prefix}/owner/{role}"
    try:
        return (
            node.service_builder(iox2.ServiceName.new(name))
            .publish_subscribe(Owner)
            .max_publishers(1)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .history_size(0)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            .enable_safe_overflow(True)
            .open_or_create()
        )
    except Exception as e:
        raise SystemExit(f"error: service '{name}': cannot open or create: {e!r}")


def claim(node, prefix: str, role: str):
    """Takes the role on the prefix (hold the result while running); call it
    once the process's ports are open. Exits naming the prefix if another
    process holds the role."""
    service = owner_service(node, prefix, role)
    try:
        return service, service.publisher_builder().create()
    except Exception as e:
        raise SystemExit(
            f"error: another {role} already runs on prefix '{prefix}': service "
            f"'{prefix}/owner/{role}' admits one publisher and it has one ({e!r})"
        )


def subscriber(service, buffer: int):
    return service.subscriber_builder().buffer_size(buffer).create()


def latest(sub, ctype):
    """Drains a subscriber; returns copies of every sample received, oldest first."""
    out = []
    while True:
        sample = sub.receive()
        if sample is None:
            return out
        out.append(ctype.from_buffer_copy(sample.payload().contents))
        sample.delete()


def percentile(sorted_values, q: float):
    """None when there is no value (JSON has no NaN)."""
    if not sorted_values:
        return None
    i = min(len(sorted_values) - 1, int(q * len(sorted_values)))
    return sorted_values[i]
