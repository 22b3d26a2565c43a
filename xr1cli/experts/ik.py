"""Differential inverse kinematics with mink: end-effector targets -> joint targets, one control period at a time.

Per arm a :class:`mink.FrameTask` pulls the ``ee_site`` towards its ``world_T_ee`` target; a
:class:`mink.PostureTask` (low weight) resolves redundancy towards the home keyframe. Limits: joint ranges
(:class:`mink.ConfigurationLimit`), the description's joint velocity maxima (:class:`mink.VelocityLimit`) and, on
two-arm robots, a minimum distance between the two hands (:class:`mink.CollisionAvoidanceLimit`). Every degree of
freedom that is not an arm joint (fingers, task objects) is frozen by an equality constraint.

The solver works on its own model and data, so it never disturbs the simulation it commands. Its configuration
is the last commanded one (open loop), which keeps targets smooth while the position actuators lag.
"""

from __future__ import annotations

import contextlib
import copy
import signal
import threading
from collections.abc import Iterator, Mapping

import mink
import mujoco
import numpy as np

from xr1cli.errors import unknown_choice
from xr1cli.experts.poses import normalize
from xr1cli.robots.description import RobotDescription

SOLVER = "daqp"
HAND_MIN_DISTANCE = 0.04  # [m] kept between the two hands' geoms
HAND_DETECTION_DISTANCE = 0.12  # [m] below which the hand-hand constraint is active


class DiffIK:
    """Differential IK for every arm of one embodiment.

    Args:
        description: The embodiment.
        model: The model to solve on (e.g. the simulation's, with task objects); copied, never modified. Default:
            the robot's own MJCF.
        dt: Control period [s]; default ``1 / control_hz``.
        substeps: QP solves per control period (each limited to ``dt / substeps``), for tighter tracking.
        position_cost: FrameTask position weight [1/m].
        orientation_cost: FrameTask orientation weight [1/rad].
        posture_cost: PostureTask weight [1/rad] towards the home keyframe.
        hand_collision: Keep the hands of a two-arm robot apart.
    """

    def __init__(
        self,
        description: RobotDescription,
        model: mujoco.MjModel | None = None,
        *,
        dt: float | None = None,
        substeps: int = 3,
        position_cost: float = 1.0,
        orientation_cost: float = 0.5,
        posture_cost: float = 1e-2,
        hand_collision: bool = True,
    ) -> None:
        self.description = description
        self.model = copy.deepcopy(model) if model is not None else mujoco.MjModel.from_xml_path(str(description.mjcf))
        self.dt = 1.0 / description.control_hz if dt is None else dt
        self.substeps = substeps
        m = self.model

        # Arm joint bookkeeping: qpos and dof addresses per arm, in description order.
        self._qadr: list[np.ndarray] = []
        self._dadr: list[int] = []
        lows, highs, vmax = [], [], []
        for arm in description.arms:
            ids = [m.joint(j).id for j in arm.joints]
            self._qadr.append(np.array([m.jnt_qposadr[i] for i in ids]))
            self._dadr += [int(m.jnt_dofadr[i]) for i in ids]
            for jid, (lo, hi) in zip(ids, arm.position_limits, strict=True):
                m.jnt_range[jid] = (lo, hi)  # the description is the authority (it equals the MJCF ranges)
                m.jnt_limited[jid] = 1
            lows += [lo for lo, _ in arm.position_limits]
            highs += [hi for _, hi in arm.position_limits]
            vmax += list(arm.velocity_limits)
        self.qpos_indices = np.concatenate(self._qadr)  # (n_arm_joints,) into the model's qpos
        self.lower, self.upper = np.array(lows), np.array(highs)  # (n_arm_joints,) [rad]
        self.max_velocity = np.array(vmax)  # (n_arm_joints,) [rad/s]

        self.configuration = mink.Configuration(m)
        key = m.key(description.home_keyframe).id
        self.home_qpos = m.key_qpos[key].copy()
        self.configuration.update(self.home_qpos)

        self.frame_tasks: dict[str, mink.FrameTask] = {
            arm.name: mink.FrameTask(
                arm.ee_site, "site", position_cost=position_cost, orientation_cost=orientation_cost
            )
            for arm in description.arms
        }
        cost = np.zeros(m.nv)
        cost[self._dadr] = posture_cost
        self.posture_task = mink.PostureTask(m, cost=cost)
        self.posture_task.set_target(self.home_qpos)

        frozen = sorted(set(range(m.nv)) - set(self._dadr))
        self.constraints = [mink.DofFreezingTask(m, dof_indices=frozen)] if frozen else []
        velocities = {j: v for arm in description.arms for j, v in zip(arm.joints, arm.velocity_limits, strict=True)}
        self.limits: list[mink.Limit] = [mink.ConfigurationLimit(m), mink.VelocityLimit(m, velocities)]
        if hand_collision and len(description.arms) == 2:
            self.limits.append(self._hand_limit())
        self.reset()

    # -- state -----------------------------------------------------------------------------------
    @property
    def arm_names(self) -> tuple[str, ...]:
        return tuple(arm.name for arm in self.description.arms)

    @property
    def q(self) -> np.ndarray:
        """The current (last commanded) arm joint positions (n_arm_joints,) [rad], arms in description order."""
        return self.configuration.q[self.qpos_indices].copy()

    def reset(self, q: np.ndarray | None = None) -> None:
        """Restart from arm joints ``q`` (n_arm_joints,) [rad] (default: home); targets become the current poses."""
        qpos = self.home_qpos.copy()
        if q is not None:
            qpos[self.qpos_indices] = np.clip(np.asarray(q, dtype=np.float64), self.lower, self.upper)
        self.configuration.update(qpos)
        for name in self.arm_names:
            self.frame_tasks[name].set_target(self.configuration.get_transform_frame_to_world(self._site(name), "site"))

    def ee_pose(self, arm: str, q: np.ndarray | None = None) -> np.ndarray:
        """Forward kinematics: ``world_T_ee`` (7,) xyz + wxyz of ``arm`` at ``q`` (default: the current solution)."""
        site = self._site(arm)
        if q is None:
            t = self.configuration.get_transform_frame_to_world(site, "site")
        else:
            data = mujoco.MjData(self.model)
            data.qpos[:] = self.configuration.q
            data.qpos[self.qpos_indices] = q
            mujoco.mj_kinematics(self.model, data)
            t = mink.SE3.from_rotation_and_translation(
                mink.SO3.from_matrix(data.site(site).xmat.reshape(3, 3)), data.site(site).xpos.copy()
            )
        return np.concatenate([t.translation(), normalize(t.rotation().wxyz)])

    def target(self, arm: str) -> np.ndarray:
        """The arm's current target ``world_T_ee`` (7,)."""
        t = self.frame_tasks[self._check_arm(arm)].transform_target_to_world
        assert t is not None
        return np.concatenate([t.translation(), normalize(t.rotation().wxyz)])

    # -- solving ---------------------------------------------------------------------------------
    def solve(self, targets: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """Advance one control period towards the targets and return the arm joint targets (n_arm_joints,) [rad].

        Args:
            targets: Arm name -> ``world_T_ee`` (7,) xyz [m] + wxyz. Arms left out keep their previous target.

        The result is always within the joint limits, and differs from the previous one by at most
        ``max_velocity * dt`` per joint, reachable target or not.
        """
        for name, pose7 in (targets or {}).items():
            pose7 = np.asarray(pose7, dtype=np.float64)
            if pose7.shape != (7,) or not np.all(np.isfinite(pose7)):
                raise ValueError(f"target of arm '{name}' must be a finite (7,) pose, got {pose7!r}")
            se3 = mink.SE3(wxyz_xyz=np.concatenate([normalize(pose7[3:]), pose7[:3]]))
            self.frame_tasks[self._check_arm(name)].set_target(se3)
        q_start = self.q
        h = self.dt / self.substeps
        tasks = [*self.frame_tasks.values(), self.posture_task]
        with sigint_after_native_code():
            for _ in range(self.substeps):
                try:
                    v = mink.solve_ik(
                        self.configuration, tasks, h, SOLVER, damping=1e-3, limits=self.limits,
                        constraints=self.constraints,
                    )  # fmt: skip
                except mink.NoSolutionFound:
                    break  # infeasible (e.g. squeezed by the hand constraint): hold what we have
                self.configuration.integrate_inplace(v, h)
        # The QP enforces both bounds; the clip only removes its numerical slack so callers can rely on them.
        step = self.max_velocity * self.dt
        q = np.clip(self.q, q_start - step, q_start + step)
        q = np.clip(q, self.lower, self.upper)
        qpos = self.configuration.q.copy()
        qpos[self.qpos_indices] = q
        self.configuration.update(qpos)
        return q

    def arm_slice(self, arm: str) -> slice:
        """Where ``arm``'s joints sit in the vector :meth:`solve` returns."""
        start = 0
        for a in self.description.arms:
            if a.name == arm:
                return slice(start, start + a.dof)
            start += a.dof
        raise unknown_choice(f"arm of robot '{self.description.name}'", arm, self.arm_names)

    # -- helpers ---------------------------------------------------------------------------------
    def _check_arm(self, arm: str) -> str:
        if arm not in self.frame_tasks:
            raise unknown_choice(f"arm of robot '{self.description.name}'", arm, self.arm_names)
        return arm

    def _site(self, arm: str) -> str:
        return self.description.arm(arm).ee_site

    def _hand_limit(self) -> mink.CollisionAvoidanceLimit:
        """Keep the two hands (the subtree of each ee_site's body) apart."""
        m = self.model
        hands = []
        for arm in self.description.arms:
            body = int(m.site_bodyid[m.site(arm.ee_site).id])
            geoms = [g for g in mink.get_subtree_geom_ids(m, body) if m.geom_contype[g] or m.geom_conaffinity[g]]
            # Robot geoms do not collide with each other in the scene; in this private copy they must, or mink
            # drops the pair.
            for g in geoms:
                m.geom_conaffinity[g] |= m.geom_contype[g]
            hands.append(geoms)
        return mink.CollisionAvoidanceLimit(
            m,
            [(hands[0], hands[1])],
            minimum_distance_from_collisions=HAND_MIN_DISTANCE,
            collision_detection_distance=HAND_DETECTION_DISTANCE,
        )


@contextlib.contextmanager
def sigint_after_native_code() -> Iterator[None]:
    """Hold Ctrl-C until the block ends, then raise KeyboardInterrupt as usual.

    Why: daqp's Cython solver turns a KeyboardInterrupt raised inside it into "ValueError: Buffer dtype
    mismatch", so Ctrl-C during a recording's IK step ended in a traceback and an unfinished episode. Outside the
    main thread, or when SIGINT is not Python's default handler (ignored, or the caller's own), nothing changes.
    """
    if threading.current_thread() is not threading.main_thread() or (
        signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return
    caught: list[int] = []
    signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if caught:
        raise KeyboardInterrupt
