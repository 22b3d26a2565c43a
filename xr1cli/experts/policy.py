"""Executing a plan: :class:`ExpertPolicy` turns an expert's segments into one action per control period.

- each segment moves every arm's end-effector target from where it is to the segment's goal along a smoothstep
  profile whose peak speed stays below ``max_speed`` [m/s] and ``max_rot_speed`` [rad/s];
- gripper commands ramp at the action space's gripper rate, and a segment may hold still for ``settle`` steps
  afterwards (a grasp closes before the lift starts);
- the IK turns the targets into joint targets, so the limits the IK enforces hold for every expert.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from xr1cli.experts.base import Expert, PlanContext, Segment, at
from xr1cli.experts.ik import DiffIK
from xr1cli.experts.poses import angle_between, interpolate, normalize, steps_between
from xr1cli.robots.description import RobotDescription
from xr1cli.robots.interface import Observation, action_space

PROBE_ITERATIONS = 60  # IK steps the reachability probe allows per target

# One scheduled control step: arm -> target world_T_ee (7,), arm -> gripper command, segment name.
Step = tuple[dict[str, np.ndarray], dict[str, float], str]


def finger_axes(description: RobotDescription, ik: DiffIK) -> dict[str, np.ndarray]:
    """Per arm, the direction its measured finger joint slides along, in the ee frame (3,)."""
    m = ik.model
    data = mujoco.MjData(m)
    data.qpos[:] = ik.home_qpos
    mujoco.mj_kinematics(m, data)
    out = {}
    for arm in description.arms:
        j = m.joint(arm.gripper.joint)
        world_axis = data.xmat[j.bodyid[0]].reshape(3, 3) @ j.axis
        world_R_ee = data.site(arm.ee_site).xmat.reshape(3, 3)
        axis = world_R_ee.T @ world_axis
        out[arm.name] = axis / np.linalg.norm(axis)
    return out


class ExpertPolicy:
    """Runs an expert's plan as a policy: ``reset`` with the scene's keypoints, then ``act`` once per control step.

    Args:
        description: The embodiment.
        expert: The task's expert.
        model: The model for the IK (the simulation's); default the robot's MJCF.
    """

    def __init__(self, description: RobotDescription, expert: Expert, model: mujoco.MjModel | None = None) -> None:
        self.description = description
        self.expert = expert
        self.ik = DiffIK(description, model, hand_collision=expert.hand_collision)
        self.dt = self.ik.dt
        space = action_space(description)
        self._gripper_rate = float(space.max_velocity[description.arms[0].dof])  # [1/s]
        self._finger_axes = finger_axes(description, self.ik)
        home = self.ik.home_qpos[self.ik.qpos_indices]
        self._home_poses = {a: self.ik.ee_pose(a, home) for a in self.ik.arm_names}
        self.segments: list[Segment] = []
        self.done = True
        self._probe: DiffIK | None = None

    def reset(self, obs: Observation, keypoints: dict[str, np.ndarray], seed: int = 0) -> list[Segment]:
        """Plan from the keypoints and the robot's measured joints; return the plan."""
        return self._start(obs, keypoints, seed, self.expert.plan)

    def recover(self, obs: Observation, keypoints: dict[str, np.ndarray], seed: int = 0) -> list[Segment]:
        """Taking over mid-task: schedule only the expert's recovery from this state (:meth:`Expert.recover`: let
        go, lift clear; empty where there is nothing to recover from). Run its :attr:`n_steps` actions, then
        :meth:`reset` from the state they leave, with the keypoints read again."""
        return self._start(obs, keypoints, seed, self.expert.recover)

    def _start(
        self,
        obs: Observation,
        keypoints: dict[str, np.ndarray],
        seed: int,
        plan: Callable[[PlanContext], list[Segment]],
    ) -> list[Segment]:
        self.ik.reset(obs.joint_positions)
        self.gripper = {arm.name: float(g) for arm, g in zip(self.description.arms, obs.gripper, strict=True)}
        ctx = PlanContext(
            description=self.description,
            keypoints={k: np.asarray(v, dtype=np.float64) for k, v in keypoints.items()},
            ee_poses={a: self.ik.ee_pose(a) for a in self.ik.arm_names},
            finger_axes=self._finger_axes,
            rng=np.random.default_rng(seed),
            reachable=self._reachable,
            home_poses=self._home_poses,
            grippers=dict(self.gripper),
        )
        self.segments = plan(ctx)
        self._targets = {a: self.ik.ee_pose(a) for a in self.ik.arm_names}
        self.schedule: list[Step] = self._schedule()
        self._steps = iter(self.schedule)
        self._last = (self._targets, dict(self.gripper))
        self.done = False
        self.segment_name = ""
        return self.segments

    def _reachable(self, arm: str, targets: np.ndarray, tol: float = 0.01, rot_tol: float = 0.1) -> bool:
        """Whether the IK, started from the configuration the plan starts at, brings ``arm`` through ``targets`` (N, 7) (or one
        (7,) pose) in turn, each within ``tol`` [m] and ``rot_tol`` [rad] (other arms hold). Plans use it to
        choose between strategies."""
        if self._probe is None:
            self._probe = DiffIK(self.description, hand_collision=False, substeps=1)
        self._probe.reset(self.ik.q)
        for target in np.atleast_2d(targets):
            for _ in range(PROBE_ITERATIONS):
                self._probe.solve({arm: target})
            reached = self._probe.ee_pose(arm)
            if np.linalg.norm(reached[:3] - target[:3]) > tol or angle_between(reached[3:], target[3:]) > rot_tol:
                return False
        return True

    @property
    def n_steps(self) -> int:
        """Control steps the plan takes."""
        return len(self.schedule)

    def _schedule(self) -> list[Step]:
        """Precompute every step's (targets, gripper commands, segment name)."""
        steps: list[Step] = []
        targets = dict(self._targets)
        gripper = dict(self.gripper)
        rate = self._gripper_rate * self.dt
        for seg in self.segments:
            if seg.gripper_first:
                gripper = self._ramp(steps, targets, gripper, seg, rate)
            goals = {a: at(p[:3], normalize(p[3:])) for a, p in seg.targets.items()}
            speed = seg.max_speed or self.expert.max_speed
            # smoothstep peaks at 1.5x the mean speed: stretch so the peak stays under the bound
            n = max(
                (
                    steps_between(targets[a], g, self.dt, speed / 1.5, self.expert.max_rot_speed / 1.5)
                    for a, g in goals.items()
                ),
                default=0,
            )
            starts = dict(targets)
            for i in range(1, n + 1):
                s = i / n
                s = s * s * (3 - 2 * s)
                targets = {**targets, **{a: interpolate(starts[a], g, s) for a, g in goals.items()}}
                steps.append((targets, dict(gripper), seg.name))
            if not seg.gripper_first:
                gripper = self._ramp(steps, targets, gripper, seg, rate)
            steps += [(targets, dict(gripper), seg.name)] * seg.settle
        return steps

    @staticmethod
    def _ramp(steps: list, targets: dict, gripper: dict[str, float], seg: Segment, rate: float) -> dict[str, float]:
        gripper = dict(gripper)
        while any(abs(gripper.get(a, 0.0) - g) > 1e-9 for a, g in seg.gripper.items()):
            for a, g in seg.gripper.items():
                gripper[a] = gripper[a] + float(np.clip(g - gripper[a], -rate, rate))
            steps.append((targets, dict(gripper), seg.name))
        return gripper

    def act(self) -> np.ndarray:
        """The next action (action_dim,): per arm its joint targets [rad], then its gripper command in [0, 1]."""
        try:
            targets, gripper, self.segment_name = next(self._steps)
        except StopIteration:
            self.done = True
            targets, gripper = self._last
        self._last = (targets, gripper)
        q = self.ik.solve(targets)
        parts = []
        for arm in self.description.arms:
            parts += [q[self.ik.arm_slice(arm.name)], [gripper[arm.name]]]
        return np.concatenate(parts)
