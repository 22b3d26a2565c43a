"""The scripted expert's success when it takes over mid-task, per robot x task and prefix kind.

    .venv/bin/python benchmarks/expert_takeover.py                      # 20 seeds, ur5e + ur5e_dual, every task
    .venv/bin/python benchmarks/expert_takeover.py --seeds 50 --robots franka_dual --kinds drift
    .venv/bin/python benchmarks/expert_takeover.py --smoke              # 1 seed, ur5e press_button

Each trial resets to its seed, lets a stand-in for a drifting policy (``xr1cli.teleop.takeover.DriftingExpert``:
``drift``, the expert on keypoints displaced 2-3 cm with joint noise; ``random``, a random walk of the joints and
grippers) drive for k control steps, k uniform over the drifting plan's length (drift) or over [1, 6] s
(random), then lets the expert take over (recovery, then its plan from the keypoints read again). Trials the
prefix solved are left out of the rate (the recorder does not write them either). No rendering.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from xr1cli.experts import ExpertPolicy, make_expert  # noqa: E402
from xr1cli.robots.description import load_robot  # noqa: E402
from xr1cli.sim.backend import SimRobot  # noqa: E402
from xr1cli.sim.tasks import tasks_for  # noqa: E402
from xr1cli.teleop.takeover import DriftingExpert, drive, expert_from_here  # noqa: E402


def takeover_trials(robot: str, task: str, kind: str, seeds: range) -> tuple[int, int, list[int]]:
    """(expert successes, trials the prefix did not solve, failed seeds) of ``kind`` prefixes over ``seeds``."""
    d = load_robot(robot)
    ok = total = 0
    failed = []
    with SimRobot(d, task=task, render=False) as sim:
        stand_in = DriftingExpert(sim, ExpertPolicy(d, make_expert(task)), kind)
        expert = ExpertPolicy(d, make_expert(task))
        for seed in seeds:
            sim.reset(seed)
            plan = stand_in.reset(seed)
            rng = np.random.default_rng([seed, 1])
            hz = d.control_hz
            k = int(rng.integers(1, plan)) if kind == "drift" else int(rng.integers(round(1 * hz), round(6 * hz)))
            solved, _, _ = drive(sim, stand_in, k)
            if solved:
                continue
            total += 1
            success, _ = expert_from_here(sim, expert, seed, sim.max_steps)
            ok += success
            if not success:
                failed.append(seed)
    return ok, total, failed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 per robot x task x kind")
    parser.add_argument("--robots", default="ur5e,ur5e_dual", help="comma-separated")
    parser.add_argument("--tasks", default="", help="comma-separated; default every task the robot supports")
    parser.add_argument("--kinds", default="drift,random", help="prefix kinds: drift, random")
    parser.add_argument("--smoke", action="store_true", help="1 seed of ur5e press_button (drift)")
    args = parser.parse_args()
    print(f"command: {' '.join([sys.executable, *sys.argv])}")
    if args.smoke:
        args.seeds, args.robots, args.tasks, args.kinds = 1, "ur5e", "press_button", "drift"
    wanted = [t for t in args.tasks.split(",") if t]
    print(f"{'robot':<14} {'task':<13} {'kind':<7} {'success':>9} {'rate':>6} {'s':>6}  failed seeds")
    for robot in args.robots.split(","):
        tasks = [t for t in tasks_for(load_robot(robot)) if not wanted or t in wanted]
        for task in tasks:
            for kind in args.kinds.split(","):
                start = time.perf_counter()
                ok, total, failed = takeover_trials(robot, task, kind, range(args.seeds))
                rate = f"{100 * ok / total:.0f} %" if total else "-"
                print(
                    f"{robot:<14} {task:<13} {kind:<7} {ok:>4}/{total:<4} {rate:>6} "
                    f"{time.perf_counter() - start:>6.0f}  {failed}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
