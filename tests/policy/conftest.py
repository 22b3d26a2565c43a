"""Shared fixtures: tiny real MCAP datasets (two embodiments) and a tiny stage-1 checkpoint trained on them."""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest
import torch

from tests.data.synth import robot_meta, write_episode
from tests.train.episodes import write_dataset

DUAL_CAMERAS = ("front", "left_wrist", "right_wrist")


@contextlib.contextmanager
def one_thread():
    """Tiny models on a shared 2-core machine: one intra-op thread is several times faster than two."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(n)


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    with one_thread():
        yield


def train_stage1(data: list[Path], out: Path, steps: int = 4) -> Path:
    from xr1cli.models.presets import get_preset, with_overrides
    from xr1cli.train.config import TrainConfig
    from xr1cli.train.stage1 import DataSpec, learn_codes

    cfg = with_overrides(get_preset("tiny"), steps=steps)
    tc = TrainConfig(steps=steps, batch_size=4, warmup_steps=0, lr=1e-3, save_every=steps)
    with one_thread():
        learn_codes(cfg, tc, DataSpec(tuple(str(d) for d in data), (1.0,) * len(data)), out, progress=False)
    return out


@pytest.fixture(scope="session")
def single(tmp_path_factory) -> Path:
    """Two ur5e episodes (7 dims, front + wrist, 32 x 32): a moving square."""
    return write_dataset(tmp_path_factory.mktemp("single") / "ur5e", episodes=2, n=60)


@pytest.fixture(scope="session")
def dual(tmp_path_factory) -> Path:
    """Two ur5e_dual episodes (14 dims, three cameras, 32 x 32), another instruction."""
    root = tmp_path_factory.mktemp("dual") / "ur5e_dual"
    for s in range(2):
        meta = robot_meta("ur5e_dual", 14, cameras=DUAL_CAMERAS, instruction="hand the cube over", seed=s)
        write_episode(root, meta, n=60, seed=s, name=f"dual-{s}", size=(32, 32))
    return root


@pytest.fixture(scope="session")
def stage1(tmp_path_factory, single, dual) -> Path:
    return train_stage1([single, dual], tmp_path_factory.mktemp("codes") / "s1")
