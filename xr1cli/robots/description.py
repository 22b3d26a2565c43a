"""Embodiment descriptions: ``robots/<name>/robot.toml`` validated into frozen dataclasses.

Adding a robot is adding a folder: an MJCF and a ``robot.toml`` beside it (format: ``docs/robots.md``).
Robots are searched in ``$XR1_ROBOT_PATH`` (``:``-separated folders) and then in the project's ``robots/``.

A **data-only** robot has no ``mjcf``: its ``[action]`` table names the values (per arm its values, then its
gripper), their units and the action space, and its ``[[cameras]]`` the cameras. Everything that needs only
data works with it (datasets, training, policies); what needs a model (simulation, IK, the physics of a
deploy) meets :attr:`RobotDescription.mjcf`, which says in one line that there is none.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from xr1cli.errors import RobotDescriptionError, unknown_choice
from xr1cli.tomlfields import Fields, read_toml

PROJECT_ROBOTS = Path(__file__).resolve().parents[2] / "robots"
ROBOT_PATH_HINT = "robots are searched in $XR1_ROBOT_PATH, then the project's robots/"
CAMERA_ROLES = ("external", "wrist")
# What an action vector means. MJCF robots command absolute joint targets [rad] and grippers in [0, 1].
ACTION_SPACES = ("joint_positions", "joint_deltas", "ee_deltas", "ee_poses", "unknown")


@dataclass(frozen=True)
class Gripper:
    """A parallel gripper driven by one position actuator.

    The interface speaks normalized commands: 0 = open, 1 = closed.
    """

    actuator: str  # MJCF actuator name
    joint: str  # MJCF joint whose position measures the opening
    open: float  # joint position when fully open [m]
    closed: float  # joint position when fully closed [m]

    def to_joint(self, command: float) -> float:
        """Normalized command in [0, 1] -> joint position [m]."""
        return self.open + (self.closed - self.open) * command

    def from_joint(self, q: float) -> float:
        """Joint position [m] -> normalized state in [0, 1]."""
        return (q - self.open) / (self.closed - self.open)


@dataclass(frozen=True)
class Arm:
    """One arm: its joints base to tip, its actuators, its end-effector site and gripper."""

    name: str
    base_body: str  # MJCF body whose frame is the arm's kinematic base (the published base frame)
    joints: tuple[str, ...]  # MJCF joint names, base to tip
    actuators: tuple[str, ...]  # MJCF position actuators, same order as joints
    position_limits: tuple[tuple[float, float], ...]  # per joint [rad]; must match the MJCF ranges
    velocity_limits: tuple[float, ...]  # per joint [rad/s]
    ee_site: str  # MJCF site at the tool centre point, between the fingertips
    gripper: Gripper
    wrist_camera: str | None = None

    @property
    def dof(self) -> int:
        return len(self.joints)


@dataclass(frozen=True)
class Camera:
    name: str  # MJCF camera name
    role: str  # "external" or "wrist"


@dataclass(frozen=True)
class Workspace:
    """Where tasks put their table and objects, in the world frame.

    Tasks are written once against this box, so the same skill is placed for every embodiment.
    """

    table_center: tuple[float, float, float]  # centre of the table top surface [m]
    table_size: tuple[float, float]  # table top extent x, y [m]
    reach_center: tuple[float, float]  # centre of the region every arm reaches comfortably, on the table [m]
    reach_half_extent: tuple[float, float]  # half extent x, y of that region [m]


@dataclass(frozen=True)
class RobotDescription:
    """A validated embodiment description. Everything a backend needs besides the MJCF itself."""

    name: str
    title: str
    folder: Path
    model_path: Path | None  # the MJCF; None for a data-only embodiment
    control_hz: float  # control (action) rate [Hz]
    home_keyframe: str
    arms: tuple[Arm, ...]
    cameras: tuple[Camera, ...]
    workspace_box: Workspace | None  # None for a data-only embodiment
    kinematics_source: str  # where the kinematic parameters come from (or how they were approximated)
    action_space: str = "joint_positions"  # one of ACTION_SPACES
    declared_names: tuple[str, ...] = ()  # a data-only robot's action (= state) names, in order
    units: tuple[str, ...] = ()  # one per action value, e.g. "rad", "m", "1" (a normalized gripper)

    @property
    def data_only(self) -> bool:
        return self.model_path is None

    def _no_model(self, what: str) -> RobotDescriptionError:
        return RobotDescriptionError(
            f"robot '{self.name}' is data-only (no mjcf in {self.folder / 'robot.toml'}): it has no model for "
            f"{what}; datasets, training and policies work without one"
        )

    @property
    def mjcf(self) -> Path:
        """The MJCF file. Raises RobotDescriptionError (one line) for a data-only embodiment."""
        if self.model_path is None:
            raise self._no_model("simulation, IK teleoperation or the hardware backends")
        return self.model_path

    @property
    def workspace(self) -> Workspace:
        if self.workspace_box is None:
            raise self._no_model("a task scene (no workspace box)")
        return self.workspace_box

    @property
    def action_units(self) -> tuple[str, ...]:
        if self.units:
            return self.units
        return tuple(u for arm in self.arms for u in ("rad",) * arm.dof + ("1",))

    @property
    def action_dim(self) -> int:
        """Per arm: its joint targets (or other values) then its gripper command."""
        return len(self.action_names)

    @property
    def action_names(self) -> tuple[str, ...]:
        if self.declared_names:
            return self.declared_names
        names: list[str] = []
        for arm in self.arms:
            names += arm.joints
            names.append(f"{arm.name}_gripper")
        return tuple(names)

    def arm(self, name: str) -> Arm:
        for arm in self.arms:
            if arm.name == name:
                return arm
        raise unknown_choice(f"arm of robot '{self.name}'", name, [a.name for a in self.arms])

    def camera(self, name: str) -> Camera:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        raise unknown_choice(f"camera of robot '{self.name}'", name, [c.name for c in self.cameras])

    @property
    def camera_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)


def search_path() -> list[Path]:
    extra = [Path(p) for p in os.environ.get("XR1_ROBOT_PATH", "").split(os.pathsep) if p]
    return [*extra, PROJECT_ROBOTS]


def robot_folders() -> dict[str, Path]:
    """Every robot folder on the search path, by name. Earlier folders win."""
    found: dict[str, Path] = {}
    for root in search_path():
        if not root.is_dir():
            continue
        for folder in sorted(root.iterdir()):
            if (folder / "robot.toml").is_file():
                found.setdefault(folder.name, folder)
    return found


def robot_names() -> list[str]:
    return sorted(robot_folders())


def load_robot(name_or_path: str | Path) -> RobotDescription:
    """Load a robot by name (searched on the robot path) or by folder path.

    Raises:
        UsageError: no such robot (the message lists the robots that exist).
        RobotDescriptionError: the folder's description is invalid (the message names the file and field).
    """
    path = Path(name_or_path)
    if path.is_dir():
        return _load_folder(path.resolve())
    folders = robot_folders()
    if str(name_or_path) not in folders:
        raise unknown_choice("robot", str(name_or_path), folders)
    return _load_folder(folders[str(name_or_path)])


@cache
def _load_folder(folder: Path) -> RobotDescription:
    toml_path = folder / "robot.toml"
    raw = read_toml(toml_path, RobotDescriptionError, f"{folder}: no robot.toml")
    return _parse(raw, folder, toml_path)


def _parse(raw: dict[str, Any], folder: Path, toml_path: Path) -> RobotDescription:
    top = Fields(raw, str(toml_path), RobotDescriptionError)
    if "mjcf" not in raw and "arms" in raw:
        raise RobotDescriptionError(
            f"{toml_path}: missing field 'mjcf' (a robot with [[arms]] needs its model; a data-only robot has an "
            "[action] table and no [[arms]])"
        )
    if "mjcf" not in raw:
        return _parse_data_only(top, folder, toml_path)
    mjcf = folder / top.get("mjcf", str)
    if not mjcf.is_file():
        raise RobotDescriptionError(f"{toml_path}: mjcf file '{mjcf.name}' does not exist")

    arms = []
    for i, arm_raw in enumerate(top.get("arms", list)):
        f = Fields(arm_raw, f"{toml_path} arms[{i}]", RobotDescriptionError)
        joints = f.strings("joints")
        limits = f.get("position_limits", list)
        if len(limits) != len(joints) or not all(isinstance(lim, list) and len(lim) == 2 for lim in limits):
            raise RobotDescriptionError(f"{f.where}: position_limits needs one [low, high] per joint")
        g = Fields(f.get("gripper", dict), f"{f.where}.gripper", RobotDescriptionError)
        arm = Arm(
            name=f.get("name", str),
            base_body=f.get("base_body", str),
            joints=joints,
            actuators=f.strings("actuators"),
            position_limits=tuple((float(lo), float(hi)) for lo, hi in limits),
            velocity_limits=f.floats("velocity_limits", len(joints)),
            ee_site=f.get("ee_site", str),
            gripper=Gripper(
                actuator=g.get("actuator", str),
                joint=g.get("joint", str),
                open=g.get("open", float),
                closed=g.get("closed", float),
            ),
            wrist_camera=f.get("wrist_camera", str, None),
        )
        if len(arm.actuators) != len(arm.joints):
            raise RobotDescriptionError(f"{f.where}: needs one actuator per joint")
        if any(lo >= hi for lo, hi in arm.position_limits):
            raise RobotDescriptionError(f"{f.where}: a position limit has low >= high")
        arms.append(arm)
    if not arms:
        raise RobotDescriptionError(f"{toml_path}: needs at least one arm")
    if len({a.name for a in arms}) != len(arms):
        raise RobotDescriptionError(f"{toml_path}: arm names must be unique")

    cameras = _cameras(top, toml_path)
    names = [c.name for c in cameras]
    for arm in arms:
        if arm.wrist_camera is not None and arm.wrist_camera not in names:
            raise RobotDescriptionError(f"{toml_path}: wrist camera '{arm.wrist_camera}' is not in cameras")

    w = Fields(top.get("workspace", dict), f"{toml_path} workspace", RobotDescriptionError)
    workspace = Workspace(
        table_center=w.floats("table_center", 3),  # type: ignore[arg-type]
        table_size=w.floats("table_size", 2),  # type: ignore[arg-type]
        reach_center=w.floats("reach_center", 2),  # type: ignore[arg-type]
        reach_half_extent=w.floats("reach_half_extent", 2),  # type: ignore[arg-type]
    )
    space = Fields(top.get("action", dict, {}), f"{toml_path} action", RobotDescriptionError).get(
        "space", str, "joint_positions"
    )
    return RobotDescription(
        name=top.get("name", str),
        title=top.get("title", str),
        folder=folder,
        model_path=mjcf,
        control_hz=_rate(top, toml_path),
        home_keyframe=top.get("home_keyframe", str, "home"),
        arms=tuple(arms),
        cameras=tuple(cameras),
        workspace_box=workspace,
        kinematics_source=top.get("kinematics_source", str),
        action_space=_space(space, toml_path),
    )


def _rate(top: Fields, toml_path: Path) -> float:
    control_hz = top.get("control_hz", float)
    if control_hz <= 0:
        raise RobotDescriptionError(f"{toml_path}: control_hz must be positive")
    return control_hz


def _space(space: str, toml_path: Path) -> str:
    if space not in ACTION_SPACES:
        raise RobotDescriptionError(f"{toml_path}: action space '{space}' is not one of {', '.join(ACTION_SPACES)}")
    return space


def _cameras(top: Fields, toml_path: Path) -> list[Camera]:
    cameras = []
    for i, cam_raw in enumerate(top.get("cameras", list)):
        f = Fields(cam_raw, f"{toml_path} cameras[{i}]", RobotDescriptionError)
        role = f.get("role", str)
        if role not in CAMERA_ROLES:
            raise RobotDescriptionError(f"{f.where}: role '{role}' is not one of {', '.join(CAMERA_ROLES)}")
        cameras.append(Camera(name=f.get("name", str), role=role))
    if len({c.name for c in cameras}) != len(cameras):
        raise RobotDescriptionError(f"{toml_path}: camera names must be unique")
    return cameras


def _parse_data_only(top: Fields, folder: Path, toml_path: Path) -> RobotDescription:
    """A robot.toml without mjcf: ``[action]`` names (per arm its values, then its gripper), units, space."""
    act = Fields(top.get("action", dict), f"{toml_path} action", RobotDescriptionError)
    names = act.strings("names")
    units = act.strings("units")
    grippers = act.strings("grippers")
    if not names or len(set(names)) != len(names):
        raise RobotDescriptionError(f"{act.where}: names must be a non-empty list of unique value names")
    if len(units) != len(names):
        raise RobotDescriptionError(f"{act.where}: units needs one unit per value ({len(names)}), has {len(units)}")
    if unknown := [g for g in grippers if g not in names]:
        raise RobotDescriptionError(f"{act.where}: grippers {unknown} are not among the names")
    # xr1's layout: per arm its values, then its gripper. Each gripper value closes an arm. A robot without a
    # gripper (grippers = []: a pusher, a point) has no arms, only its values.
    arms: list[Arm] = []
    start = 0
    for i, name in enumerate(names):
        if name in grippers:
            arms.append(_data_arm(f"arm{len(arms)}" if len(grippers) > 1 else "arm", names[start:i], name))
            start = i + 1
    if grippers and start != len(names):
        raise RobotDescriptionError(
            f"{act.where}: values {list(names[start:])} follow the last gripper; xr1 lays out each arm as its "
            "values, then its gripper (list the gripper value last in grippers)"
        )
    cameras = _cameras(top, toml_path)
    if not cameras:
        raise RobotDescriptionError(f"{toml_path}: a data-only robot needs its [[cameras]] (name and role)")
    return RobotDescription(
        name=top.get("name", str),
        title=top.get("title", str, "data-only embodiment"),
        folder=folder,
        model_path=None,
        control_hz=_rate(top, toml_path),
        home_keyframe="",
        arms=tuple(arms),
        cameras=tuple(cameras),
        workspace_box=None,
        kinematics_source=top.get("kinematics_source", str, "none: data-only"),
        action_space=_space(act.get("space", str), toml_path),
        declared_names=names,
        units=units,
    )


def _data_arm(name: str, values: tuple[str, ...], gripper: str) -> Arm:
    """An arm of a data-only robot: value names and its gripper; no model, so no limits to clamp to."""
    inf = float("inf")
    return Arm(
        name=name,
        base_body="",
        joints=values,
        actuators=values,
        position_limits=tuple((-inf, inf) for _ in values),
        velocity_limits=tuple(inf for _ in values),
        ee_site="",
        gripper=Gripper(actuator=gripper, joint=gripper, open=0.0, closed=1.0),
    )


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
) -> Path:
    """Write ``root/<name>/robot.toml`` for a data-only embodiment and return the folder (validated by loading).

    Raises:
        RobotDescriptionError: the layout is not xr1's (each arm's values, then its gripper), or the folder
            has a robot.toml already.
    """
    import json

    folder = root / name
    if (folder / "robot.toml").exists():
        raise RobotDescriptionError(f"{folder / 'robot.toml'}: exists already")
    units = units or tuple("1" if n in grippers else "unknown" for n in names)
    lines = [
        "# A data-only embodiment (no MJCF): docs/robots.md. Check the action space and units: the source of",
        "# the data may not state them, and training assumes what they say.",
        f"name = {json.dumps(name)}",
        f"title = {json.dumps(title or f'{name} (data-only)')}",
        f"control_hz = {float(control_hz)!r}",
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
        _parse(read_toml(tmp_root / "robot.toml", RobotDescriptionError, ""), folder, folder / "robot.toml")
    except RobotDescriptionError:
        (tmp_root / "robot.toml").unlink()
        tmp_root.rmdir()
        raise
    tmp_root.rename(folder)
    return folder
