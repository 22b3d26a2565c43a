"""Synthetic episodes for the data tests: random images, smooth joint trajectories."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from xr1cli.data.episode import EpisodeMeta, EpisodeWriter

JOINTS = ("j1", "j2", "j3", "j4", "j5", "j6", "gripper")


def robot_meta(
    embodiment: str = "ur5e", dim: int = 7, cameras: tuple[str, ...] = ("front", "wrist"), **kw
) -> EpisodeMeta:
    names = tuple(f"q{i}" for i in range(dim))
    fields = dict(
        embodiment=embodiment,
        task="pick_place",
        instruction="put the red cube on the green pad",
        seed=3,
        fps=20.0,
        source="scripted",
        cameras=cameras,
        state_names=names,
        action_names=names,
    )
    fields.update(kw)
    return EpisodeMeta(**fields)


def human_meta(**kw) -> EpisodeMeta:
    fields = dict(
        embodiment="human",
        task="video",
        instruction="open the drawer",
        seed=0,
        fps=20.0,
        source="human-video",
        cameras=("ego",),
    )
    fields.update(kw)
    return EpisodeMeta(**fields)


def trajectory(n: int, dim: int, seed: int = 0, offset: float = 0.0) -> np.ndarray:
    """(n, dim) smooth joint trajectory [rad]."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None] / 20.0
    return offset + np.sin(t * rng.uniform(0.5, 2.0, dim) + rng.uniform(0, 6, dim)) * rng.uniform(0.1, 1.0, dim)


def images(
    rng: np.random.Generator, cameras: tuple[str, ...], size: tuple[int, int] = (48, 64)
) -> dict[str, np.ndarray]:
    """Smooth random images (JPEG-friendly): a low-resolution noise field upsampled."""
    import cv2

    out = {}
    for cam in cameras:
        small = rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)
        out[cam] = cv2.resize(small, (size[1], size[0]), interpolation=cv2.INTER_LINEAR)
    return out


def write_episode(
    out_dir: Path,
    meta: EpisodeMeta,
    n: int = 30,
    seed: int = 0,
    name: str | None = None,
    success: bool = True,
    size: tuple[int, int] = (48, 64),
    offset: float = 0.0,
) -> Path:
    """Write one synthetic episode; state = trajectory, action = trajectory shifted by one frame."""
    rng = np.random.default_rng(seed)
    dim = len(meta.state_names)
    traj = trajectory(n + 1, dim, seed, offset) if dim else None
    with EpisodeWriter(out_dir, meta, name=name, require_robot=False) as w:
        for i in range(n):
            state = traj[i] if traj is not None else None
            action = traj[i + 1] if traj is not None else None
            ee = {"arm": np.array([0.5, 0.0, 0.2 + 0.01 * i, 1.0, 0.0, 0.0, 0.0])} if dim else None
            w.add_step(images(rng, meta.cameras, size), state, action, ee)
        return w.finish(success=success)
