"""Inference engines: ONNX Runtime gives eager PyTorch's chunk (normalised units, the same noise) within 1e-4."""

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import xr1cli.models.policy.engine  # noqa: F401  (imported before onnxruntime: its telemetry off)
from xr1cli.errors import NotAvailableError, UsageError
from xr1cli.policy import Policy, Sampling
from xr1cli.robots.interface import Observation

pytest.importorskip("onnxruntime")

REPO = Path(__file__).resolve().parents[2]
BASES = ("xr1-sim-base", "xr1-sim-base-nouvmc")
TOLERANCE = 1e-4  # max abs difference of a chunk, normalised action units
INSTRUCTION = "put the red cube on the green pad"


def _obs(policy: Policy, embodiment: str, seed: int = 0, drop: str | None = None) -> Observation:
    rng = np.random.default_rng(seed)
    robot = policy.robots[embodiment]
    size = 96
    images = {c: rng.integers(0, 256, (size, size, 3), dtype=np.uint8) for c in robot["cameras"] if c != drop}
    arms = len(robot["arm_dofs"])
    return Observation(images, rng.uniform(-1, 1, sum(robot["arm_dofs"])), rng.uniform(0, 1, arms), 0.0)


def _chunks(policy: Policy, embodiment: str, seed: int, **kw) -> tuple[torch.Tensor, torch.Tensor]:
    """(eager, engine) chunks (1, H, max_dim) in normalised units for one observation and one noise draw."""
    obs = _obs(policy, embodiment, seed, kw.pop("drop", None))
    batch = policy.batch(obs, kw.pop("instruction", INSTRUCTION), embodiment)
    g = torch.Generator().manual_seed(seed)
    noise = torch.randn(1, policy.chunk, policy.model.cfg.max_dim, generator=g)
    with torch.inference_mode():
        return policy.model.sample(batch, noise, **kw), policy.engine.sample(batch, noise, **kw)


def _max_abs(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).abs().max())


@pytest.mark.parametrize("base", BASES)
def test_onnx_chunks_equal_eager_on_every_embodiment_of_a_shipped_base(base):
    policy = Policy.from_checkpoint(REPO / "checkpoints" / base, engine="onnx")
    assert policy.engine.name == "onnx"
    for i, embodiment in enumerate(policy.embodiment_names):  # 2 and 3 cameras, one and two arms
        eager, onnx = _chunks(policy, embodiment, seed=i)
        assert eager.abs().max() > 0.1  # a real chunk, not zeros
        assert _max_abs(eager, onnx) < TOLERANCE, embodiment


def test_onnx_equals_eager_with_a_guide_fewer_steps_a_missing_camera_and_other_instructions():
    policy = Policy.from_checkpoint(REPO / "checkpoints" / BASES[0], engine="onnx")
    h, d = policy.chunk, policy.model.cfg.max_dim
    guide = (torch.randn(1, h, d), torch.cat([torch.ones(1, 10, 1), torch.zeros(1, h - 10, 1)], dim=1))
    cases = [
        {"guide": guide},
        {"steps": 3},
        {"drop": "wrist"},  # a camera the observation lacks: a masked slot, another graph signature
        {"instruction": "open the drawer"},  # another instruction length: the same graphs (dynamic axes)
        {"instruction": "press the button, then put the red cube on the green pad"},
    ]
    for kw in cases:
        eager, onnx = _chunks(policy, "ur5e", seed=3, **dict(kw))
        assert _max_abs(eager, onnx) < TOLERANCE, kw
    signatures = {(filled, steps) for filled, _, steps in policy.engine._graphs}
    assert signatures == {((True, True), 10), ((True, True), 3), ((True, False), 10)}  # no other instruction exported


def test_predict_chunk_with_onnx_matches_eager_in_robot_units():
    path = REPO / "checkpoints" / BASES[0]
    eager, onnx = Policy.from_checkpoint(path), Policy.from_checkpoint(path, engine="onnx")
    obs = _obs(eager, "ur5e_dual", 5)
    for sampling in (Sampling(), Sampling(0.0, 4)):
        a = eager.predict_chunk(obs, INSTRUCTION, "ur5e_dual", seed=11, sampling=sampling)
        b = onnx.predict_chunk(obs, INSTRUCTION, "ur5e_dual", seed=11, sampling=sampling)
        assert a.shape == b.shape == (50, 14)
        assert np.abs(a - b).max() < 1e-3  # [rad]: 1e-4 normalised units times the action std
        assert not np.array_equal(a, eager.predict_chunk(obs, INSTRUCTION, "ur5e_dual", seed=12))


@pytest.fixture(scope="module")
def finetuned(tmp_path_factory, stage1, single, dual) -> Path:
    """A tiny stage-2 run fine-tuned a few steps: a linear stem and an attention resampler (the bases: ResNet,
    grid pooling), trained weights other than the shipped ones."""
    from tests.cli.helpers import run_cli

    root = tmp_path_factory.mktemp("engine")
    common = ("--preset", "tiny", "--steps", "3", "--no-progress")
    r = run_cli("pretrain", "--codes", str(stage1), "--data", str(single), "--data", str(dual), "--out",
                str(root / "s2"), *common)  # fmt: skip
    assert r.code == 0, r.err
    r = run_cli("finetune", "--from", str(root / "s2"), "--data", str(single), "--out", str(root / "s3"), *common)
    assert r.code == 0, r.err
    return root / "s3"


def test_onnx_equals_eager_on_a_fine_tuned_checkpoint(finetuned):
    policy = Policy.from_checkpoint(finetuned, engine="onnx")
    assert policy.config["stage"] == "stage3"
    for seed in range(3):
        eager, onnx = _chunks(policy, "ur5e", seed)
        assert _max_abs(eager, onnx) < TOLERANCE


def test_onnx_equals_eager_with_the_regression_head(finetuned):
    import dataclasses

    from xr1cli.models.policy.model import XR1Policy

    policy = Policy.from_checkpoint(finetuned, engine="onnx")
    cfg = dataclasses.replace(policy.model.cfg, action_head="regression")
    torch.manual_seed(0)
    model = XR1Policy(cfg, policy.config["vocabulary"], pretrained=False).eval()
    regression = Policy(model, policy.config, policy.stats, torch.device("cpu"), finetuned, engine="onnx")
    eager, onnx = _chunks(regression, "ur5e", 1)
    assert _max_abs(eager, onnx) < TOLERANCE
    batch = regression.batch(_obs(regression, "ur5e", 1), INSTRUCTION, "ur5e")
    with torch.inference_mode():  # deterministic: other noise, the same chunk
        again = regression.engine.sample(batch, torch.randn(1, regression.chunk, cfg.max_dim))
    assert torch.equal(onnx, again)


def test_an_unknown_engine_or_a_missing_extra_is_one_line(finetuned, monkeypatch):
    with pytest.raises(UsageError, match="inference engine.*eager, onnx"):
        Policy.from_checkpoint(finetuned, engine="tensorrt")
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # as if the extra were not installed
    with pytest.raises(NotAvailableError, match=r"xr1cli\[onnx\]"):
        Policy.from_checkpoint(finetuned, engine="onnx")


def test_deploy_s_source_builds_the_graphs_before_a_robot_runs_and_threads_reuse_them(monkeypatch):
    """Exporting holds Python's lock for seconds: done mid-episode, it starved an emulated CAN bus's threads."""
    from xr1cli.deploy.sources import PolicySource
    from xr1cli.models.policy import engine

    policy = Policy.from_checkpoint(REPO / "checkpoints" / BASES[0], engine="onnx")
    exports = []
    real = engine._export
    monkeypatch.setattr(engine, "_export", lambda *a: exports.append(a[2]) or real(*a))
    PolicySource(policy, "ur5e")  # built before the target connects
    assert len(exports) == 1  # one graph per chunk: the prefix and every Euler step
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(threads + 1)  # deploy's reserve_core changes the count after the source exists
        eager, onnx = _chunks(policy, "ur5e", seed=4)
    finally:
        torch.set_num_threads(threads)
    assert len(exports) == 1 and len(policy.engine._sessions) == 2  # a new session, the same graph
    assert _max_abs(eager, onnx) < TOLERANCE


def test_xr1_deploy_engine_reaches_the_policy_and_an_unknown_one_is_one_line(tmp_path, monkeypatch):
    from tests.cli.helpers import run_cli

    base = str(REPO / "checkpoints" / BASES[0])
    r = run_cli("deploy", "--checkpoint", base, "--task", "press_button", "--engine", "tensorrt")
    assert r.code == 2 and "unknown inference engine 'tensorrt'" in r.err and "Traceback" not in r.err
    engines = []
    load = Policy.from_checkpoint.__func__

    def spy(cls, path, device="cpu", engine="eager"):
        engines.append(engine)
        return load(cls, path, device, engine)

    monkeypatch.setattr(Policy, "from_checkpoint", classmethod(spy))
    monkeypatch.setenv("MUJOCO_GL", "egl")
    r = run_cli("deploy", "--checkpoint", base, "--robot", "ur5e", "--task", "press_button", "--episodes", "1",
                "--videos", "0", "--out", str(tmp_path / "out"), "--engine", "onnx")  # fmt: skip
    assert r.code == 0, r.err
    assert engines == ["onnx"] and (tmp_path / "out" / "results.json").is_file()
