"""Bus cycle time: one MIT command + its feedback for every motor, the unit of the CAN backend's servo loop.

Two paths, 14 motors (the arm joints of franka_dual) each:

- ``virtual``: python-can's in-process virtual bus, emulator in the same process. The emulator's Python work
  shares the interpreter with the host, so this is pessimistic for the host side alone.
- ``slcan``: python-can's ``slcan`` interface over ``socket://`` to ``xr1 hw emulate`` in another process, the
  path a USB-CAN adapter takes (pyserial reads byte by byte: the host's cost grows with frame count).

Plus the host-side cost the servo cycle adds per cycle: the gravity feed-forward (``mj_forward`` on the robot's MJCF
at the measured state, then the torque check) for every motor of the robot.

Run: ``.venv/bin/python benchmarks/can_cycle.py [--cycles 500] [--robot franka_dual]``
(``--smoke``: 20 cycles, the test suite's check that the script still runs; its numbers mean nothing.)
Goal: >= 500 Hz on ``virtual`` (a 1 Mbit/s wire caps 14 motors at ~530-640 Hz anyway).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np

from xr1cli.hardware.bus.transport import Transport
from xr1cli.hardware.config import HardwareDescription, load_hardware
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.damiao.feedforward import FeedForward, limit_torques
from xr1cli.hardware.damiao.motorbus import MotorBus
from xr1cli.hardware.emulation.damiao_emulator import Emulator
from xr1cli.robots.description import load_robot


def measure(hw: HardwareDescription, cycles: int) -> dict[str, float]:
    transport = Transport(hw.bus)
    try:
        bus = MotorBus(transport, hw.motors)
        bus.read_limits()
        for _ in range(3):  # enable is idempotent: a busy machine may answer late (as bring-up retries it)
            bus.special_all(dm.Special.ENABLE, 0.2)
            if all(s.feedback is not None for s in bus.status):
                break
        else:
            raise SystemExit(f"{hw.bus.interface}: the motors did not answer enable")
        hold = [dm.MitCommand(s.feedback.q, 0.0, 5.0, 0.5, 0.0) for s in bus.status]  # type: ignore[union-attr]
        times, complete = [], 0
        for _ in range(cycles):
            start = time.perf_counter()
            answered = bus.command(hold)
            times.append(time.perf_counter() - start)
            complete += len(answered) == len(hold)
        bus.special_all(dm.Special.DISABLE, 0.05)
    finally:
        transport.close()
    t = np.array(times) * 1000
    return {"median_ms": float(np.median(t)), "p99_ms": float(np.percentile(t, 99)), "complete": complete / cycles}


def feedforward_cost(description, hw: HardwareDescription, cycles: int) -> None:  # noqa: ANN001
    ff = FeedForward(description, hw.motors, "gravity")
    limits, names = [m.expected_limits.tmax for m in hw.motors], [m.joint for m in hw.motors]
    rng = np.random.default_rng(0)
    qs = rng.uniform(-1.0, 1.0, (cycles, len(hw.motors)))
    times = []
    for q in qs:
        start = time.perf_counter()
        limit_torques(ff.motor_torques(q), limits, names)
        times.append(time.perf_counter() - start)
    t = np.array(times) * 1e6
    print(f"feed-forward ({len(hw.motors)} motors): median {np.median(t):.0f} us, p99 {np.percentile(t, 99):.0f} us")


def report(name: str, n: int, r: dict[str, float]) -> None:
    hz = 1000 / r["median_ms"]
    print(
        f"{name:8s} {n} motors: median {r['median_ms']:.3f} ms ({hz:.0f} Hz), p99 {r['p99_ms']:.3f} ms, "
        f"cycles with every reply {r['complete'] * 100:.1f}%"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robot", default="franka_dual")
    parser.add_argument("--cycles", type=int, default=500)
    parser.add_argument("--smoke", action="store_true", help="20 cycles: does it still run (numbers meaningless)")
    args = parser.parse_args()
    if args.smoke:
        args.cycles = min(args.cycles, 20)
    description = load_robot(args.robot)
    full = load_hardware(description)
    arm = replace(full, motors=tuple(m for m in full.motors if not m.is_gripper))  # 14 on franka_dual
    n = len(arm.motors)
    print(f"command: {' '.join([os.path.basename(sys.executable), *sys.argv])}")
    feedforward_cost(description, full, args.cycles)

    bus = replace(arm.bus, interface="virtual", channel="bench-virtual", reply_timeout=0.05)
    with Emulator(description, replace(arm, bus=bus)) as emulator:
        emulator.start_virtual()
        report("virtual", n, measure(replace(arm, bus=bus), args.cycles))

    cmd = [sys.executable, "-m", "xr1cli.cli.main", "hw", "emulate", "--robot", args.robot, "--seconds", "120"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env={**os.environ, "COLUMNS": "200"})
    try:
        url = None
        while url is None and (line := proc.stdout.readline()):  # type: ignore[union-attr]
            if "--channel" in line:
                url = line.split("--channel")[1].strip()
        if url is None:
            raise SystemExit("the emulator subprocess did not start")
        bus = replace(arm.bus, interface="slcan", channel=url, reply_timeout=0.05, send_timeout=0.05)
        report("slcan", n, measure(replace(arm, bus=bus), args.cycles))
    finally:
        proc.terminate()
        proc.wait(timeout=10)


if __name__ == "__main__":
    main()
