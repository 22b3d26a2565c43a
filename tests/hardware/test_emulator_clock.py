"""An in-process emulator keeps its own clock and says when it fell behind it: a robot that trips on a silence
the emulator's own stall caused names that in its trip line; a silence of the hardware it plays does not.

The stalls are injected (``faults.stall``: the emulator's thread hangs), so the tests do not depend on how loaded
the machine is; the feedback timeout is widened to 0.2 s so that a loaded machine does not trip them earlier.
"""

from __future__ import annotations

import re
from dataclasses import replace

import pytest

from xr1cli.hardware.config import load_hardware
from xr1cli.hardware.emulation.clock import EmulatorClock
from xr1cli.hardware.emulation.damiao_emulator import Emulator
from xr1cli.hardware.emulation.robots import emulate_robot
from xr1cli.hardware.robot.backend import CanRobot, SafeState
from xr1cli.robots.description import load_robot

from .test_faults import wait_for

LAG = r" \(the emulator fell \d+ ms behind its clock\)$"
_n = iter(range(10**6))


def test_the_clock_keeps_stretches_behind_and_sees_one_in_progress() -> None:
    clock = EmulatorClock(tolerance=0.01)
    clock.due(10.0)
    clock.ran(10.005)  # within tolerance: on time
    assert clock.behind(since=0.0, now=11.0) == 0.0
    clock.due(11.0)
    clock.ran(11.040)  # 40 ms late
    assert clock.behind(since=10.5, now=12.0) == pytest.approx(0.040)
    assert clock.behind(since=11.5, now=12.0) == 0.0  # that stretch ended before the window
    clock.due(12.0)  # stalled now: not run again yet
    assert clock.behind(since=11.5, now=12.3) == pytest.approx(0.3)


@pytest.fixture(scope="module")
def magic():
    return load_robot("agilex_dual")


@pytest.fixture
def piper_robot(magic):
    hw = replace(load_hardware(magic), stream_timeout=2.0, feedback_timeout=0.2)
    n = next(_n)
    station = emulate_robot(magic, hw, {p.arm: f"clock-test-{n}-{p.arm}" for p in hw.piper_arms})
    try:
        with CanRobot(magic, hw, emulator=station) as robot:
            yield robot, station
    finally:
        station.stop()


def test_a_stalled_piper_emulator_is_named_in_the_trip_line(piper_robot) -> None:
    robot, station = piper_robot
    station.arms["left"].faults.stall = 1.0
    wait_for(lambda: robot.state is SafeState.DISABLED)
    reason = robot.last_trip.reason
    assert re.match(r"arm 'left': no fresh feedback \(joint angles, gripper, status\) for \d+ ms", reason), reason
    assert re.search(LAG, reason), reason
    assert re.search(LAG[:-1], robot.last_trip.line(robot.description.name))


def test_lost_piper_feedback_with_the_emulator_on_time_blames_no_emulator(piper_robot) -> None:
    robot, station = piper_robot
    station.arms["left"].faults.drop = 1.0
    wait_for(lambda: robot.state is SafeState.DISABLED)
    reason = robot.last_trip.reason
    assert reason.startswith("arm 'left': no fresh feedback"), reason
    assert "emulator" not in reason


@pytest.fixture
def damiao_robot(tiny, tolerant_hw):
    hw = replace(tolerant_hw, feedback_timeout=0.2)
    emulator = Emulator(tiny, hw)
    emulator.start_virtual()
    try:
        with CanRobot(tiny, hw, emulator=emulator) as robot:
            yield robot, emulator
    finally:
        emulator.stop()


def test_a_stalled_damiao_emulator_is_named_in_the_trip_line(damiao_robot) -> None:
    robot, emulator = damiao_robot
    emulator.faults.stall = 1.0
    wait_for(lambda: robot.state is SafeState.DISABLED)
    reason = robot.last_trip.reason
    assert re.match(r"no fresh feedback from motor '\w+' for \d+ ms", reason), reason
    assert re.search(LAG, reason), reason


def test_a_silent_damiao_motor_blames_no_emulator(damiao_robot) -> None:
    robot, emulator = damiao_robot
    emulator.faults.silent.add(2)
    wait_for(lambda: robot.state is SafeState.DISABLED)
    assert robot.last_trip.reason.startswith("no fresh feedback from motor 'elbow'")
    assert "emulator" not in robot.last_trip.reason
