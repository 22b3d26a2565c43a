"""Hardware descriptions: ``robots/<name>/hardware.toml`` validated into frozen dataclasses.

Every arm of ``robot.toml`` has a driver (format: ``docs/hardware.md``; the drivers: :mod:`xr1cli.hardware.driver`):

- ``damiao`` (the default): one Damiao motor per joint and gripper, ``[[motors]]`` on the one ``[bus]`` that all
  Damiao arms share. Joint and motor positions are related by ``q_joint = direction * q_motor + zero_offset``; a
  gripper's normalized command c in [0, 1] maps to the motor position ``open + c * (closed - open)`` (its
  ``gripper_open/closed`` [rad]).
- ``piper``: an AgileX Piper arm controller on a bus of its own (``[[arms]]`` with ``driver = "piper"`` and an
  ``[arms.bus]``): joint angles are the controller's, a gripper's c maps to the stroke ``open + c * (closed - open)``
  [m].

Leader arms (``[[leaders]]``, for ``xr1 record --teleop leader``) are Piper arms in teaching-input mode, each on a
bus of its own: xr1 only listens to them (:mod:`xr1cli.hardware.leader`); ``follows`` names the arm they drive.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from xr1cli.errors import HardwareError
from xr1cli.hardware.damiao import KD_MAX, KP_MAX, MOTOR_TYPES, TIMEOUT_UNIT, MotorLimits
from xr1cli.hardware.piper import COLLISION_LEVEL_MAX, DOCUMENTED_LIMITS, GRIPPER_EFFORT_MAX, N_JOINTS, PiperLimits
from xr1cli.robots.description import RobotDescription
from xr1cli.tomlfields import Fields, read_toml

FEEDFORWARD = ("gravity", "bias", "none")  # [control] feedforward: xr1cli.hardware.feedforward
DRIVERS = ("damiao", "piper")  # an arm's `driver`: xr1cli.hardware.driver
PIPER_BITRATE = 1_000_000  # [bit/s] a Piper controller's bus
# every key each table may hold: anything else is refused (a misspelt gain must never fall back to a default)
BUS_KEYS = ("interface", "channel", "bitrate", "send_timeout", "reply_timeout")
CONTROL_KEYS = ("servo_hz", "max_step", "feedback_timeout", "command_timeout", "stream_timeout", "feedforward")
MOTOR_KEYS = ("joint", "can_id", "master_id", "motor_type", "direction", "zero_offset", "kp", "kd", "torque_limit",
              "can_timeout", "gripper_open", "gripper_closed")  # fmt: skip
PIPER_ARM_KEYS = ("name", "driver", "bus", "speed_percent", "collision_levels", "gripper_open", "gripper_closed",
                  "gripper_effort", "joint_limits")  # fmt: skip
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


@dataclass(frozen=True)
class PiperArmConfig:
    """One arm driven by its AgileX Piper controller, on a bus of its own."""

    arm: str  # an arm name of robot.toml
    bus: BusConfig
    limits: PiperLimits  # the description's joint limits within the documented ones (never wider)
    gripper_open: float = 0.07  # [m] stroke when open (c = 0)
    gripper_closed: float = 0.0  # [m] stroke when closed (c = 1)
    gripper_effort: float = 1.0  # [N·m] gripping effort, 0..5
    collision_levels: tuple[int, ...] = (5,) * N_JOINTS  # per joint 0..8 (0 = collision detection off)
    speed_percent: int = 100  # [%] the controller's own speed cap on joint moves (the host ramps the targets)

    def stroke(self, c: float) -> float:
        """Normalized gripper command -> stroke [m]."""
        return _stroke(c, self.gripper_open, self.gripper_closed)

    def from_stroke(self, stroke: float) -> float:
        return _command(stroke, self.gripper_open, self.gripper_closed)


def _stroke(c: float, open_: float, closed: float) -> float:
    """A gripper command c (0 open, 1 closed) -> the stroke [m] between ``open_`` and ``closed``."""
    return open_ + c * (closed - open_)


def _command(stroke: float, open_: float, closed: float) -> float:
    """The inverse of :func:`_stroke` (not clamped)."""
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
        return min(max(_command(stroke, self.gripper_open, self.gripper_closed), 0.0), 1.0)

    def stroke(self, c: float) -> float:
        """A gripper command -> the leader's stroke [m] (what an emulated leader replays)."""
        return _stroke(c, self.gripper_open, self.gripper_closed)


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
    piper_arms: tuple[PiperArmConfig, ...] = ()  # arms driven by a Piper controller, in robot.toml's arm order
    # leader arms for teleoperation, in robot.toml's order of the arms they follow
    leaders: tuple[LeaderConfig, ...] = ()

    def driver_of(self, arm: str) -> str:
        """The driver name of an arm (a :data:`DRIVERS` entry)."""
        return "piper" if any(p.arm == arm for p in self.piper_arms) else "damiao"

    def motor(self, joint: str) -> MotorConfig:
        for m in self.motors:
            if m.joint == joint:
                return m
        raise HardwareError(f"{self.path}: no motor for '{joint}'")


def load_hardware(description: RobotDescription, path: Path | None = None) -> HardwareDescription:
    """Read and validate ``hardware.toml`` of a robot (or ``path``), cross-checked against its description.

    Raises:
        HardwareError: a missing file or an invalid field (the message names the file and the field).
    """
    path = path or description.folder / "hardware.toml"
    raw = read_toml(path, HardwareError, f"robot '{description.name}' has no hardware description ({path})")
    return parse_hardware(raw, description, path)


def _strict(table: Any, allowed: tuple[str, ...], where: str) -> None:
    """Refuse a key ``table`` may not hold: one line naming the file and table, the key, and the closest valid one.

    Raises:
        HardwareError: an unknown key (or ``table`` is not a table).
    """
    if not isinstance(table, dict):
        raise HardwareError(f"{where}: must be a table, got {type(table).__name__}")
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, allowed, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise HardwareError(f"{where}: unknown key '{key}' ({hint}valid: {', '.join(allowed)})")


def _get(table: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str, default: Any = ...) -> Any:
    return Fields(table, where, HardwareError).get(key, kind, default)


def _bus(b: dict[str, Any], where: str) -> BusConfig:
    _strict(b, BUS_KEYS, where)
    interface = _get(b, "interface", str, where)
    if interface not in INTERFACES:
        raise HardwareError(f"{where}: interface '{interface}' is not one of {', '.join(INTERFACES)}")
    return BusConfig(
        interface=interface,
        channel=_get(b, "channel", str, where),
        bitrate=_get(b, "bitrate", int, where, 1_000_000),
        send_timeout=_get(b, "send_timeout", float, where, 0.005),
        reply_timeout=_get(b, "reply_timeout", float, where, 0.008),
    )


def parse_hardware(raw: dict[str, Any], description: RobotDescription, path: Path) -> HardwareDescription:
    """Validate a parsed hardware.toml: every table and key known (one line naming the closest valid name
    otherwise), every value in range, no two motors sharing an id, no two arms (followers or leaders) on one bus.

    Raises:
        HardwareError: one line naming the file, the table, the key or the motors.
    """
    where = str(path)
    _strict(raw, TOP_KEYS, where)
    arm_names = [a.name for a in description.arms]
    piper_arms = []
    for i, a in enumerate(_get(raw, "arms", list, where, [])):
        w = f"{where} arms[{i}]"
        _strict(a, PIPER_ARM_KEYS if a.get("driver") == "piper" else ("name", "driver"), w)
        name = _get(a, "name", str, w)
        if name not in arm_names:
            raise HardwareError(
                f"{w}: '{name}' is not an arm of robot '{description.name}' (valid: {', '.join(arm_names)})"
            )
        driver = _get(a, "driver", str, w, "damiao")
        if driver not in DRIVERS:
            raise HardwareError(f"{w}: driver '{driver}' is not one of {', '.join(DRIVERS)}")
        if driver == "piper":
            piper_arms.append(_piper_arm(a, description.arm(name), w))
    if len({p.arm for p in piper_arms}) != len(piper_arms):
        raise HardwareError(f"{where}: an arm is described more than once")
    on_bus: dict[tuple[str, str], str] = {}
    for p in piper_arms:
        key = (p.bus.interface, p.bus.channel)
        if key in on_bus:
            raise HardwareError(
                f"{where}: arms '{on_bus[key]}' and '{p.arm}' are both on bus {key[0]}:{key[1]}; each Piper arm "
                "needs a bus of its own"
            )
        on_bus[key] = p.arm
    piper_names = {p.arm for p in piper_arms}
    piper_arms.sort(key=lambda p: arm_names.index(p.arm))
    damiao_arms = [a for a in description.arms if a.name not in piper_names]

    bus = _bus(_get(raw, "bus", dict, where), f"{where} [bus]") if damiao_arms or "bus" in raw else None
    defaults = _get(raw, "defaults", dict, where, {})
    _strict(defaults, tuple(k for k in MOTOR_KEYS if k not in ("joint", "can_id", "master_id")), f"{where} [defaults]")
    motors = [_motor(m, defaults, f"{where} motors[{i}]") for i, m in enumerate(_get(raw, "motors", list, where, []))]

    expected = [j for a in damiao_arms for j in (*a.joints, f"{a.name}_gripper")]
    by_joint = {m.joint: m for m in motors}
    if len(by_joint) != len(motors):
        raise HardwareError(f"{where}: a joint is mapped to more than one motor")
    if unknown := sorted(set(by_joint) - set(expected)):
        valid = ", ".join(expected) or "none: every arm has a Piper driver"
        raise HardwareError(f"{where}: '{unknown[0]}' is not a joint of robot '{description.name}' (valid: {valid})")
    if missing := [j for j in expected if j not in by_joint]:
        raise HardwareError(f"{where}: no motor for '{missing[0]}' (every joint and gripper needs one)")
    for m in motors:
        if m.joint.endswith("_gripper") != m.is_gripper:
            raise HardwareError(
                f"{where}: motor for '{m.joint}': gripper_open/gripper_closed are for gripper motors only"
            )
    limits = _joint_limits(description)
    for m in motors:
        pmax = m.expected_limits.pmax
        if any(abs(m.to_motor(v)) > pmax for v in limits[m.joint]):
            raise HardwareError(
                f"{where}: the range of '{m.joint}' maps outside ±PMAX ({pmax:g} rad) of its {m.motor_type}"
            )
    owner: dict[int, str] = {}
    for m in motors:
        for kind, value in (("CAN id", m.can_id), ("master id", m.master_id)):
            if value in owner:
                raise HardwareError(f"{where}: motors '{owner[value]}' and '{m.joint}' share id 0x{value:02X} "
                                    f"('{m.joint}''s {kind}); CAN ids and master ids must all be distinct")  # fmt: skip
            owner[value] = m.joint
    if bus is not None and (bus.interface, bus.channel) in on_bus:
        arm = on_bus[(bus.interface, bus.channel)]
        raise HardwareError(f"{where}: arm '{arm}' is on the Damiao motors' bus {bus.interface}:{bus.channel}; a Piper "
                            "arm needs a bus of its own")  # fmt: skip

    cameras = []
    for i, c in enumerate(_get(raw, "cameras", list, where, [])):
        _strict(c, CAMERA_KEYS, f"{where} cameras[{i}]")
        name = _get(c, "name", str, f"{where} cameras[{i}]")
        if name not in description.camera_names:
            raise HardwareError(f"{where} cameras[{i}]: '{name}' is not a camera of robot '{description.name}'")
        cameras.append(CameraConfig(name, _get(c, "source", (int, str), f"{where} cameras[{i}]")))
    s = _get(raw, "control", dict, where, {})
    sw = f"{where} [control]"
    _strict(s, CONTROL_KEYS, sw)
    feedforward = _get(s, "feedforward", str, sw, "gravity")
    if feedforward not in FEEDFORWARD:
        raise HardwareError(f"{sw}: feedforward '{feedforward}' is not one of {', '.join(FEEDFORWARD)}")
    return HardwareDescription(
        robot=description.name,
        path=path,
        bus=bus,
        motors=tuple(by_joint[j] for j in expected),
        cameras=tuple(cameras),
        servo_hz=_get(s, "servo_hz", float, sw, 100.0),
        max_step=_get(s, "max_step", float, sw, 0.2),
        feedback_timeout=_get(s, "feedback_timeout", float, sw, 0.05),
        command_timeout=_get(s, "command_timeout", float, sw, 0.25),
        stream_timeout=_get(s, "stream_timeout", float, sw, 0.07),
        feedforward=feedforward,
        piper_arms=tuple(piper_arms),
        leaders=_leaders(raw, description, piper_arms, bus, where),
    )


def _leaders(
    raw: dict[str, Any],
    description: RobotDescription,
    piper_arms: list[PiperArmConfig],
    bus: BusConfig | None,
    where: str,
) -> tuple[LeaderConfig, ...]:
    """``[[leaders]]``: each follows a distinct 6-joint arm, on a 1 Mbit/s bus that no follower arm uses."""
    arm_names = [a.name for a in description.arms]
    taken = {(p.bus.interface, p.bus.channel): f"arm '{p.arm}'" for p in piper_arms}
    if bus is not None:
        taken[(bus.interface, bus.channel)] = "the Damiao motors' [bus]"
    leaders: list[LeaderConfig] = []
    for i, t in enumerate(_get(raw, "leaders", list, where, [])):
        w = f"{where} leaders[{i}]"
        _strict(t, LEADER_KEYS, w)
        name = _get(t, "name", str, w)
        follows = _get(t, "follows", str, w)
        if follows not in arm_names:
            raise HardwareError(
                f"{w}: follows '{follows}', not an arm of robot '{description.name}' (valid: {', '.join(arm_names)})"
            )
        if description.arm(follows).dof != N_JOINTS:
            raise HardwareError(
                f"{w}: a Piper leader has {N_JOINTS} joints; arm '{follows}' has {description.arm(follows).dof}"
            )
        b = _bus(_get(t, "bus", dict, w), f"{w} bus")
        if b.bitrate != PIPER_BITRATE:
            raise HardwareError(f"{w} bus: a Piper leader's bus runs at {PIPER_BITRATE} bit/s, not {b.bitrate}")
        if (b.interface, b.channel) in taken:
            raise HardwareError(
                f"{w}: bus {b.interface}:{b.channel} is already {taken[(b.interface, b.channel)]}'s;"
                " a leader needs a bus of its own"
            )
        taken[(b.interface, b.channel)] = f"leader '{name}'"
        timeout = _get(t, "timeout", float, w, 0.1)
        if not 0 < timeout <= 10:
            raise HardwareError(f"{w}: timeout must be in (0, 10] s, got {timeout:g}")
        g_open = _get(t, "gripper_open", float, w, 0.07)
        g_closed = _get(t, "gripper_closed", float, w, 0.0)
        lo, hi = DOCUMENTED_LIMITS.gripper
        if g_open == g_closed or not all(lo <= g <= hi for g in (g_open, g_closed)):
            raise HardwareError(f"{w}: gripper_open and gripper_closed [m] must differ and lie in [{lo:g}, {hi:g}]")
        leaders.append(LeaderConfig(name, follows, b, timeout, g_open, g_closed))
    for key, what in (("name", "are named '{}'"), ("follows", "follow arm '{}'")):
        values = [getattr(x, key) for x in leaders]
        if dup := next((v for v in values if values.count(v) > 1), None):
            raise HardwareError(f"{where}: two leaders {what.format(dup)}")
    return tuple(sorted(leaders, key=lambda x: arm_names.index(x.follows)))


def _piper_arm(raw: dict[str, Any], arm: Any, where: str) -> PiperArmConfig:
    """An ``[[arms]]`` table with ``driver = "piper"``: its bus and what bring-up sets on the controller."""
    bus = _bus(_get(raw, "bus", dict, where), f"{where} bus")
    if bus.bitrate != PIPER_BITRATE:
        raise HardwareError(f"{where} bus: a Piper controller's bus runs at {PIPER_BITRATE} bit/s, not {bus.bitrate}")
    if arm.dof != N_JOINTS:
        raise HardwareError(f"{where}: a Piper arm has {N_JOINTS} joints; arm '{arm.name}' has {arm.dof}")
    joints = [tuple(x) for x in _get(raw, "joint_limits", list, where, [list(lim) for lim in arm.position_limits])]
    if len(joints) != N_JOINTS or any(len(x) != 2 for x in joints):
        raise HardwareError(f"{where}: joint_limits are {N_JOINTS} pairs [lower, upper] [rad]")
    # never wider than robot.toml's limits nor than the documented ones (PiperLimits.narrowed refuses those)
    joints = [(max(lo, dlo), min(hi, dhi)) for (lo, hi), (dlo, dhi) in zip(joints, arm.position_limits, strict=True)]
    g_open = _get(raw, "gripper_open", float, where, 0.07)
    g_closed = _get(raw, "gripper_closed", float, where, 0.0)
    if g_open == g_closed:
        raise HardwareError(f"{where}: gripper_open and gripper_closed [m] must differ")
    try:
        limits = DOCUMENTED_LIMITS.narrowed(joints, (min(g_open, g_closed), max(g_open, g_closed)))
    except ValueError as e:  # PiperRangeError: wider than the documented limits, or not finite
        raise HardwareError(f"{where}: {e}") from None
    effort = _get(raw, "gripper_effort", float, where, 1.0)
    if not 0 <= effort <= GRIPPER_EFFORT_MAX:
        raise HardwareError(f"{where}: gripper_effort must be in [0, {GRIPPER_EFFORT_MAX:g}] N·m")
    levels = tuple(_get(raw, "collision_levels", list, where, [5] * N_JOINTS))
    if len(levels) != N_JOINTS or not all(isinstance(v, int) and 0 <= v <= COLLISION_LEVEL_MAX for v in levels):
        raise HardwareError(f"{where}: collision_levels are {N_JOINTS} integers 0..{COLLISION_LEVEL_MAX} (0 = off)")
    speed = _get(raw, "speed_percent", int, where, 100)
    if not 1 <= speed <= 100:
        raise HardwareError(f"{where}: speed_percent must be in 1..100")
    return PiperArmConfig(arm.name, bus, limits, g_open, g_closed, effort, levels, speed)


def _action_joints(description: RobotDescription) -> list[str]:
    return list(description.action_names)


def _joint_limits(description: RobotDescription) -> dict[str, tuple[float, float]]:
    limits: dict[str, tuple[float, float]] = {}
    for arm in description.arms:
        limits.update(zip(arm.joints, arm.position_limits, strict=True))
        limits[f"{arm.name}_gripper"] = (0.0, 1.0)
    return limits


def _motor(raw: dict[str, Any], defaults: dict[str, Any], where: str) -> MotorConfig:
    if isinstance(raw, dict) and isinstance(raw.get("joint"), str):
        where = f"{where} ('{raw['joint']}')"
    _strict(raw, MOTOR_KEYS, where)
    merged = {**defaults, **raw}

    def opt_float(key: str) -> float | None:
        return _get(merged, key, float, where, None)

    m = MotorConfig(
        joint=_get(merged, "joint", str, where),
        can_id=_get(merged, "can_id", int, where),
        master_id=_get(merged, "master_id", int, where),
        motor_type=_get(merged, "motor_type", str, where),
        direction=_get(merged, "direction", int, where, 1),
        zero_offset=_get(merged, "zero_offset", float, where, 0.0),
        kp=_get(merged, "kp", float, where, 30.0),
        kd=_get(merged, "kd", float, where, 1.0),
        torque_limit=opt_float("torque_limit"),
        can_timeout=_get(merged, "can_timeout", int, where, 2000),
        gripper_open=opt_float("gripper_open"),
        gripper_closed=opt_float("gripper_closed"),
    )
    if m.motor_type not in MOTOR_TYPES:
        raise HardwareError(f"{where}: motor_type '{m.motor_type}' is not one of {', '.join(MOTOR_TYPES)}")
    for key, value in (("can_id", m.can_id), ("master_id", m.master_id)):
        if not 0 < value < 0x7FF:
            raise HardwareError(f"{where}: {key} 0x{value:X} is outside 0x001..0x7FE")
    if m.direction not in (1, -1):
        raise HardwareError(f"{where}: direction must be 1 or -1")
    if not 0 <= m.kp <= KP_MAX or not 0 <= m.kd <= KD_MAX:
        raise HardwareError(f"{where}: kp must be in [0, {KP_MAX:g}] and kd in [0, {KD_MAX:g}]")
    if m.torque_limit is not None and not 0 <= m.torque_limit <= m.expected_limits.tmax:
        raise HardwareError(f"{where}: torque_limit must be in [0, {m.expected_limits.tmax:g}] for a {m.motor_type}")
    if not 0 <= m.can_timeout < 2**32:
        raise HardwareError(f"{where}: can_timeout must be a count of 50 µs units >= 0")
    if (m.gripper_open is None) != (m.gripper_closed is None) or m.gripper_open == m.gripper_closed and m.is_gripper:
        raise HardwareError(f"{where}: a gripper motor needs distinct gripper_open and gripper_closed [rad]")
    return m


def hardware_template(description: RobotDescription) -> str:
    """A starting ``hardware.toml`` for a robot: one Damiao motor per joint and gripper, ids in action order.

    Motor types are a guess by position in the arm (base half DM8009, wrist half DM4340, grippers DM4310);
    edit them, the ids, directions and zero offsets to match the wiring before connecting real motors.
    """
    names = list(description.action_names)
    master_shift = 0x10 if len(names) <= 0x10 else 0x100
    lines = [
        f"# Motor map of robot '{description.name}' (format: docs/hardware.md). Check every id against the wiring.",
        "[bus]",
        'interface = "socketcan"   # socketcan | pcan | slcan | serial | virtual | ...; `xr1 hw --interface` overrides',
        'channel = "can0"          # slcan over a USB adapter: "/dev/ttyACM0"; the emulator: "socket://127.0.0.1:PORT"',
        "bitrate = 1000000",
        "send_timeout = 0.005      # [s]",
        "reply_timeout = 0.008     # [s] per command cycle",
        "",
        "[control]",
        "servo_hz = 100.0          # [Hz] command + feedback cycles",
        "max_step = 0.2            # [rad] per action (gripper: normalized)",
        "feedback_timeout = 0.05   # [s] a silent motor disables the robot",
        "command_timeout = 0.25    # [s] no action: hold position",
        'feedforward = "gravity"   # gravity | bias | none: tau_ff from the MJCF at the measured state',
        "",
        "[defaults]",
        "can_timeout = 2000        # motor watchdog [50 us units] = 0.1 s",
        "",
    ]
    can_id = 1
    for arm in description.arms:
        for k, joint in enumerate(arm.joints):
            big = k < (arm.dof + 1) // 2
            # gravity rides on the feed-forward: kp is tracking stiffness; kd 5 is the protocol's maximum
            kind, kp, kd = ("DM8009", 200.0, 5.0) if big else ("DM4340", 100.0, 3.0)
            lines += [
                "[[motors]]",
                f'joint = "{joint}"',
                f"can_id = 0x{can_id:02X}",
                f"master_id = 0x{can_id + master_shift:02X}",
                f'motor_type = "{kind}"',
                "direction = 1",
                "zero_offset = 0.0",
                f"kp = {kp}",
                f"kd = {kd}",
                "",
            ]
            can_id += 1
        lines += [
            "[[motors]]",
            f'joint = "{arm.name}_gripper"',
            f"can_id = 0x{can_id:02X}",
            f"master_id = 0x{can_id + master_shift:02X}",
            'motor_type = "DM4310"',
            "gripper_open = 0.0        # [rad] motor position when open",
            "gripper_closed = 1.0      # [rad] motor position when closed",
            "kp = 5.0",
            "kd = 0.2",
            "",
        ]
        can_id += 1
    return "\n".join(lines)
