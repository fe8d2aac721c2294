"""The plant's side of docs/wire-contract.md, for any physics.

`run(args, physics, name)` is the cycle a plant peer runs, whatever
integrates its arm: the ownership claim, the start barrier (a controller's
claim and ports), the absolute schedule t_k = t_0 + k T, the sample at t_k,
the wait for the torque of the same seq until the budget, the last torque
held on a miss (the cause in plant-state's flags: no_answer, bad_answer,
plant_woke_late; plant-state goes out at the end of the same cycle, so a
late answer is never waited for), ±u_max, the period integrated, the END
sample. In `--lockstep` there is no schedule and no budget: each sample
goes out once the previous answer was applied, and the plant waits for
every answer (up to `--lockstep-timeout`), as `plant-proc --lockstep`
does: the loop is then the offline simulation whatever the machine does.

`physics` has `state()` -> (q1, q1', q2, q2') and `advance(u)`, which
integrates one period with the torque u held. examples/python/plant.py
(RK4 of eq. 52) and examples/mujoco/plant.py (MuJoCo) are the two.
"""

import csv
import json
import math
import signal
import sys
import time

import flexjoint_wire as w

_stop = False


def _on_signal(_sig, _frame):
    global _stop
    _stop = True


def add_loop_args(p):
    """The options of the cycle, common to every plant."""
    p.add_argument("--prefix", default="flexjoint")
    p.add_argument("--rate", type=float, default=200.0, help="Hz (the controller's --rate too)")
    p.add_argument("--duration", type=float, default=5.0, help="s")
    p.add_argument("--budget-us", type=float, default=None, help="torque deadline after t_k (default T/2)")
    p.add_argument("--warmup-cycles", type=int, default=20)
    p.add_argument("--wait-for-controller", type=float, default=10.0, help="s")
    p.add_argument("--lockstep", action="store_true",
                   help="wait for every answer (no schedule, no misses): the loop is the offline simulation")
    p.add_argument("--lockstep-timeout", type=float, default=1.0,
                   help="s without an answer after which a lockstep plant counts the controller gone")
    p.add_argument("--u-max", type=float, default=50.0, help="N·m")
    p.add_argument("--csv", help="per-cycle record: seq,t,q1,q1_dot,q2,q2_dot,u,flags,miss_run,t_sample_ns,t_torque_ns")
    p.add_argument("--json", help="summary as JSON")


def check_loop_args(p, a):
    """Refuses, by name, what the cycle cannot run with (exit 2)."""
    for name in ("rate", "duration", "u_max", "lockstep_timeout"):
        v = getattr(a, name)
        if not (math.isfinite(v) and v > 0):
            p.error(f"--{name.replace('_', '-')} {v}: must be a positive number")
    if not (0 < a.rate <= 100_000):
        p.error(f"--rate {a.rate}: must be in (0, 100000] Hz")
    period_us = 1e6 / a.rate
    if a.budget_us is not None and not (0 < a.budget_us <= period_us):
        p.error(f"--budget-us {a.budget_us}: must be positive and at most the period ({period_us} µs)")


def us(ns):
    """A duration in ns as µs, or "none" when nothing was measured."""
    return "none" if ns is None else f"{ns / 1e3:.1f} µs"


class Ports:
    """The plant's services, its claim, and the controller's presence."""

    def __init__(self, name, prefix):
        node = w.node(name)
        self.sensor_svc = w.pubsub(node, prefix, "sensor", w.SensorSample, False)
        self.torque_svc = w.pubsub(node, prefix, "torque", w.TorqueSample, False)
        state_svc = w.pubsub(node, prefix, "plant-state", w.PlantState, True)
        self.sensor = w.publisher(self.sensor_svc, f"{prefix}/sensor")
        self.state = w.publisher(state_svc, f"{prefix}/plant-state")
        self.torque = w.subscriber(self.torque_svc, 1)
        self.claim = w.claim(node, prefix, "plant")  # held while running
        self.controller_owner = w.owner_service(node, prefix, "controller")
        self.node = node

    def controller_ready(self):
        # A controller holds its claim once its ports are open: an iceoryx2
        # link's relay ports on the data services are no controller.
        return (self.controller_owner.dynamic_config.number_of_publishers >= 1
                and self.torque_svc.dynamic_config.number_of_publishers >= 1
                and self.sensor_svc.dynamic_config.number_of_subscribers >= 1)


def _wait_for_controller(a, ports, name):
    give_up = time.monotonic() + a.wait_for_controller
    while not ports.controller_ready():
        if _stop:
            return 130
        if time.monotonic() > give_up:
            print(f"{name}: error: no controller on prefix '{a.prefix}' after "
                  f"{a.wait_for_controller} s (start controller-proc --prefix {a.prefix} --rate {a.rate:g})",
                  file=sys.stderr)
            return 1
        time.sleep(0.001)
    return None


def _sleep_until(t_ns):
    # Sleep to 1 ms before the instant, then spin: Python's sleep is coarse.
    ahead = (t_ns - w.now_ns()) / 1e9 - 0.001
    if ahead > 0:
        time.sleep(ahead)
    while w.now_ns() < t_ns:
        pass


def run(a, physics, name, node_name):
    """The plant's cycle until --duration, Ctrl-C or (in lockstep) a
    silent controller; the process's exit code. `name` starts its
    messages, `node_name` names its iceoryx2 node."""
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    ports = Ports(node_name, a.prefix)
    code = _wait_for_controller(a, ports, name)
    if code is not None:
        return code

    period = 1.0 / a.rate
    period_ns = round(1e9 / a.rate)
    budget_ns = round(a.budget_us * 1e3) if a.budget_us is not None else period_ns // 2
    timeout_ns = round(a.lockstep_timeout * 1e9)
    cycles = round(a.duration * a.rate)
    u = 0.0
    miss_run = 0
    misses = stale = 0
    causes = {}
    rtts = []
    advances = []
    rows = []
    gone = False
    t0 = w.now_ns() + 2_000_000
    k = 0
    while k < cycles and not _stop:
        warm = k < a.warmup_cycles
        if a.lockstep:
            t_k = w.now_ns()
        else:
            t_k = t0 + k * period_ns
            _sleep_until(t_k)
        x = physics.state()
        t_sample = w.now_ns()
        ports.sensor.send_copy(w.SensorSample(seq=k, t_sample_ns=t_sample, sim_time=k * period,
                                              y=x[2], flags=w.WARMUP if warm else 0, reserved=0))

        flags = w.WARMUP if warm else 0
        t_torque = 0
        got = None
        deadline = t_sample + timeout_ns if a.lockstep else t_k + budget_ns
        while got is None and w.now_ns() < deadline and not _stop:
            for t in w.latest(ports.torque, w.TorqueSample):
                if t.seq == k:
                    got = t
                else:
                    stale += 1
        if got is None and a.lockstep:
            gone = not _stop
            break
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
        t_advance = w.now_ns()
        physics.advance(u)
        advances.append(w.now_ns() - t_advance)
        ports.state.send_copy(state)
        k += 1

    ports.sensor.send_copy(w.SensorSample(seq=k, t_sample_ns=w.now_ns(), sim_time=k * period,
                                          y=physics.state()[2], flags=w.END, reserved=0))
    rtts.sort()
    advances.sort()
    measured = max(0, k - a.warmup_cycles)
    summary = {
        "rate_hz": a.rate,
        "lockstep": a.lockstep,
        "cycles": k,
        "warmup_cycles": a.warmup_cycles,
        "measured_cycles": measured,
        "budget_ns": None if a.lockstep else budget_ns,
        # Of the measured cycles: answered + deadline_misses = measured_cycles.
        "answered": sum(1 for r in rows[a.warmup_cycles:] if r[10] != 0),
        "deadline_misses": misses,
        "misses_by_cause": dict(sorted(causes.items())),
        "stale_torques": stale,
        "round_trip_ns": {
            "count": len(rtts),
            "p50": w.percentile(rtts, 0.5),
            "p99": w.percentile(rtts, 0.99),
            "max": rtts[-1] if rtts else None,
        },
        # The physics' own time a period (it runs after the answer, before
        # the next sample: it must fit in the period less the budget).
        "advance_ns": {
            "p50": w.percentile(advances, 0.5),
            "p99": w.percentile(advances, 0.99),
            "max": advances[-1] if advances else None,
        },
        "controller_gone": gone,
        "stopped_by_signal": _stop,
        "iceoryx2": w.ICEORYX2_VERSION,
    }
    summary.update(getattr(physics, "summary", dict)())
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
    budget = "in lockstep" if a.lockstep else f"of a {budget_ns / 1e3:g} µs budget"
    adv = summary["advance_ns"]
    print(f"{name}: {k} cycles at {a.rate:g} Hz, {misses} misses {budget} "
          f"in {measured} measured; round trip p50 {us(rt['p50'])}, p99 {us(rt['p99'])} "
          f"(Python, {len(rtts)} answered); physics a period p50 {us(adv['p50'])}, p99 {us(adv['p99'])}")
    if causes:
        print(f"{name}: misses by cause: " + ", ".join(f"{n} {c}" for c, n in sorted(causes.items())))
    if gone:
        print(f"{name}: error: the controller is gone: no answer to seq {k} within "
              f"the lockstep timeout ({a.lockstep_timeout} s)", file=sys.stderr)
        return 1
    return 130 if _stop else 0
