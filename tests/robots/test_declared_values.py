"""Data-only robots that describe their data: state and action declared apart (an end-effector-delta arm: positions
in m, displacements in m/step), a robot without a gripper, and where the declaration matters — the checks of
episodes, the normalization statistics (a real std is never replaced by a floor), the checkpoint, the safety
filter and the LeRobot export."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.cli.helpers import run_cli
from xr1cli.data.episode import EpisodeMeta, EpisodeWriter
from xr1cli.data.preprocess import InputLayout
from xr1cli.errors import DataError
from xr1cli.robots.description import load_robot
from xr1cli.robots.interface import Observation, action_space
from xr1cli.robots.safety import ActionFilter

EE_DELTA_ARM = """
name = "ee_delta_arm"
title = "an arm commanded by end-effector displacements"
control_hz = 10.0

[state]                              # what is measured: where the end effector is
names = ["x", "y", "z", "gripper"]
units = ["m", "m", "m", "1"]
grippers = ["gripper"]
frame = "base"

[action]                             # what is commanded: how far it moves this step
space = "ee_deltas"
frame = "base"
names = ["dx", "dy", "dz", "gripper"]
units = ["m/step", "m/step", "m/step", "1"]
grippers = ["gripper"]
limits = [[-0.02, 0.02], [-0.02, 0.02], [-0.02, 0.02], [0.0, 1.0]]

[[cameras]]
name = "front"
role = "external"
"""

POINT_PUSHER = """
name = "pusher"
control_hz = 10.0

[action]                             # one list: the state holds the same values
space = "joint_positions"
names = ["px", "py"]
units = ["m", "m"]

[[cameras]]
name = "front"
role = "external"
"""


def _robot(root: Path, text: str):  # noqa: ANN202
    name = text.split('name = "', 1)[1].split('"', 1)[0]
    (root / name).mkdir()
    (root / name / "robot.toml").write_text(text)
    return load_robot(name)


def _ee_episodes(out: Path, robot, episodes: int = 2, n: int = 40) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """Episodes of a hand wandering a few cm: state its position [m], action its displacement per step [m/step]."""
    states, actions = [], []
    for e in range(episodes):
        rng = np.random.default_rng(e)
        steps = rng.normal(0.0, 0.002, (n, 3))  # ~2 mm per step: a std far below the old 1e-2 floor
        position = np.array([0.4, 0.0, 0.2]) + np.cumsum(steps, axis=0) - steps
        gripper = (np.arange(n) > n // 2).astype(float)
        meta = EpisodeMeta(
            embodiment=robot.name, task="wander", instruction="move the hand", seed=e, fps=robot.control_hz,
            source="scripted", cameras=("front",), state_names=robot.state_names, action_names=robot.action_names,
        )  # fmt: skip
        with EpisodeWriter(out, meta, name=f"ep{e}", robot=robot) as w:
            for t in range(n):
                image = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
                state = np.r_[position[t], gripper[t]]
                action = np.r_[steps[t], gripper[t]]
                w.add_step({"front": image}, state, action)
                states.append(state)
                actions.append(action)
            w.finish(success=True)
    return np.array(states), np.array(actions)


def _learn_codes(data: Path, out: Path) -> dict:
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        r = run_cli("learn-codes", "--data", str(data), "--out", str(out), "--preset", "tiny", "--steps", "3",
                    "--no-progress")  # fmt: skip
    finally:
        torch.set_num_threads(n)
    assert r.code == 0, r.err
    return json.loads((out / "stats.json").read_text())


def test_an_ee_delta_arm_declares_state_and_action_apart(robot_path) -> None:
    d = _robot(robot_path, EE_DELTA_ARM)
    assert d.data_only and d.action_space == "ee_deltas" and d.actions_are_deltas and d.action_frame == "base"
    assert d.state_names == ("x", "y", "z", "gripper") and d.state_units == ("m", "m", "m", "1")
    assert d.action_names == ("dx", "dy", "dz", "gripper") and d.action_units[:3] == ("m/step",) * 3
    assert [a.joints for a in d.arms] == [("dx", "dy", "dz")]
    r = run_cli("robots", "show", "ee_delta_arm", "--json")
    info = json.loads(r.out)
    assert info["state_names"] == list(d.state_names) and info["action_frame"] == "base", info


def test_an_ee_delta_arm_trains_with_its_real_std_and_its_checkpoint_says_what_the_values_are(
    robot_path, tmp_path
) -> None:
    d = _robot(robot_path, EE_DELTA_ARM)
    states, actions = _ee_episodes(tmp_path / "data", d)
    assert run_cli("data", "validate", str(tmp_path / "data")).code == 0
    stats = _learn_codes(tmp_path / "data", tmp_path / "codes")
    action = stats["embodiments"]["ee_delta_arm"]["action"]
    real = actions.std(axis=0)
    assert real[:3].max() < 1e-2  # below the floor that used to replace it
    np.testing.assert_allclose(action["std"][:3], real[:3], rtol=1e-9)  # the data's std, not a floor
    np.testing.assert_allclose(stats["embodiments"]["ee_delta_arm"]["state"]["std"], states.std(axis=0), rtol=1e-9)
    robots = json.loads((tmp_path / "codes" / "config.json").read_text())["robots"]["ee_delta_arm"]
    assert robots["state_names"] == ["x", "y", "z", "gripper"] and robots["action_names"][0] == "dx"
    assert robots["action_space"] == "ee_deltas" and robots["action_frame"] == "base"
    assert robots["state_units"] == ["m", "m", "m", "1"] and robots["action_units"][0] == "m/step"
    layout = InputLayout.from_config("ee_delta_arm", robots)
    obs = Observation({"front": np.zeros((24, 32, 3), np.uint8)}, np.array([0.4, 0.0, 0.2]), np.array([1.0]), 0.0)
    np.testing.assert_array_equal(layout.observation_state(obs), [0.4, 0.0, 0.2, 1.0])


def test_a_robot_without_a_gripper_trains_and_lays_out_its_state(robot_path, tmp_path) -> None:
    d = _robot(robot_path, POINT_PUSHER)
    assert d.arms == () and d.state_names == d.action_names == ("px", "py") and d.state.free_values == 2
    rng = np.random.default_rng(0)
    meta = EpisodeMeta(embodiment="pusher", task="push", instruction="push", seed=0, fps=10.0, source="scripted",
                       cameras=("front",), state_names=d.state_names, action_names=d.action_names)  # fmt: skip
    with EpisodeWriter(tmp_path / "data", meta, name="ep", robot=d) as w:
        for t in range(30):
            p = np.array([np.sin(t / 5), np.cos(t / 5)]) * 0.1
            w.add_step({"front": rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)}, p, p)
        w.finish(success=True)
    _learn_codes(tmp_path / "data", tmp_path / "codes")
    robots = json.loads((tmp_path / "codes" / "config.json").read_text())["robots"]["pusher"]
    assert robots["arm_dofs"] == [] and robots["free_values"] == 2
    obs = Observation({}, np.array([0.1, 0.2]), np.zeros(0), 0.0)
    np.testing.assert_array_equal(InputLayout.from_config("pusher", robots).observation_state(obs), [0.1, 0.2])
    assert np.isinf(action_space(d).high).all() and not action_space(d).delta.any()


def test_episodes_are_checked_against_each_declaration(robot_path, tmp_path) -> None:
    d = _robot(robot_path, EE_DELTA_ARM)
    meta = EpisodeMeta(embodiment=d.name, task="t", instruction="", seed=0, fps=10.0, source="scripted",
                       cameras=("front",), state_names=d.action_names, action_names=d.action_names)  # fmt: skip
    with pytest.raises(DataError, match=r"state names \['dx', 'dy', 'dz', 'gripper'\], the robot's are \['x'"):
        EpisodeWriter(tmp_path / "bad", meta, robot=d).open()


def test_the_safety_filter_bounds_a_delta_and_not_its_change(robot_path) -> None:
    d = _robot(robot_path, EE_DELTA_ARM)
    space = action_space(d)
    np.testing.assert_array_equal(space.delta, [True, True, True, False])
    f = ActionFilter(space, 1.0 / d.control_hz, max_step=0.01)
    f.reset(np.array([0.4, 0.0, 0.2, 0.0]))  # a measured position is no reference for a displacement
    np.testing.assert_allclose(f(np.array([0.015, -0.05, 0.0, 0.0])), [0.01, -0.01, 0.0, 0.0])
    # the same displacement twice is no jump: each is bounded on its own, not against the one before
    np.testing.assert_allclose(f(np.array([0.008, 0.008, 0.008, 0.0])), [0.008, 0.008, 0.008, 0.0])
    assert f(np.array([-0.008, -0.008, -0.008, 0.0]))[0] == -0.008


def test_the_lerobot_export_names_state_and_action_apart(robot_path, tmp_path) -> None:
    pytest.importorskip("pyarrow")
    d = _robot(robot_path, EE_DELTA_ARM)
    _ee_episodes(tmp_path / "data", d, episodes=1, n=10)
    r = run_cli("data", "export", str(tmp_path / "data"), "--format", "lerobot", "--out", str(tmp_path / "lr"))
    assert r.code == 0, r.err
    features = json.loads((tmp_path / "lr" / "meta" / "info.json").read_text())["features"]
    assert features["observation.state"]["names"] == ["x", "y", "z", "gripper"]
    assert features["action"]["names"] == ["dx", "dy", "dz", "gripper"]


def test_a_lerobot_export_imports_back_with_its_own_state(robot_path, tmp_path) -> None:
    pytest.importorskip("pyarrow")
    from xr1cli.data.episode import read_episode

    d = _robot(robot_path, EE_DELTA_ARM)
    _ee_episodes(tmp_path / "data", d, episodes=1, n=10)
    for command, src, out in (("export", "data", "lr"), ("import", "lr", "back")):
        r = run_cli("data", command, str(tmp_path / src), "--format", "lerobot", "--out", str(tmp_path / out))
        assert r.code == 0, r.err
    (before,), (after,) = ([read_episode(p) for p in sorted((tmp_path / f).glob("*.mcap"))] for f in ("data", "back"))
    assert after.meta.state_names == d.state_names and after.meta.action_names == d.action_names
    np.testing.assert_array_equal(after.states, before.states.astype(np.float32))
    np.testing.assert_array_equal(after.actions, before.actions.astype(np.float32))
    assert run_cli("data", "validate", str(tmp_path / "back")).code == 0  # the names are the robot's
