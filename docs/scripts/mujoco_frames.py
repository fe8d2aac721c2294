#!/usr/bin/env python3
"""A strip of frames of the MuJoCo arm tracking its reference, rendered
offscreen (MUJOCO_GL=egl) from a run of examples/mujoco/plant.py.

    mujoco_frames.py --model arm.xml --plant-csv mujoco.csv --sim-csv sim.csv \
        --out docs/mujoco/strip.png [--times 0,0.5,1,...]

The link (blue) and a pointer on the rotor (orange, the measured angle y =
q2) are the run's states put back into the model; the red pointer is the
reference yr at the same time, from `bench sim --csv` of the same
scenario (yr is a function of time only). Seen along the hinges' axis.
"""

import argparse
import csv
import os
import struct
import sys
import zlib

os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

# What the frames add to the arm, for the eye only (no mass, no contact).
ROTOR_POINTER = ('<geom type="box" pos="0 -0.12 -0.09" size="0.012 0.005 0.09" '
                 'rgba="1 0.55 0.1 1" contype="0" conaffinity="0"/>')
REFERENCE = ('<body name="reference"><joint name="reference" type="hinge" axis="0 1 0"/>'
             '<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>'
             '<geom type="box" pos="0 -0.14 -0.13" size="0.006 0.004 0.13" '
             'rgba="0.9 0.1 0.1 1" contype="0" conaffinity="0"/></body>')


def png(path, img):
    """An RGB uint8 image as a PNG, by zlib (no imaging package needed)."""
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[y].tobytes() for y in range(h))

    def chunk(kind, data):
        c = kind + data
        return struct.pack(">I", len(data)) + c + struct.pack(">I", zlib.crc32(c) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def column(path, names):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {n: np.array([float(r[n]) for r in rows]) for n in names}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", required=True)
    p.add_argument("--plant-csv", required=True, help="examples/mujoco/plant.py --csv")
    p.add_argument("--sim-csv", required=True, help="bench sim --csv of the same scenario (yr)")
    p.add_argument("--out", required=True)
    p.add_argument("--times", default="0,0.25,0.5,1,2,3,5,7.5,9.9")
    p.add_argument("--size", default="240x200", help="HxW of a frame")
    a = p.parse_args()
    xml = open(a.model).read()
    if '<body name="rotor">' not in xml:
        sys.exit(f"{a.model}: no body 'rotor' (a model of bench config --mjcf is expected)")
    xml = xml.replace('<body name="rotor">', '<body name="rotor">' + ROTOR_POINTER)
    xml = xml.replace("</worldbody>", REFERENCE + "</worldbody>")
    xml = xml.replace('qpos="0 0" qvel="0 0"', 'qpos="0 0 0" qvel="0 0 0"')
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    plant = column(a.plant_csv, ["t", "q1", "q2"])
    sim = column(a.sim_csv, ["t", "yr"])
    h, w = (int(v) for v in a.size.split("x"))
    renderer = mujoco.Renderer(model, h, w)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = (0.0, 0.0, -0.1)
    cam.distance, cam.azimuth, cam.elevation = 1.4, 90.0, 0.0
    adr = {n: model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)]
           for n in ("link", "motor", "reference")}
    frames = []
    for t in (float(v) for v in a.times.split(",")):
        k = int(np.argmin(abs(plant["t"] - t)))
        data.qpos[adr["link"]] = plant["q1"][k]
        data.qpos[adr["motor"]] = plant["q2"][k]
        data.qpos[adr["reference"]] = sim["yr"][int(np.argmin(abs(sim["t"] - t)))]
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, camera=cam)
        img = renderer.render().copy()
        img[:, -2:] = 255  # a white seam between frames
        frames.append(img)
        print(f"t = {plant['t'][k]:.3f} s: y = {plant['q2'][k]:+.3f} rad, "
              f"yr = {data.qpos[adr['reference']]:+.3f} rad, q1 = {plant['q1'][k]:+.3f} rad")
    png(a.out, np.concatenate(frames, axis=1))
    print(f"{a.out}: {len(frames)} frames of {h}x{w}")


if __name__ == "__main__":
    main()
