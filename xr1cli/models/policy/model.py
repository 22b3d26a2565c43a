"""The XR-1 policy pi(l, o) -> action chunk: observation backbone + [ZMO]/[ZVIS] heads + flow-matching expert.

Losses (sums and counts, like stage 1, so the stage turns them into DDP-aware means):

- ``uvmc_motion``: masked MSE between the [ZMO] outputs (projected to the code dim) and the frozen stage-1
  quantized motion codes, on samples with actions;
- ``uvmc_vision``: the same for [ZVIS] and the vision codes of each valid camera;
- ``action``: flow matching on the valid (time x dim) entries of the chunk (padded dims never count), or with
  ``action_head = "regression"`` the L1 error of one deterministic pass (ACT-style) on the same entries.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import torch
from torch import nn

from xr1cli.models.flow import Guide, euler_sample, flow_loss_terms, valid_action_mask
from xr1cli.models.layers import init_weights
from xr1cli.models.policy.backbone import BackboneOutput, ObservationBackbone
from xr1cli.models.policy.config import PolicyConfig
from xr1cli.models.policy.expert import KV, PolicyExpert

Batch = dict[str, object]


@dataclass
class PolicyOutput:
    terms: dict[str, tuple[torch.Tensor, torch.Tensor, float]] = field(default_factory=dict)  # (sum, count, weight)


class XR1Policy(nn.Module):
    def __init__(self, cfg: PolicyConfig, vocabulary: Sequence[str], pretrained: bool = True) -> None:
        super().__init__()
        self.cfg = cfg
        w = cfg.backbone.width
        self.backbone = ObservationBackbone(cfg, vocabulary, pretrained)
        self.motion_head = nn.Linear(w, cfg.code_dim) if cfg.has_motion else None
        self.vision_head = nn.Linear(w, cfg.code_dim) if cfg.has_vision else None
        self.expert = PolicyExpert(cfg.expert, cfg.max_dim, cfg.chunk, 0, cfg.code_dim, prefix_dim=w)
        for m in (self.backbone.image, self.backbone.resampler, self.backbone.state_in, self.expert):
            init_weights(m)
        for m in (self.motion_head, self.vision_head):
            if m is not None:
                init_weights(m)
        d_e, d_b = cfg.expert.transformer.depth, cfg.backbone.depth
        # decoder-only: expert layer j reads backbone layer layer_map[j]; encoder-decoder: the final output.
        self.layer_map = [max(0, round((j + 1) * d_b / d_e) - 1) for j in range(d_e)]

    def prefix(self, batch: Batch) -> tuple[BackboneOutput, KV]:
        encoded = "image_features" in batch  # a frozen stem's patch embeddings, computed once
        images = batch["image_features"] if encoded else batch["image_t"]
        out = self.backbone(images, batch["camera_mask"], batch["instruction"], batch["state"], encoded)
        if self.cfg.layout == "encoder-decoder":
            hiddens = [out.final] * len(self.layer_map)
        else:
            hiddens = [out.hiddens[i] for i in self.layer_map]
        return out, self.expert.prefix_cache(hiddens)

    def forward(
        self, batch: Batch, noise: torch.Tensor, time: torch.Tensor, targets: dict[str, torch.Tensor] | None = None
    ) -> PolicyOutput:
        """Loss terms; ``targets`` holds the stage-1 ``motion`` (B, N, C) / ``vision`` (B, K, N, C) codes, or None
        to train the action loss only."""
        cfg, res = self.cfg, PolicyOutput()
        out, kv = self.prefix(batch)
        has_actions = batch["has_actions"]
        if targets is not None and self.motion_head is not None and "motion" in targets:
            pred = self.motion_head(out.final[:, out.motion])  # (B, N, C)
            err = (pred - targets["motion"]).pow(2).sum(dim=(1, 2))
            err = torch.where(has_actions, err, torch.zeros_like(err))
            res.terms["uvmc_motion"] = (err.sum(), has_actions.sum() * cfg.n_codes * cfg.code_dim, cfg.weights.motion)
        if targets is not None and self.vision_head is not None and "vision" in targets:
            cam = batch["camera_mask"][:, out.slots]
            b, k = cam.shape
            pred = self.vision_head(out.final[:, out.vision]).view(b, k, cfg.n_codes, cfg.code_dim)
            err = (pred - targets["vision"][:, out.slots]).pow(2).sum(dim=(2, 3))
            err = torch.where(cam, err, torch.zeros_like(err))
            res.terms["uvmc_vision"] = (err.sum(), cam.sum() * cfg.n_codes * cfg.code_dim, cfg.weights.vision)
        valid = valid_action_mask(batch["action_time_mask"], batch["dim_mask"], has_actions)
        state = batch["state"]
        actions = batch["actions"]
        if cfg.action_head == "regression":
            err = (self._regress(state, kv, out.valid, actions) - actions).abs()
            err, count = torch.where(valid, err, torch.zeros_like(err)).sum(), valid.sum()
        else:
            err, count = flow_loss_terms(
                lambda x, t: self.expert.velocity(x, t, state, kv, out.valid), actions, valid, noise, time
            )
        res.terms["action"] = (err, count, cfg.weights.action)
        return res

    def _regress(
        self, state: torch.Tensor, kv: KV, valid: torch.Tensor, like: torch.Tensor, mask: torch.Tensor | None = None
    ) -> torch.Tensor:
        """The regression head: -v(x = 0, t = 1). A flow model's velocity there is E[eps - a | eps = 0] = -E[a],
        so the same expert (and a stage-1 motion decoder's weights) serves both heads."""
        zeros = torch.zeros_like(like)
        ones = torch.ones(like.shape[0], dtype=like.dtype, device=like.device)
        return -self.expert.velocity(zeros, ones, state, kv, valid, mask)

    @torch.no_grad()
    def sample(
        self, batch: Batch, noise: torch.Tensor, steps: int | None = None, guide: Guide | None = None
    ) -> torch.Tensor:
        """Actions (B, T, D) from noise (B, T, D): the backbone runs once, then ``steps`` Euler steps t = 1 -> 0.

        ``batch`` needs image_t, camera_mask, instruction, state (and dim_mask to zero padded dims). The result is
        in normalized action units. ``guide``: actions to inpaint (:func:`~xr1cli.models.flow.euler_sample`; the
        regression head, which has no integration to steer, blends them into its one pass).
        """
        out, kv = self.prefix(batch)
        mask = self.expert.attention_mask(out.valid)
        return self.integrate(
            lambda x, t: self.expert.velocity(x, t, batch["state"], kv, out.valid, mask), batch, noise, steps, guide
        )

    @torch.no_grad()
    def integrate(
        self,
        velocity: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
        batch: Batch,
        noise: torch.Tensor,
        steps: int | None = None,
        guide: Guide | None = None,
    ) -> torch.Tensor:
        """:meth:`sample` after the prefix: ``velocity(x_t, t)`` is the expert on this batch's cached prefix.

        Shared by every inference engine (``xr1cli.models.policy.engine``), so an engine that computes the same
        velocity gives the same chunk: the Euler loop, the guide and the padded dims are this code."""
        steps = steps or self.cfg.expert.flow_steps
        dims = batch["dim_mask"][:, None, :].to(noise.dtype) if "dim_mask" in batch else 1.0
        if self.cfg.action_head == "regression":  # deterministic: the noise is not used; -v(x = 0, t = 1)
            ones = torch.ones(noise.shape[0], dtype=noise.dtype, device=noise.device)
            x = -velocity(torch.zeros_like(noise), ones) * dims
            if guide is not None:
                x = torch.lerp(x, guide[0] * dims, guide[1])
        else:
            x = euler_sample(velocity, noise, steps, dims, guide)
        return x * dims
