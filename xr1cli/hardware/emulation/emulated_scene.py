"""The simulated world behind emulated CAN motors as an episode's :class:`~xr1cli.robots.scene.Scene`.

An emulator can do what no real robot can: put the world back to a seed, and tell whether the task succeeded. It
does so through the side channel's operations (:mod:`xr1cli.hardware.emulation.scene_control`): in-process on a
:class:`~xr1cli.hardware.emulation.scene_control.SceneOracle`, across processes on a
:class:`~xr1cli.hardware.emulation.scene_control.SceneClient`. A reset teleports the arm, so it runs through
:meth:`CanRobot.reposition <xr1cli.hardware.robot.backend.CanRobot.reposition>`: no motor command while the world jumps,
then the robot holds the new pose.
"""

from __future__ import annotations

from typing import Any, Protocol

import mujoco
import numpy as np

from xr1cli.errors import HardwareError, UsageError
from xr1cli.hardware.robot.backend import CanRobot
from xr1cli.robots.scene import Episode


class SceneControl(Protocol):
    """The side channel's end: a SceneOracle (in-process) or a SceneClient (another process)."""

    def call(self, op: str, **fields: Any) -> dict[str, Any]: ...


class EmulatedScene:
    """The emulated task scene that ``robot``'s motors drive.

    Args:
        robot: The CAN robot on the emulator's bus (connected before the first reset).
        control: The emulator's side channel.
        task: The task deploy evaluates: the emulator must serve it.
        where: The emulator, as error messages name it.

    Raises:
        HardwareError: the emulator emulates another robot. UsageError: it serves another task.
    """

    def __init__(self, robot: CanRobot, control: SceneControl, task: str, where: str = "the emulator") -> None:
        info = control.call("info")
        if info["robot"] != robot.description.name:
            raise HardwareError(f"{where} emulates '{info['robot']}', not '{robot.description.name}'")
        if info["task"] != task:
            raise UsageError(f"{where} serves task '{info['task']}', not '{task}'")
        self.robot, self.control, self.task = robot, control, task
        self._model: mujoco.MjModel | None = None

    @property
    def model(self) -> mujoco.MjModel:
        """The task scene compiled here, for kinematics only (the emulator's physics runs elsewhere)."""
        if self._model is None:
            from xr1cli.sim.scene import build_scene
            from xr1cli.sim.tasks import get_task

            self._model = build_scene(self.robot.description, get_task(self.task)).model
        return self._model

    def reset(self, seed: int | None) -> Episode:
        answer: dict[str, Any] = {}

        def move() -> np.ndarray:
            answer.update(self.control.call("reset", seed=seed))
            return np.asarray(answer["joints"], dtype=np.float64)

        self.robot.reposition(move)
        # read once the robot holds the new pose: the emulator's physics runs on, and objects settle
        keypoints = {k: np.asarray(v) for k, v in self.control.call("keypoints")["keypoints"].items()}
        return Episode(seed, self.task, str(answer["instruction"]), int(answer["max_steps"]), keypoints)

    def success(self, *, final: bool = False) -> bool:
        return bool(self.control.call("success")["success"])
