"""The linear-probe statistics can fail: they tell features that encode a target from features that do not."""

from __future__ import annotations

import numpy as np
import pytest

from xr1cli.models.linear_probe import between_episode_fraction, loeo_ridge_r2

EPISODES, FRAMES, DIMS = 30, 3, 40


def _targets(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-0.3, 0.3, (EPISODES, 2))  # (E, 2) an object's xy [m]


def test_features_linear_in_the_target_score_near_one() -> None:
    rng = np.random.default_rng(0)
    y = _targets(rng)
    mixing = rng.standard_normal((2, DIMS))
    x = (y @ mixing)[:, None, :] + 0.01 * rng.standard_normal((EPISODES, FRAMES, DIMS))
    result = loeo_ridge_r2(x, y)
    assert min(result.r2) > 0.95, result


def test_features_independent_of_the_target_score_at_most_zero() -> None:
    rng = np.random.default_rng(1)
    y = _targets(rng)
    x = rng.standard_normal((EPISODES, FRAMES, DIMS))  # per-episode scenes and per-frame noise, unrelated to y
    x += rng.standard_normal((EPISODES, 1, DIMS))
    result = loeo_ridge_r2(x, y)
    assert max(result.r2) < 0.1, result


def test_wider_than_the_frames_and_constant_features_score_at_most_zero() -> None:
    rng = np.random.default_rng(2)
    y = _targets(rng)
    assert max(loeo_ridge_r2(np.ones((EPISODES, FRAMES, 500)), y).r2) <= 0.0
    assert max(loeo_ridge_r2(rng.standard_normal((EPISODES, FRAMES, 500)), y).r2) < 0.1


def test_between_fraction_of_constant_features_is_zero() -> None:
    assert between_episode_fraction(np.full((EPISODES, FRAMES, DIMS), 3.7)) == 0.0


def test_between_fraction_separates_scene_from_frame_variation() -> None:
    rng = np.random.default_rng(3)
    frame_noise = rng.standard_normal((EPISODES, FRAMES, DIMS))
    scene = 5.0 * rng.standard_normal((EPISODES, 1, DIMS))
    # i.i.d. per-frame noise is no between-episode variance (the plain ratio of means would give ~1 / FRAMES)
    assert between_episode_fraction(frame_noise) < 0.1
    assert between_episode_fraction(scene + frame_noise) > 0.9
    assert between_episode_fraction(np.broadcast_to(scene, (EPISODES, FRAMES, DIMS))) == pytest.approx(1.0)


def test_shapes_are_checked() -> None:
    with pytest.raises(ValueError, match="targets"):
        loeo_ridge_r2(np.zeros((5, 2, 3)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="three episodes"):
        loeo_ridge_r2(np.zeros((2, 2, 3)), np.zeros((2, 2)))
