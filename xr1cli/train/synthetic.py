"""Synthetic stage-1 windows: moving squares whose motion is the action chunk, so codes have something to learn.

Each window has a direction (its "phase", 0..3) and a task (square colour). The external camera shows a square
moving by the chunk's displacement between o_t and o_{t+h}; the wrist camera shows the mirrored scene. Actions
are the square's trajectory (dims 0-1) plus smooth functions of it, zero past the embodiment's dims. Some
windows are human video (no actions), some miss their wrist camera, some end early (episode end).

Batches follow the window-dataset contract of ``xr1cli.data`` exactly (see ``docs/stage1.md``).
"""

from __future__ import annotations

import numpy as np
import torch

from xr1cli.sample_layout import CHUNK, MAX_DIM

DIRECTIONS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
COLORS = np.array([[1.0, -0.6, -0.6], [-0.6, 1.0, -0.6], [-0.6, -0.6, 1.0]])
EMBODIMENTS = (("synth_arm", 7), ("synth_biarm", 14))


class SyntheticWindows(torch.utils.data.Dataset):
    """A deterministic map-style dataset: item i depends only on (seed, i)."""

    def __init__(
        self,
        n: int = 512,
        image_size: int = 32,
        chunk: int = CHUNK,
        max_dim: int = MAX_DIM,
        cameras: int = 2,
        seed: int = 0,
        human_fraction: float = 0.15,
        missing_camera_fraction: float = 0.1,
        n_tasks: int = 3,
    ) -> None:
        self.n, self.size, self.chunk, self.max_dim, self.cameras = n, image_size, chunk, max_dim, cameras
        self.seed, self.human, self.missing, self.n_tasks = seed, human_fraction, missing_camera_fraction, n_tasks

    def __len__(self) -> int:
        return self.n

    def labels(self, i: int) -> tuple[int, int]:
        """(task, phase) of window i."""
        rng = np.random.default_rng([self.seed, i])
        return int(rng.integers(self.n_tasks)), int(rng.integers(len(DIRECTIONS)))

    def _square(self, center: np.ndarray, color: np.ndarray, side: int) -> np.ndarray:
        img = np.full((3, self.size, self.size), -1.0, dtype=np.float32)
        c = np.clip((center * self.size).astype(int), side // 2, self.size - side // 2 - 1)
        lo = c - side // 2
        img[:, lo[1] : lo[1] + side, lo[0] : lo[0] + side] = color[:, None, None]
        return img

    def __getitem__(self, i: int) -> dict[str, object]:
        task, phase = self.labels(i)
        rng = np.random.default_rng([self.seed, i, 1])
        emb, dim = EMBODIMENTS[i % len(EMBODIMENTS)]
        p0 = rng.uniform(0.3, 0.7, size=2)
        speed = rng.uniform(0.15, 0.25)
        s = np.linspace(0.0, 1.0, self.chunk)[:, None]
        traj = p0 + DIRECTIONS[phase] * speed * (3 * s**2 - 2 * s**3)  # (T, 2) smooth start and stop
        acts = np.zeros((self.chunk, self.max_dim), dtype=np.float32)
        feats = [traj[:, 0], traj[:, 1]] + [np.sin((k + 1) * traj[:, k % 2] * np.pi) for k in range(dim - 2)]
        acts[:, :dim] = (np.stack(feats, 1) - 0.5) * 2
        state = np.zeros(self.max_dim, dtype=np.float32)
        state[:dim] = acts[0, :dim] + rng.normal(0, 0.01, dim)
        time_mask = np.ones(self.chunk, dtype=bool)
        if rng.random() < 0.2:
            end = int(rng.integers(self.chunk // 2, self.chunk))
            time_mask[end:] = False
            acts[end:] = 0.0
        dim_mask = np.zeros(self.max_dim, dtype=bool)
        dim_mask[:dim] = True
        has_actions = rng.random() >= self.human
        if not has_actions:
            acts[:], state[:], time_mask[:], dim_mask[:] = 0.0, 0.0, False, False
        side = max(3, self.size // 6)
        end_pos = traj[-1] if time_mask.all() else traj[int(time_mask.sum()) - 1]
        ext_t, ext_h = self._square(p0, COLORS[task], side), self._square(end_pos, COLORS[task], side)
        image_t = np.zeros((self.cameras, 3, self.size, self.size), dtype=np.float32)
        image_h = np.zeros_like(image_t)
        image_t[0], image_h[0] = ext_t, ext_h
        cam_mask = np.zeros(self.cameras, dtype=bool)
        cam_mask[0] = True
        wrist = np.zeros(self.cameras, dtype=bool)
        if self.cameras > 1:
            wrist[1] = True
            if rng.random() >= self.missing:
                cam_mask[1] = True
                image_t[1], image_h[1] = ext_t[:, :, ::-1], ext_h[:, :, ::-1]
        return {
            "image_t": torch.from_numpy(image_t),
            "image_h": torch.from_numpy(image_h),
            "camera_mask": torch.from_numpy(cam_mask),
            "camera_is_wrist": torch.from_numpy(wrist),
            "state": torch.from_numpy(state),
            "actions": torch.from_numpy(acts),
            "action_time_mask": torch.from_numpy(time_mask),
            "dim_mask": torch.from_numpy(dim_mask),
            "state_mask": torch.from_numpy(dim_mask.copy()),  # the state holds the action's values here
            "has_actions": torch.tensor(bool(has_actions)),
            "instruction": f"move the square {['right', 'down', 'left', 'up'][phase]}",
            "embodiment": emb,
            "dataset": torch.tensor(0, dtype=torch.int64),
        }


def collate(samples: list[dict[str, object]]) -> dict[str, object]:
    """Stack tensors; keep strings as lists (the window-dataset batch contract)."""
    out: dict[str, object] = {}
    for key, first in samples[0].items():
        out[key] = (
            torch.stack([s[key] for s in samples]) if isinstance(first, torch.Tensor) else [s[key] for s in samples]
        )
    return out


def synthetic_batch(batch_size: int = 4, image_size: int = 32, seed: int = 0, **kw: object) -> dict[str, object]:
    """One collated batch of synthetic windows."""
    ds = SyntheticWindows(n=batch_size, image_size=image_size, seed=seed, **kw)
    return collate([ds[i] for i in range(batch_size)])
