"""The AgileX Piper protocol's field codes: enums, value ranges, the documented limits, the errors of the codec.

Shared by the command frames (:mod:`~xr1cli.hardware.piper.protocol`) and the feedback frames
(:mod:`~xr1cli.hardware.piper.feedback`). The documented joint limits are J1 +-150, J2 0..180, J3 -170..0,
J4 +-100, J5 +-70, J6 +-120 [deg], gripper stroke 0..0.07 [m]; a hardware description may narrow them
(:meth:`PiperLimits.narrowed`), never widen them. Non-finite and out-of-range values raise
:class:`PiperRangeError` instead of being clamped: a clamped NaN is a full-scale command.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

from xr1cli.errors import HardwareError, SafetyError

Frame = tuple[int, bytes]  # (11-bit arbitration id, 8 data bytes)

BITRATE = 1_000_000  # [bit/s] a Piper controller's bus (and a leader arm's)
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


def check_code(value: int, choices: type[enum.IntEnum] | frozenset[int], what: str) -> int:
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
