"""LeRobot import of a state that is not the action: a [state] table of its own in the robot folder (other names,
another size), grippers named in either vector, and the single-list form kept where the two are identical."""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch

from tests.cli.helpers import run_cli
from xr1cli.data.episode import read_episode
from xr1cli.robots import description as desc_mod

FIXTURE = Path(__file__).parent / "lerobot" / "v30_two_cams"  # toy_arm: x, y, z, gripper for both
POSE = ("x", "y", "z", "qw", "qx", "qy", "qz")  # where the hand is: position and orientation
DELTAS = ("dx", "dy", "dz", "gripper")  # what is commanded: a displacement and the gripper


def pose_dataset(
    tmp_path: Path, state_names: tuple[str, ...] | None = POSE, action_names: tuple[str, ...] = DELTAS, size: int = 0
) -> Path:
    """The lerobot-written fixture with a state of its own: ``state_names`` (None: unnamed, ``size`` values)
    measured per frame, and the action renamed to ``action_names``."""
    root = tmp_path / "src"
    shutil.copytree(FIXTURE, root)
    data = root / "data" / "chunk-000" / "file-000.parquet"
    table = pq.read_table(data)
    n = len(state_names) if state_names is not None else size
    rows = np.arange(table.num_rows, dtype=np.float32)[:, None]
    states = (0.01 * rows + np.arange(n, dtype=np.float32)).astype(np.float32)  # distinct per frame and value
    column = pa.FixedSizeListArray.from_arrays(pa.array(states.ravel(), pa.float32()), n)
    i = table.schema.get_field_index("observation.state")
    # the datasets-library schema in the metadata describes the old state: dropped rather than left stale
    pq.write_table(table.set_column(i, "observation.state", column).replace_schema_metadata(None), data)
    info_path = root / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["features"]["observation.state"] = {
        "dtype": "float32",
        "shape": [n],
        "names": state_names and list(state_names),
    }
    info["features"]["action"]["names"] = list(action_names)
    info_path.write_text(json.dumps(info, indent=2))
    stats_path = root / "meta" / "stats.json"
    stats = json.loads(stats_path.read_text())
    stats["observation.state"] = {
        "min": states.min(0).tolist(), "max": states.max(0).tolist(), "mean": states.mean(0).tolist(),
        "std": states.std(0).tolist(), "count": [len(states)],
        **{f"q{q:02d}": np.quantile(states, q / 100, axis=0).tolist() for q in (1, 10, 50, 90, 99)},
    }  # fmt: skip
    stats_path.write_text(json.dumps(stats, indent=2))
    return root


def _import(src: Path, out: Path, *extra: str):  # noqa: ANN202
    return run_cli("data", "import", str(src), "--format", "lerobot", "--out", str(out), *extra)


def _robot_toml(out: Path) -> dict:
    return tomllib.loads((out / "robots" / "toy_arm" / "robot.toml").read_text())


def _line(r, code: int) -> str:  # noqa: ANN001
    assert r.code == code, (r.out, r.err)
    assert "Traceback" not in r.err and len(r.err.strip().splitlines()) == 1, r.err
    return r.err.strip()


def _train(stage: str, *args: str) -> None:
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        r = run_cli(stage, *args, "--steps", "2", "--no-progress")
    finally:
        torch.set_num_threads(n)
    assert r.code == 0, r.err


def test_a_pose_state_and_a_delta_action_import_apart_and_train(tmp_path, robot_path, monkeypatch) -> None:
    monkeypatch.setenv("XR1_CACHE_DIR", str(tmp_path / "cache"))
    src, out = pose_dataset(tmp_path), tmp_path / "out"
    r = _import(src, out, "--action-space", "ee_deltas")
    assert r.code == 0, r.err
    said = " ".join(r.out.split())
    assert "gripper values gripper; state x, y, z, qw, qx, qy, qz apart from the action, no gripper" in said
    toml = _robot_toml(out)
    assert toml["state"] == {"names": list(POSE), "units": ["unknown"] * 7, "grippers": []}
    assert toml["action"]["names"] == list(DELTAS) and toml["action"]["grippers"] == ["gripper"]
    robot_path(out / "robots")
    d = desc_mod.load_robot("toy_arm")
    assert d.state_names == POSE and d.action_names == DELTAS and d.action_space == "ee_deltas"
    assert d.state.free_values == 7 and [a.joints for a in d.arms] == [("dx", "dy", "dz")]
    table = pq.read_table(src / "data" / "chunk-000" / "file-000.parquet").to_pylist()
    for k, path in enumerate(sorted(out.glob("*.mcap"))):
        ep, rows = read_episode(path), [row for row in table if row["episode_index"] == k]
        assert ep.meta.state_names == POSE and ep.meta.action_names == DELTAS
        np.testing.assert_array_equal(ep.states, np.array([row["observation.state"] for row in rows], np.float32))
        np.testing.assert_array_equal(ep.actions, np.array([row["action"] for row in rows], np.float32))
    assert run_cli("data", "validate", str(out)).code == 0  # the names are the robot folder's
    codes, policy = str(tmp_path / "codes"), str(tmp_path / "pre")
    _train("learn-codes", "--data", str(out), "--out", codes, "--preset", "tiny")
    _train("pretrain", "--codes", codes, "--data", str(out), "--out", policy, "--preset", "tiny")
    robots = json.loads((tmp_path / "pre" / "config.json").read_text())["robots"]["toy_arm"]
    assert robots["state_names"] == list(POSE) and robots["action_dim"] == 4 and robots["free_values"] == 7


def test_grippers_are_named_in_either_vector(tmp_path) -> None:
    src = pose_dataset(tmp_path, (*POSE, "width"), ("dx", "dy", "dz", "jaw"))
    line = _line(_import(src, tmp_path / "a"), 2)
    assert line == (
        "error: no state or action value of 'toy_arm' is named like a gripper (state: x, y, z, qw, qx, qy, qz, "
        "width; action: dx, dy, dz, jaw): name its gripper values with --gripper NAME (repeat per arm), or pass "
        "--no-gripper for a robot without one"
    )
    line = _line(_import(src, tmp_path / "a", "--gripper", "claw"), 2)
    assert line.startswith("error: unknown gripper value (--gripper) 'claw'.") and "width" in line and "jaw" in line
    r = _import(src, tmp_path / "b", "--gripper", "width", "--gripper", "jaw")
    assert r.code == 0, r.err
    toml = _robot_toml(tmp_path / "b")
    assert toml["state"]["grippers"] == ["width"] and toml["state"]["units"] == ["unknown"] * 7 + ["1"]
    assert toml["action"]["grippers"] == ["jaw"]
    assert _import(src, tmp_path / "c", "--no-gripper").code == 0
    toml = _robot_toml(tmp_path / "c")
    assert toml["state"]["grippers"] == toml["action"]["grippers"] == []


def test_a_state_the_robot_folder_cannot_describe_names_the_state(tmp_path) -> None:
    src = pose_dataset(tmp_path, ("gripper", "x", "y"))  # a gripper before the values: no arm holds x, y
    line = _line(_import(src, tmp_path / "out"), 1)
    assert line.startswith("error: no robot folder can describe 'toy_arm': the state's values ['x', 'y'] follow")
    assert "nothing was imported" in line and "robot.toml" not in line
    assert not (tmp_path / "out").exists()


def test_an_unnamed_state_of_another_size_gets_names_of_its_own(tmp_path) -> None:
    src = pose_dataset(tmp_path, None, size=3)
    assert _import(src, tmp_path / "out").code == 0
    assert _robot_toml(tmp_path / "out")["state"]["names"] == ["s0", "s1", "s2"]
    assert read_episode(next((tmp_path / "out").glob("*.mcap"))).meta.state_names == ("s0", "s1", "s2")


def test_a_state_identical_to_the_action_keeps_one_list(tmp_path) -> None:
    r = _import(FIXTURE, tmp_path / "out")
    assert r.code == 0, r.err
    assert "apart from the action" not in r.out
    toml = _robot_toml(tmp_path / "out")
    assert "state" not in toml and toml["action"]["names"] == ["x", "y", "z", "gripper"]
