"""Training windows: batch layout, masks at episode ends and padded dims, human video, mixing, statistics."""

from __future__ import annotations

import dataclasses
import json

import cv2
import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from tests.data.synth import human_meta, robot_meta, write_episode
from xr1cli.data.dataset import index_dataset
from xr1cli.data.episode import read_episode
from xr1cli.data.stats import CACHE_ENV, STATS_FILE, DatasetStats, dataset_stats, stats_cache_path
from xr1cli.data.windows import MixedWindows, WindowConfig, WindowDataset, collate_windows, mix_datasets
from xr1cli.errors import DataError

# at the 20 fps of the synthetic episodes: gaps of 5 and 3 frames
CFG = WindowConfig(chunk=8, frame_gap_s=0.25, human_frame_gap_s=0.15, image_size=(24, 32), max_dim=10, max_cameras=3)


@pytest.fixture
def robot_dir(tmp_path):
    d = tmp_path / "robot"
    write_episode(d, robot_meta(), n=20, seed=1, name="a", size=(48, 64))
    write_episode(d / "more", robot_meta(), n=12, seed=2, name="b", size=(48, 64), offset=0.5)
    return d


def _sample_at(ds, name, t):
    e = [i for i, ep in enumerate(ds.episodes) if ep.info.path.stem == name][0]
    i = int(np.flatnonzero((ds.samples[:, 0] == e) & (ds.samples[:, 1] == t))[0])
    return ds[i]


def test_batch_layout_and_masks(robot_dir):
    ds = WindowDataset(robot_dir, CFG, embodiment_check=False)
    assert len(ds) == 32
    ep = read_episode(robot_dir / "a.mcap")
    stats = ds.stats.per_embodiment["ur5e"]
    batch = collate_windows([_sample_at(ds, "a", 0), _sample_at(ds, "a", 15), _sample_at(ds, "a", 19)])
    assert batch["image_t"].shape == (3, 3, 3, 24, 32) and batch["image_t"].dtype == torch.float32
    assert batch["actions"].shape == (3, 8, 10) and batch["state"].shape == (3, 10)
    assert batch["image_t"].min() >= -1 and batch["image_t"].max() <= 1
    # front (external) in slot 0, wrist in slot 1, slot 2 empty: zero image, masked
    assert batch["camera_mask"].tolist() == [[True, True, False]] * 3
    assert batch["camera_is_wrist"].tolist() == [[False, True, False]] * 3
    assert torch.all(batch["image_t"][:, 2] == 0)
    # episode end: t = 15 has 5 actions left, t = 19 one
    assert batch["action_time_mask"].sum(1).tolist() == [8, 5, 1]
    assert torch.all(batch["actions"][1, 5:] == 0) and torch.all(batch["actions"][:, :, 7:] == 0)
    assert batch["dim_mask"].tolist() == [[True] * 7 + [False] * 3] * 3
    assert batch["has_actions"].tolist() == [True] * 3 and batch["dataset"].tolist() == [0, 0, 0]
    # normalized values are the recorded ones
    std = np.maximum(np.sqrt(stats["action"].var), 1e-2)
    expect = (ep.actions[15:20] - stats["action"].mean) / std
    np.testing.assert_allclose(batch["actions"][1, :5, :7].numpy(), expect, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(
        batch["state"][2, :7].numpy(),
        (ep.states[19] - stats["state"].mean) / np.maximum(np.sqrt(stats["state"].var), 1e-2),
        atol=1e-5,
    )
    # image_h is frame t + gap, clamped to the last frame
    a = [i for i, e in enumerate(ds.episodes) if e.info.path.stem == "a"][0]
    s = _sample_at(ds, "a", 17)
    assert np.array_equal(s["image_h"], ds.slot_frames(a, 19))
    assert np.array_equal(_sample_at(ds, "a", 2)["image_h"], ds.slot_frames(a, 7))
    assert batch["instruction"][0] == "put the red cube on the green pad" and batch["embodiment"] == ["ur5e"] * 3


def test_a_window_decodes_only_the_frames_its_stage_asks_for(robot_dir):
    ds = WindowDataset(robot_dir, CFG, embodiment_check=False)
    full = _sample_at(ds, "a", 3)
    ds.images = ("image_t",)  # stages 2-3 without computed stage-1 targets: no future frame
    only_t = _sample_at(ds, "a", 3)
    assert "image_h" not in only_t and np.array_equal(only_t["image_t"], full["image_t"])
    ds.images = ()  # a frozen image encoder's features, computed once: no frame at all
    batch = collate_windows([_sample_at(ds, "a", 3), _sample_at(ds, "a", 4)])
    assert not {"image_t", "image_h"} & set(batch) and batch["camera_mask"].shape == (2, 3)


def test_human_video_has_no_actions(tmp_path):
    write_episode(tmp_path, human_meta(), n=10, seed=3, name="h")
    ds = WindowDataset(tmp_path, CFG, embodiment_check=False)
    b = collate_windows([ds[0], ds[8]])
    assert b["has_actions"].tolist() == [False, False]
    assert not b["action_time_mask"].any() and not b["dim_mask"].any()
    assert torch.all(b["actions"] == 0) and torch.all(b["state"] == 0)
    assert b["camera_mask"].tolist() == [[True, False, False]] * 2 and not b["camera_is_wrist"].any()
    assert np.array_equal(ds[0]["image_h"], ds.slot_frames(0, 3)) and np.array_equal(
        ds[8]["image_h"], ds.slot_frames(0, 9)
    )
    assert ds.frames(0).shape[1] == 1  # the cache keeps the one present camera, not the three slots


@pytest.mark.parametrize(("fps", "gap", "human_gap"), [(20.0, 10, 6), (10.0, 5, 3)])
def test_the_frame_gap_is_a_time_whatever_the_fps(tmp_path, fps, gap, human_gap):
    write_episode(tmp_path / "robot", robot_meta(fps=fps), n=30, seed=1, name="r")
    write_episode(tmp_path / "human", human_meta(fps=fps), n=30, seed=2, name="h")
    cfg = WindowConfig(chunk=4, frame_gap_s=0.5, human_frame_gap_s=0.3, image_size=(24, 32), max_dim=10)
    for folder, frames in (("robot", gap), ("human", human_gap)):
        ds = WindowDataset(tmp_path / folder, cfg, embodiment_check=False)
        assert np.array_equal(ds[2]["image_h"], ds.slot_frames(0, 2 + frames)), folder
        assert not np.array_equal(ds[2]["image_h"], ds.slot_frames(0, 3 + frames)), folder


def test_the_default_gaps_are_the_reference_frames_at_the_robots_rate():
    from xr1cli.robots.description import load_robot, robot_names

    rates = {load_robot(name).control_hz for name in robot_names()}
    assert rates == {20.0}  # if a robot's rate changes, the defaults below no longer give the reference's frames
    cfg = WindowConfig()
    assert (cfg.gap_frames(20.0), cfg.gap_frames(20.0, human_video=True)) == (50, 25)
    assert (cfg.gap_frames(30.0), cfg.gap_frames(30.0, human_video=True)) == (75, 38)  # 37.5 rounds up


def test_stats_cached_outside_the_data_reloaded_and_recomputed(robot_dir, tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    before = sorted(p.relative_to(robot_dir) for p in robot_dir.rglob("*"))
    index = index_dataset(robot_dir, embodiment_check=False)
    stats = dataset_stats(index)
    assert sorted(p.relative_to(robot_dir) for p in robot_dir.rglob("*")) == before  # nothing written into the data
    cached = stats_cache_path(robot_dir)
    assert cached.parent == tmp_path / "cache" / "stats"
    stored = json.loads(cached.read_text())
    assert stored["embodiments"]["ur5e"]["state"]["count"] == 32
    both = np.concatenate([read_episode(p).states for p in (robot_dir / "a.mcap", robot_dir / "more" / "b.mcap")])
    np.testing.assert_allclose(stats.per_embodiment["ur5e"]["state"].mean, both.mean(0), atol=1e-12)
    # ur5e's joints are in rad and its gripper normalized: their unit floor is 1e-2 (UNIT_FLOORS); over that the
    # floor is relative to the data; a constant dimension is only centred
    spread = np.ptp(both, axis=0)
    expected = np.where(spread <= 1e-6, 1.0, np.maximum(both.std(0), np.maximum(1e-2, 1e-3 * spread)))
    np.testing.assert_allclose(stored["embodiments"]["ur5e"]["state"]["std"], expected, atol=1e-12)
    reloaded = DatasetStats.load(cached)
    np.testing.assert_array_equal(
        reloaded.per_embodiment["ur5e"]["action"].var, stats.per_embodiment["ur5e"]["action"].var
    )
    x = np.random.default_rng(0).normal(size=(4, 7))
    np.testing.assert_allclose(reloaded.unnormalize("ur5e", "action", reloaded.normalize("ur5e", "action", x)), x)
    mtime = cached.stat().st_mtime_ns
    dataset_stats(index_dataset(robot_dir, embodiment_check=False))
    assert cached.stat().st_mtime_ns == mtime  # unchanged episodes: reused
    write_episode(robot_dir, robot_meta(), n=10, seed=9, name="c", offset=3.0)
    new = dataset_stats(index_dataset(robot_dir, embodiment_check=False))
    assert new.per_embodiment["ur5e"]["state"].count == 42  # a new episode: recomputed
    assert json.loads(cached.read_text())["embodiments"]["ur5e"]["state"]["count"] == 42
    assert not (robot_dir / STATS_FILE).exists()


def test_stats_of_a_read_only_dataset_with_an_unwritable_cache(robot_dir, tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv(CACHE_ENV, str(blocker / "cache"))  # cannot be created
    stats = dataset_stats(index_dataset(robot_dir, embodiment_check=False))
    assert stats.per_embodiment["ur5e"]["state"].count == 32


def test_mixing_weights_respected(tmp_path):
    write_episode(tmp_path / "a", robot_meta(), n=30, seed=1, name="a")
    write_episode(tmp_path / "b", robot_meta(), n=10, seed=2, name="b")
    write_episode(tmp_path / "h", human_meta(), n=20, seed=3, name="h")
    mixed = mix_datasets([tmp_path / "a", tmp_path / "b", tmp_path / "h"], [0.2, 0.5, 0.3], CFG, embodiment_check=False)
    assert isinstance(mixed, MixedWindows) and len(mixed) == 60
    sampler = mixed.sampler(4000, seed=7)
    idx = list(sampler)
    assert idx == list(mixed.sampler(4000, seed=7)) and idx != list(mixed.sampler(4000, seed=8))
    which = np.searchsorted(mixed.offsets, idx, side="right") - 1
    freq = np.bincount(which, minlength=3) / 4000
    np.testing.assert_allclose(freq, [0.2, 0.5, 0.3], atol=0.03)  # not the 0.5/0.17/0.33 of uniform windows
    loader = DataLoader(mixed, batch_size=16, sampler=mixed.sampler(32, seed=1), collate_fn=collate_windows)
    batches = list(loader)
    assert len(batches) == 2
    for b in batches:
        assert torch.equal(b["has_actions"], b["dataset"] != 2)
    # pooled statistics: a and b share ur5e
    assert mixed.datasets[0].stats.per_embodiment["ur5e"]["state"].count == 40


def test_frame_cache_is_bounded(robot_dir):
    cfg = WindowConfig(chunk=4, image_size=(24, 32), max_dim=10, max_cameras=2, cache_bytes=1)
    ds = WindowDataset(robot_dir, cfg, embodiment_check=False)
    for i in (0, 25, 1, 26):
        ds[i]
    assert len(ds.cache._items) == 1 and ds.cache.misses == 4
    big = WindowDataset(
        robot_dir, WindowConfig(chunk=4, image_size=(24, 32), max_dim=10, max_cameras=2), embodiment_check=False
    )
    for i in range(len(big)):
        big[i]
    assert big.cache.misses == 2  # each episode read once


def test_camera_slots_per_embodiment_with_a_missing_camera(tmp_path):
    write_episode(tmp_path, robot_meta(cameras=("wrist", "front")), n=6, seed=1, name="a")
    write_episode(tmp_path, robot_meta(cameras=("wrist",)), n=6, seed=2, name="b")
    ds = WindowDataset(tmp_path, CFG, embodiment_check=False)
    assert ds.slots["ur5e"] == (("front", False), ("wrist", True))
    by_name = {e.info.path.stem: i for i, e in enumerate(ds.episodes)}
    b = collate_windows([ds[int(np.flatnonzero(ds.samples[:, 0] == by_name[n])[0])] for n in ("a", "b")])
    assert b["camera_mask"].tolist() == [[True, True, False], [False, True, False]]
    assert b["camera_is_wrist"].tolist() == [[False, True, False]] * 2
    assert torch.all(b["image_t"][1, 0] == 0) and b["image_t"][1, 1].abs().sum() > 0
    wrist_b = read_episode(tmp_path / "b.mcap").frames("wrist")[0]
    img = (b["image_t"][1, 1].permute(1, 2, 0).numpy() + 1) * 127.5
    small = cv2.resize(wrist_b, (32, 24), interpolation=cv2.INTER_AREA)
    assert np.abs(img - small).max() < 1.0  # slot 1 holds b's wrist camera, resized to image_size


def test_given_stats_must_cover_the_embodiments(robot_dir):
    other = DatasetStats({}, fingerprint=[])
    with pytest.raises(DataError, match="no statistics for embodiment"):
        WindowDataset(robot_dir, CFG, stats=other, embodiment_check=False)
    own = dataset_stats(index_dataset(robot_dir, embodiment_check=False))
    ds = WindowDataset(
        robot_dir, CFG, stats=DatasetStats.from_json(json.loads(json.dumps(own.to_json()))), embodiment_check=False
    )
    np.testing.assert_array_equal(ds[3]["state"], WindowDataset(robot_dir, CFG, embodiment_check=False)[3]["state"])


def test_the_folders_of_a_mix_share_one_bounded_cache(tmp_path):
    """cache_bytes bounds the process: a mix of many folders must not hold a cache per folder (a 12-folder base-model
    mix once took 13 GB per process and was killed for memory)."""
    for name in ("a", "b"):
        write_episode(tmp_path / name, robot_meta(), n=6, seed=ord(name), name=name)
    mixed = mix_datasets([tmp_path / "a", tmp_path / "b"], [1.0, 1.0], CFG)
    first, second = mixed.datasets
    assert first.cache is second.cache
    first[0], second[0]
    assert first.cache.misses == 2 and len(first.cache._items) == 2  # one entry per episode, keyed by folder
    assert first.cache.nbytes == sum(len(b) for cam in first._jpeg(0) for b in cam) + sum(
        len(b) for cam in second._jpeg(0) for b in cam
    )


def test_the_std_floor_follows_each_dimension_unit():
    """A joint that barely moves [rad] is normalized with the unit's floor, as the statistics before ranges were;
    a delta in m per step, a unit with no floor, keeps its real std however small."""
    from xr1cli.data.stats import Moments, StdFloor

    rng = np.random.default_rng(0)
    x = np.stack([rng.normal(0, 7e-5, 500), rng.normal(0, 0.3, 500), rng.normal(0, 2e-3, 500)], axis=1)
    moments = dataclasses.replace(Moments.of(x), units=("rad", "rad", "m/step"))
    std = StdFloor().apply(moments)
    assert std[0] == 1e-2  # not 7e-5: its noise would be blown up 140 times
    np.testing.assert_allclose(std[1:], x[:, 1:].std(0))
    assert StdFloor().apply(dataclasses.replace(moments, units=None))[0] < 1e-3  # without units: the range rule
    back = StdFloor.from_json(StdFloor().to_json())
    assert back == StdFloor()
    assert Moments.from_json(moments.to_json(StdFloor())).units == ("rad", "rad", "m/step")
