"""Linear-probe statistics of features grouped by episode: how much they vary with the scene, and how linearly
they encode a per-episode target (``benchmarks/backbone_probe.py``).

Features are (E episodes, F frames, D dims); a target is one (T,) vector per episode (where an object lies).

- :func:`between_episode_fraction`: the share of the features' total variance that lies between episodes, the
  one-way ANOVA variance components summed over dimensions. The plain ratio of the episode means' variance to the
  total would credit i.i.d. per-frame noise with 1/F of its variance as "between"; the components do not.
- :func:`loeo_ridge_r2`: leave-one-episode-out ridge regression R^2 per target dimension; the ridge strength is
  chosen by an inner grouped cross-validation on the training episodes alone, so the held-out episode never
  chooses anything. A features-independent-of-the-target probe scores ~0 or below (it predicts the training mean).

Pure numpy; float64 throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Ridge strengths relative to the mean eigenvalue of the training Gram matrix (trace / n): scale-free, so one
# grid fits pooled 96-d and flattened 1,000-d features alike.
RELATIVE_ALPHAS = tuple(10.0 ** np.arange(-4, 3))
INNER_FOLDS = 5
_STD_FLOOR = 1e-8  # a dimension whose training std is below this (relative to the largest) is left unscaled


def between_episode_fraction(features: np.ndarray) -> float:
    """Between-episode variance / total variance of (E, F, D) features, in [0, 1].

    sigma_b^2 = (MSB - MSW) / F and sigma_w^2 = MSW per dimension (one-way ANOVA), each summed over dimensions;
    the fraction is sum sigma_b^2 / (sum sigma_b^2 + sum sigma_w^2), clipped at 0. Constant features: 0. One
    frame per episode (F = 1) has no within-episode variance to compare with: 1 unless constant.
    """
    x = np.asarray(features, dtype=np.float64)
    e, f, _ = x.shape
    if e < 2:
        raise ValueError(f"a between-episode fraction needs at least two episodes, got {e}")
    means = x.mean(axis=1)  # (E, D)
    msb = f * ((means - means.mean(axis=0)) ** 2).sum(axis=0) / (e - 1)  # (D,)
    msw = ((x - means[:, None]) ** 2).sum(axis=(0, 1)) / (e * (f - 1)) if f > 1 else np.zeros_like(msb)
    between = max(float(((msb - msw) / f).sum()), 0.0)
    within = float(msw.sum())
    total = between + within
    scale = float((x**2).mean()) * x.shape[-1]
    if total <= 1e-12 * scale or total == 0.0:  # constant up to float rounding
        return 0.0
    return between / total


@dataclass(frozen=True)
class ProbeResult:
    r2: tuple[float, ...]  # per target dimension, over every held-out frame
    alphas: tuple[float, ...]  # per target dimension: the median relative ridge strength the inner folds chose


def _ridge_predictions(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray, alphas: np.ndarray) -> np.ndarray:
    """(len(alphas), n_test, T) ridge predictions, features z-scored and targets centred on the training rows.

    Solved in the dual (n_train x n_train Gram matrix), once eigendecomposed for every alpha: features are wider
    than the probe has frames."""
    mu, sd = x_train.mean(axis=0), x_train.std(axis=0)
    sd = np.where(sd > _STD_FLOOR * max(float(sd.max(initial=0.0)), 1e-300), sd, 1.0)
    a, b = (x_train - mu) / sd, (x_test - mu) / sd
    y_mean = y_train.mean(axis=0)
    gram = a @ a.T
    evals, vecs = np.linalg.eigh(gram)
    evals = np.clip(evals, 0.0, None)
    scale = max(float(np.trace(gram)) / len(a), 1e-12)  # all-constant features: predictions are the mean
    projected = vecs.T @ (y_train - y_mean)  # (n_train, T)
    cross = b @ a.T  # (n_test, n_train)
    preds = [cross @ (vecs @ (projected / (evals + alpha * scale)[:, None])) for alpha in alphas]
    return np.stack(preds) + y_mean


def _groups(n: int, folds: int) -> list[np.ndarray]:
    """Episode indices 0..n-1 in ``min(folds, n)`` interleaved groups (deterministic)."""
    k = min(folds, n)
    return [np.arange(i, n, k) for i in range(k)]


def _choose_alpha(x: np.ndarray, y: np.ndarray, alphas: np.ndarray) -> np.ndarray:
    """(T,) the alpha with the least inner-CV squared error per target; x (E, F, D), y (E, T)."""
    e, f, _ = x.shape
    sse = np.zeros((len(alphas), y.shape[1]))
    for held in _groups(e, INNER_FOLDS):
        train = np.setdiff1d(np.arange(e), held)
        pred = _ridge_predictions(_rows(x[train]), np.repeat(y[train], f, 0), _rows(x[held]), alphas)
        sse += ((pred - np.repeat(y[held], f, 0)) ** 2).sum(axis=1)
    return alphas[sse.argmin(axis=0)]


def _rows(x: np.ndarray) -> np.ndarray:
    return x.reshape(-1, x.shape[-1])


def loeo_ridge_r2(
    features: np.ndarray, targets: np.ndarray, alphas: tuple[float, ...] = RELATIVE_ALPHAS
) -> ProbeResult:
    """Leave-one-episode-out ridge R^2 of ``targets`` (E, T) from ``features`` (E, F, D).

    Every frame of the held-out episode is predicted by a ridge fitted on the other episodes' frames, its strength
    chosen per target by :data:`INNER_FOLDS`-fold grouped cross-validation inside those episodes. R^2 = 1 - SSE /
    SST over all held-out frames, SST about the mean target of all episodes: a probe that only knows the training
    mean scores slightly below 0.
    """
    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(targets, dtype=np.float64)
    e, f, _ = x.shape
    if y.shape[0] != e or y.ndim != 2:
        raise ValueError(f"targets must be (E={e}, T), got {y.shape}")
    if e < 3:
        raise ValueError(f"a leave-one-episode-out probe with inner folds needs at least three episodes, got {e}")
    grid = np.asarray(alphas, dtype=np.float64)
    sse = np.zeros(y.shape[1])
    chosen = []
    for held in range(e):
        train = np.delete(np.arange(e), held)
        best = _choose_alpha(x[train], y[train], grid)
        chosen.append(best)
        pred = _ridge_predictions(_rows(x[train]), np.repeat(y[train], f, 0), x[held], np.unique(best))
        # each target with its own alpha: pick the matching row of the per-alpha predictions
        rows = np.searchsorted(np.unique(best), best)
        own = pred[rows, :, np.arange(y.shape[1])].T  # (F, T)
        sse += ((own - y[held]) ** 2).sum(axis=0)
    sst = f * ((y - y.mean(axis=0)) ** 2).sum(axis=0)
    r2 = np.where(sst > 0, 1.0 - sse / np.where(sst > 0, sst, 1.0), np.nan)
    return ProbeResult(tuple(float(v) for v in r2), tuple(float(v) for v in np.median(np.stack(chosen), axis=0)))
