"""Fault injection: every fault ends in its documented safe state (docs/hardware.md) within 100 ms.

"Within 100 ms" is asserted in the robot's own servo cycles (10 ms each at 100 Hz): from the cycle the fault was
injected in to the cycle the robot disabled itself, at most ``0.1 * servo_hz`` cycles. That is what the backend
controls; how long the operating system leaves this process unscheduled (measured here: stalls of 100+ ms on a
loaded 2-core machine) is not, so the wall-clock time is only checked against a hang bound, and printed.

The host-side timeouts are the defaults (feedback 50 ms, reply 10 ms); the motors' own CAN watchdog is widened to
1 s except where it is the subject (test_dead_bus_disables, test_emulator.py), so that a stall of the whole process
(which a real motor would also punish) does not end a test about something else.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from xr1cli.errors import HardwareError, SafetyError
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.emulation.damiao_emulator import Emulator
from xr1cli.hardware.robot.backend import CanRobot, SafeState

from .conftest import physics_for

HANG = 2.0  # [s] wall clock: only a hang takes this long
SAFE_WITHIN = 0.1  # [s] of servo time: the documented bound


def wait_for(predicate: Callable[[], bool], timeout: float = 2.0) -> float:
    """Seconds until ``predicate`` held; fails the test after ``timeout``."""
    start = time.monotonic()
    while not predicate():
        if time.monotonic() - start > timeout:
            raise AssertionError("condition not reached")
        time.sleep(0.002)
    return time.monotonic() - start


@pytest.fixture
def robot(tiny, tiny_hw, emulator):
    """Default host timeouts: what the safe states are measured against (motor watchdogs 1 s, see above)."""
    hw = replace(tiny_hw, motors=tuple(replace(m, can_timeout=20_000) for m in tiny_hw.motors))
    with CanRobot(tiny, hw, emulator=emulator) as r:
        yield r


@pytest.fixture
def tolerant_robot(tiny, tolerant_hw, emulator):
    """For tests that assert the robot keeps running: a loaded machine must not trip it by itself."""
    with CanRobot(tiny, tolerant_hw, emulator=emulator) as r:
        yield r


def _drive(robot: CanRobot, seconds: float) -> None:
    """Act toward a point away from home for ``seconds`` of physics time, as a control loop would."""
    target = np.array([0.6, 0.2, 0.5])
    physics_for(robot.emulator, seconds, lambda: robot.act(target), period=robot.control_period / 2)


def _all_disabled(emulator: Emulator, skip: set[int] = frozenset()) -> bool:
    return all(not m.enabled for m in emulator.motors if m.config.can_id not in skip)


def _cycles_to_safe(robot: CanRobot, inject: Callable[[], None]) -> tuple[int, float]:
    """Inject a fault; wait until the robot disabled itself. Returns (servo cycles, wall seconds) it took."""
    first = robot.bus.stats.cycles
    inject()
    elapsed = wait_for(lambda: robot.state is SafeState.DISABLED, timeout=HANG)
    return robot.tripped_cycle - first, elapsed


def _assert_in_time(robot: CanRobot, cycles: int, elapsed: float) -> None:
    bound = round(SAFE_WITHIN * robot.hardware.servo_hz)
    assert cycles <= bound, f"{cycles} servo cycles (> {bound} = 100 ms); {elapsed * 1000:.0f} ms wall clock"


def _expect_disabled(robot: CanRobot, emulator: Emulator, inject: Callable[[], None], reason: str, skip=frozenset()):
    _drive(robot, 0.1)
    assert robot.state is SafeState.RUNNING, robot.reason
    cycles, elapsed = _cycles_to_safe(robot, inject)
    assert reason in robot.reason
    _assert_in_time(robot, cycles, elapsed)
    wait_for(lambda: _all_disabled(emulator, skip), timeout=HANG)  # disable frames reached the motors
    with pytest.raises(SafetyError, match="is stopped"):
        robot.act(np.zeros(3))
    return cycles


@pytest.mark.parametrize(
    ("fault", "reason", "skip"),
    [
        ("silent", "no fresh feedback from motor 'elbow'", {2}),
        ("drop", "no fresh feedback from motor 'elbow'", set()),
        ("delay", "no fresh feedback from motor 'elbow'", set()),
        ("wrong_id", "no fresh feedback from motor 'elbow'", set()),
    ],
)
def test_missing_feedback_disables(robot, emulator, fault: str, reason: str, skip: set[int]) -> None:
    def inject() -> None:
        f = emulator.faults
        if fault == "silent":
            f.silent.add(2)  # answers nothing and ignores everything (so it cannot be disabled: skip it)
        elif fault == "drop":
            f.drop[2] = 1.0  # obeys commands, replies are lost
        elif fault == "delay":
            f.delay[2] = 0.04  # > reply_timeout + a few servo periods: every reply arrives cycles late, stale
        else:
            f.wrong_id.add(2)

    _expect_disabled(robot, emulator, inject, reason, skip)
    if fault == "wrong_id":
        assert robot.bus.stats.wrong_id > 0
    if fault == "delay":
        assert robot.bus.stats.stale > 0


def test_motor_error_bits_disable(tolerant_robot, emulator) -> None:
    robot = tolerant_robot
    inject = lambda: emulator.faults.error.update({1: dm.MotorState.COIL_OVER_TEMPERATURE})  # noqa: E731
    _expect_disabled(robot, emulator, inject, "motor 'shoulder' reports COIL_OVER_TEMPERATURE")


def test_bus_off_disables(tolerant_robot, emulator) -> None:
    robot = tolerant_robot
    _expect_disabled(robot, emulator, lambda: setattr(emulator.faults, "bus_off", True), "CAN bus off")


def test_error_frame_burst_disables_but_a_few_do_not(tolerant_robot, emulator) -> None:
    robot = tolerant_robot
    emulator.faults.error_frames = 3
    _drive(robot, 0.2)
    assert robot.state is SafeState.RUNNING and robot._transport.health.error_frames == 3
    _expect_disabled(robot, emulator, lambda: setattr(emulator.faults, "error_frames", 20), "CAN error frames")


def test_garbage_frames_are_ignored(tolerant_robot, emulator) -> None:
    robot = tolerant_robot
    emulator.faults.garbage = 1.0  # an extra random frame after every frame the emulator handles
    _drive(robot, 0.4)
    assert robot.state is SafeState.RUNNING
    assert robot.bus.stats.garbage > 10
    assert emulator.joint_positions()[0] == pytest.approx(0.6, abs=0.15)


def test_send_failures_disable_without_blocking(tiny, tolerant_hw) -> None:
    tiny_hw = replace(tolerant_hw, bus=replace(tolerant_hw.bus, send_timeout=0.005))  # fails fast: 5 ms
    emulator = Emulator(tiny, tiny_hw)
    emulator.start_virtual(rx_queue_size=8)
    try:
        with CanRobot(tiny, tiny_hw, emulator=emulator) as robot:
            _drive(robot, 0.1)
            # its queue fills (8 frames: under 3 cycles); the host's sends time out (5 ms) instead of blocking
            cycles, elapsed = _cycles_to_safe(robot, lambda: setattr(emulator.faults, "stop_reading", True))
            _assert_in_time(robot, cycles, elapsed)
            assert robot._transport.health.send_failures > 0
            emulator.faults.stop_reading = False
            wait_for(lambda: _all_disabled(emulator), timeout=HANG)
    finally:
        emulator.stop()


def test_dead_bus_disables(tolerant_robot, emulator) -> None:
    robot = tolerant_robot

    def kill() -> None:
        robot._transport.bus.shutdown()  # every send and read now raises

    _drive(robot, 0.1)
    cycles, elapsed = _cycles_to_safe(robot, kill)
    assert "dead" in robot.reason or "fresh feedback" in robot.reason
    _assert_in_time(robot, cycles, elapsed)
    # nothing can reach the motors now; their own watchdogs (can_timeout) end in COMMUNICATION_LOST, torque off
    wait_for(lambda: all(m.fault is dm.MotorState.COMMUNICATION_LOST for m in emulator.motors), timeout=3 * HANG)


def test_emulator_gone_disables(robot, emulator) -> None:
    _expect_disabled(robot, emulator, emulator.stop, "no fresh feedback", skip={1, 2, 3})


def test_estop_event_and_broken_callable(tiny, tolerant_hw, emulator) -> None:
    tiny_hw = tolerant_hw
    stop = threading.Event()
    with CanRobot(tiny, tiny_hw, emulator=emulator, estop=stop) as robot:
        _expect_disabled(robot, emulator, stop.set, "e-stop")

    def broken() -> bool:
        raise RuntimeError("e-stop wiring")

    with CanRobot(tiny, tiny_hw, emulator=emulator, estop=broken) as robot:
        wait_for(lambda: robot.state is SafeState.DISABLED, timeout=HANG)
        assert robot.reason == "e-stop"


def test_non_finite_action_holds(tolerant_robot, emulator) -> None:
    robot = tolerant_robot
    _drive(robot, 0.6)  # reach the target: 0.6 rad at 2 rad/s
    with pytest.raises(SafetyError, match=r"action\[1\] \(elbow\) is nan"):
        robot.act(np.array([0.0, np.nan, 0.0]))
    assert robot.state is SafeState.HOLD
    commanded = robot._hold
    assert np.allclose(commanded, [0.6, 0.2, 0.5], atol=0.01)  # the ramp had reached the last valid target
    physics_for(emulator, 0.3)
    assert np.allclose(emulator.joint_positions(), commanded, atol=0.05)  # and the arm holds it
    robot.act(np.array([0.6, 0.2, 0.5]))  # a valid action resumes
    assert robot.state is SafeState.RUNNING


def test_command_watchdog_holds(tolerant_robot) -> None:
    robot = tolerant_robot
    _drive(robot, 0.1)
    wait_for(lambda: robot.state is SafeState.HOLD, timeout=robot.hardware.command_timeout + HANG)
    assert "no command for 250 ms" in robot.reason


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_motors_disabled_on_exception_exit(tiny, tolerant_hw, emulator, error: type[BaseException]) -> None:
    tiny_hw = tolerant_hw
    with pytest.raises(error), CanRobot(tiny, tiny_hw, emulator=emulator) as robot:
        _drive(robot, 0.1)
        assert all(m.enabled for m in emulator.motors)
        raise error("boom")
    assert _all_disabled(emulator)
    assert robot.state is SafeState.DISABLED and robot.reason == "closed"


def test_connect_refuses_a_missing_motor_and_enables_nothing(tiny, tiny_hw, emulator) -> None:
    emulator.faults.silent.add(2)
    with pytest.raises(HardwareError, match=r"motor 'elbow' \(CAN id 0x02\) does not answer"):
        CanRobot(tiny, tiny_hw, emulator=emulator).connect()
    assert _all_disabled(emulator)


def test_connect_refuses_a_faulted_motor(tiny, tiny_hw, emulator) -> None:
    emulator.motors[0].fault = dm.MotorState.OVER_VOLTAGE
    with pytest.raises(HardwareError, match="motor 'shoulder' reports OVER_VOLTAGE"):
        CanRobot(tiny, tiny_hw, emulator=emulator).connect()
    assert _all_disabled(emulator)


def test_connect_clears_a_leftover_watchdog_fault(tiny, tiny_hw, emulator) -> None:
    emulator.motors[1].fault = dm.MotorState.COMMUNICATION_LOST  # from a host that died earlier
    with CanRobot(tiny, tiny_hw, emulator=emulator) as robot:
        assert robot.state is SafeState.HOLD and all(m.enabled and m.fault is None for m in emulator.motors)


def test_a_stall_of_this_process_is_not_a_silent_motor(robot, emulator) -> None:
    """The servo thread and the emulator both stop for 150 ms (as when the OS does not schedule this process),
    then the emulator lags the servo by 12 ms: every motor's last fresh feedback is > feedback_timeout old, but
    only a cycle or two went unanswered. A wall-clock-only rule disabled the robot here; the counted rule does not."""
    _drive(robot, 0.1)
    with emulator.plant.lock:
        with robot._cycle_lock:
            time.sleep(0.15)
        time.sleep(0.012)  # the servo's first cycle waits its 10 ms for replies; the emulator cannot answer yet
    _drive(robot, 0.1)
    assert robot.state is SafeState.RUNNING, robot.reason
    assert max(s.silent_cycles for s in robot.bus.status) <= 1
