"""Scripted experts: a task's plan as task-space waypoints, executed through the IK at the control rate.

An expert looks at the scene once, when it starts, through the task's ``keypoints()`` (named world poses), and
returns a plan: a list of :class:`Segment`. :class:`xr1cli.experts.policy.ExpertPolicy` executes it.

An expert can start at reset or from any state a policy left mid-task (a correction, docs/recording.md): there it
first runs its :meth:`Expert.recover` segments (let go of what a hand holds, lift the hands clear of the table),
then plans from the keypoints as the recovery left them. Plans therefore read where the hands are *now* from
``ee_poses`` and where they belong (parking, the side an arm works from) from ``home_poses``.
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
    """What an expert may look at: the keypoints, the robot, and the arms' poses when the plan starts."""

    description: RobotDescription
    keypoints: dict[str, np.ndarray]  # name -> (7,) world pose
    ee_poses: dict[str, np.ndarray]  # arm -> (7,) world_T_ee now (at reset: the home pose)
    finger_axes: dict[str, np.ndarray]  # arm -> (3,) the fingers' closing direction in the ee frame
    rng: np.random.Generator
    # (arm, world_T_ee (7,) or a path of them (N, 7)) -> whether the IK gets there, in turn
    reachable: Callable[[str, np.ndarray], bool] | None = None
    home_poses: dict[str, np.ndarray] = field(default_factory=dict)  # arm -> (7,) world_T_ee at the home keyframe
    grippers: dict[str, float] = field(default_factory=dict)  # arm -> measured opening now, 0 open .. 1 closed

    def home(self, arm: str) -> np.ndarray:
        """Where ``arm``'s hand rests (7,): the home pose (default: where it is now)."""
        return self.home_poses.get(arm, self.ee_poses[arm])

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
            object_quat: The object's orientation; its faces are assumed square (a cube: any quarter turn, on any
                face).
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
            # The object's most horizontal axis: a cube knocked onto its side (a policy's doing) still has two,
            # and its quarter turns give the same candidates whichever is taken.
            axes = quat_to_mat(object_quat)
            obj_x = axes[:, int(np.argmin(np.abs(axes[2])))]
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


CLEAR_HEIGHT = 0.12  # [m] above the table: a hand this high clears every task's objects, a stacked cube included
HELD = 0.1  # a gripper measured more closed than this may hold something
EMPTY = 0.9  # ... and one measured more closed than this closed on nothing
HOLD_RADIUS = 0.04  # [m] an object whose centre is this close to a closed hand's TCP is in it
# [m] ... and held securely where the fingers pinch it at most this far off its centre, across the fingers' width
# (neither along their closing axis nor the approach): the handover's taker holds the cube 13 mm below its centre by
# design; cubes pinched 19 mm off it slipped out when carried on (benchmarks/expert_takeover.py)
HOLD_OFF_CENTRE = 0.018


def holding(ctx: PlanContext, obj: str) -> str | None:
    """The arm whose fingers hold keypoint ``obj`` securely now (closed on something, the object's centre between
    the fingers, near the TCP), or None. At reset no hand holds anything."""
    if obj not in ctx.keypoints:
        return None
    for arm, g in ctx.grippers.items():
        hand = ctx.ee_poses[arm]
        offset = quat_to_mat(hand[3:]).T @ (ctx.keypoints[obj][:3] - hand[:3])  # in the ee frame
        width = np.cross([0.0, 0.0, 1.0], ctx.finger_axes[arm])  # ee z is the approach
        near = np.linalg.norm(offset) < HOLD_RADIUS and abs(float(offset @ width)) < HOLD_OFF_CENTRE
        if HELD < g < EMPTY and near:
            return arm
    return None


def release_and_lift(ctx: PlanContext, release: float | None = OPEN, keep: tuple[str, ...] = ()) -> list[Segment]:
    """Segments that make a mid-task state one a plan can start from: open every gripper that is closed to
    ``release`` (None: leave the grippers as they are; ``keep``: arms that hold what the plan carries on with: they
    keep their grip and stay where they are), then lift every other hand below ``CLEAR_HEIGHT`` straight up to it. Empty at reset (hands
    open and high), so a plan from reset is unchanged.

    Opening first and lifting after lets a hand off a handle or out from around a cube without dragging it; an
    object that drops settles while the hand rises, and the plan then reads where it came to rest."""
    segments = []
    closed = {
        a: release
        for a, g in ctx.grippers.items()
        if release is not None and a not in keep and g > max(HELD, release + HELD)
    }
    if closed:
        segments.append(Segment("recover release", gripper=closed, settle=4))
    clear_z = ctx.description.workspace.table_center[2] + CLEAR_HEIGHT
    low = {a: p for a, p in ctx.ee_poses.items() if p[2] < clear_z and a not in keep}  # a holding hand: the plan
    if low:
        lifted = {a: at([p[0], p[1], clear_z], p[3:]) for a, p in low.items()}
        segments.append(Segment("recover lift", lifted, max_speed=0.15, settle=4))
    return segments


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
        """The whole plan, computed from the keypoints when it starts (at reset, or after :meth:`recover`)."""

    # Keypoints of objects the plan carries on with when a hand holds one at takeover (its plan() then places it
    # instead of picking it again): that hand keeps its grip through the recovery.
    carries: tuple[str, ...] = ()

    def recover(self, ctx: PlanContext) -> list[Segment]:
        """What to do first when taking over mid-task (empty at reset): by default let go (open) of everything but
        what the plan carries on with, and lift clear (:func:`release_and_lift`). The keypoints are read again once
        these segments have run."""
        keep = tuple(arm for obj in self.carries if (arm := holding(ctx, obj)) is not None)
        return release_and_lift(ctx, OPEN, keep)
