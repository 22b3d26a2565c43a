"""Scripted experts in the real simulation: every robot x task pairing solves its task; plans move smoothly."""

from __future__ import annotations

import numpy as np
import pytest

from xr1cli.errors import UsageError
from xr1cli.experts import EXPERTS, ExpertPolicy, make_expert
from xr1cli.experts.ik import DiffIK
from xr1cli.experts.poses import angle_between
from xr1cli.robots.description import load_robot, robot_names
from xr1cli.sim.backend import SimRobot
from xr1cli.sim.tasks import tasks_for
from xr1cli.teleop.recorder import run_expert

PAIRS = [(r, t) for r in robot_names() for t in tasks_for(load_robot(r))]
FAST_SEEDS = (0,)
SLOW_SEEDS = tuple(range(1, 11))


def _joints(d, action: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """The joint targets of an action (drops each arm's gripper command)."""
    parts, start = [], 0
    for arm in d.arms:
        parts.append(action[start : start + arm.dof])
        start += arm.dof + 1
    return np.concatenate(parts)


def _rollouts(robot: str, task: str, seeds: tuple[int, ...]) -> list[int]:
    d = load_robot(robot)
    sim = SimRobot(d, task=task, render=False)
    policy = ExpertPolicy(d, make_expert(task))
    with sim:
        return [seed for seed in seeds if not run_expert(sim, policy, seed)[0]]


def test_every_task_has_an_expert() -> None:
    from xr1cli.sim.tasks import task_names

    assert set(task_names()) <= set(EXPERTS)
    with pytest.raises(UsageError, match="Valid: "):
        make_expert("juggle")


@pytest.mark.parametrize(("robot", "task"), PAIRS)
def test_expert_succeeds(robot: str, task: str) -> None:
    failed = _rollouts(robot, task, FAST_SEEDS)
    assert not failed, f"{robot}/{task}: the expert failed on seeds {failed}"


@pytest.mark.slow
@pytest.mark.parametrize(("robot", "task"), PAIRS)
def test_expert_succeeds_over_more_seeds(robot: str, task: str) -> None:
    failed = _rollouts(robot, task, SLOW_SEEDS)
    assert len(failed) <= 1, f"{robot}/{task}: the expert failed on seeds {failed}"


def test_an_idle_policy_does_not_succeed() -> None:
    """The success checks above can fail: the robot holding still does not solve the task."""
    d = load_robot("ur5e")
    with SimRobot(d, task="pick_place", render=False) as sim:
        obs = sim.reset(0)
        hold = np.concatenate([obs.joint_positions, [0.0]])
        for _ in range(20):
            sim.act(hold)
        assert not sim.success()


@pytest.mark.parametrize("robot", ["ur5e", "franka_dual"])
def test_plan_is_smooth_and_bounded(robot: str) -> None:
    """Consecutive EE targets respect the expert's speed bounds; gripper commands ramp at the action-space rate."""
    d = load_robot(robot)
    expert = make_expert("pick_place")
    policy = ExpertPolicy(d, expert)
    with SimRobot(d, task="pick_place", render=False) as sim:
        obs = sim.reset(3)
        policy.reset(obs, sim.keypoints(), 3)
    steps = policy.schedule
    assert len(steps) > 50
    dt = policy.dt
    for (t0, g0, _), (t1, g1, _) in zip(steps, steps[1:], strict=False):
        for arm in t0:
            assert np.linalg.norm(t1[arm][:3] - t0[arm][:3]) <= expert.max_speed * dt * 1.01
            assert angle_between(t0[arm][3:], t1[arm][3:]) <= expert.max_rot_speed * dt * 1.01
            assert abs(g1[arm] - g0[arm]) <= 4.0 * dt + 1e-9
    names = [name for _, _, name in steps]
    for phase in ("pre-grasp", "grasp", "close", "lift", "transport", "lower", "release", "retreat"):
        assert phase in names


def test_expert_actions_stay_within_limits_and_velocity() -> None:
    d = load_robot("franka_dual")
    policy = ExpertPolicy(d, make_expert("handover"))
    ik = policy.ik
    with SimRobot(d, task="handover", render=False) as sim:
        obs = sim.reset(0)
        policy.reset(obs, sim.keypoints(), 0)
        prev = ik.q
        while not policy.done:
            action = policy.act()
            q = _joints(d, action)
            assert np.all(q >= ik.lower - 1e-9) and np.all(q <= ik.upper + 1e-9)
            assert np.all(np.abs(q - prev) <= ik.max_velocity * ik.dt + 1e-9)
            prev = q
            sim.act(action)
        assert sim.success()


@pytest.mark.parametrize("robot", robot_names())
def test_ik_frames_match_the_simulation(robot: str) -> None:
    """The IK's forward kinematics (robot MJCF alone) equals the simulated scene's ee poses at the same joints."""
    d = load_robot(robot)
    ik = DiffIK(d)
    with SimRobot(d, task=None, render=False) as sim:
        obs = sim.reset(0)
        hold = []
        rng = np.random.default_rng(0)
        q = np.clip(obs.joint_positions + rng.uniform(-0.2, 0.2, obs.joint_positions.shape), ik.lower, ik.upper)
        start = 0
        for arm in d.arms:
            hold += [q[start : start + arm.dof], [0.0]]
            start += arm.dof
        for _ in range(30):
            sim.act(np.concatenate(hold))
        obs = sim.observe()
    for arm in d.arms:
        pose = ik.ee_pose(arm.name, obs.joint_positions)
        np.testing.assert_allclose(pose[:3], obs.ee_poses[arm.name][:3], atol=1e-6)
        assert angle_between(pose[3:], obs.ee_poses[arm.name][3:]) < 1e-5
