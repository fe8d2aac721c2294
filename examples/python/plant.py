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
The cycle is flexjoint_plant.py's, which examples/mujoco/plant.py shares;
this file is the physics.

    controller-proc --rate 200 --prefix demo &
    python3 examples/python/plant.py --rate 200 --prefix demo --duration 5

The controller must run at the same --rate (it checks, and refuses another).
"""

import argparse
import math
import sys

import flexjoint_plant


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


class Rk4Arm:
    """Eq. (52) by fixed-step RK4, `substeps` steps a period."""

    def __init__(self, a):
        self.c = {
            "ma": a.mass * a.gravity * a.com_length / a.link_inertia,
            "ka": a.stiffness / a.link_inertia,
            "km": a.stiffness / a.motor_inertia,
            "bm": a.motor_friction / a.motor_inertia,
            "ba": a.link_friction / a.link_inertia,
            "jm": a.motor_inertia,
        }
        self.x = (0.0, 0.0, 0.0, 0.0)
        self.h = 1.0 / a.rate / a.substeps
        self.substeps = a.substeps

    def state(self):
        return self.x

    def advance(self, u):
        for _ in range(self.substeps):
            self.x = rk4(self.c, self.x, u, self.h)


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    flexjoint_plant.add_loop_args(p)
    # The arm (model.md defaults: Ma = 25, Ka = 200, Km = 4000, Bm = 2).
    p.add_argument("--mass", type=float, default=5.0)
    p.add_argument("--gravity", type=float, default=10.0)
    p.add_argument("--com-length", type=float, default=0.5)
    p.add_argument("--stiffness", type=float, default=200.0)
    p.add_argument("--link-inertia", type=float, default=1.0)
    p.add_argument("--motor-inertia", type=float, default=0.05)
    p.add_argument("--motor-friction", type=float, default=0.1)
    p.add_argument("--link-friction", type=float, default=0.0)
    p.add_argument("--substeps", type=int, default=4, help="RK4 steps per period")
    a = p.parse_args()
    flexjoint_plant.check_loop_args(p, a)
    for name in ("mass", "gravity", "com_length", "stiffness", "link_inertia", "motor_inertia"):
        v = getattr(a, name)
        if not (math.isfinite(v) and v > 0):
            p.error(f"--{name.replace('_', '-')} {v}: must be a positive number")
    if a.substeps < 1:
        p.error("--substeps must be at least 1")
    return a


def main():
    a = parse_args()
    return flexjoint_plant.run(a, Rk4Arm(a), "plant.py", "plant-py")


if __name__ == "__main__":
    sys.exit(main())
