"""Bring-up helpers of :class:`~xr1cli.hardware.backend.CanRobot`: enabling the motors, cameras, measured state.

:class:`BringUpMixin` is a mixin of CanRobot (it works on its bus, hardware, limits and cameras);
:class:`_Kinematics` gives the end-effector poses of each observation.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import mujoco
import numpy as np

from xr1cli.errors import HardwareError
from xr1cli.hardware import damiao as dm
from xr1cli.hardware.cameras import EmulatorCamera, OpenCVCamera
from xr1cli.hardware.motorbus import TRIES
from xr1cli.hardware.servo import SafeState
from xr1cli.robots.description import RobotDescription
from xr1cli.robots.safety import require_finite


class BringUpMixin:
    """Motor bring-up (limits, watchdogs, faults, enable, first hold), cameras and measured joint positions."""

    def _bring_up(self) -> None:
        bus = self.bus
        assert bus is not None
        bus.read_limits()
        for i, m in enumerate(self.hardware.motors):
            bus.write_param(i, dm.Register.TIMEOUT, m.can_timeout)
        self._retry(lambda idx: bus.refresh(idx, 0.05), "refresh")
        for s in bus.status:
            assert s.feedback is not None
            if s.feedback.state is dm.MotorState.COMMUNICATION_LOST:
                bus.special_all(dm.Special.CLEAR_FAULT, 0.05)  # left over from an earlier session: benign
            elif s.feedback.state.is_fault:
                raise HardwareError(f"motor '{s.config.joint}' reports {s.feedback.state.name}; fix it, then clear it")
        # every try enables every motor: the ones already enabled are fed again (their CAN watchdogs run)
        self._retry(lambda idx: bus.special_all(dm.Special.ENABLE, 0.05), "enable")
        for s in bus.status:
            if s.feedback is None or s.feedback.state is not dm.MotorState.ENABLED:
                raise HardwareError(f"motor '{s.config.joint}' did not enable")
        q = require_finite(self._measured(), self.action_space, "state")
        self._hold = np.clip(q, self._low, self._high)
        self._set_ramp(self._hold.copy(), self._hold.copy(), time.monotonic())
        self._setpoint = self._hold.copy()
        self._last_cycle = time.monotonic()  # the servo's last cycle: its stalls pause the ramp (servo.py)
        self.state, self.reason, self._disables_left = SafeState.HOLD, "connected, no command yet", 0

    def _retry(self, exchange: Callable[[list[int]], set[int]], what: str, tries: int = TRIES) -> None:
        """Send an idempotent frame (``exchange(indices)`` -> who answered) until every motor answered, at most
        ``tries`` times (a loaded bus or host loses an answer now and then).

        Raises:
            HardwareError: motors still silent after the last try, named with their ids, and the last bus error.
        """
        assert self.bus is not None
        answered: set[int] = set()
        for _ in range(tries):
            missing = [i for i in range(len(self.bus.status)) if i not in answered]
            if not missing:
                return
            answered |= exchange(missing)
        missing = [s.config for i, s in enumerate(self.bus.status) if i not in answered]
        if missing:
            ids = ", ".join(f"'{m.joint}' (0x{m.can_id:02X})" for m in missing)
            health = self._transport.health if self._transport is not None else None
            last = f"; last bus error: {health.last_error}" if health is not None and health.last_error else ""
            raise HardwareError(
                f"no answer to {what} from motor(s) {ids} on {self.bus_config.interface}:{self.bus_config.channel}"
                f" after {tries} tries{last}"
            )

    def _open_cameras(self) -> None:
        configured = {c.name: c.source for c in self.hardware.cameras}
        emulated = self.emulator is not None or self._remote is not None
        for name in self.camera_names or self.description.camera_names:
            source = configured.get(name, "emulator" if emulated else None)
            if source == "emulator" and self._remote is not None:
                from xr1cli.hardware.scene_control import RemoteCamera

                self._cameras[name] = RemoteCamera(self._remote, name, self.camera_size)
            elif source == "emulator" and self.emulator is not None:
                self._cameras[name] = EmulatorCamera(self.emulator.plant, name, self.camera_size)
            elif source is not None and source != "emulator":
                self._cameras[name] = OpenCVCamera(name, source, self.camera_size)
        for cam in self._cameras.values():
            cam.read()  # the first frame is slow (GL context, device start): take it before motors are enabled

    def _measured(self) -> np.ndarray:
        """Joint-side positions of every motor, action layout (grippers normalized)."""
        assert self.bus is not None
        out = []
        for s in self.bus.status:
            if s.feedback is None:
                raise HardwareError(f"no feedback yet from motor '{s.config.joint}'")
            out.append(s.config.from_motor(s.feedback.q))
        return np.array(out)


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
