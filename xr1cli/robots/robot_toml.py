"""The schema of ``robot.toml`` and its reading into a :class:`~xr1cli.robots.description.RobotDescription`.

Every table is a :class:`~xr1cli.tomlfields.Schema` (the keys, their types, ranges and closed sets): an unknown
or misspelt key is refused with the closest valid name, and every problem of a file is reported in one run, one
line each (docs/robots.md lists the keys). A file with ``mjcf`` (or ``[[arms]]``) is a simulated robot; one
without is a data-only robot, with ``[state]`` and ``[action]`` tables of its own.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from xr1cli.errors import RobotDescriptionError
from xr1cli.robots.spec import (
    ACTION_SPACES,
    CAMERA_ROLES,
    DELTA_SPACES,
    EE_SPACES,
    FRAMES,
    Arm,
    Camera,
    Gripper,
    RobotDescription,
    Values,
    Workspace,
)
from xr1cli.tomlfields import Key, Problems, Schema, read_checked, read_toml

# The units a value may have. "/step": a change per control step (what a delta action is); "1": unitless,
# a gripper's 0 open .. 1 closed; "unknown": the source of the data did not say (imports).
UNITS = ("rad", "deg", "m", "mm", "rad/s", "m/s", "rad/step", "deg/step", "m/step", "mm/step", "1", "unknown")


def _gripper_check(g: dict[str, Any]) -> list[str]:
    return ["open and closed must differ"] if g["open"] == g["closed"] else []


def _arm_check(a: dict[str, Any]) -> list[str]:
    n, out = len(a["joints"]), []
    for key in ("actuators", "position_limits", "velocity_limits"):
        if len(a[key]) != n:
            out.append(f"field '{key}' needs one entry per joint ({n}), has {len(a[key])}")
    if any(lo >= hi for lo, hi in a["position_limits"]):
        out.append("field 'position_limits' has a limit with low >= high")
    return out


CAMERA = Schema({
    "name": Key("string", "camera name (simulated robots: the MJCF camera)"),
    "role": Key("string", "what it sees", choices=CAMERA_ROLES),
})  # fmt: skip
GRIPPER = Schema({
    "actuator": Key("string", "MJCF position actuator that drives both fingers"),
    "joint": Key("string", "MJCF joint whose position measures the opening [m]"),
    "open": Key("number", "that joint's position when open [m]"),
    "closed": Key("number", "that joint's position when closed [m]"),
}, _gripper_check)  # fmt: skip
ARM = Schema({
    "name": Key("string", "'arm' for one arm; 'left', 'right' for two"),
    "base_body": Key("string", "MJCF body at the published base frame"),
    "joints": Key("strings", "MJCF hinge joints, base to tip", nonempty=True, unique=True),
    "actuators": Key("strings", "MJCF position actuators, in the joints' order", unique=True),
    "position_limits": Key("pairs", "[low, high] per joint [rad], equal to the MJCF ranges"),
    "velocity_limits": Key("numbers", "per joint [rad/s], the published maxima", above=0),
    "ee_site": Key("string", "MJCF site at the tool centre point"),
    "wrist_camera": Key("string", "the camera on this arm's hand", default=None),
    "gripper": Key("table", "the arm's parallel gripper", schema=GRIPPER),
}, _arm_check)  # fmt: skip
WORKSPACE = Schema({
    "table_center": Key("numbers", "centre of the table top surface, world frame [m]", length=3),
    "table_size": Key("numbers", "table top extent x, y [m]", length=2, above=0),
    "reach_center": Key("numbers", "centre of the region every arm reaches comfortably [m]", length=2),
    "reach_half_extent": Key("numbers", "half extent x, y of that region [m]", length=2, above=0),
})  # fmt: skip
SIM_ACTION = Schema({
    "space": Key("string", "what the simulation and CAN backends execute", default="joint_positions",
                 choices=("joint_positions",)),
})  # fmt: skip
SIM_ROBOT = Schema({
    "name": Key("string", "= the folder name"),
    "title": Key("string", "one line shown by `xr1 robots list`"),
    "mjcf": Key("string", "the MJCF file, beside robot.toml"),
    "control_hz": Key("number", "action rate [Hz]", above=0),
    "home_keyframe": Key("string", "MJCF keyframe of the home pose", default="home"),
    "kinematics_source": Key("string", "where the kinematic parameters come from"),
    "arms": Key("tables", "one per arm; two arms: left (+y) first", nonempty=True, schema=ARM),
    "cameras": Key("tables", "the cameras", nonempty=True, schema=CAMERA),
    "workspace": Key("table", "where tasks put their table and objects", schema=WORKSPACE),
    "action": Key("table", "what an action is", default=None, schema=SIM_ACTION),
})  # fmt: skip


def _values_check(v: dict[str, Any]) -> list[str]:
    """One vector's rules: a unit per name, grippers among the names and unitless, xr1's per-arm layout."""
    names, units, grippers, out = v["names"], v["units"], v["grippers"], []
    if len(units) != len(names):
        out.append(f"units needs one unit per value ({len(names)}), has {len(units)}")
    if unknown := [g for g in grippers if g not in names]:
        out.append(f"grippers {unknown} are not among the names")
    elif grippers and names[-1] not in grippers:
        last = max(names.index(g) for g in grippers)
        out.append(
            f"values {list(names[last + 1 :])} follow the last gripper; xr1 lays out each arm as its values, then "
            "its gripper (list the gripper value last in grippers)"
        )
    if len(units) == len(names) and (bad := [g for g in grippers if g in names and units[names.index(g)] != "1"]):
        out.append(f"gripper '{bad[0]}' has unit '{units[names.index(bad[0])]}'; a gripper is '1' (0 open .. 1 closed)")
    limits = v.get("limits")
    if limits is not None and len(limits) != len(names):
        out.append(f"limits needs one [low, high] per value ({len(names)}), has {len(limits)}")
    if limits is not None and any(lo >= hi for lo, hi in limits):
        out.append("field 'limits' has a limit with low >= high")
    return out


def _action_check(v: dict[str, Any]) -> list[str]:
    out = _values_check(v)
    if v["frame"] and v["space"] not in EE_SPACES:
        out.append(f"frame '{v['frame']}' is for end-effector spaces ({', '.join(EE_SPACES)}), not {v['space']}")
    return out


_NAMES = Key("strings", "the values, in order: per arm its values, then its gripper", nonempty=True, unique=True)
_UNITS = Key("strings", "one per value", choices=UNITS)
_GRIPPERS = Key("strings", "the values that are grippers (0 open .. 1 closed); none: a robot without one",
                default=(), unique=True)  # fmt: skip
_FRAME = Key("string", "the frame Cartesian values are in", default="", choices=FRAMES)
DATA_STATE = Schema({"names": _NAMES, "units": _UNITS, "grippers": _GRIPPERS, "frame": _FRAME}, _values_check)
DATA_ACTION = Schema({
    "space": Key("string", "what an action is", choices=ACTION_SPACES),
    "names": _NAMES,
    "units": _UNITS,
    "grippers": _GRIPPERS,
    "frame": _FRAME,
    "limits": Key("pairs", "[low, high] per value [unit]: the safety filter's bounds (a delta's: per step)",
                  default=None),
}, _action_check)  # fmt: skip
DATA_ROBOT = Schema({
    "name": Key("string", "= the folder name"),
    "title": Key("string", "one line shown by `xr1 robots list`", default="data-only embodiment"),
    "control_hz": Key("number", "action rate [Hz]", above=0),
    "kinematics_source": Key("string", "where the kinematics come from", default="none: data-only"),
    "state": Key("table", "what a state is; absent: the [action]'s names and units", default=None,
                 schema=DATA_STATE),
    "action": Key("table", "what an action is", schema=DATA_ACTION),
    "cameras": Key("tables", "the cameras of the episodes", nonempty=True, schema=CAMERA),
})  # fmt: skip
# keys only a simulated robot has: their presence makes a file one (so a missing mjcf is named as missing)
SIM_ONLY_KEYS = ("mjcf", "arms", "workspace", "home_keyframe")


def read_robot_toml(folder: Path) -> RobotDescription:
    """The description in ``folder/robot.toml``.

    Raises:
        RobotDescriptionError: every problem of the file, one line each, naming the file, the table and the key.
    """
    toml_path = folder / "robot.toml"
    raw = read_toml(toml_path, RobotDescriptionError, f"{folder}: no robot.toml")
    return parse_robot(raw, folder, toml_path)


def parse_robot(raw: dict[str, Any], folder: Path, toml_path: Path) -> RobotDescription:
    """A parsed robot.toml, checked against its schema (:data:`SIM_ROBOT` or :data:`DATA_ROBOT`)."""
    if any(k in raw for k in SIM_ONLY_KEYS):
        return _simulated(read_checked(raw, SIM_ROBOT, str(toml_path), RobotDescriptionError), folder, toml_path)
    return _data_only(read_checked(raw, DATA_ROBOT, str(toml_path), RobotDescriptionError), folder, toml_path)


def _cameras(d: dict[str, Any], where: str, problems: Problems) -> tuple[Camera, ...]:
    cameras = tuple(Camera(c["name"], c["role"]) for c in d["cameras"])
    names = [c.name for c in cameras]
    if dup := next((n for n in names if names.count(n) > 1), None):
        problems.add(where, f"camera '{dup}' is listed twice (camera names must be unique)")
    return cameras


def _simulated(d: dict[str, Any], folder: Path, toml_path: Path) -> RobotDescription:
    where, problems = str(toml_path), Problems()
    mjcf = folder / d["mjcf"]
    if not mjcf.is_file():
        problems.add(where, f"mjcf file '{d['mjcf']}' does not exist")
    arms = tuple(
        Arm(
            name=a["name"],
            base_body=a["base_body"],
            joints=a["joints"],
            actuators=a["actuators"],
            position_limits=a["position_limits"],
            velocity_limits=a["velocity_limits"],
            ee_site=a["ee_site"],
            gripper=Gripper(**a["gripper"]),
            wrist_camera=a["wrist_camera"],
        )
        for a in d["arms"]
    )
    arm_names = [a.name for a in arms]
    if dup := next((n for n in arm_names if arm_names.count(n) > 1), None):
        problems.add(where, f"arm '{dup}' is listed twice (arm names must be unique)")
    cameras = _cameras(d, where, problems)
    for i, arm in enumerate(arms):
        if arm.wrist_camera is not None and arm.wrist_camera not in [c.name for c in cameras]:
            problems.add(f"{where} [arms[{i}]]", f"wrist camera '{arm.wrist_camera}' is not in cameras")
    problems.raise_any(RobotDescriptionError)
    return RobotDescription(
        name=d["name"],
        title=d["title"],
        folder=folder,
        model_path=mjcf,
        control_hz=d["control_hz"],
        home_keyframe=d["home_keyframe"],
        arms=arms,
        cameras=cameras,
        workspace_box=Workspace(**d["workspace"]),
        kinematics_source=d["kinematics_source"],
        action_space=(d["action"] or {"space": "joint_positions"})["space"],
    )


def _values(v: dict[str, Any]) -> Values:
    return Values(v["names"], v["units"], v["grippers"], v["frame"], v.get("limits"))


def _data_only(d: dict[str, Any], folder: Path, toml_path: Path) -> RobotDescription:
    """A robot.toml without mjcf: what its state and action vectors hold, and its cameras."""
    where, problems = str(toml_path), Problems()
    action, state = _values(d["action"]), _values(d["state"]) if d["state"] is not None else None
    space = d["action"]["space"]
    if state is not None and space in DELTA_SPACES:
        # a declared state says what the positions are; the deltas then are changes per step ("m/step")
        absolute = [u for n, u in zip(action.names, action.units, strict=True) if n not in action.grippers]
        if wrong := [u for u in absolute if not u.endswith("/step") and u != "unknown"]:
            problems.add(
                f"{where} [action]",
                f"a {space} action is a change per control step: unit '{wrong[0]}' should be '{wrong[0]}/step'",
            )
    cameras = _cameras(d, where, problems)
    problems.raise_any(RobotDescriptionError)
    return RobotDescription(
        name=d["name"],
        title=d["title"],
        folder=folder,
        model_path=None,
        control_hz=d["control_hz"],
        home_keyframe="",
        arms=tuple(_data_arms(action)),
        cameras=cameras,
        workspace_box=None,
        kinematics_source=d["kinematics_source"],
        action_space=space,
        declared_action=action,
        declared_state=state,
    )


def _data_arms(action: Values) -> list[Arm]:
    """The arms of a data-only robot: each gripper closes one; no model, so no MJCF names and no limits."""
    arms, start = [], 0
    inf = float("inf")
    for i, name in enumerate(action.names):
        if name not in action.grippers:
            continue
        values = action.names[start:i]
        arms.append(
            Arm(
                name=f"arm{len(arms)}" if len(action.grippers) > 1 else "arm",
                base_body="",
                joints=values,
                actuators=values,
                position_limits=tuple((-inf, inf) for _ in values),
                velocity_limits=tuple(inf for _ in values),
                ee_site="",
                gripper=Gripper(actuator=name, joint=name, open=0.0, closed=1.0),
            )
        )
        start = i + 1
    return arms


def write_data_only(
    root: Path,
    name: str,
    *,
    names: tuple[str, ...],
    grippers: tuple[str, ...],
    cameras: tuple[Camera, ...],
    control_hz: float,
    action_space: str = "unknown",
    units: tuple[str, ...] | None = None,
    title: str = "",
    state_names: tuple[str, ...] | None = None,
    state_grippers: tuple[str, ...] | None = None,
) -> Path:
    """Write ``root/<name>/robot.toml`` for a data-only embodiment and return the folder (validated by loading).

    ``state_names``: where the state holds other values than the action (default: the same), a ``[state]``
    table of its own, its units "unknown" (the grippers' "1"); its gripper values are ``state_grippers``
    [default: those of ``state_names`` among ``grippers``].

    Raises:
        RobotDescriptionError: the layout is not xr1's (each arm's values, then its gripper), or the folder
            has a robot.toml already.
    """
    folder = root / name
    if (folder / "robot.toml").exists():
        raise RobotDescriptionError(f"{folder / 'robot.toml'}: exists already")

    if state_grippers is None:
        state_grippers = tuple(n for n in state_names or () if n in grippers)

    def units_of(values: tuple[str, ...], grips: tuple[str, ...]) -> tuple[str, ...]:
        return tuple("1" if n in grips else "unknown" for n in values)

    units = units or units_of(names, grippers)
    lines = [
        "# A data-only embodiment (no MJCF): docs/robots.md. Check the action space and units: the source of",
        "# the data may not state them, and training assumes what they say.",
        f"name = {json.dumps(name)}",
        f"title = {json.dumps(title or f'{name} (data-only)')}",
        f"control_hz = {float(control_hz)!r}",
    ]
    if state_names is not None and state_names != names:
        lines += [
            "",
            "[state]",
            f"names = {json.dumps(list(state_names))}",
            f"units = {json.dumps(list(units_of(state_names, state_grippers)))}",
            f"grippers = {json.dumps(list(state_grippers))}  # 0 open .. 1 closed",
        ]
    lines += [
        "",
        "[action]",
        f"space = {json.dumps(action_space)}  # {' | '.join(ACTION_SPACES)}",
        f"names = {json.dumps(list(names))}",
        f"units = {json.dumps(list(units))}",
        f"grippers = {json.dumps(list(grippers))}  # 0 open .. 1 closed",
    ]
    for cam in cameras:
        lines += ["", "[[cameras]]", f"name = {json.dumps(cam.name)}", f"role = {json.dumps(cam.role)}"]
    tmp_root = folder.with_name(f".{name}.new")
    tmp_root.mkdir(parents=True, exist_ok=True)
    (tmp_root / "robot.toml").write_text("\n".join(lines) + "\n")
    try:
        parse_robot(read_toml(tmp_root / "robot.toml", RobotDescriptionError, ""), folder, folder / "robot.toml")
    except RobotDescriptionError:
        (tmp_root / "robot.toml").unlink()
        tmp_root.rmdir()
        raise
    tmp_root.rename(folder)
    return folder
