"""The inference API deploy uses: Policy.from_checkpoint / predict_chunk in robot units."""

import shutil

import numpy as np
import pytest
import torch

from xr1cli.errors import CheckpointError, UsageError
from xr1cli.policy import Policy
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
    with pytest.raises(CheckpointError, match="stage1 checkpoint, not a policy"):
        Policy.from_checkpoint(stage1)


def test_an_observation_becomes_exactly_the_training_input(run, single):
    """The inference path (robot Observation) and the training path (MCAP window) build the same tensors."""
    from xr1cli.data.reader import decode_jpeg, read_episode
    from xr1cli.data.windows import WindowConfig, WindowDataset, collate_windows

    p = Policy.from_checkpoint(run)
    ds = WindowDataset(single, WindowConfig(image_size=(32, 32)), stats=p.stats)
    e, t = 1, 17
    i = int(np.flatnonzero((ds.samples[:, 0] == e) & (ds.samples[:, 1] == t))[0])
    window = collate_windows([ds[i]])
    ep = read_episode(ds.episodes[e].info.path)
    images = {c: decode_jpeg(ep.jpeg[c][t]) for c in ep.jpeg}
    obs = Observation(images, ep.states[t, :6], ep.states[t, 6:], 0.0)
    batch = p.batch(obs, ep.meta.instruction, "ur5e")
    k = batch["image_t"].shape[1]
    assert torch.allclose(batch["image_t"], window["image_t"][:, :k])
    assert torch.equal(batch["camera_mask"], window["camera_mask"][:, :k])
    assert torch.allclose(batch["state"], window["state"], atol=1e-6)
    assert torch.equal(batch["dim_mask"], window["dim_mask"])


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
