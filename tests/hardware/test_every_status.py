"""Every status bit and state of Piper and Damiao feedback, walked by a table, and the driver's reaction to each.

Each row feeds a running driver healthy feedback, then the row's frame twice in a row (a fault is believed on two
frames: one corrupted frame is not the hardware's word), and asserts the line the driver trips with, or that it
does not trip. A state the protocol does not define is named, never read as silence or as "normal". No bus, no
threads: the drivers' decoding and checks alone (the emulator tests cover the wire).
"""

from __future__ import annotations

import struct
from types import SimpleNamespace

import can
import numpy as np
import pytest

from xr1cli.hardware.config import load_hardware
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.damiao.driver import DamiaoDriver
from xr1cli.hardware.damiao.motorbus import MotorBus
from xr1cli.hardware.piper import feedback as pf
from xr1cli.hardware.piper import protocol as pp
from xr1cli.hardware.robot.drivers import bus_keys, make_drivers
from xr1cli.robots.description import load_robot

NOW = 100.0  # [s] the feedback's clock
SILENT_CYCLES = 5


# -- Piper -----------------------------------------------------------------------------------------
def _status(state: int = 0, ctrl: int = 1, move: int = 1, teach: int = 0, motion: int = 0, limit: int = 0,
            comm: int = 0) -> pp.Frame:  # fmt: skip
    return pf.STATUS_ID, bytes([ctrl, state, move, teach, motion, 0, limit, comm])


def _gripper(flags: int = int(pf.GripperFlag.ENABLED | pf.GripperFlag.ZEROED)) -> pp.Frame:
    return pf.GRIPPER_FEEDBACK_ID, struct.pack(">ihBx", 30_000, 0, flags)


def _low(motor: int, flags: int = int(pf.DriverFlag.ENABLED), temperature: int = 35) -> pp.Frame:
    return pf.encode_low_speed(pf.MotorLowSpeed(motor, 24.0, temperature, 30, pf.DriverFlag(flags), 0.0))


def _healthy() -> list[pp.Frame]:
    q = [0.0, 0.5, -0.5, 0.0, 0.0, 0.0]
    return [_status(), *pf.encode_joint_feedback(q), _gripper(), *(_low(m) for m in range(1, 7))]


@pytest.fixture(scope="module")
def piper_setup():
    magic = load_robot("agilex_dual")
    hw = load_hardware(magic)
    return magic, hw


@pytest.fixture
def piper(piper_setup):
    magic, hw = piper_setup
    d = make_drivers(magic, hw, bus_keys(hw))[0]
    d._running = True
    return d


def _feed(d, frames: list[pp.Frame], t: float) -> None:
    for arb, data in frames:
        d.fb.take(arb, data, t)


def piper_reaction(d, frame: pp.Frame | list[pp.Frame], times: int = 2) -> str | None:
    """Healthy feedback twice, then ``frame`` (with healthy feedback of every other kind) ``times`` times."""
    frames = frame if isinstance(frame, list) else [frame]
    ids = {arb for arb, _ in frames}
    t = NOW
    for _ in range(2):
        _feed(d, _healthy(), t)
        t += 0.005
    for _ in range(times):
        _feed(d, [f for f in _healthy() if f[0] not in ids] + frames, t)
        t += 0.005
    d._silent = 0
    fault = d.check(t, SILENT_CYCLES)
    return None if fault is None else fault.reason


ARM_STATES = [
    (
        s,
        None
        if s in (pf.ArmState.NORMAL, pf.ArmState.TEACH_RECORD, pf.ArmState.TEACH_EXECUTE, pf.ArmState.TEACH_PAUSE)
        else f"arm 'left' reports {s.name}",
    )  # fmt: skip
    for s in pf.ArmState
]


@pytest.mark.parametrize(("state", "expected"), ARM_STATES, ids=[s.name for s, _ in ARM_STATES])
def test_every_arm_state(piper, state: pf.ArmState, expected: str | None) -> None:
    assert piper_reaction(piper, _status(state=state)) == expected


@pytest.mark.parametrize(
    ("byte", "field", "expected"),
    [
        (1, 0x10, "unknown arm state 0x10"),  # the first state past the defined ones
        (1, 0x80, "unknown arm state 0x80"),
        (1, 0xFF, "unknown arm state 0xFF"),
        (0, 0x08, "unknown control mode 0x08"),
        (2, 0x06, "unknown move mode 0x06"),
        (3, 0x08, "unknown teach state 0x08"),
        (4, 0x02, "unknown motion state 0x02"),
        (4, 0x80, "unknown motion state 0x80"),
    ],
)
def test_an_undefined_status_is_named(piper, byte: int, field: int, expected: str) -> None:
    data = bytearray(_status()[1])
    data[byte] = field
    frame = (pf.STATUS_ID, bytes(data))
    assert piper_reaction(piper, frame) == f"arm 'left' reports an undefined status ({expected})"
    assert piper_reaction(piper, frame, times=1) is None  # one such frame: corruption, not the arm's word


@pytest.mark.parametrize("mode", [m for m in pp.CtrlMode if m is not pp.CtrlMode.CAN_COMMAND], ids=lambda m: m.name)
def test_every_other_control_mode_while_running(piper, mode: pp.CtrlMode) -> None:
    assert piper_reaction(piper, _status(ctrl=mode)) == (
        f"arm 'left' reports {mode.name} mode, move JOINT: not following xr1's commands (CAN command mode, joint moves)"
    )


@pytest.mark.parametrize("move", [m for m in pp.MoveMode if m is not pp.MoveMode.JOINT], ids=lambda m: m.name)
def test_every_other_move_mode_while_running(piper, move: pp.MoveMode) -> None:
    assert piper_reaction(piper, _status(move=move)) == (
        f"arm 'left' reports CAN_COMMAND mode, move {move.name}: not following xr1's commands (CAN command mode, "
        "joint moves)"
    )


@pytest.mark.parametrize("teach", range(8))
@pytest.mark.parametrize("motion", [0, 1])
def test_every_teach_and_motion_state_is_not_a_fault(piper, teach: int, motion: int) -> None:
    assert piper_reaction(piper, _status(teach=teach, motion=motion)) is None


@pytest.mark.parametrize("joint", range(1, 7))
def test_every_limit_and_communication_bit(piper, joint: int) -> None:
    name = f"left_joint{joint}"
    bit = 1 << (joint - 1)
    assert piper_reaction(piper, _status(state=pf.ArmState.NORMAL, limit=bit)) == (
        f"arm 'left': joint {joint} ('{name}') beyond its limit (arm state NORMAL)"
    )
    assert piper_reaction(piper, _status(state=pf.ArmState.JOINT_COMMUNICATION_ERROR, comm=bit)) == (
        f"arm 'left': joint {joint} ('{name}') lost to the controller (arm state JOINT_COMMUNICATION_ERROR)"
    )


def test_reserved_limit_and_communication_bits_are_not_faults(piper) -> None:
    assert piper_reaction(piper, _status(limit=0xC0, comm=0xC0)) is None


DRIVER_BITS = [f for f in pf.DriverFlag if f is not pf.DriverFlag.ENABLED]


@pytest.mark.parametrize("flag", DRIVER_BITS, ids=lambda f: f.name)
@pytest.mark.parametrize("joint", [1, 6])
def test_every_driver_status_bit(piper, flag: pf.DriverFlag, joint: int) -> None:
    frame = _low(joint, int(pf.DriverFlag.ENABLED | flag))
    assert piper_reaction(piper, frame) == f"arm 'left': joint {joint} ('left_joint{joint}') driver reports {flag.name}"
    assert piper_reaction(piper, frame, times=1) is None


@pytest.mark.parametrize("joint", range(1, 7))
def test_a_joint_that_loses_enable(piper, joint: int) -> None:
    assert piper_reaction(piper, _low(joint, 0)) == (
        f"arm 'left': joint {joint} ('left_joint{joint}') is disabled (power loss or reset?)"
    )


def test_a_hot_joint_driver(piper) -> None:
    assert piper_reaction(piper, _low(3, temperature=79)) is None
    assert piper_reaction(piper, _low(3, temperature=80)) == "arm 'left': joint 3 ('left_joint3') is hot (80 degC)"


GRIPPER_BITS = [f for f in pf.GripperFlag if f in pf.GRIPPER_FAULTS]


@pytest.mark.parametrize("flag", GRIPPER_BITS, ids=lambda f: f.name)
def test_every_gripper_status_bit(piper, flag: pf.GripperFlag) -> None:
    frame = _gripper(int(pf.GripperFlag.ENABLED | pf.GripperFlag.ZEROED | flag))
    assert piper_reaction(piper, frame) == f"arm 'left': gripper ('left_gripper') reports {flag.name}"
    assert piper_reaction(piper, frame, times=1) is None


def test_a_gripper_that_loses_enable(piper) -> None:
    frame = _gripper(int(pf.GripperFlag.ZEROED))
    assert piper_reaction(piper, frame) == "arm 'left': gripper ('left_gripper') is disabled (power loss or reset?)"
    assert piper_reaction(piper, frame, times=1) is None


def test_the_zeroed_bit_is_not_a_fault(piper) -> None:
    assert piper_reaction(piper, _gripper(int(pf.GripperFlag.ENABLED))) is None


def test_disabled_motors_are_no_fault_before_the_arm_runs(piper) -> None:
    piper._running = False  # bring-up: the motors are off until the enable
    assert piper_reaction(piper, [_low(2, 0), _gripper(0)]) is None


# -- the decoders: every documented range, one field at a time ---------------------------------------
@pytest.mark.parametrize(
    ("decode", "data", "match"),
    [
        (pf.decode_status, bytes([0x08, 0, 1, 0, 0, 0, 0, 0]), "unknown control mode 0x08"),
        (pf.decode_status, bytes([1, 0x10, 1, 0, 0, 0, 0, 0]), "unknown arm state 0x10"),
        (pf.decode_status, bytes([1, 0, 0x06, 0, 0, 0, 0, 0]), "unknown move mode 0x06"),
        (pf.decode_status, bytes([1, 0, 1, 0x08, 0, 0, 0, 0]), "unknown teach state 0x08"),
        (pf.decode_status, bytes([1, 0, 1, 0, 0x80, 0, 0, 0]), "unknown motion state 0x80"),
        (pp.decode_gripper, struct.pack(">iHBB", 10_000, 0x8000, 1, 0), "effort 32.768 N·m is above 5 N·m"),
        (pp.decode_gripper, struct.pack(">iHBB", 10_000, 5001, 1, 0), "effort 5.001 N·m is above 5 N·m"),
        (pp.decode_gripper, struct.pack(">iHBB", 10_000, 1000, 4, 0), "unknown gripper code 0x04"),
        (pp.decode_gripper, struct.pack(">iHBB", 10_000, 1000, 1, 0x01), "set-zero byte 0x01"),
        (pp.decode_mode, bytes([0x02, 1, 50, 0, 0, 0, 0, 0]), "control mode 0x02 cannot be commanded"),
        (pp.decode_mode, bytes([1, 0x06, 50, 0, 0, 0, 0, 0]), "unknown move mode 0x06"),
        (pp.decode_mode, bytes([1, 1, 101, 0, 0, 0, 0, 0]), "speed 101 % is above 100"),
        (pp.decode_mode, bytes([1, 1, 50, 0x01, 0, 0, 0, 0]), "unknown MIT mode 0x01"),
        (pp.decode_mode, bytes([1, 1, 50, 0, 0, 0x04, 0, 0]), "unknown installation 0x04"),
        (pp.decode_emergency, bytes([0x03, 0, 0, 0, 0, 0, 0, 0]), "unknown emergency code 0x03"),
        (pp.decode_enable, bytes([0x08, 0x02, 0, 0, 0, 0, 0, 0]), "0x471 motor 0x08"),
        (pp.decode_enable, bytes([0x01, 0x03, 0, 0, 0, 0, 0, 0]), "flag 0x03"),
        (pp.decode_collision_levels, bytes([9, 0, 0, 0, 0, 0, 0, 0]), "go above 8"),
    ],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_a_decoder_refuses_what_the_protocol_rules_out(decode, data: bytes, match: str) -> None:
    with pytest.raises(pp.PiperFrameError, match=match):
        decode(data)


def test_the_documented_edges_still_decode() -> None:
    assert pp.decode_gripper(struct.pack(">iHBB", 70_000, 5000, 1, 0)).effort == 5.0
    s = pf.decode_status(bytes([1, 0x0F, 5, 7, 1, 255, 0x3F, 0x3F]))
    assert (s.state, s.teach_state, s.motion_state) == (pf.ArmState.BRAKE_RESISTOR_OVER_TEMPERATURE, 7, 1)


# -- Damiao ----------------------------------------------------------------------------------------
@pytest.fixture
def damiao():
    ur5e = load_robot("ur5e")
    hw = load_hardware(ur5e)
    d = make_drivers(ur5e, hw, bus_keys(hw))[0]
    assert isinstance(d, DamiaoDriver)
    clock = SimpleNamespace(now=NOW)
    d.bus = MotorBus(SimpleNamespace(), hw.motors, 0.025, clock=lambda: clock.now)  # type: ignore[arg-type]
    for s in d.bus.status:
        s.feedback = dm.Feedback(s.config.can_id & 0xF, dm.MotorState.ENABLED, 0.0, 0.0, 0.0, 30, 30)
        s.last_seen = s.last_heard = NOW
    return d


def damiao_reaction(d: DamiaoDriver, motor: int, nibble: int, times: int = 2) -> str | None:
    s = d.bus.status[motor]  # type: ignore[union-attr]
    for _ in range(times):
        data = bytearray(dm.pack_feedback(s.feedback, s.limits))  # type: ignore[arg-type]
        data[0] = nibble << 4 | (s.config.can_id & 0xF)
        try:
            fb = dm.unpack_feedback(bytes(data), s.limits)
        except ValueError:
            d.bus._accept(can.Message(arbitration_id=s.config.master_id, data=bytes(data)))  # type: ignore[union-attr]
        else:
            s.feedback = fb
    fault = d.check(NOW, SILENT_CYCLES)
    return None if fault is None else fault.reason


@pytest.mark.parametrize("nibble", range(16), ids=lambda n: f"0x{n:X}")
def test_every_damiao_state_nibble(damiao, nibble: int) -> None:
    joint = damiao.motors[2].joint
    reaction = damiao_reaction(damiao, 2, nibble)
    if nibble == dm.MotorState.ENABLED:
        assert reaction is None
    elif nibble == dm.MotorState.DISABLED:
        assert reaction == f"motor '{joint}' is disabled (power loss or reset?)"
    elif nibble in dm.MotorState._value2member_map_:
        assert reaction == f"motor '{joint}' reports {dm.MotorState(nibble).name}"
    else:
        assert reaction == f"motor '{joint}' reports an undefined state (unknown motor state 0x{nibble:X})"


def test_one_undefined_damiao_reply_is_not_a_fault(damiao) -> None:
    assert damiao_reaction(damiao, 0, 0x5, times=1) is None
    assert damiao.bus.status[0].undefined_state == 1
    assert np.isfinite(damiao.bus.status[0].feedback.q)


def test_hw_check_names_an_undefined_status(piper_setup) -> None:
    from xr1cli.hardware.emulation.piper_controller import PiperArmEmulator, PiperFaults
    from xr1cli.hardware.piper.bench import piper_check

    magic, hw = piper_setup
    arm = hw.piper_arms[0]
    bus = arm.bus.with_overrides(interface="virtual", channel="every-status-check")
    with PiperArmEmulator(q0=(0.0, 0.5, -0.5, 0.0, 0.0, 0.0), faults=PiperFaults(raw_state=0x10)) as emu:
        emu.start_virtual("every-status-check")
        report = piper_check(magic, arm, bus)
    assert report.answered and report.problems == ("reports an undefined status (unknown arm state 0x10)",)
