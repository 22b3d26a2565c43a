"""The emulated Piper arm on python-can's virtual bus: bring-up, tracking, e-stop and reset, and each injected fault."""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Iterator

import can
import pytest

from xr1cli.hardware.emulation.piper_controller import PiperArmEmulator
from xr1cli.hardware.piper import feedback as pf
from xr1cli.hardware.piper import protocol as pp

_channels = itertools.count()
HOME = [0.0, 1.0, -1.0, 0.0, 0.0, 0.0]  # [rad], inside every joint's limits
GUARD = 10.0  # [s] a wall-clock guard against hangs, not a timing requirement


class Host:
    """The host's end of one arm's bus: sends frames, keeps the latest frame per id and counts frames per id."""

    def __init__(self, channel: str, bus: can.BusABC | None = None) -> None:
        self.bus = bus or can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.latest: dict[int, bytes] = {}
        self.counts: dict[int, int] = {}
        self.odd: list[can.Message] = []  # frames our decoders refuse

    def send(self, *frames: pp.Frame) -> None:
        for arb, data in frames:
            self.bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False), timeout=0.1)

    def pump(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            msg = self.bus.recv(left)
            if msg is None:
                return
            self.counts[msg.arbitration_id] = self.counts.get(msg.arbitration_id, 0) + 1
            if len(msg.data) != 8:
                self.odd.append(msg)
            else:
                self.latest[msg.arbitration_id] = bytes(msg.data)

    def until(self, what: str, ready: Callable[[], bool]) -> None:
        end = time.monotonic() + GUARD
        while not ready():
            if time.monotonic() > end:
                raise AssertionError(f"never happened: {what}")
            self.pump(0.01)

    def clear(self) -> None:
        self.pump(0.02)
        self.latest.clear()
        self.counts.clear()
        self.odd.clear()

    def status(self) -> pf.ArmStatus:
        return pf.decode_status(self.latest[pf.STATUS_ID])

    def q(self) -> list[float]:
        return [x for arb in pf.JOINT_FEEDBACK_IDS for x in pp.decode_joint_pair(self.latest[arb])]

    def low(self, motor: int) -> pf.MotorLowSpeed:
        return pf.decode_low_speed(pf.LOW_SPEED_IDS[motor - 1], self.latest[pf.LOW_SPEED_IDS[motor - 1]])

    def enabled(self) -> list[bool]:
        """Each joint driver's enable bit, from the latest low-speed frames (False where none came yet)."""
        return [
            arb in self.latest and bool(self.low(m).flags & pf.DriverFlag.ENABLED)
            for m, arb in enumerate(pf.LOW_SPEED_IDS, 1)
        ]


@pytest.fixture
def arm() -> Iterator[tuple[PiperArmEmulator, Host]]:
    channel = f"piper-test-{next(_channels)}"
    emu = PiperArmEmulator(q0=tuple(HOME))
    emu.start_virtual(channel)
    host = Host(channel)
    yield emu, host
    host.bus.shutdown()
    emu.stop()


def bring_up(host: Host) -> None:
    host.send(pp.encode_mode(pp.ModeCommand(speed_percent=100)), pp.encode_enable(pp.ALL_MOTORS, True))
    host.until("CAN command mode, all enabled", lambda: pf.STATUS_ID in host.latest and host.status().ctrl_mode == 1)
    host.until("drivers enabled", lambda: all(host.enabled()))


def near(q: list[float], target: list[float], tol: float = 2e-3) -> bool:
    return all(abs(a - b) < tol for a, b in zip(q, target, strict=True))


def test_power_on_standby_ignores_targets(arm: tuple[PiperArmEmulator, Host]) -> None:
    emu, host = arm
    host.until("all feedback ids", lambda: host.latest.keys() >= pf.FEEDBACK_IDS)
    status = host.status()
    assert status.ctrl_mode is pp.CtrlMode.STANDBY and status.state is pf.ArmState.NORMAL
    assert near(host.q(), HOME, 1e-5)
    assert not any(host.enabled())
    host.send(*pp.encode_joint_targets([0.5, 1.2, -0.8, 0.3, 0.2, 0.1]))  # no mode, no enable: nothing moves
    host.pump(0.1)
    assert near(host.q(), HOME, 1e-5) and emu.bad_frames == 0


def test_tracks_joint_and_gripper_targets(arm: tuple[PiperArmEmulator, Host]) -> None:
    emu, host = arm
    bring_up(host)
    target = [0.5, 1.2, -0.8, 0.3, 0.2, -0.1]
    host.send(*pp.encode_joint_targets(target), pp.encode_gripper(pp.GripperCommand(0.03)))
    host.until("joints at the target", lambda: near(host.q(), target))
    host.until(
        "gripper open",
        lambda: abs(pf.decode_gripper_feedback(host.latest[pf.GRIPPER_FEEDBACK_ID]).stroke - 0.03) < 1e-3,
    )
    host.until("motion reached", lambda: host.status().motion_state == 0)
    assert emu.bad_frames == 0 and emu.errors == 0


def test_only_enabled_joints_move(arm: tuple[PiperArmEmulator, Host]) -> None:
    _, host = arm
    host.send(pp.encode_mode(pp.ModeCommand(speed_percent=100)), pp.encode_enable(2, True))
    host.until("J2 enabled only", lambda: host.enabled() == [False, True, False, False, False, False])
    target = [0.5, 1.2, -0.8, 0.3, 0.2, -0.1]
    host.send(*pp.encode_joint_targets(target))
    host.until("J2 at its target", lambda: abs(host.q()[1] - 1.2) < 2e-3)
    assert near([q for j, q in enumerate(host.q()) if j != 1], [q for j, q in enumerate(HOME) if j != 1], 1e-5)
    host.send(pp.encode_enable(pp.ALL_MOTORS_FF, True))  # 0xFF: all motors too
    host.until("the rest follow", lambda: near(host.q(), target))
    host.send(pp.encode_enable(pp.ALL_MOTORS, False))
    host.until("all disabled", lambda: not any(host.enabled()))


def test_target_beyond_limit_is_ignored_and_reported(arm: tuple[PiperArmEmulator, Host]) -> None:
    emu, host = arm
    bring_up(host)
    # what our codec refuses; a host with another codec could send it
    past = pp.DOCUMENTED_LIMITS.joints_mdeg[0][1] + 1000
    host.send((0x155, past.to_bytes(4, "big", signed=True) + (1000).to_bytes(4, "big", signed=True)))
    host.until("limit reported", lambda: host.status().state is pf.ArmState.TARGET_BEYOND_LIMIT)
    host.pump(0.1)
    assert near(host.q(), HOME, 1e-5)  # a fault state: nothing moves, J1 never went for the bad target
    assert emu.target[0] == HOME[0]


def test_gripper_target_beyond_limit_is_ignored_and_reported(arm: tuple[PiperArmEmulator, Host]) -> None:
    emu, host = arm
    bring_up(host)
    host.send((pp.GRIPPER_ID, (80_000).to_bytes(4, "big") + bytes([0x03, 0xE8, 0x01, 0x00])))  # 80 mm > 70 mm
    host.until("limit reported", lambda: host.status().state is pf.ArmState.TARGET_BEYOND_LIMIT)
    assert emu.stroke_target == 0.0


def test_emergency_stop_freezes_and_resume_resets(arm: tuple[PiperArmEmulator, Host]) -> None:
    emu, host = arm
    bring_up(host)
    host.send(pp.encode_emergency(pp.Emergency.STOP))
    host.until("e-stop reported", lambda: host.status().state is pf.ArmState.EMERGENCY_STOP)
    host.send(*pp.encode_joint_targets([0.5, 1.2, -0.8, 0.3, 0.2, -0.1]))
    host.pump(0.1)
    assert near(host.q(), HOME, 1e-5)
    host.send(pp.encode_emergency(pp.Emergency.RESUME))
    host.until("reset to standby", lambda: host.status().ctrl_mode is pp.CtrlMode.STANDBY)
    assert host.status().state is pf.ArmState.NORMAL
    host.until("drivers disabled", lambda: not any(host.enabled()))


def test_collision_levels_query(arm: tuple[PiperArmEmulator, Host]) -> None:
    _, host = arm
    host.send(pp.encode_collision_levels([1, 2, 3, 4, 5, 6]), pp.encode_collision_query())
    host.until("0x47B answer", lambda: pp.COLLISION_LEVEL_FEEDBACK_ID in host.latest)
    assert pp.decode_collision_levels(host.latest[pp.COLLISION_LEVEL_FEEDBACK_ID]) == (1, 2, 3, 4, 5, 6)


def test_lost_joint_sets_its_bit_and_stops_its_frames(arm: tuple[PiperArmEmulator, Host]) -> None:
    emu, host = arm
    bring_up(host)
    emu.faults.lost_joints = {3}
    host.clear()  # what was on its way before the fault
    host.until("comm bit", lambda: pf.STATUS_ID in host.latest and host.status().joints_lost == (3,))
    assert host.status().state is pf.ArmState.JOINT_COMMUNICATION_ERROR and host.status().is_fault
    host.until("motor 4's frames, sent after motor 3's in each cycle", lambda: pf.LOW_SPEED_IDS[3] in host.counts)
    assert pf.HIGH_SPEED_IDS[2] not in host.counts and pf.LOW_SPEED_IDS[2] not in host.counts


def test_collision_and_status_faults(arm: tuple[PiperArmEmulator, Host]) -> None:
    emu, host = arm
    bring_up(host)
    emu.faults.collision_joint = 2
    host.until("collision", lambda: host.status().state is pf.ArmState.COLLISION)
    host.until("driver 2 collision bit", lambda: host.low(2).faults == pf.DriverFlag.COLLISION)
    host.send(*pp.encode_joint_targets([0.5, 1.2, -0.8, 0.3, 0.2, -0.1]))
    host.pump(0.1)
    assert near(host.q(), HOME, 1e-5)
    host.send(pp.encode_emergency(pp.Emergency.RESUME))  # the reset clears the collision
    host.until("collision cleared", lambda: host.status().state is pf.ArmState.NORMAL)
    emu.faults.state = pf.ArmState.CONTROLLER_OVER_TEMPERATURE
    emu.faults.limit_joints = {5}
    emu.faults.driver_flags = {4: pf.DriverFlag.MOTOR_OVER_TEMPERATURE}
    host.until("forced state", lambda: host.status().state is pf.ArmState.CONTROLLER_OVER_TEMPERATURE)
    host.until("limit bit", lambda: host.status().joints_beyond_limit == (5,))
    host.until("driver 4 over temperature", lambda: host.low(4).faults == pf.DriverFlag.MOTOR_OVER_TEMPERATURE)


def test_dropped_feedback(arm: tuple[PiperArmEmulator, Host]) -> None:
    emu, host = arm
    host.until("feedback", lambda: pf.STATUS_ID in host.latest)
    emu.faults.drop = 1.0
    host.clear()
    host.pump(0.1)
    assert host.counts == {}
    emu.faults.drop = 0.0
    host.until("feedback back", lambda: pf.STATUS_ID in host.latest)


def test_late_feedback(arm: tuple[PiperArmEmulator, Host]) -> None:
    emu, host = arm
    host.until("feedback", lambda: pf.STATUS_ID in host.latest)
    emu.faults.delay = 0.3
    start = time.monotonic()
    host.clear()  # what was on its way before the fault
    host.until("late frames arrive", lambda: pf.STATUS_ID in host.latest)
    # a lower bound only: the emulator holds each frame until it is due, a loaded machine only adds to that
    assert time.monotonic() - start >= 0.3
    emu.faults.delay = 0.0
    host.until("timely again", lambda: emu._pending == [])


def test_garbage_feedback_and_commands(arm: tuple[PiperArmEmulator, Host]) -> None:
    emu, host = arm
    emu.faults.garbage = 1.0
    host.until("short frames", lambda: len(host.odd) >= 3)
    for msg in host.odd:
        with pytest.raises(pp.PiperFrameError, match="8 bytes"):
            pf.decode_status(bytes(msg.data))
    host.send((pp.MODE_ID, b"\x01\x01"), (pp.ENABLE_ID, bytes([9, 2, 0, 0, 0, 0, 0, 0])), (0x123, bytes(8)))
    host.until("bad commands counted", lambda: emu.bad_frames == 3)
    assert emu.errors == 0 and emu.mode.ctrl_mode is pp.CtrlMode.STANDBY


def test_slcan_adapter() -> None:
    with PiperArmEmulator(q0=tuple(HOME)) as emu:
        url = emu.start_slcan()
        bus = can.Bus(interface="slcan", channel=url, bitrate=1_000_000, sleep_after_open=0.0)
        try:
            host = Host(url, bus)
            bring_up(host)
            target = [0.2, 1.1, -0.9, 0.1, 0.1, 0.1]
            host.send(*pp.encode_joint_targets(target))
            host.until("joints at the target over SLCAN", lambda: near(host.q(), target))
        finally:
            bus.shutdown()


def test_feedback_angles_are_finite_and_documented_units(arm: tuple[PiperArmEmulator, Host]) -> None:
    _, host = arm
    host.until("all feedback ids", lambda: host.latest.keys() >= pf.FEEDBACK_IDS)
    assert all(math.isfinite(x) for x in host.q())
    low = host.low(1)
    assert (low.voltage, low.driver_temperature, low.motor_temperature) == (24.0, 35, 30)
