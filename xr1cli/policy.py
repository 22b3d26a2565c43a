"""The inference API: the only way deploy runs a trained policy (documented in ``docs/policy.md``).

::

    policy = Policy.from_checkpoint("checkpoints/finetune", device="cpu")
    chunk = policy.predict_chunk(robot.observe(), "put the red cube on the green pad", "ur5e", seed=0)
    # chunk: (policy.chunk, action_dim) float64 in robot units ([rad] joints, [0, 1] grippers)

The network input is built by :func:`xr1cli.data.preprocess.observation_inputs`, the preprocessing training
windows use, from what the checkpoint stores: each embodiment's camera slots and state layout (``robots``), the
image size and padding (``model``) and the normalization statistics (``stats.json``); no robot folder is read.
The predicted chunk is un-normalized back to robot units. The backbone runs once per chunk; its prefix
keys/values are cached across the Euler steps. Nothing here imports the training stack (``xr1cli.train``).
For one action per control step in a loop of your own, wrap a policy in ``xr1cli.ChunkedPolicy``
(``docs/python-api.md``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from xr1cli.checkpoints import POLICY_STAGES, loading, open_checkpoint
from xr1cli.data.preprocess import InputLayout, observation_inputs
from xr1cli.errors import CheckpointError, UsageError, unknown_choice
from xr1cli.robots.interface import Observation


@dataclass(frozen=True)
class Sampling:
    """How a flow policy turns noise into a chunk (docs/policy.md measures the choices).

    noise_scale: the start noise is N(0, noise_scale^2 I); 1 samples as the paper does, 0 is deterministic.
    flow_steps: Euler steps from t = 1 to 0; None: the checkpoint's (10 for every preset)."""

    noise_scale: float = 1.0
    flow_steps: int | None = None

    def to_json(self) -> dict[str, Any]:
        return {"noise_scale": self.noise_scale, "flow_steps": self.flow_steps}


PAPER_SAMPLING = Sampling()


class Policy:
    """A stage-2 or stage-3 checkpoint, ready to predict action chunks."""

    def __init__(
        self, model: Any, config: dict[str, Any], stats: Any, device: torch.device, path: Path, engine: str = "eager"
    ) -> None:
        from xr1cli.models.policy.engine import make_engine

        self.model, self.config, self.stats, self.device, self.path = model, config, stats, device, path
        self.robots: dict[str, dict[str, Any]] = config["robots"]
        self._layouts: dict[str, InputLayout] = {}
        if engine != "eager" and device.type != "cpu":
            raise UsageError(f"the {engine} engine runs on the CPU; use device cpu or the eager engine")
        self.engine = make_engine(engine, model)

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu", engine: str = "eager") -> Policy:
        """Load a stage-2 (pretrain) or stage-3 (finetune) checkpoint folder.

        ``engine``: what runs the network, ``eager`` (PyTorch) or ``onnx`` (ONNX Runtime on the CPU, extra
        ``[onnx]``; the same chunks within 1e-4, about 2x faster on one thread: docs/policy.md, "Speed").

        Raises:
            CheckpointError: not a checkpoint, or one of another stage.
            UsageError: an unknown engine. NotAvailableError: the engine's extra is not installed.
        """
        from xr1cli.data.stats import DatasetStats
        from xr1cli.models.policy.config import PolicyConfig
        from xr1cli.models.policy.engine import check_engine
        from xr1cli.models.policy.model import XR1Policy

        check_engine(engine)  # before the weights load: a typo answers at once

        ck = open_checkpoint(path)
        if ck.stage not in POLICY_STAGES:
            raise CheckpointError(f"{path} is a {ck.stage} checkpoint, not a policy (stage2 or stage3) one")
        with loading(path):  # a damaged config.json, weights or stats.json: one CheckpointError line
            cfg = PolicyConfig.from_dict(ck.config["model"], path)
            model = XR1Policy(cfg, ck.config["vocabulary"], pretrained=False)
            model.load_state_dict(ck.weights())
            stats = DatasetStats.from_json(ck.stats)
        dev = torch.device(device)
        return cls(model.to(dev).eval(), ck.config, stats, dev, Path(path), engine)

    @property
    def embodiment_names(self) -> tuple[str, ...]:
        """The embodiments this policy was trained on (and can drive)."""
        return tuple(sorted(self.robots))

    @property
    def chunk(self) -> int:
        """H, the number of actions per predicted chunk."""
        return self.model.cfg.chunk

    def action_dim(self, embodiment: str) -> int:
        return int(self._robot(embodiment)["action_dim"])

    def _robot(self, embodiment: str) -> dict[str, Any]:
        if embodiment not in self.robots:
            raise unknown_choice("embodiment for this policy", embodiment, self.robots)
        return self.robots[embodiment]

    def layout(self, embodiment: str) -> InputLayout:
        """How this embodiment's observations become network inputs (stored in the checkpoint)."""
        if embodiment not in self._layouts:
            with loading(self.path):  # a config.json whose robots entry lacks a field: one CheckpointError line
                self._layouts[embodiment] = InputLayout.from_config(embodiment, self._robot(embodiment))
        return self._layouts[embodiment]

    def prepare(self, embodiment: str) -> None:
        """Do an engine's one-off work for ``embodiment`` now: predict one chunk of a blank observation.

        ``onnx`` exports and optimises its graph here (~2-3 s of CPU and of the interpreter lock): done while a
        robot runs, it starved an emulated CAN bus's threads until the motors reported a lost link. Deploy calls
        it before the robot connects; eager has nothing to prepare."""
        if self.engine.name == "eager":
            return
        robot = self._robot(embodiment)
        size = self.model.cfg.image.image_size
        dofs = robot.get("arm_dofs") or []
        blank = Observation(
            {c: np.zeros((size, size, 3), np.uint8) for c in robot["cameras"]},
            np.zeros(sum(dofs) + int(robot.get("free_values", 0))),
            np.zeros(len(dofs)),
            0.0,
        )
        self.predict_chunk(blank, "", embodiment, seed=0)

    def batch(self, observation: Observation, instruction: str, embodiment: str) -> dict[str, Any]:
        """The one-sample network input for an observation (exposed for tests and analysis)."""
        cfg = self.model.cfg
        size = cfg.image.image_size
        inputs = observation_inputs(observation, self.layout(embodiment), self.stats, (size, size), cfg.max_dim)
        return {**{k: v.to(self.device) for k, v in inputs.items()}, "instruction": [instruction]}

    @torch.inference_mode()
    def predict_chunk(
        self,
        observation: Observation,
        instruction: str,
        embodiment: str,
        seed: int | None = None,
        sampling: Sampling = PAPER_SAMPLING,
        guide: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """(H, action_dim) float64 actions in robot units; the same seed gives the same chunk.

        ``sampling``: how a flow policy integrates its chunk (a regression policy ignores it).
        ``guide``: (actions (n, action_dim) in robot units, weights (n,) in [0, 1]) for the chunk's first n <= H
        entries, e.g. the previous chunk's actions not yet executed: the chunk is inpainted around them (weight 1:
        kept exactly; :func:`xr1cli.models.flow.euler_sample`)."""
        cfg = self.model.cfg
        batch = self.batch(observation, instruction, embodiment)
        rng = np.random.default_rng(seed)
        noise = torch.from_numpy(rng.standard_normal((1, cfg.chunk, cfg.max_dim), dtype=np.float32))
        noise = noise * sampling.noise_scale
        dim = self.action_dim(embodiment)
        guide_t = None if guide is None else self._guide(guide, embodiment)
        actions = self.engine.sample(batch, noise.to(self.device), sampling.flow_steps, guide_t)[0, :, :dim]
        return self.stats.unnormalize(embodiment, "action", actions.double().cpu().numpy())

    def _guide(self, guide: tuple[np.ndarray, np.ndarray], embodiment: str) -> tuple[torch.Tensor, torch.Tensor]:
        """A guide in robot units -> normalized (1, H, max_dim) actions and (1, H, 1) weights (0 past its end)."""
        cfg, dim = self.model.cfg, self.action_dim(embodiment)
        actions, weights = np.asarray(guide[0], dtype=np.float64), np.asarray(guide[1], dtype=np.float64)
        n = len(actions)
        if actions.shape != (n, dim) or weights.shape != (n,) or n > cfg.chunk:
            raise ValueError(f"a guide is (n <= {cfg.chunk}, {dim}) actions and (n,) weights, got {actions.shape}")
        a = np.zeros((1, cfg.chunk, cfg.max_dim), dtype=np.float32)
        w = np.zeros((1, cfg.chunk, 1), dtype=np.float32)
        a[0, :n, :dim] = self.stats.normalize(embodiment, "action", actions)
        w[0, :n, 0] = np.clip(weights, 0.0, 1.0)
        return torch.from_numpy(a).to(self.device), torch.from_numpy(w).to(self.device)
