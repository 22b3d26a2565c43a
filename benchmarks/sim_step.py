"""Time per control step of the ``sim`` backend, per robot: physics alone, and physics + rendering one camera.

Reproduce: ``MUJOCO_GL=egl .venv/bin/python benchmarks/sim_step.py [--steps 200] [--size 96]``
Goal on the 2-core development machine: <= 10 ms per step with one 96x96 camera.
``--smoke``: 5 steps at 32x32, the test suite's check that the script still runs (numbers meaningless).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from xr1cli.robots.description import load_robot, robot_names  # noqa: E402
from xr1cli.sim.backend import SimRobot  # noqa: E402


def time_steps(robot: str, task: str, steps: int, size: int, render: bool) -> float:
    """Median [ms] of act() + observe() over ``steps`` control steps, a small sine motion around home."""
    description = load_robot(robot)
    camera = description.camera_names[:1]
    sim = SimRobot(description, task, camera_size=(size, size), cameras=camera, render=render)
    with sim:
        home = sim.reset(0).state(description)
        times = []
        for i in range(steps + 10):
            action = home + 0.05 * np.sin(i / 10.0) * (np.arange(home.size) % 2)
            t = time.perf_counter()
            sim.act(action)
            sim.observe()
            times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times[10:]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--size", type=int, default=96, help="camera image side [px]")
    parser.add_argument("--task", default="pick_place")
    parser.add_argument("--smoke", action="store_true", help="5 steps at 32x32: does it still run")
    args = parser.parse_args()
    if args.smoke:
        args.steps, args.size = min(args.steps, 5), min(args.size, 32)
    print(f"sim step, task {args.task}, median of {args.steps} steps, one {args.size}x{args.size} camera")
    print(f"{'robot':<16}{'substeps':>9}{'physics [ms]':>14}{'+ render [ms]':>15}")
    for name in robot_names():
        d = load_robot(name)
        substeps = SimRobot(d, args.task, render=False).substeps
        physics = time_steps(name, args.task, args.steps, args.size, render=False)
        rendered = time_steps(name, args.task, args.steps, args.size, render=True)
        print(f"{name:<16}{substeps:>9}{physics:>14.2f}{rendered:>15.2f}")
    print("reproduce: MUJOCO_GL=egl .venv/bin/python benchmarks/sim_step.py")


if __name__ == "__main__":
    main()
