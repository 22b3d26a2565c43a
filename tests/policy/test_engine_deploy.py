"""Deploy with the ONNX engine: the same episodes as eager PyTorch, seed by seed, in simulation."""

from pathlib import Path

import numpy as np
import pytest

import xr1cli.models.policy.engine  # noqa: F401  (imported before onnxruntime: its telemetry off)
from xr1cli.policy import Policy

pytest.importorskip("onnxruntime")

BASE = Path(__file__).resolve().parents[2] / "checkpoints" / "xr1-sim-base"


class Recording:
    """A PolicySource's policy that keeps the first chunk of every episode (its observation is the reset's)."""

    def __init__(self, policy: Policy) -> None:
        self.policy, self.chunks = policy, []
        self.chunk = policy.chunk

    def predict_chunk(self, *args, **kwargs) -> np.ndarray:
        out = self.policy.predict_chunk(*args, **kwargs)
        if kwargs["seed"] % 100_003 == 0:  # PolicySource: seed = episode seed * 100_003 + the episode's call
            self.chunks.append(out)
        return out


def _deploy(engine: str, tmp: Path, seeds: int) -> tuple[list[tuple], list[np.ndarray]]:
    from xr1cli.deploy.evaluate import DeployConfig, evaluate
    from xr1cli.deploy.sources import PolicySource
    from xr1cli.deploy.targets import sim_target

    policy = Recording(Policy.from_checkpoint(BASE, engine=engine))
    source = PolicySource(policy, "ur5e")
    config = DeployConfig(task="press_button", episodes=seeds, seed=100_000, out=tmp / engine, videos=0,
                          save_rollouts=False)  # fmt: skip
    cameras = tuple(policy.policy.robots["ur5e"]["cameras"])
    with sim_target("ur5e", "press_button", camera_size=(96, 96), cameras=cameras, perturb=()) as target:
        results = evaluate(target.robot, target.scene, source, config, source_label=engine, backend="sim")
    per_seed = [(e.seed, e.success, e.steps, e.stopped_by) for e in results.episodes]
    return per_seed, policy.chunks


@pytest.mark.slow  # ~45 s: six episodes in simulation
def test_deploy_with_onnx_gives_eager_s_episodes_seed_by_seed(tmp_path):
    eager, eager_chunks = _deploy("eager", tmp_path, 3)
    onnx, onnx_chunks = _deploy("onnx", tmp_path, 3)
    assert onnx == eager  # success, steps and how each episode ended, per seed
    assert len(onnx_chunks) == len(eager_chunks) == 4  # the warm-up chunk, then one per episode
    # [rad] (1e-4 normalised units times the action std). Later chunks see observations that the closed loop
    # has moved by float32 rounding, amplified over the episode: those are compared by the episodes' outcome.
    for a, b in zip(eager_chunks, onnx_chunks, strict=True):
        assert np.abs(a - b).max() < 1e-3
