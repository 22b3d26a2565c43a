"""Stage 2's proprio noise falls on the state's own values: a data-only robot whose state is longer or shorter than
its action gets it on exactly the state's dims, never on the padding past them."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from xr1cli.data.episode import EpisodeMeta, EpisodeWriter
from xr1cli.data.windows import WindowConfig, WindowDataset, collate_windows
from xr1cli.models.policy.config import get_policy_preset
from xr1cli.models.policy.model import XR1Policy
from xr1cli.train.distributed import DistInfo
from xr1cli.train.loop import StepContext
from xr1cli.train.stage2 import PolicyLoss


def _episode(out: Path, state_dim: int, action_dim: int, n: int = 6) -> None:
    """An episode of a robot xr1 does not know, its state and action of their own sizes."""
    meta = EpisodeMeta(
        embodiment="pose_arm", task="reach", instruction="press", seed=0, fps=10.0, source="imported",
        cameras=("front",), state_names=tuple(f"s{i}" for i in range(state_dim)),
        action_names=tuple(f"a{i}" for i in range(action_dim)),
    )  # fmt: skip
    rng = np.random.default_rng(0)
    with EpisodeWriter(out, meta, name="ep", require_robot=False) as w:
        for _ in range(n):
            image = rng.integers(0, 256, (16, 16, 3), dtype=np.uint8)
            w.add_step({"front": image}, rng.normal(size=state_dim), rng.normal(size=action_dim))
        w.finish(success=True)


@pytest.mark.parametrize(("state_dim", "action_dim"), [(7, 4), (3, 5)])
def test_state_noise_touches_exactly_the_states_dims(tmp_path, state_dim, action_dim) -> None:
    cfg = dataclasses.replace(get_policy_preset("tiny"), state_noise=0.3)
    _episode(tmp_path, state_dim, action_dim)
    size = cfg.image.image_size
    windows = WindowConfig(chunk=cfg.chunk, image_size=(size, size), max_dim=cfg.max_dim)
    ds = WindowDataset(tmp_path, windows, embodiment_check=False)
    batch = collate_windows([ds[0], ds[3]])
    seen: list[torch.Tensor] = []

    class Spy(XR1Policy):
        def forward(self, batch, noise, time, targets=None):  # type: ignore[no-untyped-def]
            seen.append(batch["state"].clone())
            return super().forward(batch, noise, time, targets)

    PolicyLoss(None)(Spy(cfg, ["press"]), batch, StepContext(3, 0, 2, DistInfo(), torch.device("cpu")))
    touched = (seen[0] != batch["state"]).any(dim=0)
    assert touched.tolist() == (torch.arange(cfg.max_dim) < state_dim).tolist()
    assert torch.equal(batch["state_mask"], torch.arange(cfg.max_dim)[None].expand(2, -1) < state_dim)
    assert torch.equal(batch["dim_mask"], torch.arange(cfg.max_dim)[None].expand(2, -1) < action_dim)
