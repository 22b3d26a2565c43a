"""Bad files give one line naming the file and the problem, and never hide the valid episodes beside them."""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
import pytest
from mcap.writer import Writer

from tests.data.synth import human_meta, robot_meta, write_episode
from xr1cli.data import dataset as dataset_mod
from xr1cli.data import writer as writer_mod
from xr1cli.data.dataset import RobotLayout, index_dataset, validate_dataset, validate_episode
from xr1cli.data.episode import read_episode
from xr1cli.data.windows import WindowDataset
from xr1cli.errors import DataError

ROBOTS = {
    "ur5e": RobotLayout(tuple(f"q{i}" for i in range(7)), ("front", "wrist")),
    "aloha": RobotLayout(tuple(f"q{i}" for i in range(14)), ("front", "wrist")),
}


@pytest.fixture(autouse=True)
def robots(monkeypatch):
    monkeypatch.setattr(dataset_mod, "known_robots", lambda: dict(ROBOTS))


def _bad_files(folder, monkeypatch):
    """name -> the problem its one-line error must mention."""
    good = write_episode(folder, robot_meta(), n=45, seed=1, name="good")
    data = good.read_bytes()
    (folder / "truncated.mcap").write_bytes(data[: len(data) // 2])
    flipped = bytearray(data)
    mid = len(data) // 3
    flipped[mid : mid + 64] = bytes(64)
    (folder / "corrupt.mcap").write_bytes(bytes(flipped))
    (folder / "text.mcap").write_text("this is not an mcap file\n")
    with open(folder / "nometa.mcap", "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    write_episode(folder / "sub", robot_meta(embodiment="spot"), n=5, name="unknown_robot")
    write_episode(folder, robot_meta(embodiment="aloha"), n=5, name="wrong_dim")
    monkeypatch.setattr(writer_mod, "_require_finite", lambda what, values: None)
    nan_meta = robot_meta()
    with writer_mod.EpisodeWriter(folder, nan_meta, name="nan") as w:
        for _ in range(5):
            w.add_step({c: np.zeros((8, 8, 3), np.uint8) for c in nan_meta.cameras}, np.full(7, np.nan), np.zeros(7))
        w.finish(success=True)
    monkeypatch.undo()
    monkeypatch.setattr(dataset_mod, "known_robots", lambda: dict(ROBOTS))
    return {
        "truncated": "truncated",
        "corrupt": "corrupt",
        "text": "not an MCAP",
        "nometa": "missing 'xr1.episode'",
        "unknown_robot": "unknown embodiment 'spot'",
        "wrong_dim": "robot 'aloha' has 14",
        "nan": "NaN",
    }


def test_validate_reports_every_bad_file_in_one_line(tmp_path, monkeypatch):
    expected = _bad_files(tmp_path, monkeypatch)
    write_episode(tmp_path / "sub", human_meta(), n=10, name="human")
    report = {p.name.removesuffix(".mcap"): err for p, err in validate_dataset(tmp_path)}
    assert report["good"] is None and report["human"] is None
    for name, problem in expected.items():
        err = report[name]
        assert err is not None and "\n" not in err, name
        assert name in err and problem in err, (name, err)


def test_index_skips_bad_files_with_a_warning(tmp_path, monkeypatch, caplog):
    _bad_files(tmp_path, monkeypatch)
    with caplog.at_level(logging.WARNING):
        index = index_dataset(tmp_path)
    # The summary alone cannot see damaged chunk data or NaN values: those two are caught by a full read.
    assert sorted(e.path.name for e in index.episodes) == ["corrupt.mcap", "good.mcap", "nan.mcap"]
    assert "truncated.mcap" in caplog.text and "text.mcap" in caplog.text and "unknown embodiment" in caplog.text
    s = index.summary()
    assert s["embodiments"]["ur5e"] >= 1 and len(s["invalid"]) >= 5


def test_windows_skip_nan_episode(tmp_path, monkeypatch, caplog):
    _bad_files(tmp_path, monkeypatch)
    with caplog.at_level(logging.WARNING):
        ds = WindowDataset(tmp_path)
    # Reading the joint streams checks chunk CRCs, so the damaged chunk of corrupt.mcap is caught here too.
    assert [e.info.path.name for e in ds.episodes] == ["good.mcap"]
    assert any("corrupt.mcap" in e and "CRC" in e for e in ds.index.errors)
    assert any("nan.mcap" in e and "NaN" in e for e in ds.index.errors)


def test_single_file_errors_name_the_file(tmp_path):
    missing = tmp_path / "nope.mcap"
    with pytest.raises(DataError, match="nope.mcap: no such file"):
        read_episode(missing)
    with pytest.raises(DataError, match="no such dataset folder"):
        index_dataset(tmp_path / "nothing")
    path = write_episode(tmp_path, robot_meta(embodiment="spot"), n=3, name="x")
    with pytest.raises(DataError, match=r"x.mcap: unknown embodiment 'spot'. Valid: aloha, ur5e"):
        validate_episode(path)
    assert validate_episode(path, embodiment_check=False).n_frames == 3


def test_real_robot_folder_on_robot_path(tmp_path, monkeypatch):
    """The real description loader: a robot folder on $XR1_ROBOT_PATH, its dims and camera roles."""
    import shutil

    from xr1cli.robots.description import PROJECT_ROBOTS

    src = PROJECT_ROBOTS / "ur5e"
    if not (src / "robot.toml").is_file():
        pytest.skip("robots/ur5e is not there yet")
    shutil.copytree(src, tmp_path / "robots" / "myarm")
    monkeypatch.undo()  # the real known_robots(), not the autouse stand-in
    monkeypatch.setenv("XR1_ROBOT_PATH", str(tmp_path / "robots"))
    names = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3", "arm_gripper")
    meta = robot_meta(embodiment="myarm", cameras=("wrist", "front"), state_names=names, action_names=names)
    ok = write_episode(tmp_path / "eps", meta, n=3, name="ok")
    assert read_episode(ok).meta.camera_roles == ("wrist", "external")  # from the description, not the names
    write_episode(tmp_path / "eps", robot_meta(embodiment="myarm", dim=6), n=3, name="short")
    # the case: j0..j6 and cam0 on a ur5e layout (training would mask every camera)
    j = tuple(f"j{i}" for i in range(7))
    write_episode(tmp_path / "eps", replace(meta, state_names=j, action_names=j), n=3, name="jnames")
    write_episode(tmp_path / "eps", replace(meta, cameras=("cam0",), camera_roles=()), n=3, name="cam0")
    report = {p.name: err for p, err in validate_dataset(tmp_path / "eps")}
    assert report["ok.mcap"] is None
    assert "state has 6 values, robot 'myarm' has 7" in report["short.mcap"]
    assert "state_names ['j0', 'j1'" in report["jnames.mcap"] and "'shoulder_pan'" in report["jnames.mcap"]
    assert "camera(s) cam0 are not cameras of robot 'myarm': front, wrist" in report["cam0.mcap"]
    # indexing for training checks the dimension only (older data keeps training)
    assert {e.path.name for e in index_dataset(tmp_path / "eps").episodes} == {"ok.mcap", "jnames.mcap", "cam0.mcap"}
