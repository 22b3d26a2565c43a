"""`xr1 learn-codes` and `xr1 codes encode` on real MCAP episodes; one-line user errors."""

import json

import pytest
import torch

from tests.cli.helpers import run_cli
from tests.train.episodes import write_dataset
from xr1cli.train.codes import default_codes_path, load_codes


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("episodes"))


def _one_line(r, code):
    assert r.code == code, r.err
    assert r.err.count("\n") == 1 and "Traceback" not in r.err


def test_learn_codes_encode_and_resume(data, tmp_path):
    out = tmp_path / "codes"
    r = run_cli(
        "learn-codes", "--data", str(data), "--out", str(out), "--preset", "tiny", "--steps", "2", "--no-progress"
    )
    assert r.code == 0, r.err
    assert "step 2" in r.out
    for name in ("config.json", "model.safetensors", "stats.json", "metrics.jsonl", "summary.md", "training_state"):
        assert (out / name).exists(), name
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["stage"] == "stage1" and cfg["model"]["name"] == "tiny"
    assert cfg["data"]["window"]["image_size"] == [32, 32] and cfg["robots"]["ur5e"]["action_dim"] == 7
    assert "ur5e" in json.loads((out / "stats.json").read_text())["embodiments"]

    r = run_cli("codes", "encode", "--checkpoint", str(out), "--data", str(data))
    assert r.code == 0, r.err
    tensors, meta = load_codes(default_codes_path(out, data))
    n = meta["windows"]
    assert n == 140 and tensors["motion"].shape == (n, 13, 16) and tensors["vision"].shape == (n, 3, 13, 16)
    assert tensors["camera_mask"][:, :2].all() and not tensors["camera_mask"][:, 2].any()
    assert torch.equal(tensors["t"][:3], torch.tensor([0, 1, 2]))

    r = run_cli("learn-codes", "--resume", "--out", str(out), "--steps", "3", "--no-progress")
    assert r.code == 0, r.err
    assert "step 3" in r.out

    r = run_cli("learn-codes", "--data", str(data), "--out", str(out), "--preset", "tiny")
    _one_line(r, 2)
    assert "--resume" in r.err


@pytest.mark.parametrize(
    ("args", "code", "msg"),
    [
        (["learn-codes", "--data", "/no/such/dir"], 2, "data folder not found: /no/such/dir"),  # parse time
        (["learn-codes", "--data", "{data}", "--preset", "cpuu"], 2, "unknown preset 'cpuu'. Did you mean 'cpu'?"),
        (["learn-codes", "--data", "{data}", "--uvmc", "motion"], 2, "unknown --uvmc mode 'motion'"),
        (["learn-codes"], 2, "needs at least one --data"),
        (["learn-codes", "--resume", "--out", "{data}"], 1, "nothing to resume"),
        (["codes", "encode", "--checkpoint", "{data}", "--data", "{data}"], 1, "is not an xr1 checkpoint"),
    ],
)
def test_user_errors_are_one_line(data, args, code, msg):
    r = run_cli(*[a.format(data=data) for a in args])
    _one_line(r, code)
    assert msg in r.err


def test_a_checkpoint_of_another_stage_is_refused(data, tmp_path):
    (tmp_path / "config.json").write_text(json.dumps({"format": "xr1-checkpoint", "stage": "stage2"}))
    r = run_cli("codes", "encode", "--checkpoint", str(tmp_path), "--data", str(data))
    _one_line(r, 1)
    assert "is a stage2 checkpoint, not a stage1 one" in r.err


def test_help_names_the_default_alignment_posterior():
    r = run_cli("learn-codes", "--help")
    assert r.code == 0
    assert "channel" in r.out and "distance" in r.out


def test_tensorboard_without_the_extra_names_it_and_writes_nothing(data, tmp_path):
    pytest.importorskip("torch")
    try:
        import tensorboard  # noqa: F401

        pytest.skip("tensorboard is installed")
    except ImportError:
        pass
    out = tmp_path / "tb"
    r = run_cli(
        "learn-codes", "--data", str(data), "--out", str(out), "--preset", "tiny", "--steps", "1", "--tensorboard"
    )
    _one_line(r, 1)
    assert "pip install 'xr1cli[tensorboard]'" in r.err
    assert not (out / "config.json").exists()
