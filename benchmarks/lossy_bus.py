"""A lossy bus is not a broken motor: a deploy on an emulated robot whose every motor loses replies at random, and
the time a muted motor takes to put the robot in its safe state (figures in docs/hardware.md).

1. ``--seconds`` (60) of the deploy loop (``run_episode``, realtime at the robot's control rate, a slow sinusoid as
   the policy) on the emulated ``--robot`` with ``--loss`` (5 %) of every motor's replies dropped at random, at the
   default host timeouts (feedback 50 ms, 100 Hz servo). Reports whether it tripped, and the bus counters.
2. ``--mutes`` (10) times: the robot running, one motor (in turn) stops answering; the servo cycles and the wall
   time from the mute to the robot's ``disabled`` state.
3. The simulated bus (tests/hardware/simbus.py, the same matching and silence rule on a simulated clock):
   ``--sim-minutes`` (30) of 7 motors at the same loss, and the first trip at 10 % and 20 %.

Run: ``.venv/bin/python benchmarks/lossy_bus.py [--seconds 60] [--loss 0.05] [--robot ur5e]``
Goal: no trip at 5 % loss; a muted motor disabled within 100 ms (10 servo cycles).
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests.hardware.simbus

from xr1cli.deploy.loop import run_episode  # noqa: E402
from xr1cli.errors import SafetyError  # noqa: E402
from xr1cli.hardware.config import load_hardware  # noqa: E402
from xr1cli.hardware.robot.backend import CanRobot, SafeState  # noqa: E402
from xr1cli.robots.description import load_robot  # noqa: E402
from xr1cli.robots.safety import ActionFilter  # noqa: E402


def _robot(name: str) -> CanRobot:
    d = load_robot(name)
    hw = load_hardware(d)
    # the motors' own watchdogs widened to 1 s: a stall of this benchmark process is not what is measured
    hw = replace(hw, motors=tuple(replace(m, can_timeout=20_000) for m in hw.motors))
    return CanRobot(d, hw, emulate=True, cameras=())


def lossy_deploy(name: str, seconds: float, loss: float) -> dict:
    with _robot(name) as robot:
        robot.emulator.faults.drop.update({m.can_id: loss for m in robot.hardware.motors})
        home = robot.observe().state(robot.description)
        hz = robot.description.control_hz

        def policy(step: int, _obs: object) -> np.ndarray:
            return home + 0.1 * np.sin(2 * np.pi * 0.2 * step / hz)  # [rad] a slow sway around home

        first = robot.observe()
        t0 = time.monotonic()
        try:
            safety = ActionFilter.for_robot(robot)
            safety.reset(first.state(robot.description))
            outcome = run_episode(
                robot, policy, int(seconds * hz), first_observation=first, safety=safety, realtime=True
            )
            stopped = outcome.stopped_by
        except SafetyError as e:
            stopped = str(e)
        s = robot.bus.stats
        return {
            "robot": name,
            "motors": len(robot.hardware.motors),
            "seconds": round(time.monotonic() - t0, 1),
            "loss": loss,
            "tripped": robot.state is SafeState.DISABLED,
            "stopped_by": stopped,
            "servo_cycles": s.cycles,
            "lost_replies": sum(s.missed.values()),
            "assumed_lost": s.assumed_lost,
            "resyncs": s.resyncs,
            "stale": s.stale,
        }


def muted(name: str, trials: int) -> dict:
    cycles, wall = [], []
    for k in range(trials):
        with _robot(name) as robot:
            target = robot.observe().state(robot.description)
            end = time.monotonic() + 0.3
            while time.monotonic() < end:
                robot.act(target)
                time.sleep(robot.control_period / 2)
            motor = robot.hardware.motors[k % len(robot.hardware.motors)]
            first, t0 = robot.bus.stats.cycles, time.monotonic()
            robot.emulator.faults.silent.add(motor.can_id)
            while robot.state is not SafeState.DISABLED and time.monotonic() - t0 < 2.0:
                time.sleep(0.0005)
            wall.append((time.monotonic() - t0) * 1000)
            cycles.append(robot.tripped_cycle - first)
    return {
        "trials": trials,
        "cycles_max": max(cycles),
        "cycles_median": statistics.median(cycles),
        "ms_median": round(statistics.median(wall), 1),
        "ms_max": round(max(wall), 1),
    }


def simulated(minutes: float, loss: float) -> dict:
    from tests.hardware.simbus import SERVO_HZ, SimMotor, motors, run

    out = {}
    for p in (loss, 0.10, 0.20):
        sim = [SimMotor(m, lost=lambda k, r=random.Random(i), p=p: r.random() < p) for i, m in enumerate(motors(7))]
        _, trip = run(sim, int(minutes * 60 * SERVO_HZ))
        out[f"{p:.0%}"] = "no trip" if trip is None else f"first trip after {trip.time:.1f} s ({trip.why})"
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="ur5e")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--loss", type=float, default=0.05)
    ap.add_argument("--mutes", type=int, default=10)
    ap.add_argument("--sim-minutes", type=float, default=30.0)
    ap.add_argument("--smoke", action="store_true", help="2 s lossy deploy, 2 mutes, 0.2 simulated minutes")
    args = ap.parse_args()
    if args.smoke:
        args.seconds, args.mutes, args.sim_minutes = 2.0, 2, 0.2
    print("lossy deploy:", lossy_deploy(args.robot, args.seconds, args.loss), flush=True)
    print("muted motor:", muted(args.robot, args.mutes), flush=True)
    print(f"simulated bus, 7 motors, {args.sim_minutes:g} min:", simulated(args.sim_minutes, args.loss), flush=True)


if __name__ == "__main__":
    main()
