"""pi0-style flow matching for action chunks.

Convention (openpi): t = 1 is pure noise, t = 0 the data. x_t = t * eps + (1 - t) * a, the velocity target is
u = eps - a, training times t ~ Beta(1.5, 1) * 0.999 + 0.001, and inference integrates dx/dt = v from t = 1 to 0
with 10 Euler steps. Loss only on valid (time x dim) entries, so padded action dims never receive a gradient.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

VelocityFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (x_t (B, T, D), t (B,)) -> v (B, T, D)


def sample_time(n: int, alpha: float = 1.5, beta: float = 1.0) -> torch.Tensor:
    """(n,) training times from Beta(alpha, beta) * 0.999 + 0.001 (uses torch's global RNG)."""
    d = torch.distributions.Beta(torch.tensor(alpha), torch.tensor(beta))
    return d.sample((n,)) * 0.999 + 0.001


def valid_action_mask(
    action_time_mask: torch.Tensor, dim_mask: torch.Tensor, has_actions: torch.Tensor
) -> torch.Tensor:
    """(B, T, D) bool: entries that are real actions of a robot sample."""
    return action_time_mask[:, :, None] & dim_mask[:, None, :] & has_actions[:, None, None]


def noisy_actions(actions: torch.Tensor, noise: torch.Tensor, time: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(x_t, u) for actions and noise (B, T, D) at times (B,)."""
    t = time[:, None, None]
    return t * noise + (1 - t) * actions, noise - actions


def flow_loss_terms(
    velocity: VelocityFn, actions: torch.Tensor, valid: torch.Tensor, noise: torch.Tensor, time: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Summed squared velocity error over valid entries, and the number of valid entries.

    Noise and actions are zeroed on padded dims (and actions on invalid entries), so whatever a padded entry
    holds, the model never sees it; the loss ignores those entries.
    """
    dims = valid.any(dim=1, keepdim=True).to(noise.dtype)  # (B, 1, D)
    actions = torch.where(valid, actions, torch.zeros_like(actions))
    x_t, u = noisy_actions(actions, noise * dims, time)
    err = (velocity(x_t, time) - u).pow(2)
    err = torch.where(valid, err, torch.zeros_like(err))
    return err.sum(), valid.sum()


Guide = tuple[torch.Tensor, torch.Tensor]  # (actions (B, T, D), weights (B, T, 1) in [0, 1])


@torch.no_grad()
def euler_sample(
    velocity: VelocityFn,
    noise: torch.Tensor,
    steps: int = 10,
    dims: torch.Tensor | float = 1.0,
    guide: Guide | None = None,
) -> torch.Tensor:
    """Integrate from t = 1 (noise (B, T, D)) to t = 0 with ``steps`` Euler steps; returns actions (B, T, D).

    ``dims`` (B, 1, D) 0/1: padded dims are held at zero at every step, as ``flow_loss_terms`` holds them in
    training (noise and actions zeroed there), so the valid outputs never depend on padded noise.

    ``guide``: inpaint known actions (training-free, by replacement): after every step, entry (b, i) is moved a
    fraction ``weights[b, i]`` of the way to where the straight noise-to-``actions`` path is at the new time, so
    every other action is integrated in the context of those (weight 1: the result holds them exactly)."""
    x = noise * dims
    dt = -1.0 / steps
    for i in range(steps):
        t = torch.full((x.shape[0],), 1.0 + i * dt, dtype=x.dtype, device=x.device)
        x = (x + dt * velocity(x, t)) * dims
        if guide is not None:
            actions, weights = guide
            t_next = max(0.0, 1.0 + (i + 1) * dt)
            x = torch.lerp(x, (t_next * noise + (1 - t_next) * actions) * dims, weights)
    return x
