"""Servo tracking of every robot's arm joints at its control rate (prints a table; not a test).

From the home keyframe, every arm joint's target ramps at a fixed speed, one new target per control period, for
0.6 s; then the target holds for 0.3 s. Printed: the worst lag behind the target at the end of a control period,
the error after settling, and the largest actuator force.

    .venv/bin/python benchmarks/robot_tracking.py [robot ...] [--smoke]

``--smoke``: the slowest speed only, the test suite's check that the script still runs.
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from xr1cli.robots.description import load_robot, robot_names

SPEEDS = (0.5, 1.5, 3.0)  # [rad/s]


def track(name: str, speed: float) -> tuple[float, float, float]:
    """Returns (worst lag [rad], settled error [rad], max |actuator force| [N m])."""
    d = load_robot(name)
    model = mujoco.MjModel.from_xml_path(str(d.mjcf))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, d.home_keyframe))
    joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for a in d.arms for j in a.joints]
    acts = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, x) for a in d.arms for x in a.actuators]
    adr = model.jnt_qposadr[joints]
    lo, hi = model.jnt_range[joints].T
    direction = np.where(hi - data.qpos[adr] > data.qpos[adr] - lo, 1.0, -1.0)
    period = 1.0 / d.control_hz
    substeps = int(round(period / model.opt.timestep))
    start, lag, force = data.qpos[adr].copy(), 0.0, 0.0
    for k in range(1, int(round(0.6 * d.control_hz)) + 1):
        target = start + direction * speed * period * k
        data.ctrl[acts] = target
        for _ in range(substeps):
            mujoco.mj_step(model, data)
            force = max(force, float(np.max(np.abs(data.actuator_force[acts]))))
        lag = max(lag, float(np.max(np.abs(data.qpos[adr] - target))))
    for _ in range(int(round(0.3 / model.opt.timestep))):
        mujoco.mj_step(model, data)
    return lag, float(np.max(np.abs(data.qpos[adr] - target))), force


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", help="robot names (default: every robot)")
    parser.add_argument("--smoke", action="store_true", help="one speed: does it still run")
    args = parser.parse_args()
    print(f"{'robot':16} {'speed [rad/s]':>13} {'worst lag [rad]':>16} {'settled [rad]':>14} {'max force':>10}")
    for name in args.robots or robot_names():
        for speed in SPEEDS[:1] if args.smoke else SPEEDS:
            lag, settled, force = track(name, speed)
            print(f"{name:16} {speed:13.1f} {lag:16.4f} {settled:14.5f} {force:10.1f}")


if __name__ == "__main__":
    main()
