"""Emulated task scenes behind :class:`~xr1cli.hardware.backend.CanRobot`: reset, success, keypoints, task.

:class:`EmulatedSceneMixin` is a mixin of CanRobot. Its accessors work only with an emulated task scene: in-process
(``emulate=True, task=...``: a SimRobot driven by the emulated motors) or in another process through the emulator's
side channel (``emulator_control=...``, :mod:`xr1cli.hardware.scene_control`). A real robot has none of these.
"""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np

from xr1cli.errors import HardwareError, NotAvailableError, SafetyError
from xr1cli.hardware.servo import SafeState
from xr1cli.robots.interface import Observation


class EmulatedSceneMixin:
    """The emulated task scene of a CanRobot: its construction, resets and task accessors."""

    def _scene_emulator(self) -> Any:
        from xr1cli.hardware.emulator import emulate_scene
        from xr1cli.sim.backend import SimRobot

        self.sim = SimRobot(self.description, task=self.task_name, camera_size=self.camera_size, render=False)
        self.sim.connect()
        self.sim.reset(None)
        return emulate_scene(self.sim, self.hardware, self.bus_config.channel)

    def _remote_reset(self, seed: int | None) -> Observation:
        """Reset the scene of an emulator in another process through its side channel.

        The servo thread pauses its MIT commands (it keeps refreshing feedback) while the emulator resets and
        latches its motors on the new pose, so no command for the old pose drags the scene back.
        """
        assert self._remote is not None
        if self.state is SafeState.DISABLED:
            raise SafetyError(f"robot '{self.description.name}' is stopped: {self.reason}")
        with self._cycle_lock, self._lock:  # no command cycle in flight from here on
            self._paused = True
        try:
            answer = self._remote.call("reset", seed=seed)
        except BaseException as e:
            self.trip(f"emulator reset failed: {e}")
            self._paused = False
            raise
        with self._lock:
            if self.state is not SafeState.DISABLED:
                self._hold_after_reset(np.asarray(answer["joints"]))
            self._paused = False
            t_reset = time.monotonic()
        self._remote_info.update(instruction=answer["instruction"], max_steps=answer["max_steps"])
        return self._await_feedback_after(t_reset)

    def _hold_after_reset(self, joints: np.ndarray) -> None:
        """Hold the reset scene's pose (call under ``_lock``)."""
        assert self.bus is not None
        home = np.clip(joints, self.filter.low, self.filter.high)
        self._hold = home
        self.filter.reset(home)
        self.state, self.reason = SafeState.HOLD, "reset"
        for s in self.bus.status:
            s.accept_jump = True  # the scene teleported: the next reply may move faster than VMAX

    def _await_feedback_after(self, t_reset: float) -> Observation:
        assert self.bus is not None
        deadline = t_reset + 1.0
        while any(s.answered_sent <= t_reset for s in self.bus.status):  # answers to frames sent after the reset
            if time.monotonic() > deadline or self.state is SafeState.DISABLED:
                raise HardwareError(f"no feedback after resetting the emulated scene ({self.reason})")
            time.sleep(0.002)
        return self._observe()

    # -- emulated task scenes (in-process or through the side channel); a real robot has none of these --------
    @property
    def emulated_scene(self) -> bool:
        """Whether reset(seed)/success()/keypoints() work: an emulated task scene, in-process or remote."""
        return self.sim is not None or self._remote is not None

    def success(self) -> bool:
        """Whether the emulated scene's task is solved (emulated task scenes only)."""
        if self._remote is not None:
            return bool(self._remote.call("success")["success"])
        if self.sim is None or self.emulator is None:
            raise NotAvailableError(
                "success() needs an emulated task scene (emulate=True, task=... or emulator_control=...); "
                "a real robot cannot tell"
            )
        with self.emulator.plant.lock:
            return bool(self.sim.success())

    def keypoints(self) -> dict[str, np.ndarray]:
        """The emulated scene's task keypoints (docs/tasks.md); emulated task scenes only."""
        if self._remote is not None:
            return {k: np.asarray(v) for k, v in self._remote.call("keypoints")["keypoints"].items()}
        if self.sim is None or self.emulator is None:
            raise NotAvailableError("keypoints() needs an emulated task scene")
        with self.emulator.plant.lock:
            return {k: np.array(v) for k, v in self.sim.keypoints().items()}

    @property
    def task(self) -> Any:
        """The emulated scene's Task (None without one)."""
        if self.sim is not None:
            return self.sim.task
        if self.task_name is not None:
            from xr1cli.sim.tasks import get_task

            return get_task(self.task_name)
        return None

    @property
    def model(self) -> mujoco.MjModel:
        """A MuJoCo model of the task scene, for kinematics (experts' IK). Never step it."""
        if self.sim is not None:
            return self.sim.model
        if self._ik_scene is None:
            if self.task_name is None:
                raise NotAvailableError("model needs an emulated task scene")
            from xr1cli.sim.backend import SimRobot

            self._ik_scene = SimRobot(self.description, task=self.task_name, render=False)
            self._ik_scene.connect()
        return self._ik_scene.model

    @property
    def instruction(self) -> str:
        if self._remote is not None:
            return str(self._remote_info["instruction"])
        return self.sim.instruction if self.sim is not None else ""

    @property
    def max_steps(self) -> int:
        if self._remote is not None:
            return int(self._remote_info["max_steps"])
        if self.sim is None:
            raise NotAvailableError("max_steps needs an emulated task scene")
        return int(self.sim.max_steps)
