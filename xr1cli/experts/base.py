"""Scripted experts: a task's plan as task-space waypoints, executed through the IK at the control rate.

An expert looks at the scene once, at reset, through the task's ``keypoints()`` (named world poses), and returns a
plan: a list of :class:`Segment`. :class:`xr1cli.experts.policy.ExpertPolicy` executes it.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from xr1cli.experts.poses import normalize, quat_from_axis_angle, quat_mul, quat_to_mat
from xr1cli.robots.description import RobotDescription

OPEN, CLOSED = 0.0, 1.0
DOWN = np.array([0.0, 1.0, 0.0, 0.0])  # wxyz: ee z along world -z, ee x along world +x


@dataclass
class Segment:
    """One leg of a plan: move to ``targets`` (arm -> world_T_ee (7,)), then set ``gripper`` and hold ``settle`` steps.

    Arms not in ``targets`` keep their target; arms not in ``gripper`` keep their command. ``gripper_first`` sets
    the gripper before moving (an opening before an approach) instead of after.
    """

    name: str
    targets: dict[str, np.ndarray] = field(default_factory=dict)
    gripper: dict[str, float] = field(default_factory=dict)
    settle: int = 0  # [control steps] held after the move and the gripper ramp
    max_speed: float | None = None  # [m/s]; None: the policy's default
    gripper_first: bool = False


@dataclass
class PlanContext:
    """What an expert may look at: the keypoints, the robot, and the arms' poses at reset."""

    description: RobotDescription
    keypoints: dict[str, np.ndarray]  # name -> (7,) world pose
    ee_poses: dict[str, np.ndarray]  # arm -> (7,) world_T_ee at reset
    finger_axes: dict[str, np.ndarray]  # arm -> (3,) the fingers' closing direction in the ee frame
    rng: np.random.Generator
    # (arm, world_T_ee (7,) or a path of them (N, 7)) -> whether the IK gets there, in turn
    reachable: Callable[[str, np.ndarray], bool] | None = None

    def grasp_down(
        self,
        arm: str,
        object_quat: np.ndarray,
        across: np.ndarray | None = None,
        at_point: np.ndarray | None = None,
        strict: bool = False,
    ) -> np.ndarray | None:
        """A top-down grasp orientation (wxyz) for ``arm``.

        Args:
            object_quat: The object's orientation; its faces are assumed square about z (a cube: any quarter turn).
            across: World direction (3,) the fingers must close along (e.g. across a handle). Default: one of the
                object's horizontal axes.
            at_point: Where the grasp happens (3,), or every point the hand visits with it (N, 3). When given,
                the first candidate (nearest the arm's current heading first) that the IK reaches at all of them
                is chosen: wrists have limits.
            strict: With ``at_point``, return None when no candidate is reachable (default: the nearest one).
        """
        fingers = self.finger_axes[arm]
        finger_yaw_in_ee = float(np.arctan2(-fingers[1], fingers[0]))  # DOWN flips ee y: world y = -ee y
        if across is not None:
            want = float(np.arctan2(across[1], across[0]))
            candidates = [want - finger_yaw_in_ee, want - finger_yaw_in_ee + np.pi]
        else:
            obj_x = quat_to_mat(object_quat)[:, 0]
            base = float(np.arctan2(obj_x[1], obj_x[0])) - finger_yaw_in_ee
            candidates = [base + k * np.pi / 2 for k in range(4)]
        current = quat_to_mat(self.ee_poses[arm][3:])[:, 0]
        heading = float(np.arctan2(current[1], current[0]))
        candidates.sort(key=lambda c: abs(_wrap(c - heading)))
        if at_point is not None and self.reachable is not None:
            points = np.atleast_2d(at_point)
            for yaw in candidates:
                if self.reachable(arm, np.stack([at(p, down(yaw)) for p in points])):
                    return down(yaw)
            if strict:
                return None
        return down(candidates[0])

    def orient(self, arm: str, approach: np.ndarray, fingers: np.ndarray) -> np.ndarray:
        """The orientation (wxyz) whose ee z axis points along world ``approach`` (3,) and whose fingers close
        along world ``fingers`` (3,, perpendicular to ``approach``)."""
        z_w = np.asarray(approach, dtype=np.float64) / np.linalg.norm(approach)
        f_w = np.asarray(fingers, dtype=np.float64)
        f_w = f_w - z_w * float(f_w @ z_w)
        f_w /= np.linalg.norm(f_w)
        f_e, z_e = self.finger_axes[arm], np.array([0.0, 0.0, 1.0])
        world = np.stack([f_w, z_w, np.cross(z_w, f_w)], axis=1)  # (3, 3) columns
        ee = np.stack([f_e, z_e, np.cross(z_e, f_e)], axis=1)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, (world @ ee.T).reshape(-1))
        return normalize(quat)


def down(yaw: float) -> np.ndarray:
    """Gripper pointing straight down, its x axis at heading ``yaw`` [rad]."""
    return normalize(quat_mul(quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw), DOWN))


def at(xyz: np.ndarray, quat: np.ndarray) -> np.ndarray:
    return np.concatenate([np.asarray(xyz, dtype=np.float64), quat])


def _wrap(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


class Expert(abc.ABC):
    """Base class of every scripted expert: one per task, registered in :mod:`xr1cli.experts`."""

    task: str
    hand_collision: bool = True  # keep the IK's hand-hand distance limit (a handover must bring the hands close)
    max_speed: float = 0.25  # [m/s] default end-effector speed bound
    max_rot_speed: float = 1.5  # [rad/s]

    @abc.abstractmethod
    def plan(self, ctx: PlanContext) -> list[Segment]:
        """The whole plan, computed from the keypoints at reset."""
