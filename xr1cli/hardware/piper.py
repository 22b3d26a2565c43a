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

Feedback frames (arm -> host) live in :mod:`xr1cli.hardware.piper_feedback`. The documented joint limits are
J1 +-150, J2 0..180, J3 -170..0, J4 +-100, J5 +-70, J6 +-120 [deg], gripper stroke 0..0.07 [m]; a hardware
description may narrow them (:meth:`PiperLimits.narrowed`), never widen them. Non-finite and out-of-range values
raise :class:`PiperRangeError` instead of being clamped: a clamped NaN is a full-scale command.
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass

from xr1cli.errors import HardwareError, SafetyError

Frame = tuple[int, bytes]  # (11-bit arbitration id, 8 data bytes)

EMERGENCY_ID = 0x150
MODE_ID = 0x151
JOINT_TARGET_IDS = (0x155, 0x156, 0x157)  # J1/J2, J3/J4, J5/J6
GRIPPER_ID = 0x159
ENABLE_ID = 0x471
PARAM_QUERY_ID = 0x477
COLLISION_LEVEL_ID = 0x47A
COLLISION_LEVEL_FEEDBACK_ID = 0x47B

N_JOINTS = 6
ALL_MOTORS = 7  # 0x471 D0 for the whole arm, as the SDK's EnablePiper/DisablePiper send it
ALL_MOTORS_FF = 0xFF  # 0x471 D0 "all motors, gripper included" by the SDK's message class
COLLISION_LEVEL_MAX = 8
GRIPPER_EFFORT_MAX = 5.0  # [N·m]
SET_ZERO = 0xAE
MDEG_PER_RAD = 180_000.0 / math.pi  # [0.001 deg / rad]
UM_PER_M = 1_000_000.0  # [0.001 mm / m]
INT32 = (-(2**31), 2**31 - 1)


class PiperRangeError(SafetyError, ValueError):
    """A value the codec refuses to put on the bus: non-finite, or outside its field or the arm's limits."""


class PiperFrameError(HardwareError, ValueError):
    """Bytes that are not the frame their id says: wrong length, or a code the protocol does not define."""


class CtrlMode(enum.IntEnum):
    """0x151 D0 (commandable: STANDBY, CAN_COMMAND, ETHERNET, WIFI, OFFLINE_TRAJECTORY) and 0x2A1 D0."""

    STANDBY = 0x00
    CAN_COMMAND = 0x01
    TEACHING = 0x02
    ETHERNET = 0x03
    WIFI = 0x04
    REMOTE = 0x05
    LINKAGE_TEACHING_INPUT = 0x06  # a leader arm: sends joint commands, ignores them
    OFFLINE_TRAJECTORY = 0x07


COMMANDABLE_CTRL_MODES = frozenset({0x00, 0x01, 0x03, 0x04, 0x07})


class MoveMode(enum.IntEnum):
    """0x151 D1 and 0x2A1 D2."""

    POSE = 0x00  # MOVE P
    JOINT = 0x01  # MOVE J
    LINEAR = 0x02  # MOVE L
    CIRCULAR = 0x03  # MOVE C
    MIT = 0x04  # MOVE M (firmware V1.5-2 and later)
    CPV = 0x05  # MOVE CPV (firmware V1.6.5 and later)


class MitMode(enum.IntEnum):
    """0x151 D3."""

    POSITION_VELOCITY = 0x00
    MIT = 0xAD
    INVALID = 0xFF


class Installation(enum.IntEnum):
    """0x151 D5 (firmware V1.5-2 and later)."""

    UNCHANGED = 0x00
    UPRIGHT = 0x01
    LEFT_SIDE = 0x02
    RIGHT_SIDE = 0x03


class Emergency(enum.IntEnum):
    """0x150 D0."""

    NONE = 0x00
    STOP = 0x01
    RESUME = 0x02


class GripperCode(enum.IntEnum):
    """0x159 D6."""

    DISABLE = 0x00
    ENABLE = 0x01
    DISABLE_CLEAR_ERROR = 0x02
    ENABLE_CLEAR_ERROR = 0x03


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


@dataclass(frozen=True)
class PiperLimits:
    """Joint and gripper limits, kept as wire codes so that the check is exact at the documented edges."""

    joints_mdeg: tuple[tuple[int, int], ...]  # 6 x (lower, upper) [0.001 deg]
    gripper_um: tuple[int, int]  # (lower, upper) stroke [0.001 mm]

    @property
    def joints(self) -> tuple[tuple[float, float], ...]:
        """6 x (lower, upper) [rad]."""
        return tuple((lo / MDEG_PER_RAD, hi / MDEG_PER_RAD) for lo, hi in self.joints_mdeg)

    @property
    def gripper(self) -> tuple[float, float]:
        """(lower, upper) stroke [m]."""
        return self.gripper_um[0] / UM_PER_M, self.gripper_um[1] / UM_PER_M

    def narrowed(
        self, joints: Sequence[tuple[float, float]] | None = None, gripper: tuple[float, float] | None = None
    ) -> PiperLimits:
        """These limits narrowed to ``joints`` (6 x (lower, upper) [rad]) and ``gripper`` ((lower, upper) [m]).

        Raises:
            PiperRangeError: a bound is not finite, lower > upper, or a range is wider than these limits.
        """
        out = list(self.joints_mdeg)
        if joints is not None:
            if len(joints) != N_JOINTS:
                raise PiperRangeError(f"a Piper arm has {N_JOINTS} joint limits, got {len(joints)}")
            for j, (lo, hi) in enumerate(joints):
                out[j] = _narrow(f"J{j + 1} limits", lo, hi, MDEG_PER_RAD, out[j], "rad", 1000, "deg")
        grip = self.gripper_um
        if gripper is not None:
            grip = _narrow("gripper stroke limits", *gripper, UM_PER_M, grip, "m", 1_000_000, "m")
        return PiperLimits(tuple(out), grip)


def _narrow(
    what: str, lo: float, hi: float, scale: float, within: tuple[int, int], unit: str, shown: float, shown_unit: str
) -> tuple[int, int]:
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise PiperRangeError(f"{what} must be finite, got [{lo}, {hi}] {unit}")
    # a bound given in [rad] is rarely a whole code: round inwards, with slack for the float error at the edges
    code = (math.ceil(lo * scale - 1e-6), math.floor(hi * scale + 1e-6))
    if code[0] > code[1]:
        raise PiperRangeError(f"{what} [{lo:g}, {hi:g}] {unit}: lower is above upper")
    if code[0] < within[0] or code[1] > within[1]:
        raise PiperRangeError(
            f"{what} [{lo:g}, {hi:g}] {unit} are wider than the arm's "
            f"[{within[0] / shown:g}, {within[1] / shown:g}] {shown_unit}"
        )
    return code


DOCUMENTED_LIMITS = PiperLimits(
    joints_mdeg=(
        (-150_000, 150_000),
        (0, 180_000),
        (-170_000, 0),
        (-100_000, 100_000),
        (-70_000, 70_000),
        (-120_000, 120_000),
    ),
    gripper_um=(0, 70_000),
)


def check_int(value: int, lo: int, hi: int, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise PiperRangeError(f"{what} must be an integer, got {value!r}")
    if not lo <= value <= hi:
        raise PiperRangeError(f"{what} {value} is outside [{lo}, {hi}]")
    return int(value)


def _check_code(value: int, choices: type[enum.IntEnum] | frozenset[int], what: str) -> int:
    valid = frozenset(int(c) for c in choices)
    if isinstance(value, bool) or not isinstance(value, int) or int(value) not in valid:
        raise PiperRangeError(f"{what} {value!r} is not one of {', '.join(f'0x{c:02X}' for c in sorted(valid))}")
    return int(value)


def finite_code(x: float, scale: float, lo: int, hi: int, what: str, unit: str) -> int:
    """``round(x * scale)``, refused (not clamped) when ``x`` is not finite or the code leaves [lo, hi]."""
    if not math.isfinite(x):
        raise PiperRangeError(f"refusing to encode a non-finite {what} ({x})")
    scaled = x * scale
    if not (lo - 1 <= scaled <= hi + 1):  # also keeps round() off a product that overflowed to inf
        raise PiperRangeError(f"{what} {x:.6g} {unit} is outside [{lo / scale:.6g}, {hi / scale:.6g}] {unit}")
    code = round(scaled)
    if not lo <= code <= hi:
        raise PiperRangeError(f"{what} {x:.6g} {unit} is outside [{lo / scale:.6g}, {hi / scale:.6g}] {unit}")
    return code


def decode_enum(kind: type[enum.IntEnum], value: int, what: str) -> enum.IntEnum:
    if value not in kind._value2member_map_:
        raise PiperFrameError(f"unknown {what} 0x{value:02X}")
    return kind(value)


def eight_bytes(data: bytes | bytearray, what: str) -> bytes:
    if len(data) != 8:
        raise PiperFrameError(f"a Piper {what} frame has 8 bytes, got {len(data)}")
    return bytes(data)


# -- 0x150 -----------------------------------------------------------------------------------------
def encode_emergency(kind: Emergency) -> Frame:
    """0x150 with only the emergency code set (no trajectory or teach command)."""
    return EMERGENCY_ID, bytes([_check_code(kind, Emergency, "emergency code"), 0, 0, 0, 0, 0, 0, 0])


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
            _check_code(cmd.ctrl_mode, COMMANDABLE_CTRL_MODES, "control mode"),
            _check_code(cmd.move_mode, MoveMode, "move mode"),
            check_int(cmd.speed_percent, 0, 100, "speed [%]"),
            _check_code(cmd.mit_mode, MitMode, "MIT mode"),
            check_int(cmd.hold_time, 0, 255, "hold time [s]"),
            _check_code(cmd.installation, Installation, "installation"),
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
    code = _check_code(cmd.code, GripperCode, "gripper code")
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
    return ENABLE_ID, bytes([_check_code(motor, _MOTORS, "motor"), 0x02 if enable else 0x01, 0, 0, 0, 0, 0, 0])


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
