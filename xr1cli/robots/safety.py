"""The safety filter between a policy and any robot: works on plain action vectors and an :class:`ActionSpace`.

One filter instance per run stands in front of the robot (``ActionFilter.for_robot``): the deploy loop applies it
once to every command, and a backend does not cap the step again (the CAN backend keeps only what protects its
motors whatever it is sent: finite values, position limits, setpoints moving no faster than the velocity limits;
docs/hardware.md).

Order matters. Non-finite values are rejected *before* anything else, because clamping NaN with min/max yields a
limit — a full-scale command. Then, per dimension:

1. position limits: ``low <= a <= high`` (optionally shrunk by ``margin`` from each end),
2. a per-step change cap relative to the last command that passed: ``|a - a_prev| <= min(max_velocity * period,
   max_step)``, which bounds velocity and any jump (e.g. after a pause).

The rows of a delta action (:attr:`ActionSpace.delta`: joint or end-effector deltas) are already changes per
step: their position limits bound the change itself, the step cap bounds ``|a|`` instead of ``|a - a_prev|``,
and a reset's measured state (a position, not a delta) gives them no reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from xr1cli.errors import SafetyError
from xr1cli.robots.interface import ActionSpace, Robot


def require_finite(vector: np.ndarray, space: ActionSpace, what: str = "action") -> np.ndarray:
    """``vector`` as float64 of the space's shape; :class:`SafetyError` naming its first non-finite dimension.

    Before any clamp: clamping NaN with min/max yields a limit, a full-scale command.
    """
    a = np.asarray(vector, dtype=np.float64)
    if a.shape != (space.dim,):
        raise SafetyError(f"{what} has shape {a.shape}, the action space has ({space.dim},)")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise SafetyError(f"{what}[{i}] ({space.names[i]}) is {a[i]}: refused, nothing sent")
    return a


@dataclass
class FilterReport:
    """What the last call changed: which dimensions hit a position limit or the step cap."""

    position_clamped: np.ndarray  # (D,) bool
    step_clamped: np.ndarray  # (D,) bool

    @property
    def any(self) -> bool:
        return bool(self.position_clamped.any() or self.step_clamped.any())


class ActionFilter:
    """Clamps action vectors into an action space, rejects non-finite ones, caps the per-step change.

    Args:
        space: Limits and velocity limits per dimension.
        period: Control period [s]: one action per period.
        max_step: Extra per-step cap [unit] (scalar or (D,)); None = velocity limit only.
        margin: Keep this far inside the position limits [unit] (scalar or (D,)).
    """

    def __init__(
        self,
        space: ActionSpace,
        period: float,
        max_step: float | np.ndarray | None = None,
        margin: float | np.ndarray = 0.0,
    ) -> None:
        if period <= 0:
            raise ValueError("period must be positive")
        self.space = space
        margin = np.broadcast_to(np.asarray(margin, dtype=np.float64), (space.dim,))
        self.low = space.low + margin
        self.high = space.high - margin
        if np.any(self.low > self.high):
            raise ValueError("margin leaves an empty range")
        self.period = period
        self.max_velocity = np.asarray(space.max_velocity, dtype=np.float64)
        step = self.max_velocity * period
        if max_step is not None:
            step = np.minimum(step, np.broadcast_to(np.asarray(max_step, dtype=np.float64), (space.dim,)))
        self.step = step  # (D,) largest change per call
        self.delta = np.zeros(space.dim, bool) if space.delta is None else np.asarray(space.delta, dtype=bool)
        self.previous: np.ndarray | None = None
        self.report = FilterReport(np.zeros(space.dim, bool), np.zeros(space.dim, bool))

    @classmethod
    def for_robot(cls, robot: Robot, max_step: float | np.ndarray | None = None) -> ActionFilter:
        """The filter for commands to ``robot``: its action space and control period, and the tighter of
        ``max_step`` and the robot's own :attr:`~xr1cli.robots.interface.Robot.step_cap` (a hardware.toml's)."""
        caps = [c for c in (max_step, robot.step_cap) if c is not None]
        cap = None if not caps else np.minimum.reduce([np.broadcast_to(c, (robot.action_space.dim,)) for c in caps])
        return cls(robot.action_space, robot.control_period, max_step=cap)

    def reset(self, current: np.ndarray | None) -> None:
        """Start from ``current`` (the measured state), or with no step reference (None)."""
        if current is None:
            self.previous = None
            return
        current = self.check_finite(current, "state")
        self.previous = np.where(self.delta, 0.0, np.clip(current, self.low, self.high))

    def check_finite(self, action: np.ndarray, what: str = "action") -> np.ndarray:
        """Raise :class:`SafetyError` naming the first non-finite dimension; return the vector as float64."""
        return require_finite(action, self.space, what)

    def __call__(self, action: np.ndarray) -> np.ndarray:
        """The safe version of ``action`` (D,) (a new array); raises :class:`SafetyError` if it is not finite."""
        a = self.check_finite(action)
        clipped = np.clip(a, self.low, self.high)
        position_clamped = clipped != a
        step_clamped = np.zeros_like(position_clamped)
        if self.previous is not None or self.delta.any():
            # a delta row steps from zero (it is the change itself); a position row from the last command
            reference = np.where(self.delta, 0.0, self.previous if self.previous is not None else clipped)
            lo, hi = reference - self.step, reference + self.step
            stepped = np.clip(clipped, lo, hi)
            step_clamped = stepped != clipped
            clipped = stepped
        self.report = FilterReport(position_clamped, step_clamped)
        self.previous = clipped.copy()
        return clipped
