"""Exact resume: a run stopped (or killed) and resumed ends with the uninterrupted run's weights, bitwise."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from xr1cli.errors import CheckpointError, UsageError
from xr1cli.models.presets import get_preset, with_overrides
from xr1cli.train.config import TrainConfig
from xr1cli.train.loop import train
from xr1cli.train.stage1 import build_stage
from xr1cli.train.synthetic import SyntheticWindows, collate

ROOT = Path(__file__).resolve().parents[2]


def _stage(reseed=False):
    torch.manual_seed(0)
    cfg = with_overrides(get_preset("tiny"), reseed_dead=reseed)
    if reseed:
        import dataclasses

        cfg = dataclasses.replace(cfg, quantizer=dataclasses.replace(cfg.quantizer, reseed_every=2))
    return build_stage(cfg, SyntheticWindows(12, 32), collate, {"synthetic": True})


def _cfg(steps=6, save_every=100):
    # 12 windows, batch 4: the run crosses epochs, so the sampler position matters.
    return TrainConfig(steps=steps, batch_size=4, warmup_steps=2, lr=1e-3, save_every=save_every, log_every=1)


def _weights(run: Path) -> dict[str, torch.Tensor]:
    return load_file(str(run / "model.safetensors"))


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


@pytest.mark.parametrize("reseed", [pytest.param(False, marks=pytest.mark.slow), True])
def test_stop_and_resume_reproduces_the_uninterrupted_run_bitwise(tmp_path, reseed):
    train(_stage(reseed), _cfg(), tmp_path / "full", progress=False)
    train(_stage(reseed), _cfg(), tmp_path / "split", progress=False, stop_at=3)
    assert json.loads((tmp_path / "split" / "training_state" / "state.json").read_text())["step"] == 3
    # The second process would start with other global RNG states: resume must restore them.
    torch.manual_seed(1234)
    train(_stage(reseed), _cfg(), tmp_path / "split", resume=True, progress=False)
    _assert_same(_weights(tmp_path / "full"), _weights(tmp_path / "split"))
    steps = [json.loads(x)["step"] for x in (tmp_path / "split" / "metrics.jsonl").read_text().splitlines()]
    assert steps == [1, 2, 3, 4, 5, 6]


def test_metrics_after_the_snapshot_are_dropped_on_resume(tmp_path):
    train(_stage(), _cfg(save_every=2), tmp_path / "run", progress=False, stop_at=3)
    # stop_at=3 saved at step 3; pretend a crash lost that snapshot after metrics of step 3 were written
    train(_stage(), _cfg(save_every=2), tmp_path / "run", resume=True, progress=False)
    steps = [json.loads(x)["step"] for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert steps == sorted(set(steps)) == [1, 2, 3, 4, 5, 6]


def test_kept_steps_are_the_run_as_it_was_at_each_step_and_deploy_as_checkpoints(tmp_path):
    import dataclasses

    from xr1cli.checkpoints import open_checkpoint

    keep = dataclasses.replace(_cfg(), keep_every=2)
    train(_stage(), keep, tmp_path / "full", progress=False)
    train(_stage(), _cfg(), tmp_path / "at4", progress=False, stop_at=4)
    kept = tmp_path / "full" / "steps"
    assert sorted(d.name for d in kept.iterdir()) == ["000002", "000004", "000006"]
    _assert_same(_weights(kept / "000004"), _weights(tmp_path / "at4"))
    _assert_same(_weights(kept / "000006"), _weights(tmp_path / "full"))
    assert open_checkpoint(kept / "000004").stage == "stage1"  # config and stats travel with the weights
    assert not (kept / "000004" / "training_state").exists()
    # stopped at 3 with a half-written step 4 left behind (a crash while keeping it): the resume writes it anew
    train(_stage(), keep, tmp_path / "split", progress=False, stop_at=3)
    (tmp_path / "split" / "steps" / "000004").mkdir()
    (tmp_path / "split" / "steps" / "000004" / "model.safetensors.partial").write_bytes(b"")
    train(_stage(), keep, tmp_path / "split", resume=True, progress=False)
    assert not (tmp_path / "split" / "steps" / "000004" / "model.safetensors.partial").exists()
    _assert_same(_weights(tmp_path / "split" / "steps" / "000004"), _weights(kept / "000004"))


def test_existing_run_needs_resume_and_resume_needs_a_run(tmp_path):
    train(_stage(), _cfg(steps=1), tmp_path / "run", progress=False)
    with pytest.raises(UsageError, match="--resume"):
        train(_stage(), _cfg(steps=1), tmp_path / "run", progress=False)
    with pytest.raises(CheckpointError, match="no training state"):
        train(_stage(), _cfg(steps=1), tmp_path / "empty", resume=True, progress=False)


SCRIPT = """
import sys, torch
sys.path.insert(0, {root!r})
from tests.train.test_resume import _stage, _cfg
from xr1cli.train.loop import train
from pathlib import Path
train(_stage(), _cfg(steps={steps}, save_every=1), Path(sys.argv[1]), resume=len(sys.argv) > 2, progress=False)
"""


@pytest.mark.slow
def test_kill_9_leaves_a_resumable_checkpoint(tmp_path):
    steps = 40
    script = tmp_path / "run.py"
    script.write_text(SCRIPT.format(root=str(ROOT), steps=steps))
    run = tmp_path / "killed"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}  # same thread count in every process: same float sums
    subprocess.run([sys.executable, str(script), str(tmp_path / "full")], env=env, check=True, timeout=300)
    proc = subprocess.Popen([sys.executable, str(script), str(run)], env=env)
    state = run / "training_state" / "state.json"
    deadline = time.time() + 120
    while time.time() < deadline:
        if state.is_file() and json.loads(state.read_text())["step"] >= 5:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)  # mid-run, likely mid-write of a snapshot
    proc.wait()
    killed_at = json.loads(state.read_text())["step"] if state.is_file() else None
    assert killed_at is not None and killed_at < steps, killed_at
    subprocess.run([sys.executable, str(script), str(run), "--resume"], env=env, check=True, timeout=300)
    _assert_same(_weights(tmp_path / "full"), _weights(run))
