"""The Piper codec's refusals and hand-computed frames (no piper-sdk needed): limits, non-finite values, bad frames."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xr1cli.errors import HardwareError, SafetyError
from xr1cli.hardware.piper import feedback as pf
from xr1cli.hardware.piper import protocol as pp

LIMITS = pp.DOCUMENTED_LIMITS
EDGES_DEG = [(-150, 150), (0, 180), (-170, 0), (-100, 100), (-70, 70), (-120, 120)]  # the documented ones
AGILEX_DUAL = [(-2.6179, 2.6179), (0.0, 3.14), (-2.967, 0.0), (-1.745, 1.745), (-1.22, 1.22), (-2.09439, 2.09439)]


def test_hand_computed_frames() -> None:
    # J1 = 90 deg = 90000 = 0x00015F90; J2 = 0; J3 = -1 deg = -1000 = 0xFFFFFC18
    frames = pp.encode_joint_targets([math.pi / 2, 0.0, math.radians(-1), 0.0, 0.0, 0.0])
    assert frames[0] == (0x155, bytes.fromhex("00 01 5F 90 00 00 00 00"))
    assert frames[1] == (0x156, bytes.fromhex("FF FF FC 18 00 00 00 00"))
    assert pp.encode_mode(pp.ModeCommand(speed_percent=30)) == (0x151, bytes.fromhex("01 01 1E 00 00 00 00 00"))
    # 35 mm = 35000 = 0x88B8; 1.5 N·m = 1500 = 0x05DC; enable
    assert pp.encode_gripper(pp.GripperCommand(0.035, 1.5)) == (0x159, bytes.fromhex("00 00 88 B8 05 DC 01 00"))
    assert pp.encode_enable(pp.ALL_MOTORS, True) == (0x471, bytes.fromhex("07 02 00 00 00 00 00 00"))
    assert pp.encode_enable(pp.ALL_MOTORS_FF, False) == (0x471, bytes.fromhex("FF 01 00 00 00 00 00 00"))
    assert pp.encode_emergency(pp.Emergency.STOP) == (0x150, bytes.fromhex("01 00 00 00 00 00 00 00"))
    assert pp.encode_collision_levels([1, 2, 3, 4, 5, 6]) == (0x47A, bytes.fromhex("01 02 03 04 05 06 00 00"))


@pytest.mark.parametrize("joint", range(6))
def test_joint_edges_accepted_one_code_past_refused(joint: int) -> None:
    for side, step in ((0, -1), (1, 1)):
        q = [0.0, math.radians(90), math.radians(-90), 0.0, 0.0, 0.0]
        q[joint] = math.radians(EDGES_DEG[joint][side])
        frames = pp.encode_joint_targets(q)
        code = int.from_bytes(frames[joint // 2][1][4 * (joint % 2) : 4 * (joint % 2) + 4], "big", signed=True)
        assert code == EDGES_DEG[joint][side] * 1000
        q[joint] = (code + step) / pp.MDEG_PER_RAD
        with pytest.raises(pp.PiperRangeError, match=f"J{joint + 1} target .* is outside"):
            pp.encode_joint_targets(q)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_refused_never_clamped(bad: float) -> None:
    with pytest.raises(pp.PiperRangeError, match="non-finite J4 target"):
        pp.encode_joint_targets([0.0, 1.0, -1.0, bad, 0.0, 0.0])
    with pytest.raises(pp.PiperRangeError, match="non-finite gripper stroke"):
        pp.encode_gripper(pp.GripperCommand(bad))
    with pytest.raises(pp.PiperRangeError, match="non-finite gripper effort"):
        pp.encode_gripper(pp.GripperCommand(0.01, bad))
    with pytest.raises(pp.PiperRangeError, match="non-finite J1 angle"):
        pf.encode_joint_feedback([bad, 0, 0, 0, 0, 0])
    with pytest.raises(pp.PiperRangeError, match="must be finite"):
        LIMITS.narrowed(gripper=(0.0, bad))


def test_huge_finite_values_refused() -> None:
    # x * scale overflows to inf for these: refused like any value out of range, not an OverflowError
    with pytest.raises(pp.PiperRangeError, match="J1 target"):
        pp.encode_joint_targets([1e305, 1.0, -1.0, 0.0, 0.0, 0.0])
    with pytest.raises(pp.PiperRangeError, match="gripper stroke"):
        pp.encode_gripper(pp.GripperCommand(-1e305))
    with pytest.raises(pp.PiperRangeError, match="J2 angle"):
        pf.encode_joint_feedback([0.0, 1e305, 0.0, 0.0, 0.0, 0.0])


def _inside(x: float, scale: float, lo: int, hi: int) -> bool:
    return math.isfinite(x) and abs(x) < 1e9 and lo <= round(x * scale) <= hi


@settings(max_examples=200, deadline=None)
@given(
    st.tuples(
        *(
            st.one_of(
                st.floats(lo / pp.MDEG_PER_RAD, hi / pp.MDEG_PER_RAD),
                *(st.floats((e - 1.2) / pp.MDEG_PER_RAD, (e + 1.2) / pp.MDEG_PER_RAD) for e in (lo, hi)),  # edges
                st.floats(),
            )
            for lo, hi in LIMITS.joints_mdeg
        )
    ).map(list),
    st.one_of(st.floats(-1e-6, 0.070001), st.floats()),
)
def test_any_float_encodes_exactly_or_is_refused(q: list[float], stroke: float) -> None:
    """Whatever comes in: frames within half a code of it and inside the limits, or PiperRangeError, nothing else."""
    inside = [_inside(x, pp.MDEG_PER_RAD, lo, hi) for x, (lo, hi) in zip(q, LIMITS.joints_mdeg, strict=True)]
    if all(inside):
        back = [x for _, data in pp.encode_joint_targets(q) for x in pp.decode_joint_pair(data)]
        assert all(abs(x - b) <= 0.5 / pp.MDEG_PER_RAD + 1e-12 for x, b in zip(q, back, strict=True))
    else:
        with pytest.raises(pp.PiperRangeError):
            pp.encode_joint_targets(q)
    if _inside(stroke, pp.UM_PER_M, *LIMITS.gripper_um):
        data = pp.encode_gripper(pp.GripperCommand(stroke))[1]
        assert int.from_bytes(data[:4], "big", signed=True) == round(stroke * pp.UM_PER_M)
    else:
        with pytest.raises(pp.PiperRangeError):
            pp.encode_gripper(pp.GripperCommand(stroke))


def test_gripper_and_field_ranges() -> None:
    assert pp.encode_gripper(pp.GripperCommand(0.0, 0.0))[1][:6] == bytes(6)
    for cmd in (pp.GripperCommand(-1e-6), pp.GripperCommand(0.070001), pp.GripperCommand(0.01, -0.001)):
        with pytest.raises(pp.PiperRangeError, match="gripper"):
            pp.encode_gripper(cmd)
    bad = [
        lambda: pp.encode_mode(pp.ModeCommand(speed_percent=-1)),
        lambda: pp.encode_mode(pp.ModeCommand(hold_time=256)),
        lambda: pp.encode_mode(pp.ModeCommand(speed_percent=True)),  # a bool is not a speed
        lambda: pp.encode_mode(pp.ModeCommand(ctrl_mode=pp.CtrlMode.LINKAGE_TEACHING_INPUT)),
        lambda: pp.encode_enable(0, True),
        lambda: pp.encode_collision_levels([0, 0, 0, 0, 0, -1]),
        lambda: pp.encode_collision_levels([0] * 5),
        lambda: pp.encode_joint_targets([0.0] * 7),
        lambda: pf.encode_low_speed(pf.MotorLowSpeed(1, -0.1, 30, 30, pf.DriverFlag.ENABLED, 0.0)),
        lambda: pf.encode_low_speed(pf.MotorLowSpeed(1, 24.0, 30, 128, pf.DriverFlag.ENABLED, 0.0)),
        lambda: pf.encode_high_speed(pf.MotorHighSpeed(7, 0.0, 0.0, 0)),
        lambda: pf.encode_high_speed(pf.MotorHighSpeed(1, 32.768, 0.0, 0)),
    ]
    for build in bad:
        with pytest.raises(pp.PiperRangeError):
            build()


def test_narrower_limits() -> None:
    narrow = LIMITS.narrowed(joints=AGILEX_DUAL, gripper=(0.0, 0.05))
    assert narrow.joints_mdeg[1] == (0, 179_908)  # 3.14 rad = 179.9087 deg, rounded inwards
    assert narrow.gripper == (0.0, 0.05)
    with pytest.raises(pp.PiperRangeError, match="J2 target"):
        pp.encode_joint_targets([0.0, math.radians(179.95), -1.0, 0.0, 0.0, 0.0], narrow)
    pp.encode_joint_targets([0.0, math.radians(179.95), -1.0, 0.0, 0.0, 0.0])  # inside the documented ones
    with pytest.raises(pp.PiperRangeError, match="gripper stroke"):
        pp.encode_gripper(pp.GripperCommand(0.06), narrow)
    assert LIMITS.narrowed(joints=[(math.radians(lo), math.radians(hi)) for lo, hi in EDGES_DEG]) == LIMITS
    with pytest.raises(pp.PiperRangeError, match="J1 limits .* wider than the arm's \\[-150, 150\\] deg"):
        LIMITS.narrowed(joints=[(-2.7, 2.7), *AGILEX_DUAL[1:]])
    with pytest.raises(pp.PiperRangeError, match="wider"):
        narrow.narrowed(gripper=(0.0, 0.06))  # narrowing again cannot widen what was narrowed
    with pytest.raises(pp.PiperRangeError, match="lower is above upper"):
        LIMITS.narrowed(joints=[(0.5, 0.4), *AGILEX_DUAL[1:]])
    with pytest.raises(pp.PiperRangeError, match="6 joint limits"):
        LIMITS.narrowed(joints=AGILEX_DUAL[:5])


def test_bad_frames_refused() -> None:
    with pytest.raises(pp.PiperFrameError, match="8 bytes"):
        pf.decode_status(bytes(7))
    with pytest.raises(pp.PiperFrameError, match="unknown arm state 0x10"):
        pf.decode_status(bytes([1, 0x10, 1, 0, 0, 0, 0, 0]))
    with pytest.raises(pp.PiperFrameError, match="unknown control mode"):
        pf.decode_status(bytes([0x08, 0, 1, 0, 0, 0, 0, 0]))
    with pytest.raises(pp.PiperFrameError, match="not a motor high-speed"):
        pf.decode_high_speed(0x257, bytes(8))
    with pytest.raises(pp.PiperFrameError, match="not a motor low-speed"):
        pf.decode_low_speed(0x251, bytes(8))
    with pytest.raises(pp.PiperFrameError, match="not an enable command"):
        pp.decode_enable(bytes([1, 0x03, 0, 0, 0, 0, 0, 0]))
    with pytest.raises(pp.PiperFrameError, match="trajectory/teach"):
        pp.decode_emergency(bytes([0, 1, 0, 0, 0, 0, 0, 0]))
    with pytest.raises(pp.PiperFrameError, match="cannot be commanded"):
        pp.decode_mode(bytes([2, 1, 50, 0, 0, 0, 0, 0]))
    with pytest.raises(pp.PiperFrameError, match="set-zero"):
        pp.decode_gripper(bytes([0, 0, 0, 0, 0, 0, 1, 0x01]))
    with pytest.raises(pp.PiperFrameError, match="go above 8"):
        pp.decode_collision_levels(bytes([9, 0, 0, 0, 0, 0, 0, 0]))


def test_status_faults_name_joints() -> None:
    ok = pf.decode_status(bytes([1, 0, 1, 0, 0, 0, 0, 0]))
    assert not ok.is_fault and ok.ctrl_mode is pp.CtrlMode.CAN_COMMAND and ok.move_mode is pp.MoveMode.JOINT
    lost = pf.decode_status(bytes([1, 0x05, 1, 0, 0, 0, 0b000100, 0b100001]))
    assert lost.is_fault and lost.state is pf.ArmState.JOINT_COMMUNICATION_ERROR
    assert lost.joints_lost == (1, 6) and lost.joints_beyond_limit == (3,)
    assert pf.decode_status(bytes([1, 0x01, 1, 0, 0, 0, 0, 0])).state.is_fault  # emergency stop
    assert not pf.ArmState.TEACH_RECORD.is_fault
    assert pf.decode_status(bytes([1, 0, 1, 0, 0, 0, 0, 0xC0])).is_fault is False  # reserved bits 6-7 only
    low = pf.decode_low_speed(0x263, bytes.fromhex("00 F0 00 28 2D 50 00 00"))  # 24.0 V, 40/45 degC, enabled+collision
    assert (low.motor, low.voltage, low.driver_temperature, low.motor_temperature) == (3, 24.0, 40, 45)
    assert low.faults == pf.DriverFlag.COLLISION and low.flags & pf.DriverFlag.ENABLED


def test_error_types() -> None:
    assert issubclass(pp.PiperRangeError, SafetyError) and issubclass(pp.PiperRangeError, ValueError)
    assert issubclass(pp.PiperFrameError, HardwareError) and issubclass(pp.PiperFrameError, ValueError)
    assert pf.FEEDBACK_IDS.isdisjoint({0x150, 0x151, *pp.JOINT_TARGET_IDS, 0x159, 0x471, 0x477, 0x47A})
