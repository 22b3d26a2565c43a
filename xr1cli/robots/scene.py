"""The episode's oracle, apart from the robot: a :class:`Scene` resets the world to a seed and says how it went.

A robot (:mod:`xr1cli.robots.interface`) is motors and cameras. A scene is everything an evaluation asks about the
task: ``reset(seed)`` puts the world in its seeded start and returns the :class:`Episode` (instruction, step limit,
keypoints); ``success()`` is true, false or unknown (None); ``model`` is a MuJoCo model of the scene for a scripted
expert's IK, where there is one. Three scenes exist (docs/robot-interface.md):

- ``xr1cli.sim.task_scene.SimScene``: the MuJoCo task the ``sim`` robot lives in;
- ``xr1cli.hardware.emulation.emulated_scene.EmulatedScene``: the simulated world behind emulated CAN motors;
- ``xr1cli.deploy.operator.OperatorScene``: real hardware, where a person sets the scene up and judges it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    import mujoco


@dataclass(frozen=True)
class Episode:
    """What a scene's reset says about the episode it starts."""

    seed: int | None
    task: str  # the task's name (xr1 tasks list)
    instruction: str  # the language instruction drawn for this seed
    max_steps: int  # the time limit [control steps]
    # the task's named world poses as placed at reset, (7,) xyz [m] + quat wxyz (docs/tasks.md); empty where the
    # scene cannot see the objects (real hardware)
    keypoints: dict[str, np.ndarray] = field(default_factory=dict)


class Scene(Protocol):
    """The episode's oracle (see the module docstring)."""

    @property
    def model(self) -> mujoco.MjModel | None:
        """A MuJoCo model of the scene for kinematics (a scripted expert's IK), or None (real hardware)."""
        ...

    def reset(self, seed: int | None) -> Episode:
        """Put the world in the seeded start of an episode (the robot included, where the scene can move it)."""
        ...

    def success(self, *, final: bool = False) -> bool | None:
        """Whether the task is solved now: True, False, or None (this scene cannot tell).

        Polled after every step; ``final=True`` once at the episode's time limit (a person is asked then).
        """
        ...
