"""LeRobot import for any robot: --gripper / --no-gripper, a robot folder whenever the import succeeds, an import
that completes or leaves --out as it was, info.json's counts checked."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch

from tests.cli.helpers import run_cli
from xr1cli.data.lerobot import importer
from xr1cli.robots import description as desc_mod

FIXTURE = Path(__file__).parent / "lerobot" / "v30_two_cams"  # toy_arm: x, y, z, gripper


def renamed_gripper_dataset(tmp_path: Path, gripper: str = "gripper", **info_changes: object) -> Path:
    """The fixture with its gripper value renamed and info.json fields changed."""
    root = tmp_path / "src"
    shutil.copytree(FIXTURE, root)
    path = root / "meta" / "info.json"
    info = json.loads(path.read_text())
    for key in ("observation.state", "action"):
        info["features"][key]["names"] = ["x", "y", "z", gripper]
    info.update(info_changes)
    path.write_text(json.dumps(info, indent=2))
    return root


def _import(src: Path, out: Path, *extra: str):  # noqa: ANN202
    return run_cli("data", "import", str(src), "--format", "lerobot", "--out", str(out), *extra)


def _line(r, code: int) -> str:  # noqa: ANN001
    assert r.code == code, (r.out, r.err)
    assert "Traceback" not in r.err and len(r.err.strip().splitlines()) == 1, r.err
    return r.err.strip()


def _untouched(out: Path) -> None:
    assert not out.exists(), list(out.iterdir())
    assert not [p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.")]  # no temporary folder


def _train_tiny(data: Path, out: Path) -> None:
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        r = run_cli("learn-codes", "--data", str(data), "--out", str(out), "--preset", "tiny", "--steps", "1",
                    "--no-progress")  # fmt: skip
    finally:
        torch.set_num_threads(n)
    assert r.code == 0, r.err


def test_a_gripper_called_jaw_needs_naming_and_then_imports_and_trains(tmp_path, robot_path, monkeypatch) -> None:
    monkeypatch.setenv("XR1_CACHE_DIR", str(tmp_path / "cache"))
    src, out = renamed_gripper_dataset(tmp_path, "jaw"), tmp_path / "out"
    line = _line(_import(src, out), 2)
    assert line == (
        "error: no action value of 'toy_arm' is named like a gripper (x, y, z, jaw): name its gripper values with "
        "--gripper NAME (repeat per arm), or pass --no-gripper for a robot without one"
    )
    _untouched(out)
    r = _import(src, out, "--gripper", "jaw")
    assert r.code == 0, r.err
    assert "wrote the data-only robot folder" in r.out and "gripper values jaw" in r.out
    robot_path(out / "robots")
    d = desc_mod.load_robot("toy_arm")
    assert d.data_only and [a.gripper.actuator for a in d.arms] == ["jaw"]
    assert run_cli("data", "validate", str(out)).code == 0
    _train_tiny(out, tmp_path / "codes")


def test_a_robot_without_a_gripper_imports_and_trains(tmp_path, robot_path, monkeypatch) -> None:
    monkeypatch.setenv("XR1_CACHE_DIR", str(tmp_path / "cache"))
    src, out = renamed_gripper_dataset(tmp_path, "w"), tmp_path / "out"  # a 4-d pusher: no gripper at all
    r = _import(src, out, "--no-gripper", "--action-space", "ee_deltas")
    assert r.code == 0, r.err
    assert "no gripper" in r.out
    robot_path(out / "robots")
    d = desc_mod.load_robot("toy_arm")
    assert d.arms == () and d.action_names == ("x", "y", "z", "w") and d.action_space == "ee_deltas"
    assert run_cli("data", "validate", str(out)).code == 0
    _train_tiny(out, tmp_path / "codes")


def test_gripper_options_are_checked(tmp_path) -> None:
    src, out = renamed_gripper_dataset(tmp_path), tmp_path / "out"
    line = _line(_import(src, out, "--gripper", "jaw"), 2)
    assert line.startswith("error: unknown gripper value (--gripper) 'jaw'.") and "Valid: gripper, x, y, z" in line
    assert _line(_import(src, out, "--gripper", "x", "--no-gripper"), 2).startswith("error: --gripper and")
    # a gripper that is not the last value of its arm leaves values no arm holds: no robot folder, no import
    line = _line(_import(src, out, "--gripper", "x"), 1)
    assert line.startswith("error: no robot folder can describe 'toy_arm':") and "nothing was imported" in line
    _untouched(out)


def test_a_non_empty_out_is_refused_and_left_as_it_was(tmp_path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("keep")
    line = _line(_import(FIXTURE, out), 2)
    assert line == f"error: --out {out} is not empty: an import writes a new folder (choose another --out)"
    assert [p.name for p in out.iterdir()] == ["mine.txt"]
    empty = tmp_path / "empty"
    empty.mkdir()
    assert _import(FIXTURE, empty).code == 0  # an empty folder is fine
    assert len(list(empty.glob("*.mcap"))) == 2 and (empty / "robots" / "toy_arm" / "robot.toml").is_file()


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        ({"total_frames": 13}, "total_frames is 13, the episode table has 12"),
        ({"total_episodes": 3}, "total_episodes is 3, the episode table has 2"),
        ({"total_tasks": 1}, "total_tasks is 1, the task list has 2"),
        ({"total_frames": "12"}, "total_frames '12' is not a count"),
    ],
)
def test_info_json_counts_are_checked(tmp_path, change, reason) -> None:
    src, out = renamed_gripper_dataset(tmp_path, **change), tmp_path / "out"
    assert _line(_import(src, out), 1) == f"error: {src / 'meta' / 'info.json'}: {reason}"
    _untouched(out)


def test_a_failure_or_ctrl_c_in_a_later_episode_leaves_nothing(tmp_path, monkeypatch) -> None:
    real, calls = importer._write, [0]

    def write(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        calls[0] += 1
        if calls[0] == 2:  # episode 0 is complete in the temporary folder
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(importer, "_write", write)
    out = tmp_path / "out"
    r = _import(FIXTURE, out)
    assert r.code == 130 and r.err.strip() == "interrupted"
    _untouched(out)
    monkeypatch.undo()
    assert _import(FIXTURE, out).code == 0  # the same command again: a fresh, complete import
    assert len(list(out.glob("*.mcap"))) == 2
