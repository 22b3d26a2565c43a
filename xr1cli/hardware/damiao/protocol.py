"""The Damiao DM-J motor protocol ("MIT mode") over classic CAN: pure frame packing and decoding.

Frames (8 data bytes unless noted; multi-byte bit fields big-endian):

- MIT command, id = the motor's CAN id: q 16 bits (D0-D1), dq 12 bits (D2 + high nibble of D3), kp 12 bits
  (low nibble of D3 + D4, 0..500), kd 12 bits (D5 + high nibble of D6, 0..5), tau 12 bits (low nibble of D6 + D7).
  q, dq, tau map linearly from [-PMAX, PMAX], [-VMAX, VMAX], [-TMAX, TMAX]: motor parameters (registers 21-23).
- Enable / disable / set zero / clear fault, id = CAN id: seven 0xFF then 0xFC / 0xFD / 0xFE / 0xFB.
- Feedback, id = the motor's master id: D0 = error << 4 | (CAN id & 0xF); q 16 bits (D1-D2), dq 12 bits (D3 + high
  nibble of D4), tau 12 bits (low nibble of D4 + D5); D6 MOSFET temperature [degC]; D7 rotor temperature [degC].
- On id 0x7FF: refresh [id_lo, id_hi, 0xCC] (answered by feedback); parameter read [id_lo, id_hi, 0x33, reg],
  write [id_lo, id_hi, 0x55, reg, value (4 bytes little-endian)], save [id_lo, id_hi, 0xAA, 0x01]. Read and write
  are answered on the master id with [id_lo, id_hi, 0x33|0x55, reg, value].

Floats are quantized to the nearest code (the vendor's C code truncates; rounding halves the worst-case error).
Other motor protocols (CANopen CiA-402) are meant to be siblings of this module.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass

PARAM_ID = 0x7FF  # the id for refresh and parameter frames
KP_MAX = 500.0  # [N·m/rad]
KD_MAX = 5.0  # [N·m·s/rad]
_PREFIX = b"\xff" * 7


class Special(enum.IntEnum):
    """Last byte of the seven-0xFF control frames."""

    ENABLE = 0xFC
    DISABLE = 0xFD
    SET_ZERO = 0xFE
    CLEAR_FAULT = 0xFB


class ParamOp(enum.IntEnum):
    READ = 0x33
    WRITE = 0x55
    SAVE = 0xAA
    REFRESH = 0xCC


class MotorState(enum.IntEnum):
    """The error nibble of a feedback frame. 0 and 1 are normal; everything from 8 up is a fault."""

    DISABLED = 0x0
    ENABLED = 0x1
    OVER_VOLTAGE = 0x8
    UNDER_VOLTAGE = 0x9
    OVER_CURRENT = 0xA
    MOSFET_OVER_TEMPERATURE = 0xB
    COIL_OVER_TEMPERATURE = 0xC
    COMMUNICATION_LOST = 0xD
    OVERLOAD = 0xE

    @property
    def is_fault(self) -> bool:
        return self >= 0x8


class Register(enum.IntEnum):
    """Registers the backend and emulator use (the vendor table has more)."""

    MST_ID = 7  # master (feedback) id, uint32
    ESC_ID = 8  # CAN id, uint32
    TIMEOUT = 9  # CAN timeout [units of 50 µs], uint32; 0 disables the watchdog
    CTRL_MODE = 10  # 1 = MIT, uint32
    PMAX = 21  # position mapping range [rad], float32
    VMAX = 22  # velocity mapping range [rad/s], float32
    TMAX = 23  # torque mapping range [N·m], float32


UINT_REGISTERS = frozenset({7, 8, 9, 10, 13, 14, 15, 16, 35, 36})
TIMEOUT_UNIT = 50e-6  # [s] per count of Register.TIMEOUT


@dataclass(frozen=True)
class MotorLimits:
    """The mapping ranges of one motor: registers PMAX, VMAX, TMAX."""

    pmax: float  # [rad]
    vmax: float  # [rad/s]
    tmax: float  # [N·m]


# Factory mapping ranges per model (vendor defaults; a motor can be re-configured, so the backend reads them).
MOTOR_TYPES: dict[str, MotorLimits] = {
    "DM3507": MotorLimits(12.5, 50.0, 5.0),
    "DM4310": MotorLimits(12.5, 30.0, 10.0),
    "DM4310_48V": MotorLimits(12.5, 50.0, 10.0),
    "DM4340": MotorLimits(12.5, 8.0, 28.0),
    "DM4340_48V": MotorLimits(12.5, 10.0, 28.0),
    "DM6006": MotorLimits(12.5, 45.0, 20.0),
    "DM8006": MotorLimits(12.5, 45.0, 40.0),
    "DM8009": MotorLimits(12.5, 45.0, 54.0),
    "DM10010L": MotorLimits(12.5, 25.0, 200.0),
}


@dataclass(frozen=True)
class MitCommand:
    q: float  # position target [rad]
    dq: float  # velocity target [rad/s]
    kp: float  # stiffness [N·m/rad], 0..500
    kd: float  # damping [N·m·s/rad], 0..5
    tau: float  # feed-forward torque [N·m]


@dataclass(frozen=True)
class Feedback:
    motor_id: int  # low nibble of the CAN id, as reported
    state: MotorState
    q: float  # [rad]
    dq: float  # [rad/s]
    tau: float  # [N·m]
    t_mos: int  # MOSFET temperature [degC]
    t_rotor: int  # rotor temperature [degC]


@dataclass(frozen=True)
class ParamReply:
    can_id: int
    op: ParamOp
    register: int
    raw: bytes  # 4 bytes, little-endian

    @property
    def value(self) -> float | int:
        return decode_register(self.register, self.raw)


def float_to_uint(x: float, limit: float, bits: int) -> int:
    """Map x in [-limit, limit] to a code in [0, 2^bits - 1]. Non-finite values are refused, not clamped."""
    if not math.isfinite(x):
        raise ValueError(f"refusing to encode a non-finite value ({x})")
    top = (1 << bits) - 1
    code = round((x + limit) * top / (2 * limit))
    return min(max(code, 0), top)


def uint_to_float(code: int, limit: float, bits: int) -> float:
    return code * (2 * limit) / ((1 << bits) - 1) - limit


def _unsigned_to_uint(x: float, high: float, bits: int) -> int:
    if not math.isfinite(x):
        raise ValueError(f"refusing to encode a non-finite gain ({x})")
    top = (1 << bits) - 1
    return min(max(round(x * top / high), 0), top)


def pack_mit(cmd: MitCommand, limits: MotorLimits) -> bytes:
    """MIT command -> 8 data bytes. Values outside the ranges saturate; non-finite values raise ValueError."""
    q = float_to_uint(cmd.q, limits.pmax, 16)
    dq = float_to_uint(cmd.dq, limits.vmax, 12)
    kp = _unsigned_to_uint(cmd.kp, KP_MAX, 12)
    kd = _unsigned_to_uint(cmd.kd, KD_MAX, 12)
    tau = float_to_uint(cmd.tau, limits.tmax, 12)
    return bytes(
        [
            q >> 8,
            q & 0xFF,
            dq >> 4,
            ((dq & 0xF) << 4) | (kp >> 8),
            kp & 0xFF,
            kd >> 4,
            ((kd & 0xF) << 4) | (tau >> 8),
            tau & 0xFF,
        ]
    )


def unpack_mit(data: bytes, limits: MotorLimits) -> MitCommand:
    if len(data) != 8:
        raise ValueError(f"an MIT command has 8 bytes, got {len(data)}")
    q = (data[0] << 8) | data[1]
    dq = (data[2] << 4) | (data[3] >> 4)
    kp = ((data[3] & 0xF) << 8) | data[4]
    kd = (data[5] << 4) | (data[6] >> 4)
    tau = ((data[6] & 0xF) << 8) | data[7]
    return MitCommand(
        q=uint_to_float(q, limits.pmax, 16),
        dq=uint_to_float(dq, limits.vmax, 12),
        kp=kp * KP_MAX / 4095,
        kd=kd * KD_MAX / 4095,
        tau=uint_to_float(tau, limits.tmax, 12),
    )


def special(kind: Special) -> bytes:
    return _PREFIX + bytes([kind])


def parse_special(data: bytes) -> Special | None:
    """The control frame kind, or None when ``data`` is not one (e.g. an MIT command)."""
    if len(data) == 8 and data[:7] == _PREFIX and data[7] in Special._value2member_map_:
        return Special(data[7])
    return None


def pack_feedback(fb: Feedback, limits: MotorLimits) -> bytes:
    q = float_to_uint(fb.q, limits.pmax, 16)
    dq = float_to_uint(fb.dq, limits.vmax, 12)
    tau = float_to_uint(fb.tau, limits.tmax, 12)
    return bytes(
        [
            (int(fb.state) << 4) | (fb.motor_id & 0xF),
            q >> 8,
            q & 0xFF,
            dq >> 4,
            ((dq & 0xF) << 4) | (tau >> 8),
            tau & 0xFF,
            min(max(fb.t_mos, 0), 255),
            min(max(fb.t_rotor, 0), 255),
        ]
    )


def unpack_feedback(data: bytes, limits: MotorLimits) -> Feedback:
    """8 data bytes -> Feedback. Raises ValueError on a wrong length or an unknown state nibble."""
    if len(data) != 8:
        raise ValueError(f"a feedback frame has 8 bytes, got {len(data)}")
    nibble = data[0] >> 4
    if nibble not in MotorState._value2member_map_:
        raise ValueError(f"unknown motor state 0x{nibble:X}")
    q = (data[1] << 8) | data[2]
    dq = (data[3] << 4) | (data[4] >> 4)
    tau = ((data[4] & 0xF) << 8) | data[5]
    return Feedback(
        motor_id=data[0] & 0xF,
        state=MotorState(nibble),
        q=uint_to_float(q, limits.pmax, 16),
        dq=uint_to_float(dq, limits.vmax, 12),
        tau=uint_to_float(tau, limits.tmax, 12),
        t_mos=data[6],
        t_rotor=data[7],
    )


def refresh(can_id: int) -> bytes:
    return bytes([can_id & 0xFF, can_id >> 8, ParamOp.REFRESH, 0x00])


def read_param(can_id: int, register: int) -> bytes:
    return bytes([can_id & 0xFF, can_id >> 8, ParamOp.READ, register, 0, 0, 0, 0])


def write_param(can_id: int, register: int, value: float | int) -> bytes:
    return bytes([can_id & 0xFF, can_id >> 8, ParamOp.WRITE, register]) + encode_register(register, value)


def save_params(can_id: int) -> bytes:
    return bytes([can_id & 0xFF, can_id >> 8, ParamOp.SAVE, 0x01, 0, 0, 0, 0])


def encode_register(register: int, value: float | int) -> bytes:
    if register in UINT_REGISTERS:
        return struct.pack("<I", int(value))
    if not math.isfinite(float(value)):
        raise ValueError(f"refusing to write a non-finite value to register {register}")
    return struct.pack("<f", float(value))


def decode_register(register: int, raw: bytes) -> float | int:
    if register in UINT_REGISTERS:
        return struct.unpack("<I", raw)[0]
    return struct.unpack("<f", raw)[0]


def parse_param_frame(data: bytes) -> tuple[int, ParamOp, int, bytes] | None:
    """A frame on 0x7FF (request) or a parameter reply -> (can_id, op, register, 4 value bytes), else None."""
    if len(data) < 3 or data[2] not in ParamOp._value2member_map_:
        return None
    op = ParamOp(data[2])
    can_id = data[0] | (data[1] << 8)
    register = data[3] if len(data) > 3 else 0
    raw = bytes(data[4:8]).ljust(4, b"\x00")
    return can_id, op, register, raw


def parse_param_reply(data: bytes) -> ParamReply | None:
    """A read/write answer on a master id, or None when the frame is something else (e.g. feedback)."""
    if len(data) != 8:
        return None
    parsed = parse_param_frame(data)
    if parsed is None or parsed[1] not in (ParamOp.READ, ParamOp.WRITE):
        return None
    return ParamReply(*parsed)
