"""Crash safety for real: SIGKILL a recording process, then every finished episode is valid and the partial
one recovers with at most one second (one chunk) of frames lost; a truncated file recovers too."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.data.synth import robot_meta, write_episode
from xr1cli.data.episode import read_episode
from xr1cli.data.recover import recover_episode
from xr1cli.errors import DataError

ROOT = Path(__file__).resolve().parents[2]
FRAMES = 70  # 3.5 s at 20 fps: three full chunks and a half


def test_sigkill_during_multi_episode_recording(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.data.record_loop", str(tmp_path), str(FRAMES)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    done, last_step = [], None
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            if line.startswith("done"):
                done.append(Path(line.split(" ", 1)[1].strip()))
            elif line.startswith("step"):
                _, ep, i = line.split()
                last_step = (int(ep), int(i))
                if len(done) == 2 and last_step[1] == 50:  # mid-episode, in its third second
                    proc.send_signal(signal.SIGKILL)
                    break
    finally:
        proc.kill()
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    finished = sorted(tmp_path.glob("*.mcap"))
    assert finished == sorted(done) and len(finished) == 2
    for path in finished:
        ep = read_episode(path)
        assert ep.meta.success is True and ep.meta.n_frames == FRAMES
    parts = list(tmp_path.glob("*.mcap.part"))
    assert [p.name for p in parts] == ["ep002.mcap.part"]
    with pytest.raises(DataError):
        read_episode(parts[0])
    part_bytes = parts[0].read_bytes()
    rec = recover_episode(parts[0])
    ep = read_episode(rec.path)
    assert rec.original.read_bytes() == part_bytes and not parts[0].exists()  # moved aside, unchanged
    assert rec.path == tmp_path / "ep002.mcap"
    assert ep.meta.success is False and "recovered" in ep.meta.note
    written = last_step[1] + 1
    assert written - 20 <= ep.meta.n_frames <= written  # at most one chunk (1 s at 20 fps) lost
    assert ep.meta.n_frames % 20 == 0  # chunks end on whole seconds


def test_recover_truncated_file(tmp_path):
    path = write_episode(tmp_path, robot_meta(), n=65, seed=4, name="full")
    full = read_episode(path)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.7)])
    with pytest.raises(DataError, match="truncated"):
        read_episode(cut)
    rec = recover_episode(cut)
    assert rec.path == tmp_path / "cut.recovered.mcap" and "readable up to byte" in rec.reason
    ep = read_episode(rec.path)
    assert 20 <= ep.meta.n_frames < 65 and ep.meta.success is False
    n = ep.meta.n_frames
    np.testing.assert_array_equal(ep.states, full.states[:n])
    np.testing.assert_array_equal(ep.actions, full.actions[:n])
    assert ep.jpeg["front"] == full.jpeg["front"][:n]  # JPEG bytes copied, not re-encoded
    assert rec.original == tmp_path / "cut.mcap.salvaged" and not cut.exists()
    with pytest.raises(DataError, match="recovered already"):
        recover_episode(cut)


def test_recover_garbage(tmp_path):
    bad = tmp_path / "x.mcap.part"
    bad.write_bytes(b"hello, not an mcap" * 10)
    with pytest.raises(DataError, match="x.mcap.part"):
        recover_episode(bad)


def test_empty_episode_is_refused(tmp_path):
    from xr1cli.data.episode import EpisodeWriter

    with EpisodeWriter(tmp_path, robot_meta(), name="empty") as w:
        with pytest.raises(DataError, match="no frames"):
            w.finish(success=True)
        w.discard()
    assert list(tmp_path.iterdir()) == []
    with EpisodeWriter(tmp_path, robot_meta(), name="e2"):
        pass  # left without finish: an empty .part
    with pytest.raises(DataError, match="no complete frame"):
        recover_episode(tmp_path / "e2.mcap.part")
    with pytest.raises(DataError, match="unfinished episode with this name exists"):
        EpisodeWriter(tmp_path, robot_meta(), name="e2").open()  # the partial is not overwritten
    write_episode(tmp_path, robot_meta(), n=2, name="e3")
    with pytest.raises(DataError, match="exists already"):
        EpisodeWriter(tmp_path, robot_meta(), name="e3").open()
