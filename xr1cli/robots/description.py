"""Embodiment descriptions: ``robots/<name>/robot.toml`` validated into frozen dataclasses.

Adding a robot is adding a folder (format: ``docs/robots.md``; the schema: :mod:`xr1cli.robots.robot_toml`).
Robots are searched in ``$XR1_ROBOT_PATH`` (``:``-separated folders) and then in the project's ``robots/``.

Two kinds of folder:

- a **simulated** robot: an MJCF beside the ``robot.toml``, whose ``[[arms]]`` name its joints, actuators and
  limits; state and action are both per arm its joint positions [rad], then its gripper in [0, 1].
- a **data-only** robot (no ``mjcf``): its ``[state]`` and ``[action]`` tables declare the values of each vector
  (names, units, grippers; the action's space and frame), and its ``[[cameras]]`` the cameras. Everything that
  needs only data works with it (datasets, training, policies); what needs a model (simulation, IK, the physics
  of a deploy) meets :attr:`RobotDescription.mjcf`, which says in one line that there is none.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from xr1cli.errors import RobotDescriptionError, unknown_choice

PROJECT_ROBOTS = Path(__file__).resolve().parents[2] / "robots"
ROBOT_PATH_HINT = "robots are searched in $XR1_ROBOT_PATH, then the project's robots/"
CAMERA_ROLES = ("external", "wrist")
# What an action vector means. Simulated robots command absolute joint targets [rad] and grippers in [0, 1].
ACTION_SPACES = ("joint_positions", "joint_deltas", "ee_deltas", "ee_poses", "unknown")
DELTA_SPACES = ("joint_deltas", "ee_deltas")  # each action is a change per control step, not a target
EE_SPACES = ("ee_deltas", "ee_poses")  # Cartesian: expressed in a frame
FRAMES = ("base", "world", "ee")  # the arm's base, the world, the end effector's own (current) frame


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
class Values:
    """What one vector of a data-only robot holds (its ``[state]`` or ``[action]`` table).

    The layout is xr1's: per arm its values, then its gripper (each gripper closes an arm); a robot without a
    gripper has only its values.
    """

    names: tuple[str, ...]  # in order
    units: tuple[str, ...]  # one per value, e.g. "m", "rad", "m/step", "1" (a gripper: 0 open .. 1 closed)
    grippers: tuple[str, ...] = ()  # the names that are grippers
    frame: str = ""  # the frame Cartesian values are in (one of FRAMES); "" where not stated or not Cartesian
    limits: tuple[tuple[float, float], ...] | None = None  # per value [unit], the safety filter's; None: none

    @property
    def arm_dofs(self) -> tuple[int, ...]:
        """The values per arm before its gripper (one entry per gripper)."""
        out, start = [], 0
        for i, name in enumerate(self.names):
            if name in self.grippers:
                out.append(i - start)
                start = i + 1
        return tuple(out)

    @property
    def free_values(self) -> int:
        """Values that belong to no arm: all of them on a robot without a gripper, else none."""
        return 0 if self.grippers else len(self.names)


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
    declared_action: Values | None = None  # a data-only robot's [action]
    declared_state: Values | None = None  # a data-only robot's [state] (its [action] where it declares none)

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

    def _joint_values(self) -> Values:
        """A simulated robot's state and action: per arm its joint positions [rad], then its gripper [0, 1]."""
        names: list[str] = []
        units: list[str] = []
        for arm in self.arms:
            names += [*arm.joints, f"{arm.name}_gripper"]
            units += ["rad"] * arm.dof + ["1"]
        grippers = tuple(f"{arm.name}_gripper" for arm in self.arms)
        return Values(tuple(names), tuple(units), grippers)

    @property
    def action(self) -> Values:
        """What an action vector holds."""
        return self.declared_action or self._joint_values()

    @property
    def state(self) -> Values:
        """What a state vector holds."""
        return self.declared_state or self.declared_action or self._joint_values()

    @property
    def action_names(self) -> tuple[str, ...]:
        return self.action.names

    @property
    def action_units(self) -> tuple[str, ...]:
        return self.action.units

    @property
    def action_dim(self) -> int:
        """Per arm: its joint targets (or other values) then its gripper command."""
        return len(self.action.names)

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.state.names

    @property
    def state_units(self) -> tuple[str, ...]:
        return self.state.units

    @property
    def action_frame(self) -> str:
        return self.action.frame

    @property
    def actions_are_deltas(self) -> bool:
        """Each action is a change per control step (joint or end-effector deltas), not a target."""
        return self.action_space in DELTA_SPACES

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
        RobotDescriptionError: the folder's description is invalid (one line per problem, each naming the file,
            the table and the field).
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
    from xr1cli.robots.robot_toml import read_robot_toml

    return read_robot_toml(folder)
