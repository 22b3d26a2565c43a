"""LeRobot datasets in and out: the lerobot-written fixtures import, xr1 -> LeRobot -> xr1 round-trips, bad input
is one line naming the file, and a failed import or export leaves only complete output."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tests.cli.helpers import run_cli
from tests.data.synth import robot_meta, write_episode
from xr1cli.data.dataset import validate_episode
from xr1cli.data.episode import read_episode
from xr1cli.data.lerobot.exporter import export_lerobot
from xr1cli.data.lerobot.importer import import_lerobot
from xr1cli.data.lerobot.mp4 import Mp4Writer, _frames
from xr1cli.errors import DataError

HERE = Path(__file__).parent
FIXTURE = HERE / "lerobot" / "v30_two_cams"  # written by lerobot 0.4.4: tests/data/lerobot/README.md
H264_IMAGE = HERE / "lerobot" / "v30_h264_image"
GOLDEN = HERE / "golden" / "v1_episode.mcap"


def fixture_image(episode: int, i: int, camera: int) -> np.ndarray:
    """What make_fixture.py gave lerobot for this frame (a copy: that script imports lerobot)."""
    img = np.full((24, 32, 3), 30 + 60 * camera, np.uint8)
    img[:, 2 + 3 * i : 6 + 3 * i] = (220, 40 + 100 * episode, 30)
    return img


def _parquet_rows(root: Path) -> list[dict]:
    return pq.read_table(root / "data" / "chunk-000" / "file-000.parquet").to_pylist()


def test_the_lerobot_written_fixture_imports(tmp_path):
    r = run_cli("data", "import", str(FIXTURE), "--format", "lerobot", "--out", str(tmp_path))
    assert r.code == 0, r.err
    assert "imported 2 episodes, 12 frames" in r.out and "'toy_arm' is not a robot xr1 knows" in r.out
    eps = [read_episode(p) for p in sorted(tmp_path.glob("*.mcap"))]
    rows = _parquet_rows(FIXTURE)
    for k, ep in enumerate(eps):
        mine = [row for row in rows if row["episode_index"] == k]
        np.testing.assert_array_equal(ep.states, np.array([row["observation.state"] for row in mine], np.float32))
        np.testing.assert_array_equal(ep.actions, np.array([row["action"] for row in mine], np.float32))
        assert ep.meta.state_names == ep.meta.action_names == ("x", "y", "z", "gripper")
        assert ep.meta.fps == 10.0 and ep.meta.source == "imported" and ep.meta.embodiment == "toy_arm"
        assert (
            ep.meta.extra["origin"].endswith(f"v30_two_cams episode {k}") and "lerobot v3.0" in ep.meta.extra["origin"]
        )
        assert ep.meta.cameras == ("front", "wrist") and ep.meta.camera_roles == ("external", "wrist")
        for c, cam in enumerate(ep.meta.cameras):
            want = np.stack([fixture_image(k, i, c) for i in range(ep.n_frames)]).astype(int)
            assert np.abs(ep.frames(cam).astype(int) - want).mean() < 8  # AV1 crf 30 then JPEG 90
        validate_episode(ep.path, embodiment_check=False)
    assert [e.meta.instruction for e in eps] == ["pick up the red cube", "push the block left"]
    assert [e.meta.success for e in eps] == [True, False] and [e.n_frames for e in eps] == [5, 7]


def test_h264_video_and_image_column_import(tmp_path):
    rep = import_lerobot(H264_IMAGE, tmp_path, embodiment="toy_arm", task="cups")
    (ep,) = [read_episode(p) for p in rep.episodes]
    assert ep.meta.task == "cups" and ep.meta.instruction == "stack the cups" and ep.meta.fps == 15.0
    assert ep.meta.success is False and "records no success" in ep.meta.note
    want_front = np.stack([fixture_image(0, i, 0) for i in range(4)]).astype(int)
    want_wrist = np.stack([fixture_image(1, i, 1) for i in range(4)]).astype(int)
    assert np.abs(ep.frames("front").astype(int) - want_front).mean() < 8  # H.264
    assert np.abs(ep.frames("wrist").astype(int) - want_wrist).mean() < 6  # PNG, then JPEG 90 (sharp 24x32 bars)


def make_v21(src: Path, dst: Path) -> Path:
    """The v3.0 fixture rewritten in the v2.1 layout: a parquet and an mp4 per episode, JSON-lines metadata."""
    info = json.loads((src / "meta" / "info.json").read_text())
    info |= {
        "codebase_version": "v2.1",
        "data_path": "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet",
        "video_path": "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4",
    }
    (dst / "meta").mkdir(parents=True)
    (dst / "meta" / "info.json").write_text(json.dumps(info))
    table = pq.read_table(src / "data" / "chunk-000" / "file-000.parquet")
    episodes = pq.read_table(src / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    lines = []
    for ep in episodes:
        k = ep["episode_index"]
        rows = table.filter(pa.compute.equal(table.column("episode_index"), k))
        (dst / "data" / "chunk-000").mkdir(parents=True, exist_ok=True)
        pq.write_table(rows, dst / "data" / "chunk-000" / f"episode_{k:06d}.parquet")
        for key in ("observation.images.front", "observation.images.wrist"):
            frames = [f for t, f in _frames(src / "videos" / key / "chunk-000" / "file-000.mp4")]
            start = round(ep[f"videos/{key}/from_timestamp"] * 10)
            w = Mp4Writer(dst / "videos" / "chunk-000" / key / f"episode_{k:06d}.mp4", 10, 24, 32, "h264")
            for f in frames[start : start + ep["length"]]:
                w.add(f)
            w.close()
        lines.append(json.dumps({"episode_index": k, "tasks": ep["tasks"], "length": ep["length"]}))
    (dst / "meta" / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    tasks = ["pick up the red cube", "push the block left"]
    (dst / "meta" / "tasks.jsonl").write_text(
        "".join(json.dumps({"task_index": i, "task": t}) + "\n" for i, t in enumerate(tasks))
    )
    return dst


def test_v21_layout_imports_like_v30(tmp_path):
    v21 = make_v21(FIXTURE, tmp_path / "v21")
    a = [read_episode(p) for p in import_lerobot(FIXTURE, tmp_path / "a").episodes]
    b = [read_episode(p) for p in import_lerobot(v21, tmp_path / "b").episodes]
    assert [e.meta.instruction for e in b] == [e.meta.instruction for e in a]
    assert "lerobot v2.1" in b[0].meta.extra["origin"]
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.states, y.states)
        np.testing.assert_array_equal(x.actions, y.actions)
        assert x.meta.success == y.meta.success
        assert np.abs(x.frames("front").astype(int) - y.frames("front")).mean() < 8


def _round_trip(src: Path, tmp_path: Path, codec: str, *import_args: str) -> list[tuple]:
    r = run_cli("data", "export", str(src), "--format", "lerobot", "--out", str(tmp_path / "lr"), "--codec", codec)
    assert r.code == 0, r.err
    back = str(tmp_path / "back")
    r = run_cli("data", "import", str(tmp_path / "lr"), "--format", "lerobot", "--out", back, *import_args)
    assert r.code == 0, r.err
    assert "not imported" not in r.out  # every column an export writes is read back
    before = sorted((read_episode(p) for p in src.glob("*.mcap")), key=lambda e: e.path.name)
    after = [read_episode(p) for p in sorted((tmp_path / "back").glob("*.mcap"))]
    assert len(before) == len(after)
    return list(zip(before, after, strict=True))


@pytest.mark.parametrize("codec", ["av1", "h264"])
def test_golden_episode_round_trips(tmp_path, codec):
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(GOLDEN, src)
    ((a, b),) = _round_trip(src, tmp_path, codec, "--gripper", "g")  # golden_arm's values: a, b, c, g
    # float32 on the LeRobot side: equal after rounding to float32, within float32 precision of the original
    np.testing.assert_array_equal(b.states, a.states.astype(np.float32))
    np.testing.assert_array_equal(b.actions, a.actions.astype(np.float32))
    np.testing.assert_allclose(b.states, a.states, rtol=2**-23)
    np.testing.assert_allclose(b.ee_poses["arm"], a.ee_poses["arm"], rtol=2**-23, atol=1e-7)
    assert (b.meta.task, b.meta.seed, b.meta.note, b.meta.success) == ("golden", 7, "golden", True)
    assert (b.meta.instruction, b.meta.fps, b.meta.cameras) == (a.meta.instruction, a.meta.fps, a.meta.cameras)
    assert b.meta.source == "imported" and b.meta.embodiment == "golden_arm"
    assert np.abs(b.frames("front").astype(int) - a.frames("front")).mean() < 10  # tiny 8x12 frames, two codecs


def test_scripted_recording_round_trips(tmp_path):
    src = tmp_path / "rec"
    r = run_cli(
        "record", "--robot", "ur5e", "--task", "press_button", "--teleop", "scripted", "--episodes", "2",
        "--seed", "1", "--out", str(src), "--camera-size", "32",
    )  # fmt: skip
    assert r.code == 0, r.err
    for a, b in _round_trip(src, tmp_path, "av1"):
        np.testing.assert_array_equal(b.states, a.states.astype(np.float32))
        np.testing.assert_array_equal(b.actions, a.actions.astype(np.float32))
        assert b.phases == a.phases and len(set(a.phases)) > 2  # the expert's segments survive
        assert (b.meta.task, b.meta.seed, b.meta.success) == (a.meta.task, a.meta.seed, a.meta.success)
        for cam in a.meta.cameras:
            assert np.abs(b.frames(cam).astype(int) - a.frames(cam)).mean() < 6
    r = run_cli("data", "validate", str(tmp_path / "back"))  # ur5e is a real robot: names and cameras match it
    assert r.code == 0, r.err


# -- bad input: one line naming the file and the problem, exit 1 ---------------------------------------------


def _copy_fixture(tmp_path: Path) -> Path:
    dst = tmp_path / "ds"
    shutil.copytree(FIXTURE, dst)
    return dst


def _rewrite_data(root: Path, edit) -> None:
    path = root / "data" / "chunk-000" / "file-000.parquet"
    table = pq.read_table(path)
    pq.write_table(edit(table), path)


def _nan_in_episode_1(table: pa.Table) -> pa.Table:
    states = table.column("observation.state").to_pylist()
    states[7][2] = float("nan")  # episode 1 (rows 5..11), frame 2
    column = pa.array(states, pa.list_(pa.float32(), 4))
    return table.set_column(table.schema.get_field_index("observation.state"), "observation.state", column)


BAD = {
    "not_a_dataset": (lambda root: shutil.rmtree(root / "meta"), "ds: not a LeRobot dataset (no meta/info.json)"),
    "version": (
        lambda root: (root / "meta" / "info.json").write_text(
            (root / "meta" / "info.json").read_text().replace('"v3.0"', '"v1.6"')
        ),
        "meta/info.json: codebase_version 'v1.6' is not supported. Valid: v3.0, v2.1, v2.0",
    ),
    "missing_video": (
        lambda root: (root / "videos" / "observation.images.wrist" / "chunk-000" / "file-000.mp4").unlink(),
        "observation.images.wrist/chunk-000/file-000.mp4: missing video file",
    ),
    "nan": (
        lambda root: _rewrite_data(root, _nan_in_episode_1),
        "episode 1: 'observation.state' is NaN or inf at frame 2",
    ),
    "lengths": (
        lambda root: _rewrite_data(root, lambda t: t.slice(0, 11)),
        "file-000.parquet: episode 1 has 6 rows, the episode table says 7",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_lerobot_input_is_one_line(tmp_path, case):
    root = _copy_fixture(tmp_path)
    breaker, reason = BAD[case]
    breaker(root)
    out = tmp_path / "out"
    r = run_cli("data", "import", str(root), "--format", "lerobot", "--out", str(out))
    assert r.code == 1 and "Traceback" not in r.err, r.err
    line = r.err.strip()
    assert "\n" not in line and line.startswith("error: ") and reason in line, line
    # an import completes or leaves --out as it was: not even episode 0 where the problem is in episode 1
    assert not out.exists() and not list(tmp_path.glob(".out.*")), list(tmp_path.iterdir())


def test_export_refuses_mixed_layouts_and_leaves_nothing(tmp_path):
    src = tmp_path / "src"
    write_episode(src, robot_meta(), n=4, name="a", size=(16, 16))
    write_episode(src, robot_meta(dim=6), n=4, name="b", size=(16, 16))
    with pytest.raises(DataError, match=r"b.mcap: embodiment|b.mcap: state_names"):
        export_lerobot(src, tmp_path / "lr")
    assert not (tmp_path / "lr").exists() and not list(tmp_path.glob(".lr.partial-*"))
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    r = run_cli("data", "export", str(src), "--format", "lerobot", "--out", str(tmp_path / "full"))
    assert r.code == 1 and "exists already and is not empty" in r.err
    r = run_cli("data", "export", str(src), "--format", "parquet", "--out", str(tmp_path / "y"))
    assert r.code == 2 and "unknown dataset format 'parquet'" in r.err


def test_odd_image_size_fails_the_export_cleanly(tmp_path):
    src = tmp_path / "src"
    write_episode(src, robot_meta(), n=3, name="odd", size=(15, 16))
    with pytest.raises(DataError, match="15x16 images: yuv420p video needs an even height and width"):
        export_lerobot(src, tmp_path / "lr")
    assert not (tmp_path / "lr").exists() and not list(tmp_path.glob(".lr.partial-*"))


def test_export_drops_human_video_and_says_so(tmp_path):
    from tests.data.synth import human_meta

    src = tmp_path / "src"
    write_episode(src, robot_meta(), n=4, name="r", size=(16, 16))
    write_episode(src, human_meta(), n=4, name="h", size=(16, 16))
    r = run_cli("data", "export", str(src), "--format", "lerobot", "--out", str(tmp_path / "lr"))
    assert r.code == 0, r.err
    assert "exported 1 episodes, 4 frames" in " ".join(r.out.split()) and "1 human-video episode(s)" in r.out
    info = json.loads((tmp_path / "lr" / "meta" / "info.json").read_text())
    assert (info["total_episodes"], info["total_frames"], info["robot_type"]) == (1, 4, "ur5e")


def test_export_rolls_over_to_new_files_and_imports_back(tmp_path, monkeypatch):
    """Past the size limits each episode starts new data and video files (an episode never spans two)."""
    from xr1cli.data.lerobot import exporter

    monkeypatch.setattr(exporter, "DATA_FILE_MB", 0)
    monkeypatch.setattr(exporter, "VIDEO_FILE_MB", 0)
    src = tmp_path / "src"
    for k in range(3):
        write_episode(src, robot_meta(seed=k), n=5 + k, seed=k, name=f"e{k}", size=(16, 16))
    export_lerobot(src, tmp_path / "lr")
    files = sorted(p.relative_to(tmp_path / "lr").as_posix() for p in (tmp_path / "lr").rglob("file-*.*"))
    assert [f for f in files if f.startswith("data/")] == [f"data/chunk-000/file-00{k}.parquet" for k in range(3)]
    assert len([f for f in files if f.startswith("videos/observation.images.front/")]) == 3
    rows = pq.read_table(tmp_path / "lr" / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert [r["data/file_index"] for r in rows] == [0, 1, 2]
    assert [r["videos/observation.images.wrist/from_timestamp"] for r in rows] == [0.0, 0.0, 0.0]
    back = [read_episode(p) for p in import_lerobot(tmp_path / "lr", tmp_path / "back").episodes]
    for k, ep in enumerate(back):
        np.testing.assert_array_equal(ep.states, read_episode(src / f"e{k}.mcap").states.astype(np.float32))
