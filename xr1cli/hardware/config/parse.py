"""Reading ``hardware.toml``: strict tables, values in range, cross-checked with ``robot.toml``.

The file's top level is the schema's own (:mod:`~xr1cli.hardware.config.schema`): the Damiao motors' ``[bus]``,
``[[motors]]`` and ``[defaults]``, ``[control]``, ``[[cameras]]`` and ``[[leaders]]``. Each ``[[arms]]`` table is
read by the motor family its ``driver`` names (:mod:`xr1cli.hardware.families`), which is how a new family brings
its own fields without an edit here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from xr1cli.errors import HardwareError
from xr1cli.hardware.config.leaders import leaders
from xr1cli.hardware.config.schema import (
    CAMERA_KEYS,
    CONTROL_KEYS,
    DEFAULT_DRIVER,
    FEEDFORWARD,
    MOTOR_KEYS,
    TOP_KEYS,
    CameraConfig,
    HardwareDescription,
    MotorConfig,
)
from xr1cli.hardware.config.tables import bus as read_bus
from xr1cli.hardware.config.tables import get, strict
from xr1cli.hardware.damiao.protocol import KD_MAX, KP_MAX, MOTOR_TYPES
from xr1cli.hardware.families import FAMILIES, family
from xr1cli.robots.description import RobotDescription
from xr1cli.tomlfields import read_toml


def load_hardware(description: RobotDescription, path: Path | None = None) -> HardwareDescription:
    """Read and validate ``hardware.toml`` of a robot (or ``path``), cross-checked against its description.

    Raises:
        HardwareError: a missing file or an invalid field (the message names the file and the field).
    """
    path = path or description.folder / "hardware.toml"
    raw = read_toml(path, HardwareError, f"robot '{description.name}' has no hardware description ({path})")
    return parse_hardware(raw, description, path)


def parse_hardware(raw: dict[str, Any], description: RobotDescription, path: Path) -> HardwareDescription:
    """Validate a parsed hardware.toml: every table and key known (one line naming the closest valid name
    otherwise), every value in range, no two motors sharing an id, no two arms (followers or leaders) on one bus.

    Raises:
        HardwareError: one line naming the file, the table, the key or the motors.
    """
    where = str(path)
    strict(raw, TOP_KEYS, where)
    arms, on_bus = _arms(raw, description, where)
    named = {p.arm for p in arms}
    damiao_arms = [a for a in description.arms if a.name not in named]

    bus = read_bus(get(raw, "bus", dict, where), f"{where} [bus]") if damiao_arms or "bus" in raw else None
    motors = _motors(raw, description, damiao_arms, where)
    if bus is not None and (bus.interface, bus.channel) in on_bus:
        arm = on_bus[(bus.interface, bus.channel)]
        title = family(_driver_of(arms, arm)).title
        raise HardwareError(f"{where}: arm '{arm}' is on the Damiao motors' bus {bus.interface}:{bus.channel}; a "
                            f"{title} arm needs a bus of its own")  # fmt: skip

    cameras = []
    for i, c in enumerate(get(raw, "cameras", list, where, [])):
        strict(c, CAMERA_KEYS, f"{where} cameras[{i}]")
        name = get(c, "name", str, f"{where} cameras[{i}]")
        if name not in description.camera_names:
            raise HardwareError(f"{where} cameras[{i}]: '{name}' is not a camera of robot '{description.name}'")
        cameras.append(CameraConfig(name, get(c, "source", (int, str), f"{where} cameras[{i}]")))
    s = get(raw, "control", dict, where, {})
    sw = f"{where} [control]"
    strict(s, CONTROL_KEYS, sw)
    feedforward = get(s, "feedforward", str, sw, "gravity")
    if feedforward not in FEEDFORWARD:
        raise HardwareError(f"{sw}: feedforward '{feedforward}' is not one of {', '.join(FEEDFORWARD)}")
    taken = {(p.bus.interface, p.bus.channel): f"arm '{p.arm}'" for p in arms}
    if bus is not None:
        taken[(bus.interface, bus.channel)] = "the Damiao motors' [bus]"
    return HardwareDescription(
        robot=description.name,
        path=path,
        bus=bus,
        motors=motors,
        cameras=tuple(cameras),
        servo_hz=get(s, "servo_hz", float, sw, 100.0),
        max_step=get(s, "max_step", float, sw, 0.2),
        feedback_timeout=get(s, "feedback_timeout", float, sw, 0.05),
        command_timeout=get(s, "command_timeout", float, sw, 0.25),
        stream_timeout=get(s, "stream_timeout", float, sw, 0.07),
        feedforward=feedforward,
        arms=arms,
        leaders=leaders(raw, description, taken, where),
    )


def _driver_of(arms: tuple[Any, ...], name: str) -> str:
    """The driver of the ``[[arms]]`` config named ``name``."""
    return next(a.driver for a in arms if a.arm == name)


def _arms(
    raw: dict[str, Any], description: RobotDescription, where: str
) -> tuple[tuple[Any, ...], dict[tuple[str, str], str]]:
    """``[[arms]]``: each read by its driver's family (a Damiao arm's table holds only its name and driver), in
    robot.toml's arm order; and which arm is on which bus (every arm of such a table has a bus of its own)."""
    arm_names = [a.name for a in description.arms]
    arms: list[Any] = []
    for i, a in enumerate(get(raw, "arms", list, where, [])):
        w = f"{where} arms[{i}]"
        named = a.get("driver") if isinstance(a, dict) else None
        strict(a, family(named).arm_keys if named in FAMILIES else ("name", "driver"), w)
        name = get(a, "name", str, w)
        if name not in arm_names:
            raise HardwareError(
                f"{w}: '{name}' is not an arm of robot '{description.name}' (valid: {', '.join(arm_names)})"
            )
        driver = get(a, "driver", str, w, DEFAULT_DRIVER)
        if driver not in FAMILIES:
            raise HardwareError(f"{w}: driver '{driver}' is not one of {', '.join(FAMILIES)}")
        if (config := family(driver).parse_arm(a, description.arm(name), w)) is not None:
            arms.append(config)
    if len({p.arm for p in arms}) != len(arms):
        raise HardwareError(f"{where}: an arm is described more than once")
    on_bus: dict[tuple[str, str], str] = {}
    for p in arms:
        key = (p.bus.interface, p.bus.channel)
        if key in on_bus:
            raise HardwareError(
                f"{where}: arms '{on_bus[key]}' and '{p.arm}' are both on bus {key[0]}:{key[1]}; each "
                f"{family(p.driver).title} arm needs a bus of its own"
            )
        on_bus[key] = p.arm
    arms.sort(key=lambda p: arm_names.index(p.arm))
    return tuple(arms), on_bus


def _motors(raw: dict[str, Any], description: RobotDescription, damiao_arms: list[Any], where: str
            ) -> tuple[MotorConfig, ...]:  # fmt: skip
    """``[[motors]]`` (with ``[defaults]``): exactly one per joint and gripper of the Damiao arms, in action order,
    every id distinct, every joint range inside its motor's ±PMAX."""
    defaults = get(raw, "defaults", dict, where, {})
    strict(defaults, tuple(k for k in MOTOR_KEYS if k not in ("joint", "can_id", "master_id")), f"{where} [defaults]")
    motors = [_motor(m, defaults, f"{where} motors[{i}]") for i, m in enumerate(get(raw, "motors", list, where, []))]

    expected = [j for a in damiao_arms for j in (*a.joints, f"{a.name}_gripper")]
    by_joint = {m.joint: m for m in motors}
    if len(by_joint) != len(motors):
        raise HardwareError(f"{where}: a joint is mapped to more than one motor")
    if unknown := sorted(set(by_joint) - set(expected)):
        valid = ", ".join(expected) or "none: no arm of it is a Damiao arm"
        raise HardwareError(f"{where}: '{unknown[0]}' is not a joint of robot '{description.name}' (valid: {valid})")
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
    return tuple(by_joint[j] for j in expected)


def _joint_limits(description: RobotDescription) -> dict[str, tuple[float, float]]:
    limits: dict[str, tuple[float, float]] = {}
    for arm in description.arms:
        limits.update(zip(arm.joints, arm.position_limits, strict=True))
        limits[f"{arm.name}_gripper"] = (0.0, 1.0)
    return limits


def _motor(raw: dict[str, Any], defaults: dict[str, Any], where: str) -> MotorConfig:
    if isinstance(raw, dict) and isinstance(raw.get("joint"), str):
        where = f"{where} ('{raw['joint']}')"
    strict(raw, MOTOR_KEYS, where)
    merged = {**defaults, **raw}

    def opt_float(key: str) -> float | None:
        return get(merged, key, float, where, None)

    m = MotorConfig(
        joint=get(merged, "joint", str, where),
        can_id=get(merged, "can_id", int, where),
        master_id=get(merged, "master_id", int, where),
        motor_type=get(merged, "motor_type", str, where),
        direction=get(merged, "direction", int, where, 1),
        zero_offset=get(merged, "zero_offset", float, where, 0.0),
        kp=get(merged, "kp", float, where, 30.0),
        kd=get(merged, "kd", float, where, 1.0),
        torque_limit=opt_float("torque_limit"),
        can_timeout=get(merged, "can_timeout", int, where, 2000),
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
