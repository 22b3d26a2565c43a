"""--ema-decay: the published weights are the moving average of the training weights, and resume continues it exactly."""

import dataclasses

import pytest
import torch
from safetensors.torch import load_file

from tests.train.test_resume import _assert_same, _cfg, _stage
from xr1cli.train.average import WeightAverage
from xr1cli.train.loop import train


def _published(run):
    return load_file(str(run / "model.safetensors"))


def _training(run):
    return load_file(str(run / "training_state" / "model.safetensors"))


def test_without_ema_the_published_weights_are_the_training_weights(tmp_path):
    train(_stage(), _cfg(steps=2), tmp_path / "run", progress=False)
    _assert_same(_published(tmp_path / "run"), _training(tmp_path / "run"))
    assert not (tmp_path / "run" / "training_state" / "average.safetensors").exists()


def test_one_step_publishes_the_ramped_average_of_the_initial_and_trained_weights(tmp_path):
    stage = _stage()
    torch.manual_seed(0)
    init = {k: v.detach().clone() for k, v in stage.model.state_dict().items()}
    train(stage, dataclasses.replace(_cfg(steps=1), ema_decay=0.999), tmp_path / "run", progress=False)
    trained, published = _training(tmp_path / "run"), _published(tmp_path / "run")
    moved = 0
    for k, w in trained.items():
        if not w.is_floating_point():
            assert torch.equal(published[k], w), k
            continue
        # the first update's decay is min(0.999, 1/10): 90 % of the way to the trained weights
        assert torch.equal(published[k], init[k].clone().lerp_(w, 0.9)), k
        moved += int(not torch.equal(w, init[k]))
    assert moved > 0  # training changed weights, so the average is not trivially the training weights


def test_stop_and_resume_with_ema_reproduces_the_uninterrupted_average_bitwise(tmp_path):
    cfg = dataclasses.replace(_cfg(), ema_decay=0.9)
    train(_stage(), cfg, tmp_path / "whole", progress=False)
    train(_stage(), cfg, tmp_path / "split", progress=False, stop_at=3)
    train(_stage(), cfg, tmp_path / "split", resume=True, progress=False)
    _assert_same(_published(tmp_path / "whole"), _published(tmp_path / "split"))
    _assert_same(_training(tmp_path / "whole"), _training(tmp_path / "split"))
    with pytest.raises(AssertionError):  # the average is not the last weights
        _assert_same(_published(tmp_path / "whole"), _training(tmp_path / "whole"))


def test_the_decay_ramps_up_to_its_value():
    avg = WeightAverage(torch.nn.Linear(2, 2), 0.9)  # (1 + n) / (10 + n) reaches 0.9 at n = 80
    rates = []
    for _ in range(200):
        rates.append(avg.rate())
        avg.updates += 1
    assert rates[0] == pytest.approx(0.1) and rates[10] == pytest.approx(11 / 20)
    assert rates[-1] == 0.9 and all(a <= b for a, b in zip(rates, rates[1:], strict=False))
    with pytest.raises(ValueError):
        WeightAverage(torch.nn.Linear(2, 2), 1.0)
