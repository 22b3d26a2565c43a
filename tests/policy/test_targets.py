"""Stage-1 targets: an `xr1 codes encode` cache gives the same targets as the frozen model, per window."""

import json
import shutil

import torch

from tests.cli.helpers import run_cli
from xr1cli.checkpoints import open_checkpoint
from xr1cli.models.policy.config import get_policy_preset
from xr1cli.models.policy.targets import IndexedWindows, Stage1Targets, collate_indexed
from xr1cli.train.checkpoint import save_weights
from xr1cli.train.codes import default_codes_path, load_codes
from xr1cli.train.stage1 import DataSpec, load_windows
from xr1cli.train.stage2 import adopt_stage1, window_config


def _windows(stage1, dirs):
    cfg = adopt_stage1(get_policy_preset("tiny"), open_checkpoint(stage1).config["model"])
    mixed, _, stats, _ = load_windows(
        DataSpec(tuple(map(str, dirs)), (1.0,) * len(dirs)), window_config(cfg, str(stage1))
    )
    return mixed, stats


def test_codes_cache_matches_the_frozen_model(tmp_path, stage1, single, dual):
    s1 = tmp_path / "s1"
    shutil.copytree(stage1, s1)
    assert run_cli("codes", "encode", "--checkpoint", str(s1), "--data", str(single)).code == 0
    mixed, stats = _windows(s1, [dual, single])
    targets = Stage1Targets(s1, stats, mixed)
    assert targets.rows is not None
    n_dual = len(mixed.datasets[0])
    assert bool((targets.rows[:n_dual] == -1).all()) and bool((targets.rows[n_dual:] >= 0).all())
    ds = IndexedWindows(mixed)
    picks = [n_dual + i for i in range(0, len(mixed) - n_dual, 7)][:8]
    batch = collate_indexed([ds[i] for i in picks])
    cached = targets(batch, torch.device("cpu"))
    computed = targets.compute(batch, torch.device("cpu"))
    assert set(cached) == {"motion", "vision"}
    for k in cached:
        assert torch.allclose(cached[k], computed[k], atol=1e-5), k
    mixed_batch = collate_indexed([ds[0], ds[picks[0]]])  # a window without a cached row: computed
    assert torch.allclose(
        targets(mixed_batch, torch.device("cpu"))["motion"], targets.compute(mixed_batch, torch.device("cpu"))["motion"]
    )


def test_targets_renormalize_actions_to_the_stage1_statistics(stage1, single):
    mixed, stats = _windows(stage1, [single])
    emb = stats["embodiments"]["ur5e"]["action"]
    shifted = {
        **stats,
        "embodiments": {
            "ur5e": {**stats["embodiments"]["ur5e"], "action": {**emb, "mean": [m + 1.0 for m in emb["mean"]]}}
        },
    }
    ds = IndexedWindows(mixed)
    batch = collate_indexed([ds[i] for i in range(0, 40, 5)])
    same = Stage1Targets(stage1, stats).compute(batch, torch.device("cpu"))
    # the same raw actions, normalized with a mean 1 higher: the bridge must undo it
    std = torch.tensor(emb["std"], dtype=torch.float32)
    moved = dict(batch)
    valid = batch["action_time_mask"][:, :, None] & batch["dim_mask"][:, None, :]
    moved["actions"] = torch.where(valid[..., :7], batch["actions"][..., :7] - 1.0 / std, 0.0)
    moved["actions"] = torch.cat([moved["actions"], batch["actions"][..., 7:]], dim=-1)

    def seen_actions(statistics: dict) -> tuple[torch.Tensor, dict]:
        """The actions the frozen stage-1 model is given, and the targets."""
        targets, seen = Stage1Targets(stage1, statistics), []
        encode = targets.model.encode
        targets.model.encode = lambda b: (seen.append(b["actions"]), encode(b))[1]
        return seen, targets.compute(moved, torch.device("cpu"))

    (bridged_in,), bridged = seen_actions(shifted)
    torch.testing.assert_close(bridged_in, batch["actions"], atol=1e-5, rtol=0)  # exactly stage 1's normalization
    assert torch.allclose(same["motion"], bridged["motion"], atol=1e-4)
    (unbridged_in,), _ = seen_actions(stats)
    assert not torch.allclose(unbridged_in, batch["actions"], atol=1e-2)  # without the bridge the shift stays


def test_a_codes_cache_with_the_gaps_in_frames_is_stale(tmp_path, stage1, single):
    s1 = tmp_path / "s1"
    shutil.copytree(stage1, s1)
    assert run_cli("codes", "encode", "--checkpoint", str(s1), "--data", str(single)).code == 0
    mixed, stats = _windows(s1, [single])
    assert Stage1Targets(s1, stats, mixed).rows is not None
    path = default_codes_path(s1, single)
    tensors, meta = load_codes(path)
    window = meta["window"]
    # as written before the gaps were seconds: the same windows at 20 fps, but in frames
    window["frame_gap"], window["human_frame_gap"] = 50, 25
    del window["frame_gap_s"], window["human_frame_gap_s"]
    save_weights(path, tensors, {"xr1": json.dumps(meta)})
    assert Stage1Targets(s1, stats, mixed).rows is None  # targets are computed instead
