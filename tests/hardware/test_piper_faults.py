"""Piper fault injection: the Cobot Magic (robots/agilex_dual: two Piper arms, two buses) behind emulated arm
controllers on a MuJoCo plant. Every fault ends in the safe state (emergency stop + every joint and the gripper
disabled) within 100 ms with one line naming the arm, the joint (where the arm says which) and the fault.

As in test_faults.py, "within 100 ms" is counted in the robot's own servo cycles (10 ms each); a stopped command
stream (the servo thread itself stalls) is timed on the wall clock: the host watchdog is the only thing running.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from xr1cli.errors import HardwareError, SafetyError
from xr1cli.hardware.config import load_hardware
from xr1cli.hardware.emulation.piper_station import PiperStation
from xr1cli.hardware.emulation.robots import emulate_robot
from xr1cli.hardware.piper import feedback as pf
from xr1cli.hardware.piper import protocol as pp
from xr1cli.hardware.robot.backend import CanRobot, SafeState
from xr1cli.robots.description import load_robot

from .conftest import physics_for
from .test_faults import wait_for as _wait_for

HANG = 3.0  # [s] wall clock: only a hang takes this long
SAFE_WITHIN = 0.1  # [s]
_n = iter(range(10**6))


@pytest.fixture(scope="module")
def magic():
    return load_robot("agilex_dual")


def _channels(hw) -> dict[str, str]:
    n = next(_n)
    return {p.arm: f"piper-test-{n}-{p.arm}" for p in hw.piper_arms}


@pytest.fixture
def station(magic):
    """The shipped hardware.toml, with the host watchdog and the feedback timeout widened to 1 s: a loaded 2-core
    machine leaves the servo thread (or the emulated arms) unscheduled for 100+ ms at times, which must not end a
    test about something else (the tests of those two use the shipped limits)."""
    hw = replace(load_hardware(magic), stream_timeout=1.0, feedback_timeout=1.0)
    emu = emulate_robot(magic, hw, _channels(hw))
    yield emu
    emu.stop()


@pytest.fixture
def robot(magic, station):
    with CanRobot(magic, station.hardware, emulator=station) as r:
        yield r


def wait_for(predicate: Callable[[], bool], timeout: float = HANG) -> float:
    """The Damiao suite's wait, with this suite's hang limit."""
    return _wait_for(predicate, timeout)


def _arm_safe(emu) -> bool:
    """The safe state as the arm controller sees it: stopped, every joint and the gripper disabled."""
    return emu.state is pf.ArmState.EMERGENCY_STOP and not any(emu.enabled)


def _drive(robot: CanRobot, station: PiperStation, seconds: float) -> None:
    q0 = robot.observe().state(robot.description)
    target = np.clip(q0 + 0.05, robot.action_space.low, robot.action_space.high)
    physics_for(station, seconds, lambda: robot.act(target), period=robot.control_period / 2)


def _expect_safe(robot: CanRobot, station: PiperStation, inject: Callable[[], None], reason: str) -> None:
    _drive(robot, station, 0.1)
    assert robot.state is SafeState.RUNNING, robot.reason
    first = robot.drivers[0].cycles
    inject()
    wait_for(lambda: robot.state is SafeState.DISABLED)
    assert reason in robot.reason, robot.reason
    cycles, bound = robot.tripped_cycle - first, round(SAFE_WITHIN * robot.hardware.servo_hz)
    assert cycles <= bound, f"{cycles} servo cycles (> {bound} = 100 ms)"
    wait_for(lambda: all(_arm_safe(e) for e in station.arms.values()))  # the frames reached both controllers
    with pytest.raises(SafetyError, match="is stopped"):
        robot.act(np.zeros(robot.action_space.dim))


@pytest.mark.parametrize(
    ("inject", "reason"),
    [
        (lambda f: setattr(f, "state", pf.ArmState.JOINT_STATUS_ERROR), "arm 'left' reports JOINT_STATUS_ERROR"),
        (lambda f: f.lost_joints.add(3), "arm 'left': joint 3 ('left_joint3') lost to the controller"),
        (lambda f: setattr(f, "collision_joint", 2), "arm 'left' reports COLLISION on joint 2 ('left_joint2')"),
        (lambda f: f.limit_joints.add(5), "arm 'left': joint 5 ('left_joint5') beyond its limit"),
        (lambda f: f.driver_flags.update({4: pf.DriverFlag.OVER_CURRENT}), "joint 4 ('left_joint4') driver reports"),
        (lambda f: f.unpowered.add(4), "arm 'left': joint 4 ('left_joint4') is disabled (power loss or reset?)"),
        (lambda f: f.unpowered.add(7), "arm 'left': gripper ('left_gripper') is disabled (power loss or reset?)"),
        (lambda f: setattr(f, "gripper_flags", pf.GripperFlag.OVER_CURRENT),
         "arm 'left': gripper ('left_gripper') reports OVER_CURRENT"),
        (lambda f: f.temperature.update({2: 85}), "arm 'left': joint 2 ('left_joint2') is hot (85 degC)"),
        (lambda f: setattr(f, "raw_state", 0x10), "arm 'left' reports an undefined status (unknown arm state 0x10)"),
    ],
    ids=["status-error", "communication-bit", "collision", "limit-bit", "driver-flag", "joint-enable-lost",
         "gripper-enable-lost", "gripper-flag", "hot-driver", "undefined-state"],
)  # fmt: skip
def test_arm_fault_reaches_the_safe_state_within_100_ms(robot, station, inject, reason: str) -> None:
    _expect_safe(robot, station, lambda: inject(station.arms["left"].faults), reason)
    assert robot.last_trip is not None
    line = robot.last_trip.line("agilex_dual")
    assert "\n" not in line and reason in line and "safe state: disabled" in line


def test_a_gripper_that_loses_enable_trips_within_the_feedback_timeout(magic, station, capfd) -> None:
    hw = replace(station.hardware, feedback_timeout=load_hardware(magic).feedback_timeout)  # the shipped 50 ms
    with CanRobot(magic, hw, emulator=station) as robot:
        _drive(robot, station, 0.1)
        assert robot.state is SafeState.RUNNING, robot.reason
        capfd.readouterr()
        first = robot.drivers[1].cycles
        station.arms["right"].faults.unpowered.add(7)
        wait_for(lambda: robot.state is SafeState.DISABLED)
        cycles, bound = robot.tripped_cycle - first, round(hw.feedback_timeout * hw.servo_hz)
        assert cycles <= bound, f"{cycles} servo cycles (> {bound} = the feedback timeout)"
        assert robot.last_trip.motor == "right_gripper"
        time.sleep(0.05)
    lines = [ln for ln in capfd.readouterr().err.splitlines() if ln.strip()]
    assert lines == [
        "robot 'agilex_dual' tripped: arm 'right': gripper ('right_gripper') is disabled (power loss or reset?) — "
        "motor 'right_gripper'; safe state: disabled (every motor disabled); re-arm with rearm() or reconnect"
    ]


@pytest.mark.parametrize(
    "inject",
    [lambda f: setattr(f, "drop", 1.0), lambda f: setattr(f, "delay", 0.5)],
    ids=["dropped", "late"],
)
def test_missing_feedback_reaches_the_safe_state_within_100_ms(magic, station, inject) -> None:
    hw = replace(station.hardware, feedback_timeout=load_hardware(magic).feedback_timeout)  # the shipped 50 ms
    with CanRobot(magic, hw, emulator=station) as robot:
        _expect_safe(robot, station, lambda: inject(station.arms["left"].faults), "arm 'left': no fresh feedback")


def test_garbage_feedback_is_ignored_and_counted(robot, station) -> None:
    station.arms["right"].faults.garbage = 1.0  # one malformed frame per feedback cycle
    _drive(robot, station, 0.5)
    assert robot.state is SafeState.RUNNING, robot.reason
    assert robot.drivers[1].fb.garbage > 10


def test_a_stopped_command_stream_is_caught_by_the_host_watchdog(magic, station, monkeypatch) -> None:
    hw = replace(station.hardware, stream_timeout=load_hardware(magic).stream_timeout)
    with CanRobot(magic, hw, emulator=station) as robot:
        _stalled_stream(robot, station, monkeypatch)


def _stalled_stream(robot: CanRobot, station: PiperStation, monkeypatch) -> None:
    _drive(robot, station, 0.1)
    assert robot.state is SafeState.RUNNING, robot.reason
    monkeypatch.setattr(robot.drivers[0], "command", lambda q, dq: time.sleep(1.0))  # the servo thread hangs
    wait_for(lambda: robot.state is SafeState.DISABLED)
    assert "command stream stopped" in robot.reason
    took = robot.last_trip.time - robot._last_cycle
    assert took <= SAFE_WITHIN, f"{took * 1000:.0f} ms from the last servo cycle to the trip"
    wait_for(lambda: all(_arm_safe(e) for e in station.arms.values()))


@pytest.mark.parametrize("how", ["normal", "exception", "ctrl-c"])
def test_every_exit_disables_both_arms(magic, station, how: str) -> None:
    error = {"normal": None, "exception": RuntimeError("boom"), "ctrl-c": KeyboardInterrupt()}[how]
    try:
        with CanRobot(magic, station.hardware, emulator=station) as robot:
            _drive(robot, station, 0.1)
            assert all(all(e.enabled) for e in station.arms.values())
            if error is not None:
                raise error
    except (RuntimeError, KeyboardInterrupt):
        pass
    assert robot.state is SafeState.DISABLED
    wait_for(lambda: all(_arm_safe(e) for e in station.arms.values()))


def test_bring_up_sets_mode_collision_levels_and_enables(robot, station) -> None:
    for emu, arm in zip(station.arms.values(), station.hardware.piper_arms, strict=True):
        assert emu.mode.ctrl_mode is pp.CtrlMode.CAN_COMMAND and emu.mode.move_mode is pp.MoveMode.JOINT
        assert emu.collision_levels == arm.collision_levels and all(emu.enabled)
    assert robot.state is SafeState.HOLD


def test_bring_up_refuses_a_faulted_arm_and_resumes_its_own_stop(magic, station) -> None:
    station.arms["right"].faults.collision_joint = 6
    with pytest.raises(HardwareError, match="arm 'right' on virtual:.* reports COLLISION on joint 6 .*; fix it"):
        CanRobot(magic, station.hardware, emulator=station).connect()
    assert not any(station.arms["left"].enabled)  # the arm brought up first was disabled again
    station.arms["right"].faults.collision_joint = None
    with station.arms["right"].lock:
        station.arms["right"].state = pf.ArmState.EMERGENCY_STOP  # what xr1's safe state leaves behind
    with CanRobot(magic, station.hardware, emulator=station) as robot:
        assert robot.state is SafeState.HOLD and all(station.arms["right"].enabled)


def test_bring_up_refuses_a_leader_arm(magic, station, monkeypatch) -> None:
    encode = pf.encode_status  # a teaching-input (leader) arm reports control mode 0x06 in its status
    monkeypatch.setattr(pf, "encode_status", lambda s: encode(replace(s, ctrl_mode=pp.CtrlMode.LINKAGE_TEACHING_INPUT)))
    with pytest.raises(HardwareError, match="is in LINKAGE_TEACHING_INPUT mode .*not commandable"):
        CanRobot(magic, station.hardware, emulator=station).connect()
    assert not any(any(e.enabled) for e in station.arms.values())


def test_joint_limits_never_wider_than_documented(magic, tmp_path) -> None:
    text = (magic.folder / "hardware.toml").read_text()
    wide = text.replace(
        "# joint_limits = [[lo, hi], ...]",
        "joint_limits = [[-3.0, 3.0], [0.0, 3.14], [-2.9, 0.0], [-1.7, 1.7], [-1.2, 1.2], [-2.0, 2.0]]",
        1,
    )
    path = tmp_path / "hardware.toml"
    path.write_text(wide)
    hw = load_hardware(magic, path)  # robot.toml's limits bound it first: J1 stays within ±150 deg
    assert hw.piper_arms[0].limits.joints_mdeg[0] == (-149994, 149994)
    assert hw.piper_arms[0].limits.joints_mdeg[3] == (-97402, 97402)  # narrower than robot.toml: taken
    path.write_text(wide.replace("gripper_open = 0.07       # [m]", "gripper_open = 0.09       # [m]", 1))
    with pytest.raises(HardwareError, match="wider than the arm's"):
        load_hardware(magic, path)
