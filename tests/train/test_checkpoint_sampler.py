"""Checkpoint folder safety and the step-addressed sampler."""

import json

import pytest
import torch

from xr1cli.train import checkpoint as ckpt
from xr1cli.train.sampler import StepSampler


def _snapshot(run, step):
    ckpt.save_training_state(run, {"w": torch.full((3,), float(step))}, {"x": torch.tensor(step)}, {"step": step})


def test_snapshot_swap_and_model_file(tmp_path):
    _snapshot(tmp_path, 1)
    _snapshot(tmp_path, 2)
    weights, state, info = ckpt.load_training_state(tmp_path)
    assert info["step"] == 2 and int(state["x"]) == 2 and torch.equal(weights["w"], torch.full((3,), 2.0))
    from safetensors.torch import load_file

    assert torch.equal(load_file(str(tmp_path / "model.safetensors"))["w"], torch.full((3,), 2.0))
    assert not (tmp_path / ".training_state.tmp").exists() and not (tmp_path / ".training_state.old").exists()


def test_crash_between_the_renames_recovers_the_previous_snapshot(tmp_path):
    _snapshot(tmp_path, 1)
    (tmp_path / "training_state").rename(tmp_path / ".training_state.old")  # what a kill between renames leaves
    (tmp_path / ".training_state.tmp").mkdir()  # and an incomplete new one
    (tmp_path / ".training_state.tmp" / "state.pt").write_bytes(b"half")
    _, _, info = ckpt.load_training_state(tmp_path)
    assert info["step"] == 1
    _snapshot(tmp_path, 2)  # the next save clears the debris
    assert ckpt.load_training_state(tmp_path)[2]["step"] == 2


def test_state_is_loaded_without_pickle_code(tmp_path):
    _snapshot(tmp_path, 1)

    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    torch.save({"x": Evil()}, tmp_path / "training_state" / "state.pt")
    with pytest.raises(Exception, match="[Ww]eights only"):
        ckpt.load_training_state(tmp_path)


def test_atomic_write_never_leaves_a_partial_file(tmp_path):
    p = tmp_path / "a.json"
    ckpt.write_json(p, {"a": 1})
    ckpt.write_json(p, {"a": 2})
    assert json.loads(p.read_text()) == {"a": 2} and sorted(x.name for x in tmp_path.iterdir()) == ["a.json"]


def test_sampler_is_a_function_of_the_step_and_covers_epochs():
    s = StepSampler(10, 4, seed=3, start=0, stop=5)
    batches = list(s)
    flat = [i for b in batches for i in b]
    assert sorted(flat[:10]) == list(range(10))  # epoch 0 is a permutation
    later = StepSampler(10, 4, seed=3, start=3, stop=5)
    assert list(later) == batches[3:]  # resuming at step 3 gives the same batches


def test_sampler_ranks_split_the_global_batch():
    full = StepSampler(10, 4, seed=1, start=0, stop=3)
    r0 = StepSampler(10, 4, seed=1, start=0, stop=3, rank=0, world=2)
    r1 = StepSampler(10, 4, seed=1, start=0, stop=3, rank=1, world=2)
    assert [a + b for a, b in zip(r0, r1, strict=True)] == list(full)


def test_weighted_sampler_follows_the_weights():
    w = [0.0] * 5 + [1.0] * 5
    s = StepSampler(10, 50, seed=0, start=0, stop=4, weights=w)
    assert all(i >= 5 for b in s for i in b)
    assert list(StepSampler(10, 50, seed=0, start=2, stop=4, weights=w)) == list(s)[2:]
