"""Bring-up helpers of :class:`~xr1cli.hardware.robot.backend.CanRobot`: enabling the arms, cameras, measured state.

:class:`BringUpMixin` is a mixin of CanRobot (it works on its drivers, limits and cameras);
:class:`_Kinematics` gives the end-effector poses of each observation.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from xr1cli.hardware.robot.cameras import EmulatorCamera, OpenCVCamera
from xr1cli.hardware.robot.servo import SafeState
from xr1cli.robots.description import RobotDescription
from xr1cli.robots.safety import require_finite


class BringUpMixin:
    """Bring-up (each arm driver's, then the first hold), cameras and measured joint positions."""

    def _bring_up(self) -> None:
        self._bring_up_drivers()
        self._hold_measured("connected, no command yet")

    def _bring_up_drivers(self) -> None:
        for d in self.drivers:
            d.bring_up()  # enables its hardware: the servo thread must follow at once (a Damiao watchdog runs)

    def _hold_measured(self, reason: str) -> None:
        """Enter ``hold`` at the measured position (after a bring-up)."""
        q = require_finite(self._measured(), self.action_space, "state")
        self._hold = np.clip(q, self._low, self._high)
        self._set_ramp(self._hold.copy(), self._hold.copy(), time.monotonic())
        self._setpoint = self._hold.copy()
        self._last_cycle = time.monotonic()  # the servo's last cycle: its stalls pause the ramp (servo.py)
        self.state, self.reason, self._disables_left = SafeState.HOLD, reason, 0

    def _open_cameras(self) -> None:
        configured = {c.name: c.source for c in self.hardware.cameras}
        emulated = self.emulator is not None or self._remote is not None
        for name in self.camera_names or self.description.camera_names:
            source = configured.get(name, "emulator" if emulated else None)
            if source == "emulator" and self._remote is not None:
                from xr1cli.hardware.emulation.scene_control import RemoteCamera

                self._cameras[name] = RemoteCamera(self._remote, name, self.camera_size)
            elif source == "emulator" and self.emulator is not None:
                self._cameras[name] = EmulatorCamera(self.emulator.plant, name, self.camera_size)
            elif source is not None and source != "emulator":
                self._cameras[name] = OpenCVCamera(name, source, self.camera_size)
        for cam in self._cameras.values():
            cam.read()  # the first frame is slow (GL context, device start): take it before motors are enabled

    def _measured(self) -> np.ndarray:
        """Joint-side positions of every joint, action layout (grippers normalized), from each driver."""
        out = np.empty(len(self.action_space.names))
        for d in self.drivers:
            out[d.rows] = d.measured()
        return out


class _Kinematics:
    """End-effector poses from measured joint positions (MuJoCo forward kinematics on a private MjData)."""

    def __init__(self, description: RobotDescription) -> None:
        self.model = mujoco.MjModel.from_xml_path(str(description.mjcf))
        self.data = mujoco.MjData(self.model)
        self.description = description
        joints = [j for arm in description.arms for j in arm.joints]
        self.adr = [self.model.jnt_qposadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in joints]
        self.sites = {
            a.name: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, a.ee_site) for a in description.arms
        }

    def ee_poses(self, joint_positions: np.ndarray) -> dict[str, np.ndarray]:
        self.data.qpos[self.adr] = joint_positions
        mujoco.mj_kinematics(self.model, self.data)
        poses = {}
        for arm, sid in self.sites.items():
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, self.data.site_xmat[sid])
            poses[arm] = np.concatenate([self.data.site_xpos[sid], quat])  # (7,) xyz [m], quat wxyz
        return poses
