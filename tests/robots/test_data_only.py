"""Data-only embodiments: a robot folder without an MJCF works for data, training and policies; what needs a model
says so in one line; `xr1 robots list` marks them and a broken folder hides no other robot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from tests.cli.helpers import run_cli
from xr1cli.errors import RobotDescriptionError
from xr1cli.robots import description as desc_mod
from xr1cli.robots.description import load_robot

FIXTURE = Path(__file__).parents[1] / "data" / "lerobot" / "v30_two_cams"  # written by lerobot 0.4.4

EE_ARM = """
name = "ee_arm"
title = "a 4-d end-effector arm: xyz deltas and a gripper"
control_hz = 10.0

[action]
space = "ee_deltas"
names = ["dx", "dy", "dz", "gripper"]
units = ["m", "m", "m", "1"]
grippers = ["gripper"]

[[cameras]]
name = "front"
role = "external"
"""


def _write(root: Path, name: str, text: str) -> Path:
    (root / name).mkdir()
    (root / name / "robot.toml").write_text(text)
    return root / name


def test_a_data_only_description_loads_and_refuses_model_uses_in_one_line(robot_path):
    _write(robot_path, "ee_arm", EE_ARM)
    d = load_robot("ee_arm")
    assert d.data_only and d.action_space == "ee_deltas" and d.action_dim == 4
    assert d.action_names == ("dx", "dy", "dz", "gripper") and d.action_units == ("m", "m", "m", "1")
    assert [a.joints for a in d.arms] == [("dx", "dy", "dz")] and d.camera_names == ("front",)
    for what in ("mjcf", "workspace"):
        with pytest.raises(RobotDescriptionError, match="robot 'ee_arm' is data-only .*: it has no model for") as e:
            getattr(d, what)
        assert "\n" not in str(e.value)
    r = run_cli("sim", "snapshot", "--robot", "ee_arm", "--out", str(robot_path / "x.png"))
    assert r.code in (1, 2) and "data-only" in r.err and "Traceback" not in r.err, r.err
    ur = load_robot("ur5e")
    assert not ur.data_only and ur.action_space == "joint_positions" and ur.action_units[-1] == "1"


@pytest.mark.parametrize(
    ("edit", "problem"),
    [
        (lambda t: t.replace('units = ["m", "m", "m", "1"]', 'units = ["m"]'), "units needs one unit per value (4)"),
        (lambda t: t.replace('space = "ee_deltas"', 'space = "cartesian"'), "field 'space' is 'cartesian'"),
        (lambda t: t.replace('grippers = ["gripper"]', 'grippers = ["dz"]'), "values ['gripper'] follow the last"),
        (lambda t: t.replace("[[cameras]]", "[[nothing]]"), "missing field 'cameras'"),
    ],
)
def test_bad_data_only_descriptions_are_one_line(robot_path, edit, problem):
    _write(robot_path, "ee_arm", edit(EE_ARM))
    with pytest.raises(RobotDescriptionError) as e:
        load_robot("ee_arm")
    lines = str(e.value).splitlines()
    assert any(problem in line for line in lines) and all("robot.toml" in line for line in lines), lines


def test_robots_list_marks_data_only_and_a_broken_folder_hides_nothing(robot_path):
    _write(robot_path, "ee_arm", EE_ARM)
    _write(robot_path, "broken", 'name = "broken"\ncontrol_hz = "fast"\n')
    r = run_cli("robots", "list")
    assert r.code == 0, r.err
    rows = {line.split()[1]: line for line in r.out.splitlines() if line.startswith("│")}
    assert "ur5e" in rows and "ee_arm" in rows and "broken" not in rows
    assert rows["ee_arm"].rstrip("│ ").endswith("data") and rows["ur5e"].rstrip("│ ").endswith("mjcf")
    (line,) = [x for x in r.err.splitlines() if x.startswith("invalid robot: ")]
    assert "broken/robot.toml" in line
    r = run_cli("robots", "show", "ee_arm", "--json")
    assert r.code == 0 and '"data_only": true' in r.out and '"action_space": "ee_deltas"' in r.out


def test_imported_lerobot_data_trains_all_stages_and_predicts_without_any_mjcf(tmp_path, monkeypatch):
    """The lerobot-written fixture -> a data-only robot folder -> learn-codes, pretrain, finetune -> a chunk."""
    from xr1cli.policy import Policy
    from xr1cli.robots.interface import Observation

    data = tmp_path / "toy"
    r = run_cli("data", "import", str(FIXTURE), "--format", "lerobot", "--out", str(data), "--action-space", "ee_poses")
    assert r.code == 0, r.err
    monkeypatch.setenv("XR1_ROBOT_PATH", str(data / "robots"))
    desc_mod._load_folder.cache_clear()
    d = load_robot("toy_arm")
    assert d.data_only and not list(tmp_path.rglob("*.xml"))  # no MJCF anywhere
    assert run_cli("data", "validate", str(data)).code == 0  # names and cameras match the new robot
    common = ("--preset", "tiny", "--steps", "2", "--no-progress")
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        r = run_cli("learn-codes", "--data", str(data), "--out", str(tmp_path / "s1"), *common)
        assert r.code == 0, r.err
        r = run_cli(
            "pretrain", "--codes", str(tmp_path / "s1"), "--data", str(data), "--out", str(tmp_path / "s2"), *common
        )
        assert r.code == 0, r.err
        r = run_cli(
            "finetune", "--from", str(tmp_path / "s2"), "--data", str(data), "--out", str(tmp_path / "s3"), *common
        )
        assert r.code == 0, r.err
        p = Policy.from_checkpoint(tmp_path / "s3")
        assert p.embodiment_names == ("toy_arm",) and p.robots["toy_arm"]["cameras"] == ["front", "wrist"]
        rng = np.random.default_rng(0)
        images = {c: rng.integers(0, 256, (24, 32, 3), dtype=np.uint8) for c in ("front", "wrist")}
        obs = Observation(images, np.array([0.1, -0.2, 0.3]), np.array([0.5]), 0.0)
        chunk = p.predict_chunk(obs, "pick up the red cube", "toy_arm", seed=0)
    finally:
        torch.set_num_threads(n)
    assert chunk.shape == (p.chunk, 4) and np.all(np.isfinite(chunk))
