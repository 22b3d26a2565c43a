"""The physics behind emulated motors: a MuJoCo model whose robot actuators become MIT-mode torque motors.

Each motor drives one MJCF joint through an affine transmission ``q_joint = offset + scale * q_motor`` (arm
joints: ``scale = direction``, ``offset = zero_offset``; a gripper: motor radians to finger metres). The motor's
law ``tau = kp (q_des - q) + kd (dq_des - dq) + tau_ff`` is written into the robot's own actuator as an affine
actuator in joint space (gain 1, bias ``-kp' q - kd' dq``, ctrl ``kp' q_des' + kd' dq_des' + tau_ff'``), so MuJoCo's
implicit integrator treats the damping implicitly: stiff gripper transmissions stay stable at 2 ms steps.

The model and data are injectable (``MujocoPlant(..., model=, data=, step=)``, or :meth:`MujocoPlant.from_sim` on
any object with ``.model``/``.data``), so a task scene can sit behind the motors instead of the bare robot.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from xr1cli.errors import RobotDescriptionError
from xr1cli.hardware.config import HardwareDescription, MotorConfig
from xr1cli.robots.description import RobotDescription


@dataclass(frozen=True)
class _Drive:
    qpos_adr: int
    dof_adr: int
    actuator: int
    offset: float  # joint position at motor position 0
    scale: float  # d q_joint / d q_motor


class MujocoPlant:
    """Thread-safe access to a MuJoCo simulation driven by per-motor MIT laws. ``lock`` guards model/data."""

    def __init__(
        self,
        description: RobotDescription,
        hardware: HardwareDescription,
        model: mujoco.MjModel | None = None,
        data: mujoco.MjData | None = None,
        step: Callable[[], None] | None = None,
    ) -> None:
        if model is None:
            model = mujoco.MjModel.from_xml_path(str(description.mjcf))
            data = mujoco.MjData(model)
            key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, description.home_keyframe)
            if key >= 0:
                mujoco.mj_resetDataKeyframe(model, data, key)
        elif data is None:
            data = mujoco.MjData(model)
        self.model, self.data = model, data
        self._step = step or (lambda: mujoco.mj_step(self.model, self.data))
        self.lock = threading.RLock()
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        self._joints: list[str] = []
        self.drives = [self._drive(description, m) for m in hardware.motors]
        for drive, motor in zip(self.drives, hardware.motors, strict=True):
            a = drive.actuator
            model.actuator_gaintype[a] = mujoco.mjtGain.mjGAIN_FIXED
            model.actuator_biastype[a] = mujoco.mjtBias.mjBIAS_AFFINE
            model.actuator_gainprm[a, :] = 0.0
            model.actuator_gainprm[a, 0] = 1.0
            model.actuator_biasprm[a, :] = 0.0
            model.actuator_ctrllimited[a] = 0
            model.actuator_forcelimited[a] = 1
            limit = motor.expected_limits.tmax / abs(drive.scale)
            model.actuator_forcerange[a] = (-limit, limit)
            data.ctrl[a] = 0.0
        self._raw_motors(hardware)
        mujoco.mj_forward(model, data)

    def _raw_motors(self, hardware: HardwareDescription) -> None:
        """Turn the MJCF's ``gravcomp`` off on every body a motor moves: it models the simulation's ideal servo;
        Damiao motors carry the whole weight (the host's feed-forward, :mod:`xr1cli.hardware.damiao.feedforward`, or
        their PD term does). ``hardware.toml`` ``[control] feedforward = "none"`` shows the difference."""
        m = self.model
        driven = {int(m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]) for j in self._joints}
        for body in range(1, m.nbody):
            b = body
            while b > 0 and b not in driven:
                b = int(m.body_parentid[b])
            if b > 0:
                m.body_gravcomp[body] = 0.0

    @classmethod
    def from_sim(cls, sim: Any, description: RobotDescription, hardware: HardwareDescription) -> MujocoPlant:
        """Drive an existing simulation (e.g. a SimRobot's scene): anything with ``.model`` and ``.data``."""
        step = getattr(sim, "physics_step", None)
        return cls(description, hardware, model=sim.model, data=sim.data, step=step)

    def _drive(self, description: RobotDescription, motor: MotorConfig) -> _Drive:
        m = self.model
        joint, actuator, offset, scale = None, None, motor.zero_offset, float(motor.direction)
        for arm in description.arms:
            if motor.joint in arm.joints:
                i = arm.joints.index(motor.joint)
                joint, actuator = arm.joints[i], arm.actuators[i]
            elif motor.joint == f"{arm.name}_gripper":
                g = arm.gripper
                joint, actuator = g.joint, g.actuator
                # finger [m] = open + c (closed - open), motor [rad] = go + c (gc - go)
                scale = (g.closed - g.open) / (motor.gripper_closed - motor.gripper_open)  # type: ignore[operator]
                offset = g.open - motor.gripper_open * scale  # type: ignore[operator]
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint or "")
        aid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator or "")
        if jid < 0 or aid < 0:
            raise RobotDescriptionError(f"MJCF of robot '{description.name}' lacks joint/actuator for '{motor.joint}'")
        self._joints.append(str(joint))
        return _Drive(int(m.jnt_qposadr[jid]), int(m.jnt_dofadr[jid]), aid, offset, scale)

    # -- motor side --------------------------------------------------------------------------------
    def motor_state(self, i: int) -> tuple[float, float, float]:
        """Motor ``i``: position [rad], velocity [rad/s], torque [N·m] (motor side)."""
        d = self.drives[i]
        q = (self.data.qpos[d.qpos_adr] - d.offset) / d.scale
        dq = self.data.qvel[d.dof_adr] / d.scale
        tau = self.data.actuator_force[d.actuator] * d.scale
        return float(q), float(dq), float(tau)

    def motor_states(self) -> np.ndarray:
        with self.lock:
            return np.array([self.motor_state(i) for i in range(len(self.drives))])  # (n_motors, 3)

    def set_law(self, i: int, kp: float, kd: float, q_des: float, dq_des: float, tau_ff: float) -> None:
        """Motor ``i`` applies ``kp (q_des - q) + kd (dq_des - dq) + tau_ff`` (motor side units); all 0 = limp."""
        d = self.drives[i]
        s2 = d.scale * d.scale
        kp_j, kd_j = kp / s2, kd / s2
        q_j, dq_j = d.offset + d.scale * q_des, d.scale * dq_des
        self.model.actuator_biasprm[d.actuator, 1] = -kp_j
        self.model.actuator_biasprm[d.actuator, 2] = -kd_j
        self.data.ctrl[d.actuator] = kp_j * q_j + kd_j * dq_j + tau_ff / d.scale

    def step(self) -> None:
        with self.lock:
            self._step()

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)
