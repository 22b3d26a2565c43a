"""Bench tool behind `xr1 hw check` for a Piper arm: listen to its controller and report what it says.
Nothing is ever sent to the arm here."""

from __future__ import annotations

import time
from dataclasses import dataclass

from xr1cli.hardware.bus.transport import Transport
from xr1cli.hardware.config import BusConfig
from xr1cli.hardware.piper.arm_config import PiperArmConfig
from xr1cli.hardware.piper.driver import MAX_TEMPERATURE as PIPER_MAX_TEMPERATURE
from xr1cli.hardware.piper.feedback import DRIVER_FAULTS, GRIPPER_FAULTS, DriverFlag
from xr1cli.hardware.piper.feedback_state import PiperFeedback, describe_status
from xr1cli.robots.description import RobotDescription

BENCH_TIMEOUT = 1.0  # [s] how long to listen: the arm reports every 5 ms; a busy host must not fail


@dataclass(frozen=True)
class PiperReport:
    """What a Piper arm's controller says about itself, listened to (nothing is sent to it)."""

    arm: PiperArmConfig
    answered: bool
    ctrl_mode: str = "-"
    state: str = "-"
    positions: tuple[float, ...] = ()  # [rad] J1..J6
    stroke: float | None = None  # [m]
    voltage: float | None = None  # [V] lowest bus voltage of the joint drivers
    hottest: int | None = None  # [degC] hottest driver or motor
    enabled: tuple[int, ...] = ()  # joints whose driver reports enabled
    problems: tuple[str, ...] = ()


def piper_check(description: RobotDescription, arm: PiperArmConfig, bus: BusConfig) -> PiperReport:
    """Listen to one Piper arm for up to ``BENCH_TIMEOUT``: its status, joints, temperatures, voltage and faults."""
    joints = description.arm(arm.arm).joints
    fb = PiperFeedback(tuple(description.arm(arm.arm).velocity_limits))
    transport = Transport(bus)
    try:
        deadline = time.monotonic() + BENCH_TIMEOUT
        while not fb.complete() and (left := deadline - time.monotonic()) > 0:
            if (msg := transport.recv(min(left, 0.01))) is not None:
                fb.take(msg.arbitration_id, bytes(msg.data), time.monotonic())
    finally:
        transport.close()
    if fb.status is None or fb.undefined_status >= 2:  # named, not read as silence
        what = f"reports an undefined status ({fb.undefined_what})" if fb.undefined_status else "no status feedback"
        return PiperReport(arm, fb.status is not None or fb.undefined_status > 0, problems=(what,))
    problems = []
    if fb.status.is_fault:
        problems.append(describe_status(fb.status, tuple(joints), fb.low).reason)
    for j, (x, (lo, hi)) in enumerate(zip(fb.q, arm.limits.joints, strict=True)):
        if not lo - 0.01 <= x <= hi + 0.01:
            problems.append(f"J{j + 1} at {x:+.3f} rad outside [{lo:+.3f}, {hi:+.3f}]")
    for m, low in sorted(fb.low.items()):
        if faults := low.flags & DRIVER_FAULTS:
            problems.append(f"J{m} driver: {faults.name}")
    if bad := fb.gripper_flags & GRIPPER_FAULTS:
        problems.append(f"gripper: {bad.name}")
    hottest = max((max(m.driver_temperature, m.motor_temperature) for m in fb.low.values()), default=None)
    if hottest is not None and hottest >= PIPER_MAX_TEMPERATURE:
        problems.append(f"hot ({hottest} degC)")
    if len(fb.low) < 6:
        problems.append(f"motor feedback from {len(fb.low)} of 6 joints")
    return PiperReport(
        arm,
        True,
        fb.status.ctrl_mode.name,
        fb.status.state.name,
        tuple(float(x) for x in fb.q),
        fb.stroke if fb.t_gripper > 0 else None,
        min((m.voltage for m in fb.low.values()), default=None),
        hottest,
        tuple(m for m, low in sorted(fb.low.items()) if DriverFlag.ENABLED in low.flags),
        tuple(problems),
    )
