"""The one robot interface. Every backend — the MuJoCo simulation, CAN motors — implements it.

Semantics (documented in ``docs/robot-interface.md``):

- A robot is a context manager: ``with backend(...) as robot:`` connects on enter and closes on every exit path.
- ``act(action)`` commands joint-position targets for the next control period (``1 / control_hz`` s). A
  simulated backend advances its simulation by that period; a hardware backend sends the command and returns
  (the control loop paces it).
- A robot is motors and cameras. What an episode is about (its instruction, step limit, objects, success) is a
  :class:`~xr1cli.robots.scene.Scene`'s; what may be sent is the safety filter's (:mod:`xr1cli.robots.safety`).
- The action vector is, per arm in description order: that arm's joint targets [rad], then its gripper command
  in [0, 1] (0 open, 1 closed). The state vector in an :class:`Observation` has the same layout.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from types import TracebackType

import numpy as np

from xr1cli.errors import NotAvailableError, UsageError, XR1Error
from xr1cli.robots.description import RobotDescription


@dataclass(frozen=True)
class Observation:
    """What a robot sees and feels at one instant."""

    images: dict[str, np.ndarray]  # camera name -> (H, W, 3) uint8 RGB
    joint_positions: np.ndarray  # (n_arm_joints,) [rad], arms in description order
    gripper: np.ndarray  # (n_arms,) normalized opening, 0 open .. 1 closed
    timestamp: float  # [s] since reset (simulation) or since connect (hardware)
    ee_poses: dict[str, np.ndarray] = field(default_factory=dict)  # arm -> (7,) world_T_ee: xyz [m], quat wxyz
    # hardware: the measurements are not fresh — the robot tripped (its motors are disabled and positions frozen at
    # their last reading) or a motor's last fresh feedback is older than its feedback timeout. Sim: always False.
    stale: bool = False

    def state(self, description: RobotDescription) -> np.ndarray:
        """The proprio state vector: per arm its joints (a data-only robot: its state values), then its gripper."""
        return self.state_of_arms(description.state.arm_dofs, description.state.free_values)

    def state_of_arms(self, arm_dofs: list[int] | tuple[int, ...], free_values: int = 0) -> np.ndarray:
        """:meth:`state` from the joints per arm alone (what a checkpoint stores: no robot folder needed).

        ``free_values``: values after the arms that have no gripper (a data-only robot without one: all of its
        values, in ``joint_positions``)."""
        parts: list[np.ndarray] = [np.zeros(0)]
        start = 0
        for i, dof in enumerate(arm_dofs):
            parts.append(self.joint_positions[start : start + dof])
            parts.append(self.gripper[i : i + 1])
            start += dof
        parts.append(self.joint_positions[start : start + free_values])
        return np.concatenate(parts).astype(np.float64)


@dataclass(frozen=True)
class ActionSpace:
    names: tuple[str, ...]
    low: np.ndarray  # (D,)
    high: np.ndarray  # (D,)
    max_velocity: np.ndarray  # (D,) [unit/s]; gripper rows are in [1/s] of normalized command
    # (D,) bool or None (no row): the row is a change per control step (a delta action), so its limits bound that
    # change and there is no previous command to step from
    delta: np.ndarray | None = None

    @property
    def dim(self) -> int:
        return len(self.names)


@dataclass(frozen=True)
class ObservationSpace:
    cameras: dict[str, tuple[int, int]]  # camera name -> (height, width)
    state: ActionSpace  # the state vector has the action's layout and limits


GRIPPER_MAX_VELOCITY = 4.0  # [1/s] of normalized command: a gripper closes fully in a quarter second at most


def action_space(description: RobotDescription) -> ActionSpace:
    """The action space every backend of this embodiment shares.

    A simulated robot's: its joints' position and velocity limits, grippers in [0, 1]. A data-only robot's: its
    ``[action]`` ``limits`` where it declares them (else unbounded), grippers in [0, 1]; it declares no
    velocities, and the rows of a delta action are changes per step (:attr:`ActionSpace.delta`)."""
    if not description.data_only:
        low, high, vel = [], [], []
        for arm in description.arms:
            low += [lo for lo, _ in arm.position_limits] + [0.0]
            high += [hi for _, hi in arm.position_limits] + [1.0]
            vel += list(arm.velocity_limits) + [GRIPPER_MAX_VELOCITY]
        return ActionSpace(description.action_names, np.array(low), np.array(high), np.array(vel))
    values, inf = description.action, float("inf")
    limits = values.limits or tuple((-inf, inf) for _ in values.names)
    grip = np.array([n in values.grippers for n in values.names], dtype=bool)
    low = np.where(grip, 0.0, [lo for lo, _ in limits])
    high = np.where(grip, 1.0, [hi for _, hi in limits])
    vel = np.where(grip, GRIPPER_MAX_VELOCITY, inf)
    delta = ~grip & description.actions_are_deltas
    return ActionSpace(values.names, low, high, vel, delta)


class Robot(abc.ABC):
    """Base class of every backend. Subclasses implement the underscored methods."""

    def __init__(self, description: RobotDescription, camera_size: tuple[int, int] = (96, 96)) -> None:
        self.description = description
        self.camera_size = camera_size  # (height, width) of every rendered/captured image
        self._connected = False

    # -- lifecycle -------------------------------------------------------------------------------
    def connect(self) -> None:
        if not self._connected:
            self._connect()
            self._connected = True

    def close(self) -> None:
        if self._connected:
            self._connected = False
            self._close()

    def __enter__(self) -> Robot:
        self.connect()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # -- spaces ----------------------------------------------------------------------------------
    @property
    def action_space(self) -> ActionSpace:
        return action_space(self.description)

    @property
    def observation_space(self) -> ObservationSpace:
        return ObservationSpace(
            cameras={name: self.camera_size for name in self.description.camera_names},
            state=self.action_space,
        )

    @property
    def control_period(self) -> float:
        """[s] between two actions."""
        return 1.0 / self.description.control_hz

    @property
    def step_cap(self) -> float | None:
        """A per-action change cap of this backend's own [unit] (a hardware.toml's ``max_step``), or None: the
        velocity limits alone. The safety filter applies it (``ActionFilter.for_robot``); the backend does not."""
        return None

    # -- the loop --------------------------------------------------------------------------------
    def observe(self) -> Observation:
        self._require_connected()
        return self._observe()

    def act(self, action: np.ndarray) -> None:
        """Command joint targets for the next control period. ``action`` has shape (action_dim,)."""
        self._require_connected()
        try:
            action = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as e:  # strings, ragged lists, objects: nothing is sent
            raise UsageError(
                f"robot '{self.description.name}' takes a numeric action of shape ({self.description.action_dim},);"
                f" got {type(action).__name__} that is not numbers ({e})"
            ) from None
        if action.shape != (self.description.action_dim,):
            raise UsageError(
                f"robot '{self.description.name}' takes actions of shape ({self.description.action_dim},), "
                f"got {action.shape}"
            )
        self._act(action)

    def reset(self, seed: int | None = None) -> Observation:
        """Put the robot and its world in a seeded initial state, where the backend simulates one (sim: its
        :class:`~xr1cli.sim.task_scene.SimScene` resets through this). Elsewhere the episode's scene resets the
        world (:mod:`xr1cli.robots.scene`) and this raises NotAvailableError."""
        self._require_connected()
        return self._reset(seed)

    def _require_connected(self) -> None:
        if not self._connected:
            raise XR1Error(f"robot '{self.description.name}' is not connected (use it as a context manager)")

    # -- for subclasses --------------------------------------------------------------------------
    def _connect(self) -> None:  # noqa: B027 - optional hook
        pass

    def _close(self) -> None:  # noqa: B027 - optional hook
        pass

    @abc.abstractmethod
    def _observe(self) -> Observation: ...

    @abc.abstractmethod
    def _act(self, action: np.ndarray) -> None: ...

    def _reset(self, seed: int | None) -> Observation:
        raise NotAvailableError(f"the {type(self).__name__} backend cannot reset its scene")
