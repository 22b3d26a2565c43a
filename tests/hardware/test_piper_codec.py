"""Our Piper codec against piper-sdk's own parser (``C_PiperParserV2``), frame for frame.

Every command is encoded by both and must give the same id and bytes; every feedback frame is decoded by both and
must give the same values. Values come from hypothesis (bounded examples), plus the documented edges. piper-sdk is
a dev dependency; without it these tests skip (test_piper_limits.py checks our own refusals without it).
"""

from __future__ import annotations

import math

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xr1cli.hardware.piper import feedback as pf
from xr1cli.hardware.piper import protocol as pp

sdk = pytest.importorskip(
    "piper_sdk.piper_msgs.msg_v2", reason="piper-sdk (the oracle) is not installed: pip install -e .[dev]"
)
from piper_sdk.protocol.protocol_v2.piper_protocol_v2 import C_PiperParserV2  # noqa: E402

PARSER = C_PiperParserV2()
T = sdk.ArmMsgType
bounded = settings(max_examples=150, deadline=None)
int32 = st.integers(-(2**31), 2**31 - 1)
raw8 = st.binary(min_size=8, max_size=8)


def sdk_encode(**fields: object) -> pp.Frame:
    """Encode one PiperMessage (its ``type_`` and the one sub-message named) with the SDK's parser."""
    msg = sdk.PiperMessage(**fields)
    tx = can.Message()
    assert PARSER.EncodeMessage(msg, tx), f"the SDK does not encode {fields['type_']}"
    return tx.arbitration_id, bytes(tx.data)


def sdk_decode(arbitration_id: int, data: bytes) -> object:
    msg = sdk.PiperMessage()
    assert PARSER.DecodeMessage(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False), msg)
    return msg


def mdeg_codes(limits: pp.PiperLimits = pp.DOCUMENTED_LIMITS) -> st.SearchStrategy[list[int]]:
    return st.tuples(*(st.integers(lo, hi) for lo, hi in limits.joints_mdeg)).map(list)


# -- commands: encode --------------------------------------------------------------------------------
@bounded
@given(
    st.sampled_from(sorted(pp.COMMANDABLE_CTRL_MODES)),
    st.sampled_from(list(pp.MoveMode)),
    st.integers(0, 100),
    st.sampled_from(list(pp.MitMode)),
    st.integers(0, 255),
    st.sampled_from(list(pp.Installation)),
)
def test_mode_command_matches_sdk(ctrl: int, move: int, speed: int, mit: int, hold: int, inst: int) -> None:
    cmd = pp.ModeCommand(pp.CtrlMode(ctrl), pp.MoveMode(move), speed, pp.MitMode(mit), hold, pp.Installation(inst))
    ours = pp.encode_mode(cmd)
    theirs = sdk_encode(
        type_=T.PiperMsgMotionCtrl_2,
        arm_motion_ctrl_2=sdk.ArmMsgMotionCtrl_2(ctrl, move, speed, mit, hold, inst),
    )
    assert ours == theirs
    back = sdk_decode(*ours).arm_motion_ctrl_2  # the SDK reads 0x151 too (a leader arm's output)
    assert (back.ctrl_mode, back.move_mode, back.move_spd_rate_ctrl, back.mit_mode, back.residence_time) == (
        ctrl,
        move,
        speed,
        mit,
        hold,
    )
    assert pp.decode_mode(ours[1]) == cmd


@bounded
@given(mdeg_codes())
def test_joint_targets_match_sdk(codes: list[int]) -> None:
    q = [c / pp.MDEG_PER_RAD for c in codes]
    ours = pp.encode_joint_targets(q)
    ctrl = sdk.ArmMsgJointCtrl(*codes)
    types = (T.PiperMsgJointCtrl_12, T.PiperMsgJointCtrl_34, T.PiperMsgJointCtrl_56)
    assert ours == tuple(sdk_encode(type_=t, arm_joint_ctrl=ctrl) for t in types)
    for k, (arb, data) in enumerate(ours):
        back = sdk_decode(arb, data).arm_joint_ctrl
        assert (getattr(back, f"joint_{2 * k + 1}"), getattr(back, f"joint_{2 * k + 2}")) == tuple(
            codes[2 * k : 2 * k + 2]
        )
        a, b = pp.decode_joint_pair(data)
        assert (round(a * pp.MDEG_PER_RAD), round(b * pp.MDEG_PER_RAD)) == tuple(codes[2 * k : 2 * k + 2])


@bounded
@given(st.integers(0, 70_000), st.integers(0, 5000), st.sampled_from(list(pp.GripperCode)), st.booleans())
def test_gripper_command_matches_sdk(stroke_um: int, effort_mnm: int, code: int, zero: bool) -> None:
    cmd = pp.GripperCommand(stroke_um / 1e6, effort_mnm / 1000, pp.GripperCode(code), zero)
    ours = pp.encode_gripper(cmd)
    set_zero = pp.SET_ZERO if zero else 0
    theirs = sdk_encode(
        type_=T.PiperMsgGripperCtrl, arm_gripper_ctrl=sdk.ArmMsgGripperCtrl(stroke_um, effort_mnm, code, set_zero)
    )
    assert ours == theirs
    back = sdk_decode(*ours).arm_gripper_ctrl
    assert (back.grippers_angle, back.grippers_effort, back.status_code, back.set_zero) == (
        stroke_um,
        effort_mnm,
        code,
        set_zero,
    )
    decoded = pp.decode_gripper(ours[1])
    assert round(decoded.stroke * 1e6) == stroke_um and round(decoded.effort * 1000) == effort_mnm
    assert (decoded.code, decoded.set_zero) == (code, zero)


@pytest.mark.parametrize("motor", [*range(1, 8), pp.ALL_MOTORS_FF])
@pytest.mark.parametrize("enable", [True, False])
def test_enable_matches_sdk(motor: int, enable: bool) -> None:
    ours = pp.encode_enable(motor, enable)
    flag = 0x02 if enable else 0x01
    theirs = sdk_encode(
        type_=T.PiperMsgMotorEnableDisableConfig, arm_motor_enable=sdk.ArmMsgMotorEnableDisableConfig(motor, flag)
    )
    assert ours == theirs
    assert pp.decode_enable(ours[1]) == (motor, enable)


@pytest.mark.parametrize("kind", list(pp.Emergency))
def test_emergency_matches_sdk(kind: pp.Emergency) -> None:
    ours = pp.encode_emergency(kind)
    assert ours == sdk_encode(type_=T.PiperMsgMotionCtrl_1, arm_motion_ctrl_1=sdk.ArmMsgMotionCtrl_1(int(kind), 0, 0))
    assert pp.decode_emergency(ours[1]) is kind


@bounded
@given(st.lists(st.integers(0, pp.COLLISION_LEVEL_MAX), min_size=6, max_size=6))
def test_collision_levels_match_sdk(levels: list[int]) -> None:
    ours = pp.encode_collision_levels(levels)
    theirs = sdk_encode(
        type_=T.PiperMsgCrashProtectionRatingConfig,
        arm_crash_protection_rating_config=sdk.ArmMsgCrashProtectionRatingConfig(*levels),
    )
    assert ours == theirs
    assert pp.decode_collision_levels(ours[1]) == tuple(levels)
    # the arm answers a query on 0x47B in the same layout; the SDK decodes that one
    answer = sdk_decode(pp.COLLISION_LEVEL_FEEDBACK_ID, ours[1]).arm_crash_protection_rating_feedback
    assert [getattr(answer, f"joint_{j}_protection_level") for j in range(1, 7)] == levels


def test_collision_query_matches_sdk() -> None:
    # SDK's defaults for the other fields: no parameter set, no 0x48X change, end load 0x03 = "invalid" (unchanged)
    theirs = sdk_encode(
        type_=T.PiperMsgParamEnquiryAndConfig,
        arm_param_enquiry_and_config=sdk.ArmMsgParamEnquiryAndConfig(param_enquiry=0x02),
    )
    assert pp.encode_collision_query() == theirs


# -- feedback: decode ---------------------------------------------------------------------------------
status_bytes = st.tuples(
    st.sampled_from(list(pp.CtrlMode)),
    st.sampled_from(list(pf.ArmState)),
    st.sampled_from(list(pp.MoveMode)),
    st.integers(0, 255),
    st.integers(0, 255),
    st.integers(0, 255),
    st.integers(0, 255),
    st.integers(0, 255),
).map(bytes)


@bounded
@given(status_bytes)
def test_status_matches_sdk(data: bytes) -> None:
    theirs = sdk_decode(pf.STATUS_ID, data).arm_status_msgs
    if data[3] > 7 or data[4] > 1:  # a teach or motion state the protocol does not define: the SDK says 0xFF
        assert 0xFF in (int(theirs.teach_status), int(theirs.motion_status))
        with pytest.raises(pp.PiperFrameError, match="unknown (teach|motion) state"):
            pf.decode_status(data)
        return
    ours = pf.decode_status(data)
    assert (int(theirs.ctrl_mode), int(theirs.arm_status), int(theirs.mode_feed)) == (
        ours.ctrl_mode,
        ours.state,
        ours.move_mode,
    )
    assert (ours.teach_state, ours.motion_state) == (data[3], data[4])
    assert int(theirs.teach_status) == (data[3] if data[3] <= 7 else 0xFF)  # the SDK maps unknown codes to 0xFF
    assert int(theirs.motion_status) == (data[4] if data[4] <= 1 else 0xFF)
    assert theirs.trajectory_num == ours.trajectory_point
    assert theirs.err_code == ours.limit_bits << 8 | ours.comm_bits
    err = theirs.err_status
    for j in range(1, 7):
        assert getattr(err, f"joint_{j}_angle_limit") == (j in ours.joints_beyond_limit)
        assert getattr(err, f"communication_status_joint_{j}") == (j in ours.joints_lost)
    assert pf.encode_status(ours) == (pf.STATUS_ID, data)


@bounded
@given(int32, int32, st.sampled_from(range(3)))
def test_joint_feedback_matches_sdk(a: int, b: int, k: int) -> None:
    arb = pf.JOINT_FEEDBACK_IDS[k]
    data = a.to_bytes(4, "big", signed=True) + b.to_bytes(4, "big", signed=True)
    theirs = sdk_decode(arb, data).arm_joint_feedback
    qa, qb = pp.decode_joint_pair(data)
    assert (round(qa * pp.MDEG_PER_RAD), round(qb * pp.MDEG_PER_RAD)) == (
        getattr(theirs, f"joint_{2 * k + 1}"),
        getattr(theirs, f"joint_{2 * k + 2}"),
    )
    q = [0.0] * 6
    q[2 * k], q[2 * k + 1] = qa, qb
    assert pf.encode_joint_feedback(q)[k] == (arb, data)


@bounded
@given(raw8)
def test_gripper_feedback_matches_sdk(data: bytes) -> None:
    ours = pf.decode_gripper_feedback(data)
    theirs = sdk_decode(pf.GRIPPER_FEEDBACK_ID, data).gripper_feedback
    assert round(ours.stroke * 1e6) == theirs.grippers_angle
    assert round(ours.effort * 1000) == theirs.grippers_effort
    assert int(ours.flags) == theirs.status_code
    s, f = theirs.foc_status, pf.GripperFlag
    assert (s.voltage_too_low, s.motor_overheating, s.driver_overcurrent, s.driver_overheating) == tuple(
        bool(ours.flags & x)
        for x in (f.VOLTAGE_LOW, f.MOTOR_OVER_TEMPERATURE, f.OVER_CURRENT, f.DRIVER_OVER_TEMPERATURE)
    )
    assert (s.sensor_status, s.driver_error_status, s.driver_enable_status, s.homing_status) == tuple(
        bool(ours.flags & x) for x in (f.SENSOR_ERROR, f.DRIVER_ERROR, f.ENABLED, f.ZEROED)
    )
    assert pf.encode_gripper_feedback(ours) == (pf.GRIPPER_FEEDBACK_ID, data[:7] + b"\x00")  # D7 reserved


@bounded
@given(raw8, st.integers(1, 6))
def test_high_speed_matches_sdk(data: bytes, motor: int) -> None:
    arb = pf.HIGH_SPEED_IDS[motor - 1]
    ours = pf.decode_high_speed(arb, data)
    theirs = getattr(sdk_decode(arb, data), f"arm_high_spd_feedback_{motor}")
    assert ours.motor == motor and theirs.can_id == arb
    assert round(ours.speed * 1000) == theirs.motor_speed
    assert round(ours.current * 1000) == theirs.current
    assert ours.position_raw == theirs.pos
    assert ours.effort == pytest.approx(theirs.cal_effort() / 1000, rel=1e-12, abs=1e-12)
    assert pf.encode_high_speed(ours) == (arb, data)


@bounded
@given(raw8, st.integers(1, 6))
def test_low_speed_matches_sdk(data: bytes, motor: int) -> None:
    arb = pf.LOW_SPEED_IDS[motor - 1]
    ours = pf.decode_low_speed(arb, data)
    theirs = getattr(sdk_decode(arb, data), f"arm_low_spd_feedback_{motor}")
    assert round(ours.voltage * 10) == theirs.vol
    assert (ours.driver_temperature, ours.motor_temperature) == (theirs.foc_temp, theirs.motor_temp)
    assert int(ours.flags) == theirs.foc_status_code
    assert round(ours.bus_current * 1000) == theirs.bus_current
    s, f = theirs.foc_status, pf.DriverFlag
    assert (s.collision_status, s.driver_error_status, s.driver_enable_status, s.stall_status) == tuple(
        bool(ours.flags & x) for x in (f.COLLISION, f.DRIVER_ERROR, f.ENABLED, f.STALL)
    )
    assert (s.voltage_too_low, s.motor_overheating, s.driver_overcurrent, s.driver_overheating) == tuple(
        bool(ours.flags & x)
        for x in (f.VOLTAGE_LOW, f.MOTOR_OVER_TEMPERATURE, f.OVER_CURRENT, f.DRIVER_OVER_TEMPERATURE)
    )
    assert pf.encode_low_speed(ours) == (arb, data)


# -- edges and out-of-range: where the SDK refuses, we refuse; we also refuse what it would send ----------
def test_documented_edges_match_sdk() -> None:
    for corner in (0, 1):
        codes = [lims[corner] for lims in pp.DOCUMENTED_LIMITS.joints_mdeg]
        q = [math.radians(c / 1000) for c in codes]  # the edge given in degrees, as documented
        ctrl = sdk.ArmMsgJointCtrl(*codes)
        assert pp.encode_joint_targets(q)[0] == sdk_encode(type_=T.PiperMsgJointCtrl_12, arm_joint_ctrl=ctrl)
    assert pp.encode_gripper(pp.GripperCommand(0.07, 5.0)) == sdk_encode(
        type_=T.PiperMsgGripperCtrl, arm_gripper_ctrl=sdk.ArmMsgGripperCtrl(70_000, 5000, 0x01, 0)
    )


def test_out_of_range_refused_by_both() -> None:
    cases = [
        (
            lambda: sdk.ArmMsgMotionCtrl_2(move_spd_rate_ctrl=101),
            lambda: pp.encode_mode(pp.ModeCommand(speed_percent=101)),
        ),
        (
            lambda: sdk.ArmMsgMotionCtrl_2(ctrl_mode=0x02),
            lambda: pp.encode_mode(pp.ModeCommand(ctrl_mode=pp.CtrlMode.TEACHING)),
        ),
        (
            lambda: sdk.ArmMsgGripperCtrl(grippers_effort=5001),
            lambda: pp.encode_gripper(pp.GripperCommand(0.01, 5.001)),
        ),
        (lambda: sdk.ArmMsgMotorEnableDisableConfig(motor_num=8), lambda: pp.encode_enable(8, True)),
        (lambda: sdk.ArmMsgMotionCtrl_1(emergency_stop=3), lambda: pp.encode_emergency(3)),  # type: ignore[arg-type]
        (
            lambda: sdk_encode(type_=T.PiperMsgJointCtrl_12, arm_joint_ctrl=sdk.ArmMsgJointCtrl(2**31, 0)),
            lambda: pf.encode_joint_feedback([2**31 / pp.MDEG_PER_RAD, 0, 0, 0, 0, 0]),
        ),
    ]
    for theirs, ours in cases:
        with pytest.raises((ValueError, OverflowError)):
            theirs()
        with pytest.raises(pp.PiperRangeError):
            ours()


def test_sdk_parser_sends_what_we_refuse() -> None:
    """The SDK's parser puts a joint target past the documented limit, or a collision level of 9, on the wire
    (its interface clamps joints to limits it can be told to widen); our codec refuses both."""
    past = pp.DOCUMENTED_LIMITS.joints_mdeg[0][1] + 1
    arb, data = sdk_encode(type_=T.PiperMsgJointCtrl_12, arm_joint_ctrl=sdk.ArmMsgJointCtrl(past, 0))
    assert arb == 0x155 and int.from_bytes(data[:4], "big", signed=True) == past
    with pytest.raises(pp.PiperRangeError, match="J1 target"):
        pp.encode_joint_targets([past / pp.MDEG_PER_RAD, 0, 0, 0, 0, 0])
    levels = sdk.ArmMsgCrashProtectionRatingConfig(9, 0, 0, 0, 0, 0)
    assert sdk_encode(type_=T.PiperMsgCrashProtectionRatingConfig, arm_crash_protection_rating_config=levels)[1][0] == 9
    with pytest.raises(pp.PiperRangeError, match="J1 collision level"):
        pp.encode_collision_levels([9, 0, 0, 0, 0, 0])
