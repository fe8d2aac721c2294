#!/usr/bin/env python3
"""A MuJoCo model as the loop's plant (docs/mujoco.md).

It takes plant-proc's place on the wire exactly as examples/python/plant.py
does, with the same cycle (examples/python/flexjoint_plant.py: the claim,
the start barrier, the absolute schedule and budget or --lockstep, the miss
causes, END); the physics is MuJoCo's, from an MJCF file: the paper's arm
as `bench config --mjcf` writes it, or your own model, with the link's and
the motor's hinges and the motor's actuator named on the command line.

    bench config --mjcf > arm.xml
    controller-proc --rate 1000 --prefix demo &
    python3 examples/mujoco/plant.py --model arm.xml --rate 1000 --prefix demo

y is the motor hinge's angle; plant-state's x is (q1, q1', q2, q2') of the
link and motor hinges; the torque u (N·m, limited to ±u_max) is the motor
actuator's control divided by its gear. Each period is the model's own
timestep repeated (its integrator: RK4 in the arm bench config writes), so
the period must be a whole number of timesteps; --substeps N sets the
timestep to period / N instead.
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))

import flexjoint_plant  # noqa: E402

try:
    import mujoco  # noqa: E402
except ImportError as e:  # pragma: no cover: the message is the point
    sys.exit(f"plant.py: error: MuJoCo's Python bindings are not installed ({e}): "
             f"pip install -r {os.path.join(os.path.dirname(os.path.abspath(__file__)), 'requirements.txt')}")


class ModelError(Exception):
    """A model this plant cannot drive; the message names what is wrong."""


JOINT_TYPES = {
    int(mujoco.mjtJoint.mjJNT_FREE): "a free joint",
    int(mujoco.mjtJoint.mjJNT_BALL): "a ball joint",
    int(mujoco.mjtJoint.mjJNT_SLIDE): "a slide joint",
    int(mujoco.mjtJoint.mjJNT_HINGE): "a hinge",
}


def names(model, obj, count):
    return [mujoco.mj_id2name(model, obj, i) or f"#{i}" for i in range(count)]


def hinge(model, path, role, name):
    """The id of the hinge `name`, or a ModelError naming what is wrong."""
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if j < 0:
        have = ", ".join(names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)) or "none"
        raise ModelError(f"{path}: no joint '{name}' (--{role}-joint); its joints: {have}")
    kind = int(model.jnt_type[j])
    if kind != int(mujoco.mjtJoint.mjJNT_HINGE):
        raise ModelError(f"{path}: joint '{name}' (--{role}-joint) is {JOINT_TYPES.get(kind, kind)}, "
                         f"not a hinge: the arm's angles are hinge angles")
    return j


def motor_actuator(model, path, joint, joint_name, name):
    """The id of the actuator driving `joint`: `name`, or the only one."""
    on_joint = [a for a in range(model.nu)
                if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
                and model.actuator_trnid[a][0] == joint]
    if name is not None:
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        if a < 0:
            have = ", ".join(names(model, mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu)) or "none"
            raise ModelError(f"{path}: no actuator '{name}' (--actuator); its actuators: {have}")
        if a not in on_joint:
            raise ModelError(f"{path}: actuator '{name}' does not act on the motor joint '{joint_name}' alone")
        return a
    if not on_joint:
        raise ModelError(f"{path}: no actuator on the motor joint '{joint_name}': "
                         f"add <motor joint=\"{joint_name}\"/> to its <actuator>")
    if len(on_joint) > 1:
        which = ", ".join(names(model, mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu)[a] for a in on_joint)
        raise ModelError(f"{path}: {len(on_joint)} actuators on '{joint_name}' ({which}): name one with --actuator")
    return on_joint[0]


class MujocoArm:
    """The physics of one MJCF model: a period is `substeps` mj_step."""

    def __init__(self, a):
        try:
            self.model = mujoco.MjModel.from_xml_path(a.model)
        except (ValueError, OSError) as e:
            raise ModelError(f"{a.model}: MuJoCo cannot load it: {e}") from e
        m = self.model
        link = hinge(m, a.model, "link", a.link_joint)
        motor = hinge(m, a.model, "motor", a.motor_joint)
        if link == motor:
            raise ModelError(f"{a.model}: --link-joint and --motor-joint name the same joint '{a.link_joint}'")
        act = motor_actuator(m, a.model, motor, a.motor_joint, a.actuator)
        self.gear = m.actuator_gear[act][0]
        if self.gear == 0:
            raise ModelError(f"{a.model}: actuator '{mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, act)}' has gear 0")
        if m.actuator_ctrllimited[act]:
            lo, hi = m.actuator_ctrlrange[act]
            reach = min(-lo, hi) * abs(self.gear)
            if reach < a.u_max:
                raise ModelError(f"{a.model}: the motor actuator's ctrlrange [{lo:g}, {hi:g}] "
                                 f"(gear {self.gear:g}) limits the torque to {reach:g} N·m below "
                                 f"--u-max {a.u_max:g}: MuJoCo would clip it silently; pass --u-max {reach:g}")
        period = 1.0 / a.rate
        if a.substeps is not None:
            if a.substeps < 1:
                raise ModelError(f"--substeps {a.substeps}: must be at least 1")
            m.opt.timestep = period / a.substeps
        steps = period / m.opt.timestep
        self.substeps = round(steps)
        if self.substeps < 1 or abs(steps - self.substeps) > 1e-9 * steps:
            raise ModelError(f"{a.model}: its timestep {m.opt.timestep:g} s is not a whole fraction of the "
                             f"period 1/{a.rate:g} s ({steps:g} steps): pass --substeps N")
        self.data = mujoco.MjData(m)
        key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, a.keyframe)
        # The default keyframe may be absent (the model starts at qpos0); one named is not.
        if key < 0 and a.keyframe != "x0":
            raise ModelError(f"{a.model}: no keyframe '{a.keyframe}' (--keyframe)")
        if key >= 0:
            mujoco.mj_resetDataKeyframe(m, self.data, key)
        mujoco.mj_forward(m, self.data)
        self.act = act
        self.q = (m.jnt_qposadr[link], m.jnt_dofadr[link], m.jnt_qposadr[motor], m.jnt_dofadr[motor])
        self.integrator = {int(v): k for k, v in mujoco.mjtIntegrator.__members__.items()}.get(
            int(m.opt.integrator), str(m.opt.integrator))

    def state(self):
        d, (q1, v1, q2, v2) = self.data, self.q
        return (float(d.qpos[q1]), float(d.qvel[v1]), float(d.qpos[q2]), float(d.qvel[v2]))

    def advance(self, u):
        self.data.ctrl[self.act] = u / self.gear
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, self.data)

    def summary(self):
        return {
            "mujoco": mujoco.__version__,
            "timestep_s": self.model.opt.timestep,
            "substeps": self.substeps,
            "integrator": self.integrator,
        }


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    flexjoint_plant.add_loop_args(p)
    p.add_argument("--model", required=True, help="MJCF file (bench config --mjcf writes the paper's arm)")
    p.add_argument("--link-joint", default="link", help="the link's hinge (q1)")
    p.add_argument("--motor-joint", default="motor", help="the motor's hinge (q2, the measured angle y)")
    p.add_argument("--actuator", help="the actuator on the motor hinge (default: the only one)")
    p.add_argument("--keyframe", default="x0", help="the initial state's keyframe (x0 if the model has one)")
    p.add_argument("--substeps", type=int, help="timestep = period / N (default: the model's timestep)")
    a = p.parse_args()
    flexjoint_plant.check_loop_args(p, a)
    return a


def main():
    a = parse_args()
    try:
        arm = MujocoArm(a)
    except ModelError as e:
        print(f"plant.py: error: {e}", file=sys.stderr)
        return 2
    return flexjoint_plant.run(a, arm, "mujoco plant.py", "plant-mujoco")


if __name__ == "__main__":
    sys.exit(main())
