"""Deploy videos for people: the rollout filmed by a viewing camera at a watchable size, apart from the policy.

The policy sees the scene at its trained camera size (96 px by default), which is a few dozen pixels of robot to a
person. A :class:`RolloutFilm` records the simulation's state at every control step (a few hundred floats) and,
after the episode, replays those states into its *own* ``MjData`` and renders them with its *own* renderer at
``height`` px from the viewing camera. Nothing it does touches the robot's data, renderer or the loop's timing: the
policy's observations are exactly those it would get without a video (``tests/deploy/test_video.py``).

Each frame shows the viewing camera's image with the instruction, the step and the time overlaid, and beside it
the policy's own camera images (nearest-neighbour enlarged, so its pixels stay visible). The last frame is held
for a second with the outcome: SUCCESS, FAILED or why the episode stopped.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import cv2
import mujoco
import numpy as np

from xr1cli.errors import DataError
from xr1cli.robots.interface import Observation

VIDEO_HEIGHT = 480  # [px] of the viewing camera's image
VIDEO_WIDTH = 640  # [px]
HOLD = 1.0  # [s] the last frame is shown with the outcome
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # everything that places a body: qpos, mocap poses, time, ...
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_WHITE, _GREEN, _RED, _AMBER = (255, 255, 255), (60, 220, 90), (235, 70, 60), (240, 190, 60)  # RGB


class Filmable(Protocol):
    """What a film needs of a simulated world: its MuJoCo model and data (``SimRobot`` has both)."""

    model: mujoco.MjModel
    data: mujoco.MjData


class RolloutFilm:
    """One episode's video. Call :meth:`add` at every control step, then :meth:`finish` once.

    Args:
        scene: The simulated robot; its model must stay the same during the episode (it does: a perturbed scene
            is recompiled only at reset).
        path: The .mp4 to write.
        camera: The scene camera that films (by default deploy uses the robot's first external camera).
        fps: Frames per second: the control rate, so the video plays in real time.
        instruction: The episode's instruction, shown on top.
        max_steps: The episode's step limit, shown with the step.
        height, width: Size of the viewing camera's image [px].
    """

    def __init__(
        self,
        scene: Filmable,
        path: Path,
        *,
        camera: str,
        fps: float,
        instruction: str,
        max_steps: int,
        height: int = VIDEO_HEIGHT,
        width: int = VIDEO_WIDTH,
    ) -> None:
        self.model = scene.model
        self.path, self.camera, self.fps = Path(path), camera, fps
        self.instruction, self.max_steps = instruction, max_steps
        self.size = (height, width)
        self._size = mujoco.mj_stateSize(self.model, _STATE)
        self._states: list[np.ndarray] = []
        self._views: list[dict[str, np.ndarray]] = []
        self._scene = scene

    def add(self, observation: Observation) -> None:
        """Keep the scene's state now and the policy's images of this step (nothing is rendered yet)."""
        state = np.empty(self._size)
        mujoco.mj_getState(self.model, self._scene.data, state, _STATE)
        self._states.append(state)
        self._views.append(observation.images)

    def finish(self, success: bool | None, stopped_by: str | None) -> Path:
        """Render and write the video; the last frame is held for :data:`HOLD` seconds with the outcome."""
        if self._scene.model is not self.model:
            raise RuntimeError("the scene was rebuilt before its film was finished")  # a bug, not a user error
        state = np.empty(self._size)
        mujoco.mj_getState(self.model, self._scene.data, state, _STATE)  # after the last action
        self._states.append(state)
        self._views.append(self._views[-1] if self._views else {})
        outcome = _outcome(success, stopped_by)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        data = mujoco.MjData(self.model)  # the robot's data is never written
        renderer = mujoco.Renderer(self.model, *self.size)
        option = mujoco.MjvOption()
        option.sitegroup[:] = 0  # no site markers, as on the policy's cameras
        writer: cv2.VideoWriter | None = None
        try:
            last = len(self._states) - 1
            for step, (state, views) in enumerate(zip(self._states, self._views, strict=True)):
                mujoco.mj_setState(self.model, data, state, _STATE)
                mujoco.mj_forward(self.model, data)
                renderer.update_scene(data, camera=self.camera, scene_option=option)
                frame = compose(renderer.render(), views, self.instruction, step, self.max_steps, data.time,
                                outcome if step == last else None)  # fmt: skip
                if writer is None:
                    writer = _open(self.path, self.fps, frame.shape)
                for _ in range(max(1, round(HOLD * self.fps)) if step == last else 1):
                    writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        finally:
            if writer is not None:
                writer.release()
            renderer.close()
        self._states, self._views = [], []
        return self.path


def compose(
    image: np.ndarray,
    views: dict[str, np.ndarray],
    instruction: str,
    step: int,
    max_steps: int,
    time_s: float,
    outcome: tuple[str, tuple[int, int, int]] | None = None,
) -> np.ndarray:
    """One video frame (RGB): the viewing camera's ``image`` with the overlays, the policy's ``views`` beside it."""
    h, w = image.shape[:2]
    frame = np.ascontiguousarray(image)
    band = max(24, h // 14)  # [px] height of the text bands
    _shade(frame, 0, band)
    _text(frame, _fit(instruction, w - 16, 0.6), (8, band - 8), 0.6, _WHITE)
    _shade(frame, h - band, h)
    _text(frame, f"step {step}/{max_steps}   {time_s:.2f} s", (8, h - 8), 0.55, _WHITE)
    if outcome is not None:
        label, colour = outcome
        (tw, _), _ = cv2.getTextSize(label, _FONT, 0.7, 2)
        _text(frame, label, (w - tw - 10, h - 8), 0.7, colour, bold=True)
    if not views:
        return frame
    side = min(h // len(views), w // 3) // 2 * 2  # [px] of each policy view, all in one column; even for the codec
    column = np.zeros((h, side, 3), np.uint8)
    for i, (name, view) in enumerate(views.items()):
        tile = cv2.resize(view, (side, side), interpolation=cv2.INTER_NEAREST)  # the policy's own pixels
        column[i * side : (i + 1) * side] = tile
        _shade(column, i * side, i * side + 20)
        _text(column, f"policy: {name}", (4, i * side + 15), 0.45, _AMBER)
    return np.concatenate([frame, column], axis=1)


def _outcome(success: bool | None, stopped_by: str | None) -> tuple[str, tuple[int, int, int]]:
    if success:
        return "SUCCESS", _GREEN
    if success is None:
        return "success not measured", _AMBER
    if stopped_by and stopped_by != "success":
        return f"STOPPED ({stopped_by})"[:60], _RED
    return "FAILED (time limit)", _RED


def _fit(text: str, width: int, scale: float) -> str:
    """``text``, cut short with "..." to fit ``width`` [px] at font ``scale``."""
    if cv2.getTextSize(text, _FONT, scale, 1)[0][0] <= width:
        return text
    while text and cv2.getTextSize(text + "...", _FONT, scale, 1)[0][0] > width:
        text = text[:-1]
    return text.rstrip() + "..."


def _shade(frame: np.ndarray, top: int, bottom: int) -> None:
    """Darken rows ``top:bottom`` so white text reads on any scene."""
    frame[top:bottom] = (frame[top:bottom] * 0.45).astype(np.uint8)


def _text(
    img: np.ndarray, text: str, origin: tuple[int, int], scale: float, colour: tuple[int, ...], bold: bool = False
) -> None:
    cv2.putText(img, text, origin, _FONT, scale, colour, 2 if bold else 1, cv2.LINE_AA)


def _open(path: Path, fps: float, shape: tuple[int, ...]) -> cv2.VideoWriter:
    h, w = shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    if not writer.isOpened():
        raise DataError(f"{path}: cannot open an mp4v video writer")
    return writer


__all__ = ["HOLD", "VIDEO_HEIGHT", "VIDEO_WIDTH", "Filmable", "RolloutFilm", "compose"]
