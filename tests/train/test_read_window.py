"""A run's window config read back from config.json: new checkpoints (gaps in seconds) and old ones (in frames)."""

from __future__ import annotations

from dataclasses import asdict
from types import SimpleNamespace

import numpy as np
import pytest

from tests.data.synth import robot_meta, write_episode
from xr1cli.data.windows import WindowConfig
from xr1cli.errors import CheckpointError
from xr1cli.train.codes import window_dataset
from xr1cli.train.windows import read_window


def _old(frame_gap: int, human_frame_gap: int, robots: dict) -> dict:
    """A config.json as xr1 wrote it before the gaps were in seconds."""
    window = {"chunk": 50, "frame_gap": frame_gap, "human_frame_gap": human_frame_gap, "image_size": [32, 32]}
    window |= {"max_dim": 32, "max_cameras": 3, "cache_bytes": 1 << 30, "decode_threads": 2}
    return {"data": {"window": window}, "robots": robots}


def test_a_new_window_reads_back_as_written():
    w = WindowConfig(frame_gap_s=1.5, human_frame_gap_s=0.4, image_size=(32, 48), max_cameras=2)
    as_json = {**asdict(w), "image_size": list(w.image_size)}
    assert read_window({"data": {"window": as_json}}) == w


def test_old_frame_gaps_keep_their_frames_at_the_runs_rates():
    robots = {"ur5e": {"fps": 20.0, "human_video": False}, "human": {"fps": 30.0, "human_video": True}}
    w = read_window(_old(50, 25, robots))
    assert (w.gap_frames(20.0), w.gap_frames(30.0, human_video=True)) == (50, 25)
    assert w.frame_gap_s == 2.5 and w.human_frame_gap_s == pytest.approx(25 / 30)
    # a stage-2 run lists no human video (and robots at several rates give no one rate): the robots' 20 Hz
    mixed = {"ur5e": {"fps": 20.0}, "franka_dual": {"fps": 15.0}}
    assert read_window(_old(50, 25, mixed)) == WindowConfig(image_size=(32, 32), cache_bytes=1 << 30)


def test_an_unknown_window_field_is_one_line():
    config = _old(50, 25, {})
    config["data"]["window"]["stride"] = 2
    with pytest.raises(CheckpointError, match=r"data\.window\.stride"):
        read_window(config)


def test_an_old_checkpoint_encodes_the_same_windows(tmp_path):
    write_episode(tmp_path / "data", robot_meta(), n=30, seed=1, name="a")  # random images: every frame differs
    old = SimpleNamespace(config=_old(7, 3, {"ur5e": {"fps": 20.0, "human_video": False}}), stats=None)
    ds = window_dataset(old, tmp_path / "data")
    assert np.array_equal(ds[2]["image_h"], ds.slot_frames(0, 9))  # t + 7 frames, as the old run saw it
    assert not np.array_equal(ds[2]["image_h"], ds.slot_frames(0, 10))
