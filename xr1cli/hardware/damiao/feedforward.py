"""Feed-forward torques for MIT commands: the embodiment's gravity (or all bias forces) at the measured state.

A Damiao motor in MIT mode applies ``tau = kp (q_des - q) + kd (dq_des - dq) + tau_ff``. With ``tau_ff = 0`` an arm
holds a pose against gravity only by sagging until ``kp * error`` carries the load: at the kp a motor can run
safely that is centimetres at the hand. Arms built on these motors (OpenArm, LeRobot's Damiao arms) therefore send
a gravity-compensation torque computed from a model at the *measured* joint state; so does :class:`FeedForward`,
from the robot's own MJCF:

- ``gravity``: ``qfrc_bias`` with zero velocity — the joint torques that hold the arm still against gravity;
- ``bias``: ``qfrc_bias`` at the measured velocity — gravity plus Coriolis and centrifugal forces;
- ``none``: no feed-forward (``tau_ff = 0``).

MuJoCo's ``qfrc_bias`` never contains the MJCF's ``gravcomp`` (that is a passive force the *simulation* applies):
real motors carry the whole weight, and so do the emulated ones (:mod:`xr1cli.hardware.emulation.plant` turns gravcomp off
on the bodies they move). Joint torques map to the motor through the motor map, ``tau_motor = direction *
tau_joint`` (``q_joint = direction * q_motor + zero_offset``: the same power on both sides). Grippers get none:
their fingers squeeze by position error, and a gravity term along the finger slide would bias the grip force.

Every torque then passes :func:`limit_torques`, the torque side of the safety layer: a non-finite value is refused
(SafetyError) *before* clipping, then each is clipped to ``min(torque_limit, TMAX)`` of its motor (TMAX as read
from the motor). Payloads (a grasped object) are not in the model: the PD term carries them.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from xr1cli.errors import RobotDescriptionError, SafetyError
from xr1cli.hardware.config import FEEDFORWARD, MotorConfig
from xr1cli.robots.description import RobotDescription

__all__ = ["FEEDFORWARD", "FeedForward", "limit_torques"]


class FeedForward:
    """Per-motor feed-forward torques [N·m] (motor side) from the robot's MJCF, on a private MjData.

    Args:
        description: The embodiment (its MJCF is loaded: the model the torques come from).
        motors: The motor map, in action order.
        mode: ``"gravity"`` or ``"bias"`` (``"none"`` needs no model: don't build one).
    """

    def __init__(self, description: RobotDescription, motors: Sequence[MotorConfig], mode: str = "gravity") -> None:
        if mode not in ("gravity", "bias"):
            raise ValueError(f"feed-forward mode '{mode}' computes nothing (valid: gravity, bias)")
        self.mode = mode
        self.model = mujoco.MjModel.from_xml_path(str(description.mjcf))
        self.data = mujoco.MjData(self.model)
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, description.home_keyframe)
        if key >= 0:
            mujoco.mj_resetDataKeyframe(self.model, self.data, key)  # joints without a motor sit at home
        self.motors = tuple(motors)
        self._qpos, self._dof, self._arm_rows = [], [], []
        for row, m in enumerate(self.motors):
            if m.is_gripper:
                continue
            jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, m.joint)
            if jid < 0:
                raise RobotDescriptionError(f"MJCF of robot '{description.name}' has no joint '{m.joint}'")
            self._arm_rows.append(row)
            self._qpos.append(int(self.model.jnt_qposadr[jid]))
            self._dof.append(int(self.model.jnt_dofadr[jid]))
        self._direction = np.array([float(self.motors[r].direction) for r in self._arm_rows])

    def joint_torques(self, q: np.ndarray, dq: np.ndarray | None = None) -> np.ndarray:
        """Joint-side torques (n_motors,) [N·m] at joint positions ``q`` (n_motors,) [rad] and velocities ``dq``
        [rad/s] (action layout; gripper rows are ignored and get 0)."""
        rows = self._arm_rows
        self.data.qpos[self._qpos] = np.asarray(q, dtype=np.float64)[rows]
        self.data.qvel[:] = 0.0
        if self.mode == "bias" and dq is not None:
            self.data.qvel[self._dof] = np.asarray(dq, dtype=np.float64)[rows]
        mujoco.mj_forward(self.model, self.data)
        out = np.zeros(len(self.motors))
        out[rows] = self.data.qfrc_bias[self._dof]
        return out

    def motor_torques(self, q: np.ndarray, dq: np.ndarray | None = None) -> np.ndarray:
        """Motor-side torques (n_motors,) [N·m]: :meth:`joint_torques` through each motor's direction."""
        tau = self.joint_torques(q, dq)
        tau[self._arm_rows] *= self._direction
        return tau


def limit_torques(tau: np.ndarray, limits: Sequence[float], names: Sequence[str]) -> np.ndarray:
    """The torque safety check: refuse non-finite torques, then clip each to ±``limits`` [N·m].

    Raises:
        SafetyError: a torque is NaN or infinite (naming the motor): clipping would not make it safe.
    """
    tau = np.asarray(tau, dtype=np.float64)
    bad = ~np.isfinite(tau)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise SafetyError(f"feed-forward torque for motor '{names[i]}' is {tau[i]}: refused, nothing sent")
    limit = np.asarray(limits, dtype=np.float64)
    return np.clip(tau, -limit, limit)
