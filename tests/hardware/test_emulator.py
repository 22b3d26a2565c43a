"""The emulated motors at the frame level: registers, PD law on the MuJoCo joints, watchdog, zero; SLCAN codec."""

from __future__ import annotations

import socket
import time

import can
import pytest

from xr1cli.hardware.bus.slcan import SlcanServer, decode_frame, encode_frame
from xr1cli.hardware.bus.transport import Transport
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.damiao.motorbus import MotorBus

# An exchange returns as soon as every motor answered: its timeout only bounds a wait for an answer that never
# comes, so it is generous (a loaded 2-core machine leaves a process unscheduled for 100+ ms at times).
ANSWER = 0.5  # [s]


@pytest.fixture
def motors(emulator, tiny_hw):
    """The emulated motors, their CAN watchdogs at 1 s: a test about something else must not end because this
    process was not scheduled for 100 ms (test_host_that_stops_commanding_trips_the_motor_watchdog sets its own)."""
    transport = Transport(tiny_hw.bus)
    bus = MotorBus(transport, tiny_hw.motors)
    for i in range(len(bus.status)):
        bus.write_param(i, dm.Register.TIMEOUT, 20_000, timeout=ANSWER)
    yield bus
    transport.close()


def test_registers_read_write(motors, tiny_hw) -> None:
    motors.read_limits()
    assert [s.limits for s in motors.status] == [m.expected_limits for m in tiny_hw.motors]
    motors.write_param(0, dm.Register.TIMEOUT, 4000)
    assert motors.read_param(0, dm.Register.TIMEOUT) == 4000
    motors.write_param(1, dm.Register.VMAX, 20.0)
    assert motors.read_param(1, dm.Register.VMAX) == pytest.approx(20.0)


def test_pd_law_moves_the_simulated_joint(motors, emulator) -> None:
    motors.read_limits()
    assert motors.special_all(dm.Special.ENABLE, ANSWER) == {0, 1, 2}
    shoulder = emulator.hardware.motor("shoulder")
    target = shoulder.to_motor(0.9)
    hold = [s.feedback.q for s in motors.status]
    # The emulator's physics falls behind the wall clock on a loaded machine: command until the joint has settled
    # or 3 s of *physics* time have passed, then check.
    deadline, settled, wall = emulator.plant.time + 3.0, 0, time.monotonic() + 120
    while emulator.plant.time < deadline and settled < 20 and time.monotonic() < wall:
        motors.command([dm.MitCommand(target, 0, 20, 0.5, 0), *(dm.MitCommand(q, 0, 10, 0.3, 0) for q in hold[1:])])
        time.sleep(0.01)
        settled = settled + 1 if abs(emulator.joint_positions()[0] - 0.9) < 0.05 else 0
    assert emulator.joint_positions()[0] == pytest.approx(0.9, abs=0.05)
    fb = motors.status[0].feedback
    assert fb.state is dm.MotorState.ENABLED and shoulder.from_motor(fb.q) == pytest.approx(0.9, abs=0.05)
    # a disabled motor applies no torque and is not moved by commands
    motors.special_all(dm.Special.DISABLE, ANSWER)
    assert motors.status[0].feedback.state is dm.MotorState.DISABLED
    assert emulator.motors[0].law() == (0.0, 0.0, 0.0, 0.0, 0.0)


def test_host_that_stops_commanding_trips_the_motor_watchdog(motors, emulator) -> None:
    motors.read_limits()
    motors.write_param(0, dm.Register.TIMEOUT, 1000)  # 50 ms
    motors.special_all(dm.Special.ENABLE, ANSWER)
    q = motors.status[0].feedback.q
    motors.command([dm.MitCommand(q, 0, 10, 0.3, 0)] * 3)
    last = time.monotonic()
    # Wait for the emulated motor itself, not a fixed sleep: an emulator thread stalled for the whole sleep would
    # answer the refresh below before its watchdog had looked (it handles queued frames first, as on a wire).
    while emulator.motors[0].fault is None and time.monotonic() - last < 10:
        time.sleep(0.005)
    assert time.monotonic() - last >= 0.05  # not before its 50 ms CAN timeout
    motors.refresh_all(ANSWER)
    assert motors.status[0].feedback.state is dm.MotorState.COMMUNICATION_LOST
    assert emulator.motors[0].law() == (0.0, 0.0, 0.0, 0.0, 0.0)  # torque off
    motors.special_all(dm.Special.CLEAR_FAULT, ANSWER)
    assert motors.status[0].feedback.state is dm.MotorState.DISABLED


def test_set_zero_makes_the_present_position_zero(motors) -> None:
    motors.read_limits()
    motors.refresh_all(ANSWER)
    assert abs(motors.status[0].feedback.q) > 0.1  # the home keyframe has the shoulder at 0.2 rad
    fresh = MotorBus(motors.transport, motors.status and tuple(s.config for s in motors.status))
    fresh.special_all(dm.Special.SET_ZERO, ANSWER)
    fresh.refresh_all(ANSWER)
    assert fresh.status[0].feedback.q == pytest.approx(0.0, abs=1e-3)


def test_slcan_frame_codec() -> None:
    msg = can.Message(arbitration_id=0x11, data=bytes.fromhex("1180008008002820"), is_extended_id=False)
    assert encode_frame(msg) == b"t01181180008008002820\r"
    back = decode_frame("t01181180008008002820")
    assert back.arbitration_id == 0x11 and bytes(back.data) == bytes(msg.data)
    ext = decode_frame("T1234567820102")
    assert ext.is_extended_id and ext.arbitration_id == 0x12345678 and bytes(ext.data) == b"\x01\x02"
    for bad in ("t01", "t0119", "tZZZ0", "t8001"):
        assert decode_frame(bad) is None


def test_slcan_adapter_speaks_lawicel() -> None:
    server = SlcanServer(0)
    try:
        with socket.create_connection((server.host, server.port), timeout=2) as s:

            def ask(cmd: bytes) -> bytes:
                s.sendall(cmd + b"\r")
                out = b""
                while not out.endswith((b"\r", b"\a")):
                    out += s.recv(64)
                return out

            assert ask(b"V") == b"V1013\r"
            assert ask(b"t0012AABB") == b"\a"  # channel closed: refused
            assert ask(b"S8") == b"\r" and server.bitrate == 1_000_000
            assert ask(b"O") == b"\r"
            assert ask(b"S6") == b"\a"  # no bitrate change while open
            assert ask(b"t0012AABB") == b"z\r"
            got = server.recv(1.0)
            assert got.arbitration_id == 0x001 and bytes(got.data) == b"\xaa\xbb"
            assert ask(b"F") == b"F00\r"
            assert ask(b"Q") == b"\a"
    finally:
        server.close()


def test_malformed_frames_do_not_stop_the_emulator(motors, emulator) -> None:
    t = motors.transport
    for arb, data in [(0x01, b""), (0x01, b"\x01\x02\x03"), (0x7FF, b"\x01"), (0x7FF, b"\x09\x00\x33"), (0x7FF, b"")]:
        t.send(arb, data)
    t.bus.send(can.Message(arbitration_id=0x01, is_extended_id=True, data=bytes(8)))
    t.bus.send(can.Message(arbitration_id=0x01, is_remote_frame=True, is_extended_id=False, dlc=8))
    time.sleep(0.05)
    assert motors.refresh_all(ANSWER) == {0, 1, 2} and emulator.errors == 0
    assert not any(m.enabled for m in emulator.motors)  # none of it enabled or moved a motor
