"""Bench tools behind `xr1 hw` for Damiao motors: scan which answer, check them, set zero. Nothing is ever
enabled here."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass

from xr1cli.errors import HardwareError, UsageError, unknown_choice
from xr1cli.hardware.bus.transport import Transport
from xr1cli.hardware.config import BusConfig, HardwareDescription, MotorConfig
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.damiao.motorbus import MotorBus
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
