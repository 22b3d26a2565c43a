"""The inference API deploy uses: Policy.from_checkpoint / predict_chunk in robot units."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.train.episodes import write_square_episode
from xr1cli.errors import CheckpointError, UsageError
from xr1cli.policy import Policy, Sampling
from xr1cli.robots.interface import Observation


@pytest.fixture(scope="module")
def run(tmp_path_factory, stage1, single, dual):
    from tests.cli.helpers import run_cli

    out = tmp_path_factory.mktemp("api") / "s2"
    r = run_cli(
        *("pretrain", "--codes", str(stage1), "--data", str(single), "--data", str(dual), "--out", str(out)),
        *("--preset", "tiny", "--steps", "3", "--no-progress"),
    )
    assert r.code == 0, r.err
    return out


def _obs(arms: int, cameras: tuple[str, ...], size: int = 96, seed: int = 0) -> Observation:
    rng = np.random.default_rng(seed)
    images = {c: rng.integers(0, 256, (size, size, 3), dtype=np.uint8) for c in cameras}
    return Observation(images, rng.uniform(-1, 1, 6 * arms), rng.uniform(0, 1, arms), 0.0)


def test_reloaded_checkpoint_predicts_identically_with_the_same_seed(run, tmp_path):
    p = Policy.from_checkpoint(run)
    obs = _obs(1, ("front", "wrist"))
    a = p.predict_chunk(obs, "put the red cube on the green pad", "ur5e", seed=7)
    shutil.copytree(run, tmp_path / "copy")
    b = Policy.from_checkpoint(tmp_path / "copy").predict_chunk(
        obs, "put the red cube on the green pad", "ur5e", seed=7
    )
    assert a.shape == (p.chunk, 7) == (50, 7) and a.dtype == np.float64
    assert np.array_equal(a, b)
    c = p.predict_chunk(obs, "put the red cube on the green pad", "ur5e", seed=8)
    assert not np.allclose(a, c)


def test_zero_noise_scale_makes_the_chunk_independent_of_the_seed(run):
    p = Policy.from_checkpoint(run)
    obs = _obs(1, ("front", "wrist"))
    zero = Sampling(noise_scale=0.0)
    one, two = (p.predict_chunk(obs, "move the square", "ur5e", seed=s, sampling=zero) for s in (1, 2))
    assert np.array_equal(one, two)
    assert not np.allclose(one, p.predict_chunk(obs, "move the square", "ur5e", seed=1))  # scale 1: a sample
    coarse = p.predict_chunk(obs, "move the square", "ur5e", seed=1, sampling=Sampling(0.0, flow_steps=1))
    assert not np.allclose(one, coarse)  # one Euler step instead of the checkpoint's 10


def test_chunk_is_unnormalized_into_robot_units(run):
    p = Policy.from_checkpoint(run)
    obs = _obs(2, ("front", "left_wrist", "right_wrist"))
    chunk = p.predict_chunk(obs, "hand the cube over", "ur5e_dual", seed=0)
    assert chunk.shape == (50, 14)
    batch = p.batch(obs, "hand the cube over", "ur5e_dual")
    noise = torch.from_numpy(np.random.default_rng(0).standard_normal((1, 50, 32), dtype=np.float32))
    normalized = p.model.sample(batch, noise)[0, :, :14].double().numpy()
    m = p.stats.per_embodiment["ur5e_dual"]["action"]
    np.testing.assert_allclose(chunk, normalized * m.std(p.stats.std_floor) + m.mean, rtol=1e-6, atol=1e-9)


def test_cameras_go_to_the_checkpoint_slots_resized_and_missing_ones_masked(run):
    p = Policy.from_checkpoint(run)
    assert p.embodiment_names == ("ur5e", "ur5e_dual")
    assert p.robots["ur5e_dual"]["cameras"] == ["front", "left_wrist", "right_wrist"]
    obs = _obs(2, ("front", "right_wrist"), size=64)
    batch = p.batch(obs, "hand the cube over", "ur5e_dual")
    assert batch["image_t"].shape == (1, 3, 3, 32, 32)
    assert batch["camera_mask"].tolist() == [[True, False, True]]
    assert float(batch["image_t"][0, 1].abs().max()) == 0.0
    assert float(batch["image_t"].min()) >= -1.0 and float(batch["image_t"].max()) <= 1.0
    assert p.predict_chunk(obs, "hand the cube over", "ur5e_dual", seed=1).shape == (50, 14)


def test_one_line_errors(run, stage1):
    p = Policy.from_checkpoint(run)
    with pytest.raises(UsageError, match="Did you mean 'ur5e'"):
        p.predict_chunk(_obs(1, ("front",)), "x", "ur5", seed=0)
    with pytest.raises(UsageError, match="observation has 12 joints and 2 gripper\\(s\\), 'ur5e' has 6 joints"):
        p.predict_chunk(_obs(2, ("front",)), "x", "ur5e", seed=0)
    with pytest.raises(CheckpointError, match="stage1 checkpoint, not a policy"):
        Policy.from_checkpoint(stage1)


def test_the_same_frame_gives_identical_tensors_through_training_and_inference(run, tmp_path):
    """One recorded frame through WindowDataset + collate_windows (training) and Policy.batch (inference)."""
    from xr1cli.data.reader import decode_jpeg, read_episode
    from xr1cli.data.windows import WindowConfig, WindowDataset, collate_windows

    p = Policy.from_checkpoint(run)
    window = {**p.config["data"]["window"], "image_size": tuple(p.config["data"]["window"]["image_size"])}
    # 48 px frames: both paths must resize them to the checkpoint's 32 px, with the same interpolation
    path = write_square_episode(tmp_path / "ur5e", seed=5, n=30, size=48)
    ds = WindowDataset(path.parent, WindowConfig(**window), stats=p.stats)
    t = 17
    window_batch = collate_windows([ds[t]])
    ep = read_episode(path)
    # Training decodes the episode's JPEGs, while a deployed robot hands over raw camera pixels: the observation
    # gets the decoded JPEG pixels, so that what is compared is the preprocessing, not the JPEG codec's loss.
    images = {c: decode_jpeg(ep.jpeg[c][t]) for c in ep.jpeg}
    assert images["front"].shape == (48, 48, 3)
    obs = Observation(images, ep.states[t, :6], ep.states[t, 6:], 0.0)
    batch = p.batch(obs, ep.meta.instruction, "ur5e")
    k = len(p.robots["ur5e"]["cameras"])
    assert ds.slots["ur5e"] == tuple(zip(p.robots["ur5e"]["cameras"], p.robots["ur5e"]["camera_is_wrist"], strict=True))
    for key in ("image_t", "camera_mask", "camera_is_wrist"):
        assert torch.equal(batch[key], window_batch[key][:, :k]), key
    # the slots training has past the embodiment's are masked zero images: inference leaves them out
    assert not window_batch["camera_mask"][:, k:].any() and not window_batch["image_t"][:, k:].any()
    for key in ("state", "dim_mask"):
        assert torch.equal(batch[key], window_batch[key]), key
    assert batch["image_t"].shape == (1, k, 3, 32, 32) and batch["camera_mask"].all()


def test_a_checkpoint_without_a_state_layout_is_refused_in_one_line(run, tmp_path):
    """No arm layout stored (no robot description at training): inference does not guess one from robots/."""
    copy = tmp_path / "copy"
    shutil.copytree(run, copy)
    config = json.loads((copy / "config.json").read_text())
    del config["robots"]["ur5e"]["arm_dofs"]
    (copy / "config.json").write_text(json.dumps(config))
    p = Policy.from_checkpoint(copy)
    with pytest.raises(CheckpointError, match="no state layout \\(arm_dofs\\) for embodiment 'ur5e'"):
        p.predict_chunk(_obs(1, ("front", "wrist")), "x", "ur5e", seed=0)


def test_inference_imports_no_training_code(run):
    """Loading a checkpoint and predicting a chunk never imports xr1cli.train (checked in a fresh interpreter)."""
    code = (
        "import sys, numpy as np; from xr1cli.policy import Policy; from xr1cli.robots.interface import Observation;"
        f"p = Policy.from_checkpoint({str(run)!r});"
        "obs = Observation({'front': np.zeros((64, 64, 3), np.uint8)}, np.zeros(6), np.zeros(1), 0.0);"
        "assert p.predict_chunk(obs, 'move the square', 'ur5e', seed=0).shape == (50, 7);"
        "print(sorted(m for m in sys.modules if m.startswith('xr1cli.train')))"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_a_checkpoint_predicts_without_any_robot_folder(run, monkeypatch):
    """The checkpoint carries each embodiment's state layout: inference never reads robots/ (or $XR1_ROBOT_PATH)."""
    import xr1cli.robots.description as description

    p = Policy.from_checkpoint(run)
    assert p.robots["ur5e"]["arm_dofs"] == [6] and p.robots["ur5e_dual"]["arm_dofs"] == [6, 6]
    obs = _obs(2, ("front", "left_wrist", "right_wrist"))
    expected = p.predict_chunk(obs, "hand the cube over", "ur5e_dual", seed=3)

    def absent(name, *a, **k):
        raise AssertionError(f"inference looked up robot folder {name}")

    monkeypatch.setattr(description, "load_robot", absent)
    again = Policy.from_checkpoint(run).predict_chunk(obs, "hand the cube over", "ur5e_dual", seed=3)
    assert np.array_equal(expected, again)


def test_a_guide_inpaints_the_chunk_around_the_actions_it_keeps(run):
    """deploy's guided re-planning: weight 1 keeps the previous plan's actions exactly, weight 0 is no guide, and
    the rest of the chunk is integrated in the guide's context (it changes with the guide)."""
    p = Policy.from_checkpoint(run)
    obs = _obs(1, ("front", "wrist"))
    plain = p.predict_chunk(obs, "move the square", "ur5e", seed=3)
    old = p.predict_chunk(obs, "move the square", "ur5e", seed=4)[:20] + 0.5
    kept = p.predict_chunk(obs, "move the square", "ur5e", seed=3, guide=(old, np.ones(20)))
    np.testing.assert_allclose(kept[:20], old, atol=1e-5)
    assert not np.allclose(kept[20:], plain[20:], atol=1e-4)
    unguided = p.predict_chunk(obs, "move the square", "ur5e", seed=3, guide=(old, np.zeros(20)))
    np.testing.assert_allclose(unguided, plain, atol=1e-6)
    with pytest.raises(ValueError, match="guide"):
        p.predict_chunk(obs, "move the square", "ur5e", seed=3, guide=(old[:, :5], np.ones(20)))
