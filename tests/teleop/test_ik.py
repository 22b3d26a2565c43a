"""Differential IK against every robot's real MJCF: reaching, limits, velocity bounds, forward kinematics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from xr1cli.experts.ik import DiffIK
from xr1cli.experts.poses import angle_between, normalize
from xr1cli.robots.description import load_robot, robot_names

ROBOTS = robot_names()
_CACHE: dict[str, DiffIK] = {}


def _ik(name: str) -> DiffIK:
    if name not in _CACHE:
        _CACHE[name] = DiffIK(load_robot(name))
    ik = _CACHE[name]
    ik.reset()
    return ik


def _reachable_targets(ik: DiffIK, rng: np.random.Generator) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """FK of a random joint configuration near home: a target set that is reachable by construction."""
    home = ik.q
    q = np.clip(home + rng.uniform(-0.35, 0.35, home.shape), ik.lower, ik.upper)
    return q, {arm: ik.ee_pose(arm, q) for arm in ik.arm_names}


@pytest.mark.parametrize("name", ROBOTS)
def test_reaches_reachable_targets_within_5mm(name: str) -> None:
    ik = _ik(name)
    rng = np.random.default_rng(0)
    for _ in range(3):
        ik.reset()
        _, targets = _reachable_targets(ik, rng)
        for _ in range(100):
            ik.solve(targets)
        for arm, target in targets.items():
            reached = ik.ee_pose(arm)
            assert np.linalg.norm(reached[:3] - target[:3]) < 0.005, f"{name}/{arm}"
            assert angle_between(reached[3:], target[3:]) < np.deg2rad(2.0), f"{name}/{arm}"


@pytest.mark.parametrize("name", ROBOTS)
def test_fk_matches_mujoco_site(name: str) -> None:
    """ee_pose(q) is the MJCF site pose at q, computed independently with a fresh MjData."""
    ik = _ik(name)
    d = ik.description
    model = mujoco.MjModel.from_xml_path(str(d.mjcf))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    q = rng.uniform(ik.lower, ik.upper)
    mujoco.mj_resetDataKeyframe(model, data, model.key(d.home_keyframe).id)
    data.qpos[ik.qpos_indices] = q
    mujoco.mj_kinematics(model, data)
    for arm in d.arms:
        site = data.site(arm.ee_site)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, site.xmat)
        pose = ik.ee_pose(arm.name, q)
        np.testing.assert_allclose(pose[:3], site.xpos, atol=1e-9)
        assert angle_between(pose[3:], quat) < 1e-6


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobian_matches_finite_differences(name: str) -> None:
    """The site Jacobian the QP uses equals d(ee position)/dq by central differences."""
    ik = _ik(name)
    rng = np.random.default_rng(2)
    q = np.clip(ik.q + rng.uniform(-0.3, 0.3, ik.q.shape), ik.lower, ik.upper)
    qpos = ik.configuration.q.copy()
    qpos[ik.qpos_indices] = q
    ik.configuration.update(qpos)
    eps = 1e-6
    for arm in ik.description.arms:
        # mink's frame Jacobian is expressed in the site frame (6, nv), translation rows first.
        jac = ik.configuration.get_frame_jacobian(arm.ee_site, "site")
        world_R_site = ik.configuration.data.site(arm.ee_site).xmat.reshape(3, 3)
        dofs = [int(ik.model.jnt_dofadr[ik.model.joint(j).id]) for j in arm.joints]
        sl = ik.arm_slice(arm.name)
        for k, dof in enumerate(dofs):
            dq = np.zeros_like(q)
            dq[sl.start + k] = eps
            fd = (ik.ee_pose(arm.name, q + dq)[:3] - ik.ee_pose(arm.name, q - dq)[:3]) / (2 * eps)
            np.testing.assert_allclose(world_R_site @ jac[:3, dof], fd, atol=1e-5)


def _random_pose(draw: st.DrawFn) -> np.ndarray:
    xyz = [draw(st.floats(-2.0, 2.0)), draw(st.floats(-2.0, 2.0)), draw(st.floats(-0.5, 2.5))]
    quat = [draw(st.floats(-1.0, 1.0)) for _ in range(4)]
    if np.linalg.norm(quat) < 1e-3:
        quat = [1.0, 0.0, 0.0, 0.0]
    return np.concatenate([xyz, normalize(np.array(quat))])


@st.composite
def _targets(draw: st.DrawFn) -> tuple[str, list[dict[str, np.ndarray]]]:
    name = draw(st.sampled_from(ROBOTS))
    arms = [a.name for a in load_robot(name).arms]
    sequence = [{arm: _random_pose(draw) for arm in arms} for _ in range(draw(st.integers(1, 3)))]
    return name, sequence


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_targets())
def test_never_leaves_limits_and_respects_velocity(case: tuple[str, list[dict[str, np.ndarray]]]) -> None:
    """Random targets, most of them unreachable: joints stay in range and move at most v_max * dt per step."""
    name, sequence = case
    ik = _ik(name)
    step = ik.max_velocity * ik.dt
    q_prev = ik.q
    for targets in sequence:
        for _ in range(8):
            q = ik.solve(targets)
            assert np.all(q >= ik.lower - 1e-9) and np.all(q <= ik.upper + 1e-9)
            assert np.all(np.abs(q - q_prev) <= step + 1e-9)
            q_prev = q


@pytest.mark.parametrize("name", [n for n in ROBOTS if len(load_robot(n).arms) == 2])
def test_hands_do_not_pass_through_each_other(name: str) -> None:
    """Both hands sent to the same point stop apart (the hand-hand collision limit)."""
    ik = _ik(name)
    left, right = ik.arm_names
    a, b = ik.ee_pose(left), ik.ee_pose(right)
    middle = (a[:3] + b[:3]) / 2
    for _ in range(80):
        ik.solve({left: np.concatenate([middle, a[3:]]), right: np.concatenate([middle, b[3:]])})
    gap = np.linalg.norm(ik.ee_pose(left)[:3] - ik.ee_pose(right)[:3])
    assert gap > 0.03, f"{name}: hands {gap * 1000:.0f} mm apart"


def test_solves_on_a_copy_of_the_scene_model_and_moves_only_arm_joints() -> None:
    """Given the simulation's model (with free task objects), the IK copies it and moves nothing but arm joints."""
    from xr1cli.sim.backend import SimRobot

    d = load_robot("ur5e")
    with SimRobot(d, task="pick_place", render=False) as sim:
        sim.reset(0)
        before = sim.model.jnt_range.copy()
        ik = DiffIK(d, sim.model)
        assert ik.model is not sim.model
        qpos0 = ik.configuration.q.copy()
        _, targets = _reachable_targets(ik, np.random.default_rng(3))
        for _ in range(100):
            ik.solve(targets)
        others = np.setdiff1d(np.arange(ik.model.nq), ik.qpos_indices)
        np.testing.assert_allclose(ik.configuration.q[others], qpos0[others], atol=1e-9)
        assert np.linalg.norm(ik.ee_pose("arm")[:3] - targets["arm"][:3]) < 0.005
        np.testing.assert_array_equal(sim.model.jnt_range, before)
