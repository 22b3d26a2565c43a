"""The AgileX Piper arm protocol, feedback side: what the arm controller sends, each frame ~200 Hz, unasked.

Layouts (8 data bytes, big-endian two's complement; read from piper-sdk 0.6.2's ``C_PiperParserV2.DecodeMessage``
and ``piper_msgs/msg_v2/feedback``):

- 0x2A1 arm status: D0 control mode (:class:`~xr1cli.hardware.piper.protocol.CtrlMode`), D1 arm state
  (:class:`ArmState`), D2 move mode, D3 teach state (0x00-0x07), D4 motion state (0 target reached, 1 not yet), D5 offline
  trajectory point, D6 joint-limit bits (bit j-1 = joint j beyond its limit), D7 joint-communication bits
  (bit j-1 = joint j not answering the controller). The SDK reads D6-D7 as one uint16 ``err_code``.
- 0x2A5 / 0x2A6 / 0x2A7 joint angles J1,J2 / J3,J4 / J5,J6: two int32 [0.001 deg].
- 0x2A8 gripper: D0-D3 stroke int32 [0.001 mm], D4-D5 effort int16 [0.001 N·m], D6 status bits
  (:class:`GripperFlag`), D7 reserved.
- 0x251-0x256 motor 1-6 "high speed": D0-D1 speed int16 [0.001 rad/s], D2-D3 current int16 [0.001 A] (the
  SDK's docs say uint16, its parser reads it signed: signed here too), D4-D7 position int32 (unit not stated
  reliably by the SDK: kept as a raw count; the joint angles of 0x2A5-0x2A7 are the control feedback).
- 0x261-0x266 motor 1-6 "low speed": D0-D1 bus voltage uint16 [0.1 V], D2-D3 driver temperature int16 [degC],
  D4 motor temperature int8 [degC], D5 driver status bits (:class:`DriverFlag`), D6-D7 bus current uint16
  [0.001 A] (0 on joints without a current sensor).

Decoding never applies joint limits (an arm may report a joint past one: that is what the limit bits say);
encoding (the emulator's side) refuses non-finite values and values outside a field.
"""

from __future__ import annotations

import enum
import struct
from collections.abc import Sequence
from dataclasses import dataclass

from xr1cli.hardware.piper.fields import (
    INT32,
    MDEG_PER_RAD,
    N_JOINTS,
    UM_PER_M,
    CtrlMode,
    Frame,
    MoveMode,
    PiperFrameError,
    PiperRangeError,
    check_int,
    decode_enum,
    eight_bytes,
    finite_code,
)

STATUS_ID = 0x2A1
JOINT_FEEDBACK_IDS = (0x2A5, 0x2A6, 0x2A7)
GRIPPER_FEEDBACK_ID = 0x2A8
HIGH_SPEED_IDS = tuple(range(0x251, 0x257))  # motor 1..6
LOW_SPEED_IDS = tuple(range(0x261, 0x267))  # motor 1..6
FEEDBACK_IDS = frozenset({STATUS_ID, *JOINT_FEEDBACK_IDS, GRIPPER_FEEDBACK_ID, *HIGH_SPEED_IDS, *LOW_SPEED_IDS})
TEACH_STATE_MAX = 0x07  # 0x2A1 D3: 0 off .. 7 move to the trajectory's start (SDK)
FEEDBACK_PERIOD = 0.005  # [s] each feedback frame's nominal period (~200 Hz)
# [N·m per A]: the SDK's fixed current-to-torque factors (ArmMsgFeedbackHighSpd.cal_effort)
TORQUE_PER_AMP = (1.18125, 1.18125, 1.18125, 0.95844, 0.95844, 0.95844)


class ArmState(enum.IntEnum):
    """0x2A1 D1."""

    NORMAL = 0x00
    EMERGENCY_STOP = 0x01
    NO_SOLUTION = 0x02
    SINGULARITY = 0x03
    TARGET_BEYOND_LIMIT = 0x04
    JOINT_COMMUNICATION_ERROR = 0x05
    JOINT_BRAKE_NOT_RELEASED = 0x06
    COLLISION = 0x07
    DRAG_TEACH_OVERSPEED = 0x08
    JOINT_STATUS_ERROR = 0x09
    OTHER_ERROR = 0x0A
    TEACH_RECORD = 0x0B
    TEACH_EXECUTE = 0x0C
    TEACH_PAUSE = 0x0D
    CONTROLLER_OVER_TEMPERATURE = 0x0E
    BRAKE_RESISTOR_OVER_TEMPERATURE = 0x0F

    @property
    def is_fault(self) -> bool:
        """Everything but normal operation and the teach states (which are not faults, but not xr1 control)."""
        return self not in (ArmState.NORMAL, ArmState.TEACH_RECORD, ArmState.TEACH_EXECUTE, ArmState.TEACH_PAUSE)


class DriverFlag(enum.IntFlag):
    """0x261-0x266 D5: one joint driver's status bits."""

    VOLTAGE_LOW = 1 << 0
    MOTOR_OVER_TEMPERATURE = 1 << 1
    OVER_CURRENT = 1 << 2
    DRIVER_OVER_TEMPERATURE = 1 << 3
    COLLISION = 1 << 4  # collision protection triggered (earlier firmware: sensor status)
    DRIVER_ERROR = 1 << 5
    ENABLED = 1 << 6
    STALL = 1 << 7  # stall protection triggered (earlier firmware: zeroing status)


class GripperFlag(enum.IntFlag):
    """0x2A8 D6: the gripper driver's status bits."""

    VOLTAGE_LOW = 1 << 0
    MOTOR_OVER_TEMPERATURE = 1 << 1
    OVER_CURRENT = 1 << 2
    DRIVER_OVER_TEMPERATURE = 1 << 3
    SENSOR_ERROR = 1 << 4
    DRIVER_ERROR = 1 << 5
    ENABLED = 1 << 6
    ZEROED = 1 << 7


DRIVER_FAULTS = DriverFlag(0xFF) & ~DriverFlag.ENABLED
GRIPPER_FAULTS = GripperFlag(0x3F)


def _bits_to_joints(bits: int) -> tuple[int, ...]:
    return tuple(j + 1 for j in range(N_JOINTS) if bits >> j & 1)


@dataclass(frozen=True)
class ArmStatus:
    """0x2A1."""

    ctrl_mode: CtrlMode
    state: ArmState
    move_mode: MoveMode
    teach_state: int = 0
    motion_state: int = 0  # 0 target reached, 1 not yet
    trajectory_point: int = 0
    limit_bits: int = 0  # bit j-1: joint j beyond its limit
    comm_bits: int = 0  # bit j-1: joint j lost to the controller

    @property
    def joints_beyond_limit(self) -> tuple[int, ...]:
        """Joint numbers (1-6) whose limit bit is set."""
        return _bits_to_joints(self.limit_bits)

    @property
    def joints_lost(self) -> tuple[int, ...]:
        """Joint numbers (1-6) whose communication bit is set."""
        return _bits_to_joints(self.comm_bits)

    @property
    def is_fault(self) -> bool:
        return self.state.is_fault or bool(self.limit_bits & 0x3F) or bool(self.comm_bits & 0x3F)


@dataclass(frozen=True)
class GripperFeedback:
    """0x2A8."""

    stroke: float  # [m]
    effort: float  # [N·m]
    flags: GripperFlag = GripperFlag(0)


@dataclass(frozen=True)
class MotorHighSpeed:
    """0x251-0x256."""

    motor: int  # 1..6
    speed: float  # [rad/s]
    current: float  # [A]
    position_raw: int  # D4-D7 as sent

    @property
    def effort(self) -> float:
        """[N·m] the SDK's estimate: current times a fixed per-joint factor."""
        return self.current * TORQUE_PER_AMP[self.motor - 1]


@dataclass(frozen=True)
class MotorLowSpeed:
    """0x261-0x266."""

    motor: int  # 1..6
    voltage: float  # [V]
    driver_temperature: int  # [degC]
    motor_temperature: int  # [degC]
    flags: DriverFlag
    bus_current: float  # [A]

    @property
    def faults(self) -> DriverFlag:
        return self.flags & DRIVER_FAULTS


# -- encoding (the emulator's side) ----------------------------------------------------------------
def encode_status(s: ArmStatus) -> Frame:
    fields = [
        check_int(int(s.ctrl_mode), 0, 255, "control mode"),
        check_int(int(s.state), 0, 255, "arm state"),
        check_int(int(s.move_mode), 0, 255, "move mode"),
        check_int(s.teach_state, 0, 255, "teach state"),
        check_int(s.motion_state, 0, 255, "motion state"),
        check_int(s.trajectory_point, 0, 255, "trajectory point"),
        check_int(s.limit_bits, 0, 255, "limit bits"),
        check_int(s.comm_bits, 0, 255, "communication bits"),
    ]
    return STATUS_ID, bytes(fields)


def encode_joint_feedback(q: Sequence[float]) -> tuple[Frame, ...]:
    """Six joint angles [rad] -> 0x2A5, 0x2A6, 0x2A7 (no joint limits: only the int32 field's range)."""
    if len(q) != N_JOINTS:
        raise PiperRangeError(f"a Piper arm reports {N_JOINTS} joint angles, got {len(q)}")
    codes = [finite_code(x, MDEG_PER_RAD, *INT32, f"J{j + 1} angle", "rad") for j, x in enumerate(q)]
    return tuple((JOINT_FEEDBACK_IDS[k], struct.pack(">ii", codes[2 * k], codes[2 * k + 1])) for k in range(3))


def encode_gripper_feedback(fb: GripperFeedback) -> Frame:
    stroke = finite_code(fb.stroke, UM_PER_M, *INT32, "gripper stroke", "m")
    effort = finite_code(fb.effort, 1000.0, -(2**15), 2**15 - 1, "gripper effort", "N·m")
    flags = check_int(int(fb.flags), 0, 255, "gripper flags")
    return GRIPPER_FEEDBACK_ID, struct.pack(">ihBx", stroke, effort, flags)


def encode_high_speed(m: MotorHighSpeed) -> Frame:
    motor = check_int(m.motor, 1, N_JOINTS, "motor")
    speed = finite_code(m.speed, 1000.0, -(2**15), 2**15 - 1, f"motor {motor} speed", "rad/s")
    current = finite_code(m.current, 1000.0, -(2**15), 2**15 - 1, f"motor {motor} current", "A")
    position = check_int(m.position_raw, *INT32, f"motor {motor} position")
    return HIGH_SPEED_IDS[motor - 1], struct.pack(">hhi", speed, current, position)


def encode_low_speed(m: MotorLowSpeed) -> Frame:
    motor = check_int(m.motor, 1, N_JOINTS, "motor")
    voltage = finite_code(m.voltage, 10.0, 0, 2**16 - 1, f"motor {motor} voltage", "V")
    t_driver = check_int(m.driver_temperature, -(2**15), 2**15 - 1, f"motor {motor} driver temperature [degC]")
    t_motor = check_int(m.motor_temperature, -128, 127, f"motor {motor} temperature [degC]")
    flags = check_int(int(m.flags), 0, 255, f"motor {motor} status bits")
    current = finite_code(m.bus_current, 1000.0, 0, 2**16 - 1, f"motor {motor} bus current", "A")
    return LOW_SPEED_IDS[motor - 1], struct.pack(">HhbBH", voltage, t_driver, t_motor, flags, current)


# -- decoding (the host's side) --------------------------------------------------------------------
def decode_status(data: bytes) -> ArmStatus:
    """0x2A1 -> ArmStatus. Raises PiperFrameError on a wrong length or a control mode / state / move mode /
    teach state / motion state the protocol does not define (an unknown state must not read as "normal")."""
    d = eight_bytes(data, "arm status")
    if d[3] > TEACH_STATE_MAX:
        raise PiperFrameError(f"unknown teach state 0x{d[3]:02X}")
    if d[4] not in (0, 1):
        raise PiperFrameError(f"unknown motion state 0x{d[4]:02X}")
    return ArmStatus(
        ctrl_mode=decode_enum(CtrlMode, d[0], "control mode"),  # type: ignore[arg-type]
        state=decode_enum(ArmState, d[1], "arm state"),  # type: ignore[arg-type]
        move_mode=decode_enum(MoveMode, d[2], "move mode"),  # type: ignore[arg-type]
        teach_state=d[3],
        motion_state=d[4],
        trajectory_point=d[5],
        limit_bits=d[6],
        comm_bits=d[7],
    )


def decode_gripper_feedback(data: bytes) -> GripperFeedback:
    stroke, effort, flags = struct.unpack(">ihBx", eight_bytes(data, "gripper feedback"))
    return GripperFeedback(stroke / UM_PER_M, effort / 1000.0, GripperFlag(flags))


def decode_high_speed(arbitration_id: int, data: bytes) -> MotorHighSpeed:
    if arbitration_id not in HIGH_SPEED_IDS:
        raise PiperFrameError(f"0x{arbitration_id:03X} is not a motor high-speed feedback id (0x251-0x256)")
    speed, current, position = struct.unpack(">hhi", eight_bytes(data, "motor high-speed"))
    return MotorHighSpeed(arbitration_id - 0x250, speed / 1000.0, current / 1000.0, position)


def decode_low_speed(arbitration_id: int, data: bytes) -> MotorLowSpeed:
    if arbitration_id not in LOW_SPEED_IDS:
        raise PiperFrameError(f"0x{arbitration_id:03X} is not a motor low-speed feedback id (0x261-0x266)")
    voltage, t_driver, t_motor, flags, current = struct.unpack(">HhbBH", eight_bytes(data, "motor low-speed"))
    return MotorLowSpeed(arbitration_id - 0x260, voltage / 10.0, t_driver, t_motor, DriverFlag(flags), current / 1000.0)
