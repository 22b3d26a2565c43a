"""The AgileX Piper arm protocol over classic CAN, commands side: pure frame packing and decoding, no I/O.

A Piper arm has its own controller: one 1 Mbit/s bus per arm, 11-bit ids, DLC 8, every field big-endian two's
complement. Layouts read from piper-sdk 0.6.2 (``C_PiperParserV2`` and ``piper_msgs/msg_v2``), which the tests
use as an oracle. Commands (host -> arm):

- 0x150 motion control 1: D0 emergency stop (0x00 none, 0x01 stop, 0x02 resume; the SDK's ``ResetPiper`` sends
  0x02 and documents it as "the arm loses power and falls, errors cleared"), D1 trajectory control, D2 drag-teach
  control (xr1 sends 0 in both), D3-D7 zero.
- 0x151 motion control 2: D0 control mode (0x00 standby, 0x01 CAN command, 0x03 Ethernet, 0x04 Wi-Fi, 0x07
  offline trajectory), D1 move mode (0x00 P, 0x01 J = joint, 0x02 L, 0x03 C, 0x04 M, 0x05 CPV), D2 speed
  0..100 [%], D3 0x00 position-velocity / 0xAD MIT / 0xFF invalid, D4 offline-trajectory hold time 0..255 [s],
  D5 installation (0x00 unchanged, 0x01 upright, 0x02 left side, 0x03 right side), D6-D7 zero.
- 0x155 / 0x156 / 0x157 joint targets J1,J2 / J3,J4 / J5,J6: two int32 [0.001 deg] (D0-D3, D4-D7).
- 0x159 gripper: D0-D3 stroke int32 [0.001 mm]; D4-D5 effort uint16 [0.001 N·m], 0..5000; D6 code (0x00
  disable, 0x01 enable, 0x02 disable + clear error, 0x03 enable + clear error); D7 0xAE = set zero here, else 0.
- 0x471 enable / disable: D0 motor, D1 0x01 disable / 0x02 enable. D0 1-6 is one joint; the SDK contradicts
  itself on the rest: its message class says 7 = the gripper and 0xFF = all motors, its interface says 7 = all
  motors and ``EnablePiper``/``DisablePiper`` send 7. xr1 sends 7 for "all" (what the SDK's users run).
- 0x47A collision protection level per joint: D0-D5 J1..J6, 0..8 (0 = no collision detection).
- 0x477 parameter query: D0 0x02 asks for the collision levels (answered on 0x47B, the same layout as 0x47A);
  D4 must be 0x03 ("end load: invalid" = unchanged) or the query also sets the end load.

Feedback frames (arm -> host) live in :mod:`xr1cli.hardware.piper.feedback`, the field codes, limits and errors
both use in :mod:`xr1cli.hardware.piper.fields` (their names are also this module's, so one import gives a
caller the whole command side).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass

from xr1cli.hardware.piper.fields import (
    ALL_MOTORS,
    ALL_MOTORS_FF,
    BITRATE,
    COLLISION_LEVEL_MAX,
    COMMANDABLE_CTRL_MODES,
    DOCUMENTED_LIMITS,
    GRIPPER_EFFORT_MAX,
    INT32,
    MDEG_PER_RAD,
    N_JOINTS,
    SET_ZERO,
    UM_PER_M,
    CtrlMode,
    Emergency,
    Frame,
    GripperCode,
    Installation,
    MitMode,
    MoveMode,
    PiperFrameError,
    PiperLimits,
    PiperRangeError,
    check_code,
    check_int,
    decode_enum,
    eight_bytes,
    finite_code,
)

__all__ = [
    "ALL_MOTORS", "ALL_MOTORS_FF", "BITRATE", "COLLISION_LEVEL_FEEDBACK_ID", "COLLISION_LEVEL_ID", "COLLISION_LEVEL_MAX",
    "COMMANDABLE_CTRL_MODES", "DOCUMENTED_LIMITS", "EMERGENCY_ID", "ENABLE_ID", "GRIPPER_EFFORT_MAX", "GRIPPER_ID",
    "INT32", "JOINT_TARGET_IDS", "MDEG_PER_RAD", "MODE_ID", "N_JOINTS", "PARAM_QUERY_ID", "SET_ZERO", "UM_PER_M",
    "CtrlMode", "Emergency", "Frame", "GripperCode", "GripperCommand", "Installation", "MitMode", "ModeCommand",
    "MoveMode", "PiperFrameError", "PiperLimits", "PiperRangeError", "check_int", "decode_collision_levels",
    "decode_emergency", "decode_enable", "decode_enum", "decode_gripper", "decode_joint_pair", "decode_mode",
    "eight_bytes", "encode_collision_levels", "encode_collision_query", "encode_emergency", "encode_enable",
    "encode_gripper", "encode_joint_targets", "encode_mode", "finite_code", "motion_command",
]  # fmt: skip

EMERGENCY_ID = 0x150
MODE_ID = 0x151
JOINT_TARGET_IDS = (0x155, 0x156, 0x157)  # J1/J2, J3/J4, J5/J6
GRIPPER_ID = 0x159
ENABLE_ID = 0x471
PARAM_QUERY_ID = 0x477
COLLISION_LEVEL_ID = 0x47A
COLLISION_LEVEL_FEEDBACK_ID = 0x47B


@dataclass(frozen=True)
class ModeCommand:
    """0x151. The default is what xr1 drives with: CAN command mode, joint moves, position-velocity control."""

    ctrl_mode: CtrlMode = CtrlMode.CAN_COMMAND
    move_mode: MoveMode = MoveMode.JOINT
    speed_percent: int = 50  # [%] 0..100
    mit_mode: MitMode = MitMode.POSITION_VELOCITY
    hold_time: int = 0  # [s] 0..255, offline trajectory points only
    installation: Installation = Installation.UNCHANGED


@dataclass(frozen=True)
class GripperCommand:
    """0x159."""

    stroke: float  # [m] jaw opening
    effort: float = 1.0  # [N·m] 0..5
    code: GripperCode = GripperCode.ENABLE
    set_zero: bool = False


# -- 0x150 -----------------------------------------------------------------------------------------
def encode_emergency(kind: Emergency) -> Frame:
    """0x150 with only the emergency code set (no trajectory or teach command)."""
    return EMERGENCY_ID, bytes([check_code(kind, Emergency, "emergency code"), 0, 0, 0, 0, 0, 0, 0])


def decode_emergency(data: bytes) -> Emergency:
    """0x150 -> its emergency code. A frame that also carries trajectory or teach commands is refused."""
    data = eight_bytes(data, "motion control 1")
    if any(data[1:3]):
        raise PiperFrameError(f"0x150 carries trajectory/teach commands ({data[1]:#04x}, {data[2]:#04x})")
    return decode_enum(Emergency, data[0], "emergency code")  # type: ignore[return-value]


# -- 0x151 -----------------------------------------------------------------------------------------
def encode_mode(cmd: ModeCommand) -> Frame:
    """0x151. Raises PiperRangeError on a mode that cannot be commanded or a field out of range."""
    return MODE_ID, bytes(
        [
            check_code(cmd.ctrl_mode, COMMANDABLE_CTRL_MODES, "control mode"),
            check_code(cmd.move_mode, MoveMode, "move mode"),
            check_int(cmd.speed_percent, 0, 100, "speed [%]"),
            check_code(cmd.mit_mode, MitMode, "MIT mode"),
            check_int(cmd.hold_time, 0, 255, "hold time [s]"),
            check_code(cmd.installation, Installation, "installation"),
            0,
            0,
        ]
    )


def decode_mode(data: bytes) -> ModeCommand:
    """0x151 (what a host sent, or a leader arm's own output) -> ModeCommand."""
    data = eight_bytes(data, "motion control 2")
    if data[0] not in COMMANDABLE_CTRL_MODES:
        raise PiperFrameError(f"0x151 control mode 0x{data[0]:02X} cannot be commanded")
    if data[2] > 100:
        raise PiperFrameError(f"0x151 speed {data[2]} % is above 100")
    return ModeCommand(
        ctrl_mode=CtrlMode(data[0]),
        move_mode=decode_enum(MoveMode, data[1], "move mode"),  # type: ignore[arg-type]
        speed_percent=data[2],
        mit_mode=decode_enum(MitMode, data[3], "MIT mode"),  # type: ignore[arg-type]
        hold_time=data[4],
        installation=decode_enum(Installation, data[5], "installation"),  # type: ignore[arg-type]
    )


# -- 0x155-0x157 -----------------------------------------------------------------------------------
def encode_joint_targets(q: Sequence[float], limits: PiperLimits = DOCUMENTED_LIMITS) -> tuple[Frame, ...]:
    """Six joint targets [rad] -> the three frames 0x155, 0x156, 0x157.

    Raises:
        PiperRangeError: not six values, a value not finite or outside ``limits`` (then no frame is built).
    """
    if len(q) != N_JOINTS:
        raise PiperRangeError(f"a Piper arm takes {N_JOINTS} joint targets, got {len(q)}")
    codes = []
    for j, (x, (lo, hi)) in enumerate(zip(q, limits.joints_mdeg, strict=True)):
        if not math.isfinite(x):
            raise PiperRangeError(f"refusing to encode a non-finite J{j + 1} target ({x})")
        scaled = x * MDEG_PER_RAD
        code = round(scaled) if lo - 1 <= scaled <= hi + 1 else None  # round() fails on an overflowed product
        if code is None or not lo <= code <= hi:
            raise PiperRangeError(
                f"J{j + 1} target {x:.4f} rad ({math.degrees(x):.3f} deg) is outside [{lo / 1000:g}, {hi / 1000:g}] deg"
            )
        codes.append(code)
    return tuple((JOINT_TARGET_IDS[k], struct.pack(">ii", codes[2 * k], codes[2 * k + 1])) for k in range(3))


def decode_joint_pair(data: bytes) -> tuple[float, float]:
    """A joint target (0x155-0x157) or joint feedback (0x2A5-0x2A7) frame -> its two angles [rad]."""
    a, b = struct.unpack(">ii", eight_bytes(data, "joint angle"))
    return a / MDEG_PER_RAD, b / MDEG_PER_RAD


# -- 0x159 -----------------------------------------------------------------------------------------
def encode_gripper(cmd: GripperCommand, limits: PiperLimits = DOCUMENTED_LIMITS) -> Frame:
    """0x159. Raises PiperRangeError on a stroke outside ``limits`` or an effort outside 0..5 N·m."""
    stroke = finite_code(cmd.stroke, UM_PER_M, *limits.gripper_um, "gripper stroke", "m")
    effort = finite_code(cmd.effort, 1000.0, 0, round(GRIPPER_EFFORT_MAX * 1000), "gripper effort", "N·m")
    code = check_code(cmd.code, GripperCode, "gripper code")
    return GRIPPER_ID, struct.pack(">iHBB", stroke, effort, code, SET_ZERO if cmd.set_zero else 0)


def decode_gripper(data: bytes) -> GripperCommand:
    """0x159 -> GripperCommand (no stroke limits applied: the receiver judges the stroke). An effort above the
    documented 5 N·m is refused (an effort code of 0x8000 and more is not a torque the gripper takes)."""
    stroke, effort, code, zero = struct.unpack(">iHBB", eight_bytes(data, "gripper command"))
    if effort > round(GRIPPER_EFFORT_MAX * 1000):
        raise PiperFrameError(f"0x159 gripper effort {effort / 1000:g} N·m is above {GRIPPER_EFFORT_MAX:g} N·m")
    if zero not in (0, SET_ZERO):
        raise PiperFrameError(f"0x159 set-zero byte 0x{zero:02X} is neither 0x00 nor 0xAE")
    return GripperCommand(
        stroke=stroke / UM_PER_M,
        effort=effort / 1000.0,
        code=decode_enum(GripperCode, code, "gripper code"),  # type: ignore[arg-type]
        set_zero=zero == SET_ZERO,
    )


# -- 0x471 -----------------------------------------------------------------------------------------
_MOTORS = frozenset({*range(1, 8), ALL_MOTORS_FF})


def encode_enable(motor: int, enable: bool) -> Frame:
    """Enable (or disable) joint 1-6, or the whole arm (:data:`ALL_MOTORS`; 0xFF also encodes)."""
    return ENABLE_ID, bytes([check_code(motor, _MOTORS, "motor"), 0x02 if enable else 0x01, 0, 0, 0, 0, 0, 0])


def decode_enable(data: bytes) -> tuple[int, bool]:
    """0x471 -> (motor, enable)."""
    data = eight_bytes(data, "enable")
    if data[0] not in _MOTORS or data[1] not in (0x01, 0x02):
        raise PiperFrameError(f"0x471 motor 0x{data[0]:02X} / flag 0x{data[1]:02X} is not an enable command")
    return data[0], data[1] == 0x02


def motion_command(arb: int, data: bytes) -> str | None:
    """What a host frame asks of the arm that must never follow an emergency stop before its resume (0x150 D0
    0x02): "enable" (0x471 enabling), "control mode" (0x151), "joint targets" (0x155-0x157), "gripper enable"
    (0x159 with an enable code). None for the rest: stop, resume, disable, a gripper disable, collision levels,
    queries."""
    if arb == ENABLE_ID:
        return "enable" if len(data) > 1 and data[1] == 0x02 else None
    if arb == MODE_ID:
        return "control mode"
    if arb in JOINT_TARGET_IDS:
        return "joint targets"
    if arb == GRIPPER_ID:
        enabling = len(data) > 6 and data[6] in (GripperCode.ENABLE, GripperCode.ENABLE_CLEAR_ERROR)
        return "gripper enable" if enabling else None
    return None


# -- 0x47A / 0x47B / 0x477 -------------------------------------------------------------------------
def encode_collision_levels(levels: Sequence[int]) -> Frame:
    """Six collision protection levels 0..8 (0 = off) -> 0x47A."""
    if len(levels) != N_JOINTS:
        raise PiperRangeError(f"a Piper arm takes {N_JOINTS} collision levels, got {len(levels)}")
    codes = [check_int(v, 0, COLLISION_LEVEL_MAX, f"J{j + 1} collision level") for j, v in enumerate(levels)]
    return COLLISION_LEVEL_ID, bytes([*codes, 0, 0])


def decode_collision_levels(data: bytes) -> tuple[int, ...]:
    """0x47A (command) or 0x47B (the arm's answer to :func:`encode_collision_query`) -> six levels."""
    data = eight_bytes(data, "collision level")
    if any(v > COLLISION_LEVEL_MAX for v in data[:6]):
        raise PiperFrameError(f"collision levels {list(data[:6])} go above {COLLISION_LEVEL_MAX}")
    return tuple(data[:6])


def encode_collision_query() -> Frame:
    """0x477 asking for the collision levels (answered on 0x47B); D4 0x03 leaves the end load unchanged."""
    return PARAM_QUERY_ID, bytes([0x02, 0x00, 0x00, 0x00, 0x03, 0, 0, 0])
