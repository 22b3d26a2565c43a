"""Re-arm as a state machine (running -> disabled -> rearming -> hold -> running), checked on the wire.

The Cobot Magic (two Piper arms, two buses) behind emulated controllers, with a sniffer on both buses: a third node
that sees every frame the host sends. With the host watchdog at 120 ms (the shipped 70 ms, plus room for a
loaded 2-core machine's own stalls), a re-arm slowed to 300+ ms is not a stalled command stream: the watchdog stays out of it, no STOP goes out during it, and on the wire no
enable and no target ever follows a STOP before the RESUME the Piper needs. ``rearm()`` returns only on fresh
feedback showing both arms enabled and normal, or raises one line naming the arm, the motor and the cause.
"""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import numpy as np
import pytest

from xr1cli.errors import HardwareError, SafetyError
from xr1cli.hardware.config import load_hardware
from xr1cli.hardware.diagnostics.sniffer import Sniffer, piper_is_stop, piper_violations
from xr1cli.hardware.emulation.robots import emulate_robot
from xr1cli.hardware.piper import feedback as pf
from xr1cli.hardware.piper import protocol as pp
from xr1cli.hardware.robot.backend import CanRobot, SafeState
from xr1cli.robots.description import load_robot

from .conftest import physics_for
from .test_faults import wait_for

SLOW_REARM = 0.15  # [s] extra time each arm's fault clearing takes: two arms, longer than the watchdog's limit
_n = iter(range(10**6))


@pytest.fixture(scope="module")
def magic():
    return load_robot("agilex_dual")


@pytest.fixture
def rig(magic):
    """Emulated arms on private channels, a sniffer on both, the watchdog at 120 ms (far below a slowed re-arm's
    300 ms); the feedback timeout widened to 1 s (a loaded 2-core machine starves the emulated arms at times)."""
    shipped = load_hardware(magic)
    hw = replace(shipped, feedback_timeout=1.0, stream_timeout=0.12)
    n = next(_n)
    channels = {p.arm: f"rearm-test-{n}-{p.arm}" for p in hw.piper_arms}
    station = emulate_robot(magic, hw, channels)
    with Sniffer(list(channels.values())) as sniffer:
        yield station, sniffer
    station.stop()


def _trip_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if "tripped:" in ln]


def _drive(robot: CanRobot, station, seconds: float = 0.15) -> np.ndarray:
    q0 = robot.observe().state(robot.description)
    target = np.clip(q0 + 0.05, robot.action_space.low, robot.action_space.high)
    physics_for(station, seconds, lambda: robot.act(target), period=robot.control_period / 2)
    return target


def _running_arms(station) -> bool:
    return all(
        all(e.enabled) and e.state is pf.ArmState.NORMAL and e.mode.ctrl_mode is pp.CtrlMode.CAN_COMMAND
        for e in station.arms.values()
    )


def _safe_arms(station) -> bool:
    return all(e.state is pf.ArmState.EMERGENCY_STOP and not any(e.enabled) for e in station.arms.values())


def _no_violations(sniffer: Sniffer) -> None:
    time.sleep(0.05)  # the last frames reach the sniffer
    for ch, frames in sniffer.snapshot().items():
        assert piper_violations(frames) == [], ch


def _slow_clear(robot: CanRobot, monkeypatch) -> None:
    for d in robot.drivers:
        clear = d.clear_faults

        def slow(clear=clear) -> None:
            time.sleep(SLOW_REARM)
            clear()

        monkeypatch.setattr(d, "clear_faults", slow)


def _trip_left(robot: CanRobot, station) -> None:
    _drive(robot, station)
    assert robot.state is SafeState.RUNNING, robot.reason
    station.arms["left"].faults.state = pf.ArmState.JOINT_STATUS_ERROR
    wait_for(lambda: robot.state is SafeState.DISABLED)
    wait_for(lambda: _safe_arms(station))


def test_a_slow_rearm_is_not_a_stalled_stream_and_ends_running(magic, rig, monkeypatch, capfd) -> None:
    station, sniffer = rig
    with CanRobot(magic, station.hardware, emulator=station) as robot:
        _trip_left(robot, station)
        assert "arm 'left' reports JOINT_STATUS_ERROR" in robot.reason
        station.arms["left"].faults.state = None
        _slow_clear(robot, monkeypatch)
        t0 = time.monotonic()
        robot.rearm()
        took = time.monotonic() - t0
        assert took > robot.hardware.stream_timeout  # longer than the watchdog's limit: it stood aside
        assert robot.state is SafeState.HOLD and not robot._watchdog.fired
        assert _running_arms(station)  # fresh feedback said so before rearm() returned
        target = _drive(robot, station, 0.3)
        assert robot.state is SafeState.RUNNING, robot.reason
        assert np.abs(robot.observe().state(magic) - target)[:6].max() < 0.02  # the arms act
    lines = _trip_lines(capfd.readouterr().err)
    assert len(lines) == 1 and "arm 'left' reports JOINT_STATUS_ERROR — arm 'left'; safe state" in lines[0], lines
    _no_violations(sniffer)
    for frames in sniffer.snapshot().values():
        assert any(piper_is_stop(f) for f in frames if f.t < t0)  # the trip's stop
        during = [f for f in frames if t0 < f.t < t0 + took]
        resumed = next(i for i, f in enumerate(during) if f.arb == 0x150 and f.data[0] == 0x02)
        assert not any(piper_is_stop(f) for f in during[resumed:])  # no stop once resumed: no watchdog in between


def test_the_estop_during_a_rearm_aborts_it_with_one_line(magic, rig, monkeypatch, capfd) -> None:
    station, sniffer = rig
    stop = threading.Event()
    with CanRobot(magic, station.hardware, emulator=station, estop=stop) as robot:
        _trip_left(robot, station)
        station.arms["left"].faults.state = None
        _slow_clear(robot, monkeypatch)
        timer = threading.Timer(SLOW_REARM * 1.5, stop.set)  # during the second arm's clearing
        timer.start()
        with pytest.raises(SafetyError) as e:
            robot.rearm()
        timer.join()
        assert "\n" not in str(e.value)
        assert str(e.value) == (
            "robot 'agilex_dual' re-arm aborted (the e-stop): it stays disabled (every motor disabled)"
        )
        assert robot.state is SafeState.DISABLED
        wait_for(lambda: _safe_arms(station))
        with pytest.raises(SafetyError, match="e-stop still says stop"):
            robot.rearm()
        stop.clear()
        monkeypatch.undo()
        robot.rearm()
        assert robot.state is SafeState.HOLD and _running_arms(station)
    assert len(_trip_lines(capfd.readouterr().err)) == 1
    _no_violations(sniffer)


def test_a_trip_during_a_rearm_aborts_it_naming_the_cause(magic, rig, monkeypatch) -> None:
    station, sniffer = rig
    with CanRobot(magic, station.hardware, emulator=station) as robot:
        _trip_left(robot, station)
        station.arms["left"].faults.state = None
        _slow_clear(robot, monkeypatch)
        timer = threading.Timer(SLOW_REARM / 2, lambda: robot.trip("operator stop"))
        timer.start()
        with pytest.raises(SafetyError, match=r"re-arm aborted \(operator stop\): it stays disabled"):
            robot.rearm()
        timer.join()
        assert robot.state is SafeState.DISABLED
        wait_for(lambda: _safe_arms(station))
        with pytest.raises(SafetyError, match="is stopped"):
            robot.act(np.zeros(robot.action_space.dim))
    _no_violations(sniffer)


@pytest.mark.parametrize(
    ("fault", "cause"),
    [
        (lambda f: setattr(f, "state", pf.ArmState.JOINT_STATUS_ERROR), "arm 'left' on virtual:.*: reports "
                                                                        "JOINT_STATUS_ERROR; fix it, then clear it"),
        (lambda f: f.unpowered.add(2), r"arm 'left' on virtual:.*: did not enable every joint and the gripper "
                                       r"\(3 tries, 500 ms each\): joint 2 \('left_joint2'\) still disabled"),
        (lambda f: f.unpowered.add(7), r"the gripper \('left_gripper'\) still disabled"),
        (lambda f: setattr(f, "raw_state", 0x10), r"arm 'left' on virtual:.*: reports an undefined status "
                                                  r"\(unknown arm state 0x10\)"),
    ],
    ids=["fault-kept", "joint-cannot-enable", "gripper-cannot-enable", "undefined-state"],
)  # fmt: skip
def test_a_rearm_that_cannot_run_refuses_with_one_line(magic, rig, fault, cause: str) -> None:
    station, sniffer = rig
    with CanRobot(magic, station.hardware, emulator=station) as robot:
        _trip_left(robot, station)
        station.arms["left"].faults.state = None
        fault(station.arms["left"].faults)
        with pytest.raises(HardwareError) as e:
            robot.rearm()
        message = str(e.value)
        assert "\n" not in message and message.startswith("robot 'agilex_dual' not re-armed: ")
        assert message.endswith("; it stays disabled (every motor disabled)")
        assert __import__("re").search(cause, message), message
        assert robot.state is SafeState.DISABLED
        wait_for(lambda: all(not any(e.enabled) for e in station.arms.values()))
        station.arms["left"].faults.__init__()  # every fault cleared: now it runs
        robot.rearm()
        assert robot.state is SafeState.HOLD and _running_arms(station)
    _no_violations(sniffer)


def test_after_a_stop_the_driver_sends_nothing_that_moves_until_a_resume(magic, rig) -> None:
    station, sniffer = rig
    with CanRobot(magic, station.hardware, emulator=station) as robot:
        _trip_left(robot, station)
        d = robot.drivers[1]
        with pytest.raises(SafetyError, match="arm 'right' .*refusing to send control mode after an emergency stop"):
            d.command(d.measured(), np.zeros(7))  # a servo cycle that raced the trip: nothing goes out
        with pytest.raises(SafetyError, match="refusing to send enable after an emergency stop without a resume"):
            d._send([pp.encode_enable(pp.ALL_MOTORS, True)])
        assert d.stopped
    _no_violations(sniffer)


def test_a_host_stall_then_a_rearm_runs(magic, rig, monkeypatch, capfd) -> None:
    station, sniffer = rig
    hw = replace(station.hardware, stream_timeout=0.2)  # the stall is the subject: no other stall may count
    with CanRobot(magic, hw, emulator=station) as robot:
        _drive(robot, station)
        command = robot.drivers[0].command
        stalled = threading.Event()

        def stall(q, dq) -> None:  # noqa: ANN001
            if not stalled.is_set():
                stalled.set()
                time.sleep(0.5)  # the servo thread hangs once: the watchdog stops both arms
            command(q, dq)

        monkeypatch.setattr(robot.drivers[0], "command", stall)
        wait_for(lambda: robot.state is SafeState.DISABLED)
        assert "command stream stopped" in robot.reason and robot._watchdog.fired
        wait_for(lambda: _safe_arms(station))
        time.sleep(0.55)  # the stalled cycle ends (and sends nothing after the stop)
        robot.rearm()
        assert robot.state is SafeState.HOLD and not robot._watchdog.fired and _running_arms(station)
        _drive(robot, station)
        assert robot.state is SafeState.RUNNING, robot.reason
    assert len(_trip_lines(capfd.readouterr().err)) == 1
    _no_violations(sniffer)
