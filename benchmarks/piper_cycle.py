"""Servo-loop cycle time of the Piper driver: two Piper arms on two python-can ``virtual`` buses (the Cobot Magic).

Each cycle is what the servo thread does per arm: read everything the arm sent since the last cycle (its feedback
arrives unasked), send 0x151 + 0x155-0x157 + 0x159, then the driver's fault and silence checks. The emulated
controllers (``PiperArmEmulator``, no physics: their setpoints are the joints) share the interpreter with the
host, so this is pessimistic for the host side alone. Reported per cycle (both arms): median and p99 [ms], the
cycle rate it allows, and how many cycles found a complete set of feedback (joint angles, status, gripper) per arm.
On a shared, loaded machine the p99 is the operating system's: a process left unscheduled for 100+ ms.

Run: ``.venv/bin/python benchmarks/piper_cycle.py [--cycles 1000] [--feedback-period 0.005]``
(``--smoke``: 20 cycles, the test suite's check that the script still runs; its numbers mean nothing.)
Goal: well under the 10 ms period of the 100 Hz servo thread (5 frames per arm per cycle on a 1 Mbit/s bus:
~0.6 ms of wire time).
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

from xr1cli.hardware.config import load_hardware
from xr1cli.hardware.emulation.piper_controller import PiperArmEmulator
from xr1cli.hardware.robot.drivers import bus_keys, make_drivers
from xr1cli.robots.description import load_robot

_n = itertools.count()


def measure(cycles: int, feedback_period: float, period: float) -> dict[str, float]:
    description = load_robot("agilex_dual")
    hw = load_hardware(description)
    run = f"piper-bench-{next(_n)}"
    buses = {k: b.with_overrides(interface="virtual", channel=f"{run}-{k}") for k, b in bus_keys(hw).items()}
    q0 = (0.0, 0.5, -0.5, 0.0, 0.0, 0.0)
    arms = [PiperArmEmulator(q0=q0, feedback_period=feedback_period) for _ in hw.piper_arms]
    for emu, arm in zip(arms, hw.piper_arms, strict=True):
        emu.start_virtual(buses[arm.arm].channel)
    drivers = make_drivers(description, hw, buses)
    try:
        for d in drivers:
            d.open()
            d.bring_up()
        silent = max(1, round(hw.feedback_timeout * hw.servo_hz))
        q = [d.measured() for d in drivers]
        times, fed, faults = [], 0, 0
        for _ in range(cycles):
            start = time.perf_counter()
            for d, qi in zip(drivers, q, strict=True):
                d.command(qi, np.zeros_like(qi))
                faults += d.check(time.monotonic(), silent) is not None
                fed += d._silent == 0  # this cycle read a complete set: joint angles, status, gripper
            times.append(time.perf_counter() - start)
            time.sleep(max(period - times[-1], 0.0))
    finally:
        for d in drivers:
            d.disable(0.05)
            d.close()
        for emu in arms:
            emu.stop()
    t = np.array(times) * 1000
    return {
        "median_ms": float(np.median(t)),
        "p99_ms": float(np.percentile(t, 99)),
        "fed": fed / (cycles * len(drivers)),
        "faults": faults,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cycles", type=int, default=1000)
    p.add_argument("--feedback-period", type=float, default=0.005, help="[s] the emulated arms' (real arm: 5 ms)")
    p.add_argument("--period", type=float, default=0.01, help="[s] servo period (100 Hz)")
    p.add_argument("--smoke", action="store_true", help="20 cycles: only checks that the script runs")
    a = p.parse_args()
    cycles = 20 if a.smoke else a.cycles
    r = measure(cycles, a.feedback_period, a.period)
    print(
        f"2 Piper arms, 2 virtual buses, {cycles} cycles: median {r['median_ms']:.3f} ms "
        f"({1000 / r['median_ms']:.0f} Hz possible), p99 {r['p99_ms']:.3f} ms; "
        f"cycles that found a complete feedback set: {r['fed'] * 100:.0f} %; fault reports: {r['faults']}"
    )


if __name__ == "__main__":
    main()
