"""The public Python face (docs/python-api.md): a script outside the package drives a policy step by step with
``guided:10`` and records the episode with a robot description loaded from a folder xr1 does not search, through
the names ``xr1cli`` exports only."""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import xr1cli
from xr1cli.data.episode import read_episode

ROOT = Path(xr1cli.__file__).parents[1]

# A user's loop: their own "environment" (a point that reaches its command), the policy through ChunkedPolicy,
# the episode through EpisodeWriter.for_robot. It prints what it did as JSON.
USER_LOOP = '''
import json
import sys

import numpy as np

import xr1cli

checkpoint, robot_folder, out = sys.argv[1:4]
robot = xr1cli.load_robot(robot_folder)
policy = xr1cli.Policy.from_checkpoint(checkpoint)


class Counting:
    """The policy, counting the chunks it is asked for."""

    def __init__(self, policy):
        self.policy, self.calls = policy, 0

    def __getattr__(self, name):
        return getattr(self.policy, name)

    def predict_chunk(self, *args, **kwargs):
        self.calls += 1
        return self.policy.predict_chunk(*args, **kwargs)


def observe(state, t):
    rng = np.random.default_rng(t)
    images = {c: rng.integers(0, 256, (48, 48, 3), dtype=np.uint8) for c in robot.camera_names}
    return xr1cli.Observation(images, state[:6], state[6:], t / robot.control_hz)


def rollout(seed, writer=None):
    counting = Counting(policy)
    actor = xr1cli.ChunkedPolicy(counting, "guided:10", embodiment="ur5e", robot=robot)
    actor.reset("put the red cube on the green pad", seed=seed)
    state = np.zeros(robot.action_dim)
    actions = []
    for t in range(25):
        observation = observe(state, t)
        action = actor.act(observation)
        if writer is not None:
            writer.add_step(observation.images, observation.state(robot), action)
        actions.append(action.tolist())
        state = action
    return actions, counting.calls


with xr1cli.EpisodeWriter.for_robot(out, robot, task="pick_place", instruction="put the red cube", seed=3) as w:
    actions, calls = rollout(3, w)
    path = w.finish(success=True)
again, _ = rollout(3)
other, _ = rollout(4)
print(json.dumps({"path": str(path), "actions": actions, "calls": calls, "again": again, "other": other}))
'''


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory, stage1, single) -> Path:
    from tests.cli.helpers import run_cli

    out = tmp_path_factory.mktemp("public") / "s2"
    r = run_cli(
        *("pretrain", "--codes", str(stage1), "--data", str(single), "--out", str(out)),
        *("--preset", "tiny", "--steps", "2", "--no-progress"),
    )
    assert r.code == 0, r.err
    return out


@pytest.fixture
def lab_robot(tmp_path) -> Path:
    """The ur5e description as a lab keeps its own: another name, in a folder not on the robot search path."""
    folder = tmp_path / "robots" / "lab_ur5e"
    shutil.copytree(ROOT / "robots" / "ur5e", folder)
    toml = folder / "robot.toml"
    toml.write_text(toml.read_text().replace('name = "ur5e"', 'name = "lab_ur5e"', 1))
    return folder


def test_the_user_loop_uses_only_the_public_names():
    tree = ast.parse(USER_LOOP)
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert imported == {"json", "sys", "numpy", "xr1cli"}
    assert not [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    used = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and ast.unparse(n.value) == "xr1cli"}
    assert used == {"load_robot", "Policy", "ChunkedPolicy", "Observation", "EpisodeWriter"}
    assert used <= set(xr1cli.__all__)
    assert not [n for n in ast.walk(tree) if isinstance(n, ast.Attribute) and n.attr.startswith("_")]


def test_a_script_drives_a_policy_with_guided_10_and_records_the_episode(checkpoint, lab_robot, tmp_path):
    script = tmp_path / "my_loop.py"
    script.write_text(USER_LOOP)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    r = subprocess.run(
        [sys.executable, str(script), str(checkpoint), str(lab_robot), str(tmp_path / "episodes")],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    actions = np.array(out["actions"])
    assert actions.shape == (25, 7) and np.isfinite(actions).all()
    assert out["calls"] == 3  # guided:10 over 25 steps: a chunk at steps 0, 10 and 20
    assert out["again"] == out["actions"]  # the same seed: the same rollout
    assert not np.allclose(out["other"], actions)
    # the robot's safety filter: gripper in [0, 1], no step beyond a control period's velocity limit from zero
    assert (actions[:, 6] >= 0).all() and (actions[:, 6] <= 1).all()
    assert np.all(np.abs(actions[0, :6]) <= 3.141593 / 20 + 1e-12)  # robot.toml: 3.141593 rad/s, 20 Hz

    episode = read_episode(out["path"])
    assert episode.meta.embodiment == "lab_ur5e" and episode.meta.success is True
    assert episode.meta.camera_roles == ("external", "wrist") and episode.meta.fps == 20.0
    assert episode.n_frames == 25
    np.testing.assert_allclose(episode.actions, actions, rtol=0, atol=1e-12)


def test_importing_the_package_loads_no_model_stack_and_every_public_name_resolves():
    code = (
        "import json, sys, xr1cli\n"
        "heavy = [m for m in ('torch', 'mujoco', 'can') if m in sys.modules]\n"
        "missing = [n for n in xr1cli.__all__ if getattr(xr1cli, n, None) is None]\n"
        "print(json.dumps([heavy, missing]))"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == [[], []]  # nothing heavy until a name is used; then every name is there
    assert set(xr1cli.__all__) == {*xr1cli.PUBLIC, "__version__"}
    with pytest.raises(AttributeError, match="no attribute 'Polcy'"):
        xr1cli.Polcy  # noqa: B018
