"""What a robot is, as data: the frozen dataclasses a ``robot.toml`` is validated into.

:mod:`xr1cli.robots.robot_toml` parses the files into these; :mod:`xr1cli.robots.description` finds and loads robot
folders and re-exports these names.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from xr1cli.errors import RobotDescriptionError, unknown_choice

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
