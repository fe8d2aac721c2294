#!/usr/bin/env bash
# docs/mujoco/arm-tracking.png: the paper's arm in MuJoCo, 10 s at 1 kHz in
# lockstep with controller-proc, frames rendered offscreen (EGL). PY: a
# Python with examples/mujoco/requirements.txt (the tests' target/py-mujoco
# by default).
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${B:-target/release}
PY=${PY:-target/py-mujoco/bin/python}
out=$(mktemp -d)
"$B/bench" config --mjcf > "$out/arm.xml"
"$B/controller-proc" --rate 1000 --duration 10 --prefix mjstrip-$$ --out "$out/controller" 2>"$out/controller.log" &
"$PY" examples/mujoco/plant.py --model "$out/arm.xml" --rate 1000 --duration 10 --prefix mjstrip-$$ \
  --lockstep --csv "$out/mujoco.csv"
wait
"$B/bench" sim --duration 10 --csv "$out/sim.csv" -q
MUJOCO_GL=egl "$PY" docs/scripts/mujoco_frames.py --model "$out/arm.xml" --plant-csv "$out/mujoco.csv" \
  --sim-csv "$out/sim.csv" --out docs/mujoco/arm-tracking.png
