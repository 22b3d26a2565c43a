"""Bench tools behind `xr1 hw`: scan which Damiao motors answer, check them, set zero; read a Piper arm's status.
Nothing is ever enabled here."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from dataclasses import dataclass

from xr1cli.errors import HardwareError, UsageError, unknown_choice
from xr1cli.hardware import damiao as dm
from xr1cli.hardware.config import BusConfig, HardwareDescription, MotorConfig, PiperArmConfig
from xr1cli.hardware.motorbus import MotorBus
from xr1cli.hardware.transport import Transport
from xr1cli.robots.description import RobotDescription

MAX_TEMPERATURE = 80  # [degC] MOSFET or rotor temperature at which `check` fails
BENCH_TIMEOUT = 1.0  # [s] replies to the bench tools: an exchange ends when all answered; a busy host must not fail


@dataclass(frozen=True)
class MotorReport:
    motor: MotorConfig
    answered: bool
    state: str = "-"
    position: float | None = None  # joint side [rad] (gripper: normalized)
    t_mos: int | None = None
    t_rotor: int | None = None
    limits: dm.MotorLimits | None = None  # PMAX/VMAX/TMAX as read from the motor
    problems: tuple[str, ...] = ()


@contextlib.contextmanager
def open_motors(hardware: HardwareDescription, bus: BusConfig) -> Iterator[MotorBus]:
    transport = Transport(bus)
    try:
        yield MotorBus(transport, hardware.motors)
    finally:
        transport.close()


def scan(description: RobotDescription, hardware: HardwareDescription, bus: BusConfig) -> list[MotorReport]:
    """Refresh every configured motor and read its ranges; report who answered, and what it said."""
    with open_motors(hardware, bus) as motors:
        answered = motors.refresh_all(timeout=BENCH_TIMEOUT)
        reports = []
        for i, s in enumerate(motors.status):
            if i not in answered or s.feedback is None:
                reports.append(MotorReport(s.config, False, problems=("no answer",)))
                continue
            limits = None
            with contextlib.suppress(HardwareError):
                motors.read_limits_of(i)
                limits = s.limits
            reports.append(_report(description, s.config, s.feedback, limits))
        return reports


def _report(
    description: RobotDescription, m: MotorConfig, fb: dm.Feedback, limits: dm.MotorLimits | None
) -> MotorReport:
    problems = []
    position = m.from_motor(fb.q)
    lo, hi = _limits(description, m.joint)
    if not lo <= position <= hi:
        problems.append(f"position {position:.3f} outside [{lo:g}, {hi:g}]")
    if fb.state.is_fault:
        problems.append(f"fault {fb.state.name}")
    if max(fb.t_mos, fb.t_rotor) >= MAX_TEMPERATURE:
        problems.append(f"hot ({fb.t_mos} / {fb.t_rotor} degC)")
    if limits is None:
        problems.append("ranges unreadable")
    elif limits != m.expected_limits:
        problems.append(f"ranges {limits} differ from a {m.motor_type} (the backend uses the motor's)")
    return MotorReport(m, True, fb.state.name, position, fb.t_mos, fb.t_rotor, limits, tuple(problems))


def _limits(description: RobotDescription, joint: str) -> tuple[float, float]:
    for arm in description.arms:
        if joint in arm.joints:
            return arm.position_limits[arm.joints.index(joint)]
        if joint == f"{arm.name}_gripper":
            return (-0.05, 1.05)  # normalized, with room for the fingers' compliance
    raise KeyError(joint)


def set_zero(hardware: HardwareDescription, bus: BusConfig, joints: list[str]) -> dict[str, float]:
    """Disable the named motors and make their present position their zero. Returns the new readings [rad].

    Raises:
        UsageError: an unknown joint.
        HardwareError: a motor did not answer.
    """
    names = [m.joint for m in hardware.motors]
    for j in joints:
        if j not in names:
            raise unknown_choice(f"joint of robot '{hardware.robot}'", j, names)
    if not joints:
        raise UsageError("name the joints to zero (--joint NAME, repeatable) or pass --all")
    with open_motors(hardware, bus) as motors:
        index = [names.index(j) for j in joints]
        out = {}
        motors.special(index, dm.Special.DISABLE, timeout=BENCH_TIMEOUT)
        motors.special(index, dm.Special.SET_ZERO, timeout=BENCH_TIMEOUT)
        answered = motors.refresh_all(timeout=BENCH_TIMEOUT)
        for i in index:
            s = motors.status[i]
            if i not in answered or s.feedback is None:
                raise HardwareError(f"motor '{s.config.joint}' (0x{s.config.can_id:02X}) did not answer after set zero")
            out[s.config.joint] = s.feedback.q
        return out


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
    from xr1cli.hardware.piper_driver import MAX_TEMPERATURE as PIPER_MAX_TEMPERATURE
    from xr1cli.hardware.piper_driver import PiperFeedback, describe_status
    from xr1cli.hardware.piper_feedback import DRIVER_FAULTS, GRIPPER_FAULTS, DriverFlag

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
