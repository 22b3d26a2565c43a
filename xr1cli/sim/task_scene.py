"""The ``sim`` robot's task as a :class:`~xr1cli.robots.scene.Scene`: the MuJoCo world the robot lives in.

Robot and scene share one simulation here (the robot's reset re-seeds the whole world); the scene is the task's
side of it: the instruction and time limit of the seed, the keypoints, the success predicate.
"""

from __future__ import annotations

import mujoco

from xr1cli.robots.scene import Episode
from xr1cli.sim.backend import SimRobot


class SimScene:
    """The task scene of a connected :class:`SimRobot`."""

    def __init__(self, sim: SimRobot) -> None:
        self.sim = sim

    @property
    def model(self) -> mujoco.MjModel:
        # read at every use: a perturbed scene is recompiled at each reset
        return self.sim.model

    def reset(self, seed: int | None) -> Episode:
        self.sim.reset(seed)
        task = self.sim.task
        return Episode(
            seed=seed,
            task=task.name if task is not None else "",
            instruction=self.sim.instruction,
            max_steps=self.sim.max_steps,
            keypoints=self.sim.keypoints(),
        )

    def success(self, *, final: bool = False) -> bool:
        return bool(self.sim.success())
