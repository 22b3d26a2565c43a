"""The MJCF of every robot against its published kinematics (kinematics.toml), and the FK helper itself."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from xr1cli.errors import RobotDescriptionError
from xr1cli.robots.description import load_robot, robot_names
from xr1cli.robots.kinematics import (
    ArmKinematics,
    dh_transform,
    load_kinematics,
    mdh_transform,
    rot_x,
    rot_z,
    translation,
)

WITH_KINEMATICS = [n for n in robot_names() if (load_robot(n).folder / "kinematics.toml").is_file()]
POS_TOL = 1e-3  # [m]
ROT_TOL = np.radians(0.2)  # [rad]
N_RANDOM = 6

# UR5e, standard DH, from Universal Robots' published table [m, rad].
UR5E = ArmKinematics(
    name="arm",
    convention="dh",
    rows=(
        (0.1625, 0.0, np.pi / 2, 0.0),
        (0.0, -0.425, 0.0, 0.0),
        (0.0, -0.3922, 0.0, 0.0),
        (0.1333, 0.0, np.pi / 2, 0.0),
        (0.0997, 0.0, -np.pi / 2, 0.0),
        (0.0996, 0.0, 0.0, 0.0),
    ),
    flange_site="flange",
)


def _rotation_angle(a_R_b: np.ndarray) -> float:
    """Angle [rad] of a rotation matrix (3, 3)."""
    return float(np.arccos(np.clip((np.trace(a_R_b) - 1.0) / 2.0, -1.0, 1.0)))


def _frame(model: mujoco.MjModel, data: mujoco.MjData, kind: str, name: str) -> np.ndarray:
    """world_T_<name> of a body or site. Shape (4, 4)."""
    out = np.eye(4)
    if kind == "body":
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        out[:3, :3], out[:3, 3] = data.xmat[i].reshape(3, 3), data.xpos[i]
    else:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
        out[:3, :3], out[:3, 3] = data.site_xmat[i].reshape(3, 3), data.site_xpos[i]
    assert i >= 0, f"no {kind} '{name}'"
    return out


# -- the helper ------------------------------------------------------------------------------------------------


def test_ur5e_zero_pose_matches_the_published_geometry() -> None:
    # At q = 0 the UR5e is stretched out along -x of its base: x = a2 + a3, y = -(d4 + d6), z = d1 - d5,
    # with the flange z axis along -y.
    base_T_flange = UR5E.base_T_flange(np.zeros(6))
    np.testing.assert_allclose(base_T_flange[:3, 3], [-0.8172, -0.2329, 0.0628], atol=1e-9)
    np.testing.assert_allclose(base_T_flange[:3, 2], [0.0, -1.0, 0.0], atol=1e-9)


def test_dh_link_is_a_rigid_transform_with_the_documented_order() -> None:
    t = dh_transform(0.1, 0.2, 0.3, 0.4)
    np.testing.assert_allclose(t, rot_z(0.4) @ translation(z=0.1) @ translation(x=0.2) @ rot_x(0.3))
    np.testing.assert_allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-12)
    # theta rotates about the previous z, so the origin moves on a circle of radius a at height d.
    np.testing.assert_allclose(t[:3, 3], [0.2 * np.cos(0.4), 0.2 * np.sin(0.4), 0.1], atol=1e-12)


def test_planar_arm_in_both_conventions() -> None:
    # Two links of lengths 0.3 and 0.2 in the plane: the textbook answer, in DH and in modified DH.
    q = np.array([0.7, -0.4])
    expected = [0.3 * np.cos(0.7) + 0.2 * np.cos(0.3), 0.3 * np.sin(0.7) + 0.2 * np.sin(0.3), 0.0]
    dh = ArmKinematics("p", "dh", ((0.0, 0.3, 0.0, 0.0), (0.0, 0.2, 0.0, 0.0)), "f")
    np.testing.assert_allclose(dh.base_T_flange(q)[:3, 3], expected, atol=1e-12)
    # Modified DH puts a_{i-1} before joint i, so the second link's length goes on a final fixed row.
    mdh = ArmKinematics("p", "mdh", ((0.0, 0.0, 0.0, 0.0), (0.3, 0.0, 0.0, 0.0)), "f")
    tip = mdh.base_T_flange(q) @ translation(x=0.2)
    np.testing.assert_allclose(tip[:3, 3], expected, atol=1e-12)
    np.testing.assert_allclose(mdh_transform(0.3, 0.0, 0.0, -0.4), translation(x=0.3) @ rot_z(-0.4), atol=1e-12)


def test_theta_offset_adds_to_q() -> None:
    arm = ArmKinematics("p", "dh", ((0.0, 0.5, 0.0, np.pi / 2),), "f")
    np.testing.assert_allclose(arm.base_T_flange(np.zeros(1))[:3, 3], [0.0, 0.5, 0.0], atol=1e-12)
    with pytest.raises(ValueError, match="1 joints"):
        arm.base_T_flange(np.zeros(2))


def test_load_kinematics(tmp_path: Path) -> None:
    assert load_kinematics(tmp_path) is None
    path = tmp_path / "kinematics.toml"
    path.write_text(
        '[[arms]]\nname = "arm"\nconvention = "mdh"\nrows = [[0, 0, 0.333, 0], [0, -1.5708, 0, 0]]\n'
        'flange_site = "flange"\n'
    )
    (arm,) = load_kinematics(tmp_path)
    assert arm.convention == "mdh" and arm.dof == 2 and arm.rows[0] == (0.0, 0.0, 0.333, 0.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("arms = [", "not valid TOML"),
        ("x = 1", "unknown key 'x' (valid: arms)"),
        ("arms = []", "needs at least one [[arms]] table"),
        ('[[arms]]\nname = "a"\nconvention = "dh"\nrows = [[0, 0, 0, 0]]', "missing field 'flange_site'"),
        (
            '[[arms]]\nname = "a"\nconvention = "xx"\nrows = [[0, 0, 0, 0]]\nflange_site = "f"',
            "field 'convention' is 'xx'",
        ),
        (
            '[[arms]]\nname = "a"\nconvention = "dh"\nrows = [[0, 0, 0]]\nflange_site = "f"',
            "rows of 4 numbers (entry 0",
        ),
    ],
)
def test_invalid_kinematics_names_the_file(tmp_path: Path, text: str, message: str) -> None:
    (tmp_path / "kinematics.toml").write_text(text + "\n")
    with pytest.raises(RobotDescriptionError) as e:
        load_kinematics(tmp_path)
    assert str(tmp_path / "kinematics.toml") in str(e.value) and message in str(e.value)


# -- every robot's MJCF against its kinematics.toml ----------------------------------------------------------


@pytest.mark.parametrize("name", WITH_KINEMATICS)
def test_mjcf_matches_published_kinematics(name: str) -> None:
    d = load_robot(name)
    chains = load_kinematics(d.folder)
    assert sorted(c.name for c in chains) == sorted(a.name for a in d.arms), "one chain per arm in kinematics.toml"
    model = mujoco.MjModel.from_xml_path(str(d.mjcf))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for chain in chains:
        arm = d.arm(chain.name)
        assert chain.dof == arm.dof, f"{name}/{arm.name}: {chain.dof} rows for {arm.dof} joints"
        qadr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in arm.joints]
        lo, hi = np.array(arm.position_limits).T
        configs = [np.zeros(arm.dof)] + [rng.uniform(lo, hi) for _ in range(N_RANDOM)]
        for q in configs:
            mujoco.mj_resetData(model, data)
            data.qpos[qadr] = q
            mujoco.mj_kinematics(model, data)
            world_T_base = _frame(model, data, "body", arm.base_body)
            world_T_flange = _frame(model, data, "site", chain.flange_site)
            mj = np.linalg.inv(world_T_base) @ world_T_flange
            ref = chain.base_T_flange(q)
            where = f"{name}/{arm.name} at q={np.round(q, 3).tolist()}"
            assert np.linalg.norm(mj[:3, 3] - ref[:3, 3]) < POS_TOL, f"{where}: flange position differs"
            assert _rotation_angle(mj[:3, :3].T @ ref[:3, :3]) < ROT_TOL, f"{where}: flange orientation differs"
