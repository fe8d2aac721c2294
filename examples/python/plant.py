#!/usr/bin/env python3
"""The flexible-joint plant of docs/wire-contract.md / model.md, in Python.

It takes plant-proc's place in the loop: publishes the motor angle on
`<prefix>/sensor` at the start of every period, waits for the torque of the
same sequence number on `<prefix>/torque` until the budget, holds the last
torque on a miss, integrates the arm over the period (fixed-step RK4, the
same arithmetic as the Rust plant), and publishes `<prefix>/plant-state`
at the end of the same cycle, with the cause of a miss in its flags
(no_answer, bad_answer, plant_woke_late; unlike plant-proc it does not wait
a cycle to see a late answer, so it never reports the other causes).
It measures its own round trips (sensor published -> torque received).

    controller-proc --rate 200 --prefix demo &
    python3 examples/python/plant.py --rate 200 --prefix demo --duration 5

The controller must run at the same --rate (it checks, and refuses another).
"""

import argparse
import csv
import json
import math
import signal
import sys
import time

import flexjoint_wire as w

stop = False


def on_signal(_sig, _frame):
    global stop
    stop = True


def derivative(c, x, u):
    spring = x[0] - x[2]
    return (
        x[1],
        -c["ma"] * math.sin(x[0]) - c["ka"] * spring - c["ba"] * x[1],
        x[3],
        -c["bm"] * x[3] + c["km"] * spring + u / c["jm"],
    )


def axpy(s, h, d):
    return tuple(s[i] + d[i] * h for i in range(4))


def rk4(c, x, u, h):
    k1 = derivative(c, x, u)
    k2 = derivative(c, axpy(x, 0.5 * h, k1), u)
    k3 = derivative(c, axpy(x, 0.5 * h, k2), u)
    k4 = derivative(c, axpy(x, h, k3), u)
    return axpy(axpy(axpy(axpy(x, h / 6.0, k1), h / 3.0, k2), h / 3.0, k3), h / 6.0, k4)


def us(ns):
    """A duration in ns as µs, or "none" when nothing was measured."""
    return "none" if ns is None else f"{ns / 1e3:.1f} µs"


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--prefix", default="flexjoint")
    p.add_argument("--rate", type=float, default=200.0, help="Hz (the controller's --rate too)")
    p.add_argument("--duration", type=float, default=5.0, help="s")
    p.add_argument("--budget-us", type=float, default=None, help="torque deadline after t_k (default T/2)")
    p.add_argument("--warmup-cycles", type=int, default=20)
    p.add_argument("--wait-for-controller", type=float, default=10.0, help="s")
    p.add_argument("--csv", help="per-cycle record: seq,t,q1,q1_dot,q2,q2_dot,u,flags,miss_run,t_sample_ns,t_torque_ns")
    p.add_argument("--json", help="summary as JSON")
    # The arm (model.md defaults: Ma = 25, Ka = 200, Km = 4000, Bm = 2).
    p.add_argument("--mass", type=float, default=5.0)
    p.add_argument("--gravity", type=float, default=10.0)
    p.add_argument("--com-length", type=float, default=0.5)
    p.add_argument("--stiffness", type=float, default=200.0)
    p.add_argument("--link-inertia", type=float, default=1.0)
    p.add_argument("--motor-inertia", type=float, default=0.05)
    p.add_argument("--motor-friction", type=float, default=0.1)
    p.add_argument("--link-friction", type=float, default=0.0)
    p.add_argument("--u-max", type=float, default=50.0, help="N·m")
    p.add_argument("--substeps", type=int, default=4, help="RK4 steps per period")
    a = p.parse_args()
    for name in ("rate", "duration", "mass", "gravity", "com_length", "stiffness",
                 "link_inertia", "motor_inertia", "u_max"):
        v = getattr(a, name)
        if not (math.isfinite(v) and v > 0):
            p.error(f"--{name.replace('_', '-')} {v}: must be a positive number")
    if not (0 < a.rate <= 100_000):
        p.error(f"--rate {a.rate}: must be in (0, 100000] Hz")
    period_us = 1e6 / a.rate
    if a.budget_us is not None and not (0 < a.budget_us <= period_us):
        p.error(f"--budget-us {a.budget_us}: must be positive and at most the period ({period_us} µs)")
    if a.substeps < 1:
        p.error("--substeps must be at least 1")
    return a


def main():
    a = parse_args()
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    c = {
        "ma": a.mass * a.gravity * a.com_length / a.link_inertia,
        "ka": a.stiffness / a.link_inertia,
        "km": a.stiffness / a.motor_inertia,
        "bm": a.motor_friction / a.motor_inertia,
        "ba": a.link_friction / a.link_inertia,
        "jm": a.motor_inertia,
    }
    node = w.node("plant-py")
    sensor_svc = w.pubsub(node, a.prefix, "sensor", w.SensorSample, False)
    torque_svc = w.pubsub(node, a.prefix, "torque", w.TorqueSample, False)
    state_svc = w.pubsub(node, a.prefix, "plant-state", w.PlantState, True)
    sensor_pub = w.publisher(sensor_svc, f"{a.prefix}/sensor")
    state_pub = w.publisher(state_svc, f"{a.prefix}/plant-state")
    torque_sub = w.subscriber(torque_svc, 1)
    plant_claim = w.claim(node, a.prefix, "plant")  # noqa: F841 (held while running)
    controller_owner = w.owner_service(node, a.prefix, "controller")

    give_up = time.monotonic() + a.wait_for_controller
    # A controller holds its claim once its ports are open: an iceoryx2
    # link's relay ports on the data services are no controller.
    while not (controller_owner.dynamic_config.number_of_publishers >= 1
               and torque_svc.dynamic_config.number_of_publishers >= 1
               and sensor_svc.dynamic_config.number_of_subscribers >= 1):
        if stop:
            return 130
        if time.monotonic() > give_up:
            print(f"plant.py: error: no controller on prefix '{a.prefix}' after "
                  f"{a.wait_for_controller} s (start controller-proc --prefix {a.prefix} --rate {a.rate:g})",
                  file=sys.stderr)
            return 1
        time.sleep(0.001)

    period = 1.0 / a.rate
    period_ns = round(1e9 / a.rate)
    budget_ns = round(a.budget_us * 1e3) if a.budget_us is not None else period_ns // 2
    cycles = round(a.duration * a.rate)
    h = period / a.substeps
    x = (0.0, 0.0, 0.0, 0.0)
    u = 0.0
    miss_run = 0
    misses = stale = 0
    causes = {}
    rtts = []
    rows = []
    t0 = w.now_ns() + 2_000_000
    k = 0
    while k < cycles and not stop:
        warm = k < a.warmup_cycles
        t_k = t0 + k * period_ns
        # Sleep to 1 ms before the instant, then spin: Python's sleep is coarse.
        ahead = (t_k - w.now_ns()) / 1e9 - 0.001
        if ahead > 0:
            time.sleep(ahead)
        while w.now_ns() < t_k:
            pass
        t_sample = w.now_ns()
        sample = w.SensorSample(seq=k, t_sample_ns=t_sample, sim_time=k * period,
                                y=x[2], flags=w.WARMUP if warm else 0, reserved=0)
        sensor_pub.send_copy(sample)

        flags = w.WARMUP if warm else 0
        t_torque = 0
        got = None
        deadline = t_k + budget_ns
        while got is None and w.now_ns() < deadline:
            for t in w.latest(torque_sub, w.TorqueSample):
                if t.seq == k:
                    got = t
                else:
                    stale += 1
        if got is not None and math.isfinite(got.u):
            t_torque = w.now_ns()
            if abs(got.u) > a.u_max:
                flags |= w.SATURATED
                u = max(-a.u_max, min(a.u_max, got.u))
            else:
                u = got.u
            miss_run = 0
            if not warm:
                rtts.append(t_torque - t_sample)
        else:
            # The cause of this miss, as far as this plant can tell: it
            # publishes plant-state in the same cycle, so it never waits for
            # a late answer (docs/wire-contract.md, "Miss causes").
            if got is not None:
                flags |= w.REJECTED | w.cause_bits(w.BAD_ANSWER)
            elif t_sample >= deadline:
                flags |= w.cause_bits(w.PLANT_WOKE_LATE)
            else:
                flags |= w.cause_bits(w.NO_ANSWER)
            flags |= w.MISS
            miss_run += 1
            if not warm:
                misses += 1
                cause = w.miss_cause(flags)
                causes[cause] = causes.get(cause, 0) + 1
        state = w.PlantState(seq=k, t_sample_ns=t_sample, t_torque_ns=t_torque,
                             sim_time=k * period, u=u, flags=flags, miss_run=miss_run)
        state.x[:] = x
        rows.append((k, k * period, *x, u, flags, miss_run, t_sample, t_torque))
        for _ in range(a.substeps):
            x = rk4(c, x, u, h)
        state_pub.send_copy(state)
        k += 1

    sensor_pub.send_copy(w.SensorSample(seq=k, t_sample_ns=w.now_ns(), sim_time=k * period,
                                        y=x[2], flags=w.END, reserved=0))
    rtts.sort()
    measured = max(0, k - a.warmup_cycles)
    summary = {
        "rate_hz": a.rate,
        "cycles": k,
        "warmup_cycles": a.warmup_cycles,
        "measured_cycles": measured,
        "budget_ns": budget_ns,
        "deadline_misses": misses,
        "misses_by_cause": dict(sorted(causes.items())),
        "stale_torques": stale,
        "round_trip_ns": {
            "count": len(rtts),
            "p50": w.percentile(rtts, 0.5),
            "p99": w.percentile(rtts, 0.99),
            "max": rtts[-1] if rtts else None,
        },
        "stopped_by_signal": stop,
        "iceoryx2": w.ICEORYX2_VERSION,
    }
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            out = csv.writer(f)
            out.writerow(["seq", "t", "q1", "q1_dot", "q2", "q2_dot", "u", "flags",
                          "miss_run", "t_sample_ns", "t_torque_ns"])
            for r in rows:
                out.writerow([repr(v) if isinstance(v, float) else v for v in r])
    if a.json:
        with open(a.json, "w") as f:
            json.dump(summary, f, indent=2)
    rt = summary["round_trip_ns"]
    print(f"plant.py: {k} cycles at {a.rate:g} Hz, {misses} misses of a {budget_ns / 1e3:g} µs budget "
          f"in {measured} measured; round trip p50 {us(rt['p50'])}, p99 {us(rt['p99'])} "
          f"(Python, {len(rtts)} answered)")
    if causes:
        print("plant.py: misses by cause: " + ", ".join(f"{n} {c}" for c, n in sorted(causes.items())))
    return 130 if stop else 0


if __name__ == "__main__":
    sys.exit(main())
