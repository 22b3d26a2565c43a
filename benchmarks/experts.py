"""Scripted-expert success rate per robot x task, and scripted episodes per minute.

    .venv/bin/python benchmarks/experts.py                 # 100 seeds per pairing, no rendering
    .venv/bin/python benchmarks/experts.py --seeds 10 --robots ur5e,franka_dual --tasks pick_place
    .venv/bin/python benchmarks/experts.py --seeds 5 --render 96   # with 96x96 camera images, as `xr1 record`
    .venv/bin/python benchmarks/experts.py --smoke                  # 1 seed, ur5e press_button, plain and at 32 px

Success uses each task's own predicate after the expert's plan (or the task's time limit). "episodes/min" is
wall-clock throughput of one process on this machine (simulation + IK, + rendering with --render).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from xr1cli.experts import ExpertPolicy, make_expert  # noqa: E402
from xr1cli.robots.description import load_robot, robot_names  # noqa: E402
from xr1cli.sim.backend import SimRobot  # noqa: E402
from xr1cli.sim.tasks import tasks_for  # noqa: E402
from xr1cli.teleop.recorder import run_expert  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=100, help="seeds 0..N-1 per pairing")
    parser.add_argument("--robots", default="", help="comma-separated; default all")
    parser.add_argument("--tasks", default="", help="comma-separated; default every task the robot supports")
    parser.add_argument("--render", type=int, default=0, help="render every camera at this size [px] (0: off)")
    parser.add_argument("--smoke", action="store_true", help="1 seed of one pairing, without and with rendering")
    args = parser.parse_args()
    print(f"command: {' '.join([sys.executable, *sys.argv])}")
    if args.smoke:  # the test suite's check that the script still runs: both paths, the shortest task
        for render in (0, 32):
            _table(1, ["ur5e"], ["press_button"], render)
        return
    robots = [r for r in args.robots.split(",") if r] or robot_names()
    _table(args.seeds, robots, [t for t in args.tasks.split(",") if t], args.render)


def _table(seeds: int, robots: list[str], wanted: list[str], render: int) -> None:
    """Print one row per robot x task (all the robot's tasks where ``wanted`` is empty), then the overall rate."""
    print(f"{'robot':<16} {'task':<14} {'success':>9} {'rate':>7} {'steps/ep':>9} {'ep/min':>8}  failed seeds")
    total_ok = total = 0
    for robot in robots:
        d = load_robot(robot)
        for task in tasks_for(d):
            if wanted and task not in wanted:
                continue
            size = (render, render) if render else (96, 96)
            sim = SimRobot(d, task=task, camera_size=size, render=bool(render))
            policy = ExpertPolicy(d, make_expert(task))
            failed, steps = [], 0
            start = time.perf_counter()
            with sim:
                for seed in range(seeds):
                    if render:
                        ok, n = _rendered(sim, policy, seed)
                    else:
                        ok, n = run_expert(sim, policy, seed)
                    steps += n
                    if not ok:
                        failed.append(seed)
            wall = time.perf_counter() - start
            ok = seeds - len(failed)
            total_ok, total = total_ok + ok, total + seeds
            shown = ",".join(map(str, failed[:12])) + ("…" if len(failed) > 12 else "")
            print(
                f"{robot:<16} {task:<14} {ok:>4}/{seeds:<4} {100 * ok / seeds:>6.1f}% "
                f"{steps / seeds:>9.0f} {60 * seeds / wall:>8.1f}  {shown}",
                flush=True,
            )
    print(f"overall: {total_ok}/{total} = {100 * total_ok / max(1, total):.1f}%")


def _rendered(sim: SimRobot, policy: ExpertPolicy, seed: int) -> tuple[bool, int]:
    """Like run_expert, but observing (and so rendering) every step, as recording does."""
    obs = sim.reset(seed)
    policy.reset(obs, sim.keypoints(), seed)
    steps = 0
    while not policy.done and steps < sim.max_steps:
        sim.act(policy.act())
        sim.observe()
        steps += 1
    return bool(sim.success()), steps


if __name__ == "__main__":
    main()
