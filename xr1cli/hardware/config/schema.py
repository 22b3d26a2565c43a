"""The ``hardware.toml`` schema: frozen dataclasses of a robot's buses, Damiao motors, leaders and cameras.

Every arm of ``robot.toml`` has a driver, a motor family of :data:`xr1cli.hardware.families.FAMILIES`:

- ``damiao`` (the default): one Damiao motor per joint and gripper, ``[[motors]]`` on the one ``[bus]`` that all
  Damiao arms share. Joint and motor positions are related by ``q_joint = direction * q_motor + zero_offset``; a
  gripper's normalized command c in [0, 1] maps to the motor position ``open + c * (closed - open)`` (its
  ``gripper_open/closed`` [rad]).
- any other family: an ``[[arms]]`` table naming its ``driver`` and a bus of its own, read by that family into
  its arm config (the Piper's: :class:`~xr1cli.hardware.piper.arm_config.PiperArmConfig`).

Leader arms (``[[leaders]]``, for ``xr1 record --teleop leader``) are Piper arms in teaching-input mode, each on a
bus of its own: xr1 only listens to them (:mod:`xr1cli.hardware.piper.leader`); ``follows`` names the arm they
drive. Reading a file is :mod:`~xr1cli.hardware.config.parse`; the format is ``docs/hardware.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from xr1cli.errors import HardwareError
from xr1cli.hardware.damiao.protocol import MOTOR_TYPES, TIMEOUT_UNIT, MotorLimits

FEEDFORWARD = ("gravity", "bias", "none")  # [control] feedforward: xr1cli.hardware.damiao.feedforward
DEFAULT_DRIVER = "damiao"  # an arm no [[arms]] table names: its joints are [[motors]] on the [bus]
# every key each table may hold: anything else is refused (a misspelt gain must never fall back to a default)
BUS_KEYS = ("interface", "channel", "bitrate", "send_timeout", "reply_timeout")
CONTROL_KEYS = ("servo_hz", "max_step", "feedback_timeout", "command_timeout", "stream_timeout", "feedforward")
MOTOR_KEYS = ("joint", "can_id", "master_id", "motor_type", "direction", "zero_offset", "kp", "kd", "torque_limit",
              "can_timeout", "gripper_open", "gripper_closed")  # fmt: skip
LEADER_KEYS = ("name", "follows", "bus", "timeout", "gripper_open", "gripper_closed")
CAMERA_KEYS = ("name", "source")
TOP_KEYS = ("bus", "control", "defaults", "motors", "arms", "cameras", "leaders")
INTERFACES = ("socketcan", "pcan", "slcan", "serial", "virtual", "kvaser", "vector", "ixxat", "gs_usb", "udp_multicast")


@dataclass(frozen=True)
class BusConfig:
    interface: str
    channel: str
    bitrate: int = 1_000_000  # [bit/s]
    send_timeout: float = 0.005  # [s] a frame that cannot be queued within this fails instead of blocking
    reply_timeout: float = 0.008  # [s] wait for all replies of one command cycle

    def with_overrides(self, **kw: Any) -> BusConfig:
        return replace(self, **{k: v for k, v in kw.items() if v is not None})


@dataclass(frozen=True)
class MotorConfig:
    """One motor: which joint it drives and how (all angles on the joint side unless said otherwise)."""

    joint: str  # an arm joint name, or "<arm>_gripper"
    can_id: int
    master_id: int  # the id its feedback arrives on
    motor_type: str  # a key of damiao.MOTOR_TYPES: the expected PMAX/VMAX/TMAX
    direction: int = 1  # +1 or -1
    zero_offset: float = 0.0  # [rad] joint position at motor position 0
    kp: float = 30.0  # [N·m/rad] MIT stiffness
    kd: float = 1.0  # [N·m·s/rad] MIT damping
    torque_limit: float | None = None  # [N·m] |feed-forward torque| allowed; None = TMAX
    can_timeout: int = 2000  # motor watchdog [units of 50 µs]: 2000 = 0.1 s; written on connect
    gripper_open: float | None = None  # [rad] motor position when open (grippers only)
    gripper_closed: float | None = None  # [rad] motor position when closed (grippers only)

    @property
    def is_gripper(self) -> bool:
        return self.gripper_open is not None

    @property
    def expected_limits(self) -> MotorLimits:
        return MOTOR_TYPES[self.motor_type]

    @property
    def can_timeout_s(self) -> float:
        return self.can_timeout * TIMEOUT_UNIT

    def to_motor(self, q_joint: float) -> float:
        """Joint position [rad] (or a gripper's normalized command) -> motor position [rad]."""
        if self.is_gripper:
            return self.gripper_open + q_joint * (self.gripper_closed - self.gripper_open)  # type: ignore[operator]
        return self.direction * (q_joint - self.zero_offset)

    def from_motor(self, q_motor: float) -> float:
        if self.is_gripper:
            return (q_motor - self.gripper_open) / (self.gripper_closed - self.gripper_open)  # type: ignore[operator]
        return self.direction * q_motor + self.zero_offset

    def velocity_to_motor(self, dq_joint: float) -> float:
        if self.is_gripper:
            return dq_joint * (self.gripper_closed - self.gripper_open)  # type: ignore[operator]
        return self.direction * dq_joint


def stroke_of(c: float, open_: float, closed: float) -> float:
    """A gripper command c (0 open, 1 closed) -> the stroke [m] between ``open_`` and ``closed``."""
    return open_ + c * (closed - open_)


def command_of(stroke: float, open_: float, closed: float) -> float:
    """The inverse of :func:`stroke_of` (not clamped)."""
    return (stroke - open_) / (closed - open_)


@dataclass(frozen=True)
class LeaderConfig:
    """A leader arm: a Piper in teaching-input mode that sends joint and gripper command frames, on its own bus."""

    name: str
    follows: str  # the arm of robot.toml whose joint targets it gives, J1..J6 in that arm's joint order
    bus: BusConfig
    timeout: float = 0.1  # [s] no complete set of joint + gripper frames this long: the leader is stale (a fault)
    gripper_open: float = 0.07  # [m] the leader's stroke that maps to gripper command 0
    gripper_closed: float = 0.0  # [m] the leader's stroke that maps to gripper command 1

    def command(self, stroke: float) -> float:
        """The leader's gripper stroke [m] -> the normalized gripper command in [0, 1]."""
        return min(max(command_of(stroke, self.gripper_open, self.gripper_closed), 0.0), 1.0)

    def stroke(self, c: float) -> float:
        """A gripper command -> the leader's stroke [m] (what an emulated leader replays)."""
        return stroke_of(c, self.gripper_open, self.gripper_closed)


@dataclass(frozen=True)
class CameraConfig:
    name: str
    source: int | str  # OpenCV device index or URL; "emulator" = rendered by the emulator


@dataclass(frozen=True)
class HardwareDescription:
    robot: str
    path: Path
    bus: BusConfig | None  # the Damiao motors' bus (None: no Damiao arm)
    motors: tuple[MotorConfig, ...]  # Damiao motors in action order: per arm its joints, then its gripper
    cameras: tuple[CameraConfig, ...] = ()
    servo_hz: float = 100.0  # [Hz] command + feedback cycles of the backend's servo thread
    max_step: float = 0.2  # [rad] per-step joint change cap (gripper rows: normalized units)
    feedback_timeout: float = 0.05  # [s] a motor silent this long puts the robot in its fault state
    command_timeout: float = 0.25  # [s] no act() for this long: the backend's watchdog holds position
    stream_timeout: float = 0.07  # [s] no servo cycle this long: the host watchdog disables arms without their own
    feedforward: str = "gravity"  # a FEEDFORWARD mode: the torque added to every MIT command (feedforward.py)
    # arms described by an [[arms]] table of their family (each with .arm, .bus and .driver), robot.toml's order
    arms: tuple[Any, ...] = ()
    # leader arms for teleoperation, in robot.toml's order of the arms they follow
    leaders: tuple[LeaderConfig, ...] = ()

    @property
    def piper_arms(self) -> tuple[Any, ...]:
        """The arms driven by a Piper controller (:class:`~xr1cli.hardware.piper.arm_config.PiperArmConfig`)."""
        return self.arms_of("piper")

    def arms_of(self, driver: str) -> tuple[Any, ...]:
        """The ``[[arms]]`` configs of one driver, in robot.toml's arm order."""
        return tuple(a for a in self.arms if a.driver == driver)

    def driver_of(self, arm: str) -> str:
        """The driver name of an arm (a key of :data:`~xr1cli.hardware.families.FAMILIES`)."""
        return next((a.driver for a in self.arms if a.arm == arm), DEFAULT_DRIVER)

    def motor(self, joint: str) -> MotorConfig:
        for m in self.motors:
            if m.joint == joint:
                return m
        raise HardwareError(f"{self.path}: no motor for '{joint}'")
