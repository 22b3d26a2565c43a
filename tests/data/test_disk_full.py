"""A full disk, a read-only folder, a file in the way: one line naming the operation, the path and what was kept.

Recording keeps every complete episode and the partial one (recoverable); data tools and deploy results name the
file they could not write. Injected OSErrors run everywhere; the small-tmpfs test where this process may mount.
"""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path

import numpy as np
import pytest

from tests.cli.helpers import run_cli
from tests.data.disk import enospc, error_lines, fail_after, small_tmpfs
from tests.train.episodes import NAMES, write_square_episode
from xr1cli.data import writer as writer_module
from xr1cli.data.episode import EpisodeMeta, EpisodeWriter, read_episode
from xr1cli.deploy.results import DeployResults, EpisodeResult
from xr1cli.errors import StorageError

RECORD = ("record", "--robot", "ur5e", "--task", "press_button", "--teleop", "scripted", "--camera-size", "16")


def _one_error(r) -> str:  # noqa: ANN001 - tests.cli.helpers.Result
    assert r.code == 1, (r.out, r.err)
    assert "Traceback" not in r.err
    lines = error_lines(r.err)
    assert len(lines) == 1, r.err
    return lines[0]


def test_disk_full_while_recording_keeps_the_episodes_and_names_the_partial_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "eps"
    real = os.fsync
    after_two = fail_after(real, 3)  # once two episodes are complete: dir sync, header, one chunk; then full

    def fsync(fd: int) -> None:
        return after_two(fd) if len(list(out.glob("*.mcap"))) >= 2 else real(fd)

    monkeypatch.setattr(writer_module.os, "fsync", fsync)
    line = _one_error(run_cli(*RECORD, "--episodes", "4", "--out", str(out)))
    monkeypatch.undo()
    parts = list(out.glob("*.mcap.part"))
    assert len(list(out.glob("*.mcap"))) == 2 and len(parts) == 1
    part = parts[0]
    assert f"writing episode {part}: no space left on the device (disk full)" in line
    assert f"2 complete episodes kept in {out}; the partial one is {part}" in line
    assert f"recover it with `xr1 data recover {part}`" in line
    for f in out.glob("*.mcap"):
        assert read_episode(f).n_frames > 0
    r = run_cli("data", "recover", str(part))  # and it is recoverable, as the line says
    assert r.code == 0, r.err
    assert read_episode(part.with_name(part.name.removesuffix(".part"))).n_frames > 0


def test_recording_into_a_read_only_folder_or_under_a_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    line = _one_error(run_cli(*RECORD, "--out", str(blocker / "eps")))
    assert f"creating the episode folder {blocker / 'eps'}" in line and "is in the way" in line
    assert "0 complete episodes kept" in line

    def read_only(path, mode="r", *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))

    monkeypatch.setattr(writer_module, "open", read_only, raising=False)  # the writer's open(): root ignores chmod
    out = tmp_path / "ro"
    line = _one_error(run_cli(*RECORD, "--out", str(out)))
    assert "creating episode" in line and "read-only file system" in line and "0 complete episodes kept" in line
    assert not list(out.glob("*.part"))


def test_the_writer_keeps_what_reached_the_disk_and_removes_an_empty_part(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    meta = EpisodeMeta("ur5e", "t", "i", 0, 10.0, "scripted", ("front", "wrist"), NAMES, NAMES)
    img = np.zeros((8, 8, 3), np.uint8)
    monkeypatch.setattr(writer_module.os, "fsync", fail_after(os.fsync, 2))  # header, one chunk of 10 frames
    w = EpisodeWriter(tmp_path, meta, name="e")
    with pytest.raises(StorageError, match=r"writing episode .*e\.mcap\.part: no space left"), w:
        for _ in range(25):
            w.add_step({"front": img, "wrist": img}, np.zeros(7), np.zeros(7))
    assert w.durable_frames == 10 and w.partial_path.is_file()
    monkeypatch.setattr(writer_module.os, "fsync", fail_after(os.fsync, 0))
    w = EpisodeWriter(tmp_path, meta, name="f")
    with pytest.raises(StorageError, match="no space left"):
        w.open()
    assert not w.partial_path.exists()  # nothing in it to recover


def test_recover_into_a_file_in_the_way(tmp_path: Path) -> None:
    episode = write_square_episode(tmp_path, seed=1, n=5, size=16)
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    line = _one_error(run_cli("data", "recover", str(episode), "--out", str(blocker / "x.mcap")))
    assert f"creating the episode folder {blocker}" in line and "is in the way" in line


def test_deploy_results_that_cannot_be_written_keep_the_previous_ones(tmp_path: Path) -> None:
    results = DeployResults("ur5e", "t", "sim", "expert", "sync", [], "seeded paraphrase")
    results.episodes.append(EpisodeResult(0, True, 10, None, {}))
    results.write(tmp_path)
    (tmp_path / "results.json.tmp").mkdir()  # a folder in the way of the temporary file
    results.episodes.append(EpisodeResult(1, False, 12, None, {}))
    with pytest.raises(StorageError) as e:
        results.write(tmp_path)
    assert str(e.value) == (
        f"writing the results of episode 2 to {tmp_path / 'results.json'}: a folder is in the way where a file is "
        f"needed ({tmp_path / 'results.json.tmp'}); the previous results.json (the first 1 episodes) is kept"
    )
    assert len(json.loads((tmp_path / "results.json").read_text())["episodes"]) == 1


def test_an_unnamed_write_site_still_prints_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """main() maps a disk OSError that no write site named (here: `data video`'s folder) to one line."""
    from xr1cli.data import video

    episode = write_square_episode(tmp_path, seed=2, n=5, size=16)
    monkeypatch.setattr(video.Path, "mkdir", lambda self, *a, **k: (_ for _ in ()).throw(enospc(self)))
    line = _one_error(
        run_cli("data", "video", str(episode), "--camera", "front", "--out", str(tmp_path / "v" / "x.mp4"))
    )
    assert line == f"error: cannot write {tmp_path / 'v'}: no space left on the device (disk full)"


def test_a_real_3mb_disk_fills_while_recording(tmp_path: Path) -> None:
    with small_tmpfs(tmp_path / "disk", "3m") as disk:
        line = _one_error(run_cli(*RECORD[:-1], "96", "--episodes", "30", "--out", str(disk)))
        kept = list(disk.glob("*.mcap"))
        assert "no space left on the device" in line and f"{len(kept)} complete episode" in line
        for f in kept:
            assert read_episode(f).n_frames > 0
        assert not list(disk.glob(".*.tmp"))
