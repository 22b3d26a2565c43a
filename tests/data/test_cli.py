"""`xr1 data ...` through run_cli, on real episode files."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tests.cli.helpers import fixed_terminal, run_cli
from tests.data.synth import human_meta, robot_meta, write_episode
from xr1cli.data import dataset as dataset_mod
from xr1cli.data.dataset import RobotLayout
from xr1cli.data.episode import EpisodeWriter, read_episode

UR5E = RobotLayout(tuple(f"q{i}" for i in range(7)), ("front", "wrist"))


@pytest.fixture(autouse=True)
def robots(monkeypatch):
    monkeypatch.setattr(dataset_mod, "known_robots", lambda: {"ur5e": UR5E})


@pytest.fixture
def folder(tmp_path):
    write_episode(tmp_path, robot_meta(), n=20, seed=1, name="a")
    write_episode(tmp_path / "x", robot_meta(task="stack"), n=10, seed=2, name="b", success=False)
    write_episode(tmp_path / "x", human_meta(), n=15, seed=3, name="h")
    return tmp_path


def test_info_json_and_table(folder):
    r = run_cli("data", "info", str(folder), "--json")
    assert r.code == 0, r.err
    s = json.loads(r.out)
    assert (s["episodes"], s["frames"], s["successes"]) == (3, 45, 2)
    assert s["duration_s"] == pytest.approx(2.25)
    assert s["embodiments"] == {"ur5e": 2, "human": 1} and s["sources"] == {"scripted": 2, "human-video": 1}
    assert s["tasks"] == {"pick_place": 1, "stack": 1, "video": 1}
    with fixed_terminal(300):  # a long temporary path must not wrap the line checked here
        r = run_cli("data", "info", str(folder))
    assert r.code == 0 and "3 episodes, 45 frames" in r.out and "pick_place" in r.out and "human-video" in r.out


def test_validate_exit_codes(folder):
    r = run_cli("data", "validate", str(folder))
    assert r.code == 0 and "3 valid, 0 invalid" in r.out
    (folder / "x" / "junk.mcap").write_bytes(b"\x00" * 100)
    write_episode(folder, robot_meta(embodiment="spot"), n=3, name="spot")
    r = run_cli("data", "validate", str(folder))
    assert r.code == 1
    assert "junk.mcap: not an MCAP file" in r.err and "spot.mcap: unknown embodiment 'spot'" in r.err
    assert "Traceback" not in r.err and r.err.strip().splitlines()[-1].startswith("error: 2 of 5")
    assert run_cli("data", "validate", str(folder / "nothing")).code == 1
    (folder / "empty").mkdir()
    r = run_cli("data", "validate", str(folder / "empty"))
    assert r.code == 1 and "no episode files" in r.err


def test_recover_cli(tmp_path):
    meta = robot_meta()
    rng = np.random.default_rng(0)
    with pytest.raises(KeyboardInterrupt), EpisodeWriter(tmp_path, meta, name="p") as w:
        for i in range(45):
            w.add_step(
                {c: rng.integers(0, 255, (16, 16, 3), dtype=np.uint8) for c in meta.cameras},
                np.zeros(7) + i,
                np.ones(7),
            )
        raise KeyboardInterrupt
    r = run_cli("data", "recover", str(tmp_path / "p.mcap.part"), "--out", str(tmp_path / "r.mcap"))
    assert r.code == 0, r.err
    assert "recovered 45 frames" in r.out  # leaving the with-block flushed the open chunk: nothing lost
    ep = read_episode(tmp_path / "r.mcap")
    np.testing.assert_array_equal(ep.states[:, 0], np.arange(45))
    r = run_cli("data", "recover", str(tmp_path / "p.mcap.part"), "--out", str(tmp_path / "r.mcap"))
    assert r.code == 1 and "recovered already" in r.err  # the original was moved aside
    assert (tmp_path / "p.mcap.part.salvaged").is_file() and not (tmp_path / "p.mcap.part").exists()


def test_video_export_and_import_round_trip(folder, tmp_path):
    out = tmp_path / "v" / "front.mp4"
    r = run_cli("data", "video", str(folder / "a.mcap"), "--camera", "front", "--out", str(out))
    assert r.code == 0, r.err
    cap = cv2.VideoCapture(str(out))
    assert cap.get(cv2.CAP_PROP_FRAME_COUNT) == 20 and cap.get(cv2.CAP_PROP_FPS) == 20
    cap.release()
    r = run_cli("data", "video", str(folder / "a.mcap"), "--camera", "top", "--out", str(out))
    assert r.code == 2 and "unknown camera" in r.err and "front, wrist" in r.err
    r = run_cli("data", "import-video", str(out), "--instruction", "wipe the table", "--out", str(tmp_path / "hv"),
                "--fps", "10", "--size", "24x32")  # fmt: skip
    assert r.code == 0, r.err
    ep = read_episode(tmp_path / "hv" / "front.mcap")
    assert ep.meta.source == "human-video" and ep.meta.instruction == "wipe the table" and not ep.has_actions
    assert ep.meta.n_frames == 10 and ep.meta.fps == 10 and ep.frames("ego").shape == (10, 24, 32, 3)
    orig = read_episode(folder / "a.mcap").frames("front")
    small = cv2.resize(orig[2], (32, 24), interpolation=cv2.INTER_AREA).astype(float)
    assert np.abs(ep.frames("ego")[1].astype(float) - small).mean() < 20  # frame 1 at 10 Hz = frame 2 at 20 Hz
    assert (
        run_cli("data", "import-video", str(folder / "a.mcap"), "--instruction", "x", "--out", str(tmp_path)).code == 1
    )
    r = run_cli("data", "import-video", str(out), "--instruction", "x", "--out", str(tmp_path), "--size", "big")
    assert r.code == 2 and "HEIGHTxWIDTH" in r.err


def test_unknown_embodiment_is_counted_and_named_once_with_the_robot_path(tmp_path):
    for k in range(3):
        write_episode(tmp_path, robot_meta(embodiment="spot"), n=4, seed=k, name=f"spot{k}", size=(16, 16))
    r = run_cli("data", "info", str(tmp_path))
    assert r.code == 0 and "3 episodes, 12 frames" in " ".join(r.out.split()), r.err
    (line,) = [x for x in r.err.splitlines() if x.startswith("unknown embodiment")]
    assert "'spot' (3 episodes)" in line and "$XR1_ROBOT_PATH" in line
    r = run_cli("data", "validate", str(tmp_path))
    assert r.code == 1 and r.err.count("$XR1_ROBOT_PATH") == 3  # one line per file, each naming the variable
    (tmp_path / "junk.mcap").write_bytes(b"junk")
    for p in tmp_path.glob("spot*.mcap"):
        p.unlink()
    r = run_cli("data", "info", str(tmp_path))
    assert r.code == 1 and "no valid episodes, 1 invalid file(s)" in r.err
