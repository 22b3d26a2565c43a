"""Camera sources for the hardware backend: OpenCV devices/URLs, or images rendered by the emulator."""

from __future__ import annotations

from typing import Protocol

import cv2
import mujoco
import numpy as np

from xr1cli.errors import HardwareError
from xr1cli.hardware.emulation.plant import MujocoPlant

# What a real camera sees, as the simulation renders it (xr1cli.sim.backend): no site markers. Images of the
# emulator then match the simulation's, so a policy trained in simulation sees the same pixels on emulated motors.
SCENE_OPTION = mujoco.MjvOption()
SCENE_OPTION.sitegroup[:] = 0


class CameraSource(Protocol):
    def read(self) -> np.ndarray:
        """The latest frame, (H, W, 3) uint8 RGB."""
        ...

    def close(self) -> None: ...


class OpenCVCamera:
    """A V4L2/USB device index or a stream URL (rtsp://, http://, a file) read with OpenCV."""

    def __init__(self, name: str, source: int | str, size: tuple[int, int]) -> None:
        self.name, self.size = name, size
        self._cap = cv2.VideoCapture(source)
        if not self._cap.isOpened():
            raise HardwareError(f"camera '{name}': cannot open OpenCV source {source!r}")

    def read(self) -> np.ndarray:
        ok, frame = self._cap.read()
        if not ok or frame is None:
            raise HardwareError(f"camera '{self.name}': no frame")
        h, w = self.size
        frame = cv2.resize(frame, (w, h), interpolation=cv2.INTER_AREA)
        return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)

    def close(self) -> None:
        self._cap.release()


class EmulatorCamera:
    """Renders an MJCF camera of the emulated scene. Create and read it from one thread (the GL context's)."""

    def __init__(self, plant: MujocoPlant, name: str, size: tuple[int, int]) -> None:
        self.plant, self.name = plant, name
        if mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_CAMERA, name) < 0:
            raise HardwareError(f"camera '{name}' is not in the emulated model")
        plant.model.vis.quality.shadowsize = 0
        plant.model.vis.quality.offsamples = 0
        h, w = size
        self._renderer = mujoco.Renderer(plant.model, h, w)

    def read(self) -> np.ndarray:
        with self.plant.lock:
            self._renderer.update_scene(self.plant.data, camera=self.name, scene_option=SCENE_OPTION)
        return self._renderer.render().copy()

    def close(self) -> None:
        self._renderer.close()
