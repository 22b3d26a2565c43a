"""The dual-branch VQ-VAE that learns Unified Vision-Motion Codes (stage 1).

Vision branch: (o_t, o_{t+h}) per camera -> 13 codes -> VQ -> decoder predicts o_{t+h}.
Motion branch: action chunk -> 13 codes -> VQ -> pi0-style action expert reconstructs the chunk by flow matching,
conditioned on the codes and the state. Alignment: KL(q(z_mo) || q(z_vis)) on robot samples with a valid camera.
L_robot = L_vis + L_mo + L_align; human-video samples (``has_actions`` False) train L_vis only.

The model returns loss *sums and counts*; the training stage turns them into means (DDP-aware), so two processes
on half batches compute the same gradients as one process on the whole batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import torch
from torch import nn

from xr1cli.models.action_expert import ActionExpert
from xr1cli.models.align import alignment_kl, contrastive_alignment
from xr1cli.models.flow import euler_sample, flow_loss_terms, valid_action_mask
from xr1cli.models.layers import init_weights
from xr1cli.models.motion import MotionEncoder
from xr1cli.models.presets import Stage1Config
from xr1cli.models.quantizer import CodebookStatus, Quantized, VectorQuantizer, code_statistics
from xr1cli.models.vision import VisionDecoder, VisionEncoder, load_image_encoder, reconstruction_loss

Batch = dict[str, object]


@dataclass
class Stage1Output:
    terms: dict[str, tuple[torch.Tensor, torch.Tensor, float]] = field(
        default_factory=dict
    )  # name -> (sum, count, weight)
    metrics: dict[str, float] = field(default_factory=dict)
    motion: Quantized | None = None  # (B, N, C)
    vision: Quantized | None = None  # (B, K, N, C)
    motion_z: torch.Tensor | None = None  # (B, N, C) encoder output before quantization
    vision_z: torch.Tensor | None = None  # (B, K, N, C)


class UVMCModel(nn.Module):
    def __init__(self, cfg: Stage1Config) -> None:
        super().__init__()
        self.cfg = cfg
        q = cfg.quantizer
        n, c, d = cfg.n_codes, q.dim, cfg.max_dim
        self.vision_encoder = VisionEncoder(cfg.vision, n, c) if cfg.has_vision else None
        self.vision_decoder = VisionDecoder(cfg.vision, n, c) if cfg.has_vision else None
        self.motion_encoder = MotionEncoder(cfg.motion, d, cfg.chunk, n, c) if cfg.has_motion else None
        self.motion_decoder = ActionExpert(cfg.expert, d, cfg.chunk, n, c) if cfg.has_motion else None
        separate = q.codebook == "separate" and cfg.uvmc == "both"
        self.quantizer = VectorQuantizer(q.entries, c, q.normalize)
        self.vision_quantizer = VectorQuantizer(q.entries, c, q.normalize) if separate else None
        # Training forward passes so far: drives the quantizer warm-up; a buffer so --resume restores it.
        self.register_buffer("steps_seen", torch.tensor(0, dtype=torch.int64))
        for m in (self.vision_encoder, self.vision_decoder, self.motion_encoder, self.motion_decoder):
            if m is not None:
                init_weights(m)
        if cfg.vision.pretrained and self.vision_encoder is not None:
            load_image_encoder(self.vision_encoder.image, Path(cfg.vision.pretrained))

    def codebook_status(self) -> CodebookStatus:
        return CodebookStatus(self.cfg.quantizer.warmup_steps, int(self.steps_seen))

    @property
    def vq_vision(self) -> VectorQuantizer:
        return self.vision_quantizer if self.vision_quantizer is not None else self.quantizer

    # -- encoding -------------------------------------------------------------------------------------------

    def vision_codes(self, batch: Batch) -> torch.Tensor:
        """Continuous vision codes z (B, K, N, C) of every camera slot."""
        assert self.vision_encoder is not None
        img_t, img_h = batch["image_t"], batch["image_h"]
        b, k = img_t.shape[:2]
        return self.vision_encoder(img_t.flatten(0, 1), img_h.flatten(0, 1)).unflatten(0, (b, k))

    def motion_codes(self, batch: Batch) -> torch.Tensor:
        """Continuous motion codes z (B, N, C)."""
        assert self.motion_encoder is not None
        return self.motion_encoder(batch["actions"])

    def quantize_vision(self, z: torch.Tensor, batch: Batch, passthrough: bool = False) -> Quantized:
        return self.vq_vision(z, batch["camera_mask"][:, :, None].expand(z.shape[:3]), passthrough)

    def quantize_motion(self, z: torch.Tensor, batch: Batch, passthrough: bool = False) -> Quantized:
        return self.quantizer(z, batch["has_actions"][:, None].expand(z.shape[:2]), passthrough)

    def encode_vision(self, batch: Batch) -> tuple[torch.Tensor, Quantized]:
        """(z, quantized) of shape (B, K, N, C)."""
        z = self.vision_codes(batch)
        return z, self.quantize_vision(z, batch)

    def encode_motion(self, batch: Batch) -> tuple[torch.Tensor, Quantized]:
        """(z, quantized) of shape (B, N, C)."""
        z = self.motion_codes(batch)
        return z, self.quantize_motion(z, batch)

    @torch.no_grad()
    def _init_codebooks(self, z_v: torch.Tensor | None, z_m: torch.Tensor | None, batch: Batch) -> None:
        """Data-dependent codebook init on the first training batch (``quantizer.init = "data"``)."""
        pools: dict[int, list[torch.Tensor]] = {}
        if z_v is not None:
            rows = z_v[batch["camera_mask"]].flatten(0, 1)
            pools.setdefault(id(self.vq_vision), []).append(rows)
        if z_m is not None:
            pools.setdefault(id(self.quantizer), []).append(z_m[batch["has_actions"]].flatten(0, 1))
        for vq in {id(q): q for q in (self.quantizer, self.vq_vision)}.values():
            if id(vq) in pools and not bool(vq.initialized):
                vq.init_from_data(torch.cat(pools[id(vq)]))

    @torch.no_grad()
    def encode(self, batch: Batch) -> dict[str, torch.Tensor]:
        """The stage-1 codes of a batch (quantized vectors and entry indices), for stage-2 targets."""
        out: dict[str, torch.Tensor] = {}
        if self.motion_encoder is not None:
            _, qm = self.encode_motion(batch)
            out["motion"], out["motion_index"] = qm.z_e, qm.indices
        if self.vision_encoder is not None:
            _, qv = self.encode_vision(batch)
            out["vision"], out["vision_index"] = qv.z_e, qv.indices
        return out

    @torch.no_grad()
    def decode_actions(
        self, codes: torch.Tensor, state: torch.Tensor, noise: torch.Tensor, dim_mask: torch.Tensor
    ) -> torch.Tensor:
        """Reconstruct an action chunk (B, T, D) from quantized motion codes (B, N, C) by Euler integration.

        ``dim_mask`` (B, D): padded dims stay zero, as they always are in training, so they cannot move the valid
        ones."""
        assert self.motion_decoder is not None
        dec = self.motion_decoder
        dims = dim_mask[:, None, :].to(noise.dtype)
        return euler_sample(lambda x, t: dec(x, t, state, codes), noise, self.cfg.expert.flow_steps, dims)

    # -- training -------------------------------------------------------------------------------------------

    def forward(
        self, batch: Batch, noise: torch.Tensor, time: torch.Tensor, keep: torch.Tensor | None = None
    ) -> Stage1Output:
        """Loss terms of one batch.

        Args:
            batch: the window batch (see ``docs/stage1.md``).
            noise: (B, T, D) flow-matching noise; time: (B,) flow times. Given by the caller so that the
                randomness is reproducible and identical under any data-parallel split.
            keep: (B, K, P) bool, the patches of o_t the vision decoder sees (``vision.context_drop``); None: all.
        """
        cfg, out = self.cfg, Stage1Output()
        beta = cfg.quantizer.beta
        has_actions = batch["has_actions"]
        z_v = self.vision_codes(batch) if self.vision_encoder is not None else None
        z_m = self.motion_codes(batch) if self.motion_encoder is not None else None
        warm = self.training and int(self.steps_seen) < cfg.quantizer.warmup_steps
        out.metrics["codebook_active"] = float(not warm)
        if self.training:
            self.steps_seen += 1
            if cfg.quantizer.init == "data" and not warm:
                self._init_codebooks(z_v, z_m, batch)
        if z_v is not None:
            q_v = self.quantize_vision(z_v, batch, warm)
            out.vision, out.vision_z = q_v, z_v
            img_t, img_h = batch["image_t"].flatten(0, 1), batch["image_h"].flatten(0, 1)
            seen = keep.flatten(0, 1) if keep is not None and self.training else None
            pred = self.vision_decoder(img_t, q_v.z_q.flatten(0, 1), seen)
            cam = batch["camera_mask"]  # (B, K)
            rec = reconstruction_loss(pred, img_t, img_h, batch["camera_is_wrist"].flatten(), cfg.vision)
            rec = torch.where(cam.flatten(), rec, torch.zeros_like(rec))
            # the paper's Eq. (1): beta on both terms (the vision branch's own beta when one is set)
            vq = cfg.quantizer.beta_vision * (q_v.codebook_loss + q_v.commit_loss).sum(-1)  # (B, K)
            vq = torch.where(cam, vq, torch.zeros_like(vq))
            out.terms["vision_recon"] = (rec.sum(), cam.sum(), 1.0)
            out.terms["vision_vq"] = (vq.sum(), cam.sum() * cfg.n_codes, 1.0)
            usage, ppl = code_statistics(q_v.indices, cam[:, :, None].expand(q_v.indices.shape), cfg.quantizer.entries)
            out.metrics.update(vision_usage=usage, vision_perplexity=ppl)
            if cfg.quantizer.vision_usage_weight > 0 and not warm:
                out.terms["vision_usage_deficit"] = (*self._usage_deficit(z_v, cam), cfg.quantizer.vision_usage_weight)
        if z_m is not None:
            q_m = self.quantize_motion(z_m, batch, warm)
            out.motion, out.motion_z = q_m, z_m
            valid = valid_action_mask(batch["action_time_mask"], batch["dim_mask"], has_actions)
            dec, state = self.motion_decoder, batch["state"]
            err, count = flow_loss_terms(lambda x, t: dec(x, t, state, q_m.z_q), batch["actions"], valid, noise, time)
            vq = beta * (q_m.codebook_loss + q_m.commit_loss).sum(-1)  # (B,)
            vq = torch.where(has_actions, vq, torch.zeros_like(vq))
            out.terms["motion_flow"] = (err, count, 1.0)
            out.terms["motion_vq"] = (vq.sum(), has_actions.sum() * cfg.n_codes, 1.0)
            rows = has_actions[:, None].expand(q_m.indices.shape)
            usage, ppl = code_statistics(q_m.indices, rows, cfg.quantizer.entries)
            out.metrics.update(motion_usage=usage, motion_perplexity=ppl)
        if out.motion is not None and out.vision is not None and cfg.align.enabled:
            s, count, weight = self._alignment(out, batch)
            # a distance posterior to entries the quantizer has not yet seeded means nothing: off in the warm-up
            out.terms["align"] = (s, count, 0.0 if warm and cfg.align.posterior == "distance" else weight)
        return out

    def _usage_deficit(self, z_v: torch.Tensor, cam: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(sum, count) of the usage deficit per (camera slot, code position) over the batch's valid rows.

        Per camera slot: over rows of all cameras, one camera's varied codes (the wrist's) would satisfy the term
        while another's (the front camera's) stayed constant."""
        slots = [k for k in range(z_v.shape[1]) if bool(cam[:, k].any())]
        total = sum((self.vq_vision.usage_deficit(z_v[:, k], cam[:, k]).sum() for k in slots), z_v.new_zeros(()))
        return total, torch.tensor(len(slots) * self.cfg.n_codes)

    def _alignment(self, out: Stage1Output, batch: Batch) -> tuple[torch.Tensor, torch.Tensor, float]:
        """The (sum, count, weight) of L_align over the robot samples with a valid camera."""
        a = self.cfg.align
        pair = batch["has_actions"][:, None] & batch["camera_mask"]
        if a.posterior == "contrastive":  # the retrieval's query (the motion entries) against continuous vision
            # z_q's forward value: the entry once the codebook is active, the encoder output in the warm-up
            motion, vision = out.motion.z_q, self.vq_vision.lookup_space(out.vision_z)
            per_cam = contrastive_alignment(motion.detach(), vision, pair, a.temperature)
            cams = pair.sum(1)
            return (per_cam.sum(1) / cams.clamp_min(1)).sum(), (cams > 0).sum(), a.weight
        if a.posterior == "distance":  # on the continuous outputs, as the quantizer looks them up
            motion, vision = self.quantizer.lookup_space(out.motion_z), self.vq_vision.lookup_space(out.vision_z)
        else:
            motion, vision = out.motion.z_q, out.vision.z_q
        target = motion.detach() if a.detach_motion else motion
        entries = self.quantizer.entries_vectors.detach()  # the alignment moves the encoders, not the codebook
        kl = alignment_kl(target, vision, pair, a.posterior, entries, a.temperature, a.reduce)
        # As the reference: the mean over a row's valid cameras, then over the rows that have any (robot
        # samples with a valid camera); human-video rows and masked cameras neither add nor dilute.
        cams = pair.sum(1)
        per_row = kl.sum(1) / cams.clamp_min(1)
        return per_row.sum(), (cams > 0).sum(), a.weight

    @torch.no_grad()
    def reseed_dead_codes(self, out: Stage1Output, batch: Batch, generator: torch.Generator) -> int:
        """Re-seed unused codebook entries from this batch's encoder outputs (``--reseed-dead-codes``)."""
        n = 0
        if self.vision_quantizer is not None:
            if out.motion_z is not None:
                n += self.quantizer.reseed_dead(
                    out.motion_z, batch["has_actions"][:, None].expand(out.motion_z.shape[:2]), generator
                )
            n += self.vision_quantizer.reseed_dead(
                out.vision_z, batch["camera_mask"][:, :, None].expand(out.vision_z.shape[:3]), generator
            )
            return n
        pools, masks = [], []
        if out.motion_z is not None:
            pools.append(out.motion_z.flatten(0, 1))
            masks.append(batch["has_actions"][:, None].expand(out.motion_z.shape[:2]).flatten())
        if out.vision_z is not None:
            pools.append(out.vision_z.flatten(0, 2))
            masks.append(batch["camera_mask"][:, :, None].expand(out.vision_z.shape[:3]).flatten())
        return self.quantizer.reseed_dead(torch.cat(pools), torch.cat(masks), generator)
