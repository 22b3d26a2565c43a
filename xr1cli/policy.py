"""The inference API: the only way deploy runs a trained policy (documented in ``docs/policy.md``).

::

    policy = Policy.from_checkpoint("checkpoints/finetune", device="cpu")
    chunk = policy.predict_chunk(robot.observe(), "put the red cube on the green pad", "ur5e", seed=0)
    # chunk: (policy.chunk, action_dim) float64 in robot units ([rad] joints, [0, 1] grippers)

Everything the network needs is done here: camera images are placed in the checkpoint's camera slots and resized
to the trained size, the state comes from ``observation.state(description)`` and is normalized with the
checkpoint's statistics, and the predicted chunk is un-normalized back to robot units. The backbone runs once per
chunk; its prefix keys/values are cached across the Euler steps.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from xr1cli.errors import CheckpointError, UsageError, unknown_choice
from xr1cli.robots.interface import Observation


class Policy:
    """A stage-2 or stage-3 checkpoint, ready to predict action chunks."""

    def __init__(self, model: Any, config: dict[str, Any], stats: Any, device: torch.device, path: Path) -> None:
        self.model, self.config, self.stats, self.device, self.path = model, config, stats, device, path
        self.robots: dict[str, dict[str, Any]] = config["robots"]
        self._descriptions: dict[str, Any] = {}

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu") -> Policy:
        """Load a stage-2 (pretrain) or stage-3 (finetune) checkpoint folder.

        Raises:
            CheckpointError: not a checkpoint, or one of another stage.
        """
        from xr1cli.data.stats import DatasetStats
        from xr1cli.models.policy.config import PolicyConfig
        from xr1cli.models.policy.model import XR1Policy
        from xr1cli.train.checkpoint import loading, open_checkpoint
        from xr1cli.train.stage2 import POLICY_STAGES

        ck = open_checkpoint(path)
        if ck.stage not in POLICY_STAGES:
            raise CheckpointError(f"{path} is a {ck.stage} checkpoint, not a policy (stage2 or stage3) one")
        with loading(path):  # a damaged config.json, weights or stats.json: one CheckpointError line
            cfg = PolicyConfig.from_dict(ck.config["model"])
            model = XR1Policy(cfg, ck.config["vocabulary"], pretrained=False)
            model.load_state_dict(ck.weights())
            stats = DatasetStats.from_json(ck.stats)
        dev = torch.device(device)
        return cls(model.to(dev).eval(), ck.config, stats, dev, Path(path))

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

    def _description(self, embodiment: str) -> Any:
        if embodiment not in self._descriptions:
            from xr1cli.robots.description import load_robot

            self._descriptions[embodiment] = load_robot(embodiment)
        return self._descriptions[embodiment]

    def batch(self, observation: Observation, instruction: str, embodiment: str) -> dict[str, Any]:
        """The one-sample network input for an observation (exposed for tests and analysis)."""
        cfg = self.model.cfg
        robot = self._robot(embodiment)
        size = cfg.image.image_size
        k = len(robot["cameras"])  # slots past the embodiment's are always masked: leaving them out is exact
        images = torch.zeros(1, k, 3, size, size)
        mask = torch.zeros(1, k, dtype=torch.bool)
        for slot, cam in enumerate(robot["cameras"]):
            img = observation.images.get(cam)
            if img is None:
                continue  # a missing camera: zero image, masked, as in training
            if img.shape[:2] != (size, size):
                img = cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA)
            images[0, slot] = torch.from_numpy(np.ascontiguousarray(img)).permute(2, 0, 1).float() / 127.5 - 1.0
            mask[0, slot] = True
        if "arm_dofs" in robot:  # the checkpoint knows the layout: no robot folder needed
            raw = observation.state_of_arms(robot["arm_dofs"])
        else:  # checkpoints written before the layout was stored
            raw = observation.state(self._description(embodiment))
        dim = robot["action_dim"]
        if raw.shape != (len(robot["state_names"]),):
            raise UsageError(f"observation state has {raw.shape[0]} values, '{embodiment}' has {dim}")
        state = torch.zeros(1, cfg.max_dim)
        state[0, : raw.shape[0]] = torch.from_numpy(self.stats.normalize(embodiment, "state", raw).astype(np.float32))
        dim_mask = torch.zeros(1, cfg.max_dim, dtype=torch.bool)
        dim_mask[0, :dim] = True
        anchor = torch.zeros(1, cfg.max_dim)
        names = (tuple(robot["state_names"]), tuple(robot["action_names"]))
        anchor[0, :dim] = torch.from_numpy(self.stats.action_anchor(embodiment, *names, raw).astype(np.float32))
        return {
            "action_anchor": anchor.to(self.device),
            "image_t": images.to(self.device),
            "camera_mask": mask.to(self.device),
            "instruction": [instruction],
            "state": state.to(self.device),
            "dim_mask": dim_mask.to(self.device),
        }

    @torch.inference_mode()
    def predict_chunk(
        self, observation: Observation, instruction: str, embodiment: str, seed: int | None = None
    ) -> np.ndarray:
        """(H, action_dim) float64 actions in robot units; the same seed gives the same chunk."""
        cfg = self.model.cfg
        batch = self.batch(observation, instruction, embodiment)
        rng = np.random.default_rng(seed)
        noise = torch.from_numpy(rng.standard_normal((1, cfg.chunk, cfg.max_dim), dtype=np.float32))
        actions = self.model.sample(batch, noise.to(self.device))[0, :, : self.action_dim(embodiment)]
        return self.stats.unnormalize(embodiment, "action", actions.double().cpu().numpy())
