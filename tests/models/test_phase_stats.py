"""Per-window nearest-neighbour statistics: blocked retrieval, other-episode exclusion, chance levels, ties,
missing branches and the Table-12 task pairs, on synthetic codes whose structure is known."""

from __future__ import annotations

import numpy as np
import torch

from xr1cli.models.analysis import cosine_matrix, nearest_neighbours, neighbour_hits, task_pairs


def _labelled(episodes_per_task: int = 6, windows: int = 12, tasks: int = 3, phases: int = 3):
    """(task, phase, episode) per window: each episode walks through the phases in equal runs."""
    task, phase, episode = [], [], []
    for t in range(tasks):
        for e in range(episodes_per_task):
            for w in range(windows):
                task.append(f"task{t}")
                phase.append(f"phase{w * phases // windows}")
                episode.append(t * episodes_per_task + e)
    return np.array(task), np.array(phase), np.array(episode)


def _protos(labels: np.ndarray, noise: float, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    ids = np.unique(labels, return_inverse=True)[1].reshape(-1)
    protos = torch.randn(int(ids.max()) + 1, 13, 8, generator=g)
    return protos[torch.from_numpy(ids)] + noise * torch.randn(len(ids), 13, 8, generator=g)


def _brute_chance(label: np.ndarray, episode: np.ndarray) -> np.ndarray:
    cand = episode[:, None] != episode[None, :]
    return ((label[:, None] == label[None, :]) & cand).sum(1) / cand.sum(1)


def test_blocked_retrieval_matches_the_full_matrix_and_skips_own_episodes() -> None:
    g = torch.Generator().manual_seed(0)
    q, k = torch.randn(70, 5, 4, generator=g), torch.randn(70, 5, 4, generator=g)
    ep = torch.arange(70) // 7
    full = cosine_matrix(q, k).masked_fill(ep[:, None] == ep[None, :], -float("inf")).argmax(1)
    assert torch.equal(nearest_neighbours(q, k, ep, block=16), full)
    assert torch.equal(
        nearest_neighbours(q, q, exclude_self=True, block=9), cosine_matrix(q, q).fill_diagonal_(-2).argmax(1)
    )
    # a single episode leaves nothing to retrieve
    assert (nearest_neighbours(q, k, torch.zeros(70, dtype=torch.int64)) == -1).all()


def test_separable_codes_retrieve_their_phase_and_random_ones_score_chance() -> None:
    task, phase, episode = _labelled()
    label = np.char.add(np.char.add(task, "/"), phase)
    motion = _protos(label, 0.2, 1)
    vision = motion + 0.2 * torch.randn(motion.shape, generator=torch.Generator().manual_seed(2))
    hits = neighbour_hits(motion, vision, task, phase, episode)
    s = hits.summary()
    assert s.motion_same_label == 1.0 and s.vision_matches_motion == 1.0 and s.vision_same_label == 1.0
    assert s.motion_same_task == 1.0 and s.n == len(task)
    ids = np.unique(label, return_inverse=True)[1].reshape(-1)
    np.testing.assert_allclose(hits.chance, _brute_chance(ids, episode))
    # 17 other episodes of 12 windows; 5 of them share the task, each with 4 windows of the phase
    np.testing.assert_allclose(s.chance, 5 * 4 / (17 * 12), atol=1e-9)
    np.testing.assert_allclose(s.task_chance, 5 / 17, atol=1e-9)

    g = torch.Generator().manual_seed(3)
    big_task, big_phase, big_ep = _labelled(episodes_per_task=20, windows=15)
    noise_m, noise_v = torch.randn(len(big_task), 13, 8, generator=g), torch.randn(len(big_task), 13, 8, generator=g)
    r = neighbour_hits(noise_m, noise_v, big_task, big_phase, big_ep).summary()
    for value in (r.motion_same_label, r.vision_matches_motion, r.vision_same_label):
        assert abs(value - r.chance) < 0.05, (value, r.chance)
    assert abs(r.motion_same_task - r.task_chance) < 0.06


def test_per_task_rows_and_ties_between_identical_codes() -> None:
    task, phase, episode = _labelled()
    # task0's codes are separable, the other tasks' are all one identical (collapsed) code
    motion = _protos(np.char.add(task, phase), 0.1, 4)
    motion[task != "task0"] = 1.0
    hits = neighbour_hits(motion, None, task, phase, episode)
    assert hits.summary(task == "task0").motion_same_label == 1.0
    # exact ties are broken at random: collapsed windows retrieve at about chance, not always one fixed window
    collapsed = hits.summary(task != "task0")
    assert abs(collapsed.motion_same_label - collapsed.chance) < 0.12
    assert np.isnan(collapsed.vision_matches_motion) and np.isnan(collapsed.vision_same_label)
    assert collapsed.to_dict()["vision_matches_motion"] is None


def test_task_pairs_same_task_scores_above_other_tasks() -> None:
    task, phase, episode = _labelled()
    label = np.char.add(task, phase)
    motion = _protos(label, 0.3, 5)
    vision = motion + 0.3 * torch.randn(motion.shape, generator=torch.Generator().manual_seed(6))
    pairs = task_pairs(motion, vision, task, episode)
    assert set(pairs) == {(a, b) for a in ("task0", "task1", "task2") for b in ("task0", "task1", "task2")}
    for a in ("task0", "task1", "task2"):
        same_mode, same_mean = pairs[(a, a)]
        assert same_mode > 0.9 and same_mean > 0.9
        for b in ("task0", "task1", "task2"):
            if b != a:
                assert pairs[(a, b)][1] < same_mean - 0.2


def test_a_skill_shared_by_tasks_counts_as_the_same_phase_not_the_same_task() -> None:
    task, phase, episode = _labelled(episodes_per_task=8)
    motion = _protos(phase, 0.1, 7)  # the codes know the phase only, not the task
    s = neighbour_hits(motion, None, task, phase, episode).summary()
    assert s.motion_same_phase == 1.0 and abs(s.phase_chance - 1 / 3) < 0.02
    assert abs(s.motion_same_task - s.task_chance) < 0.06 and s.motion_same_label < 0.5
