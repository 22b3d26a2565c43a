"""Code-quality statistics: the nearest-neighbour analyses of the paper's appendix (Table 12).

Two questions, asked of windows with known labels (task, phase):

- Does a window's nearest *motion* code (cosine similarity, other windows only, optionally other episodes only)
  belong to the same task and phase?
- Is the nearest *vision* code to a window's motion code that of a window with the same task and phase, i.e. do
  the two branches agree?

And the paper's task-to-task statistic: for source motion codes MC_i and target vision codes VC_j,
s_j = max_i cos(MC_i, VC_j), mapped to [0, 1] by (s + 1) / 2; its mode (histogram peak) and mean.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import torch


def _flat(codes: torch.Tensor | np.ndarray) -> torch.Tensor:
    t = torch.as_tensor(np.asarray(codes) if not isinstance(codes, torch.Tensor) else codes).float()
    return t.reshape(t.shape[0], -1)


def cosine_matrix(a: torch.Tensor | np.ndarray, b: torch.Tensor | np.ndarray) -> torch.Tensor:
    """(N, M) cosine similarity between flattened codes a (N, ...) and b (M, ...)."""
    x, y = _flat(a), _flat(b)
    x = x / x.norm(dim=1, keepdim=True).clamp_min(1e-12)
    y = y / y.norm(dim=1, keepdim=True).clamp_min(1e-12)
    return x @ y.t()


def _ids(labels: np.ndarray | list) -> np.ndarray:
    """(N,) int ids of arbitrary hashable labels (strings, ints)."""
    return np.unique(np.asarray(labels), return_inverse=True)[1].reshape(-1)


TIE = 1e-5  # cosine similarities closer than this count as equal: far below distinct quantized codes' differences


def nearest_neighbours(
    query: torch.Tensor | np.ndarray,
    keys: torch.Tensor | np.ndarray,
    exclude: torch.Tensor | None = None,
    exclude_self: bool = False,
    block: int = 1024,
    seed: int = 0,
) -> torch.Tensor:
    """(N,) index of each query's most cosine-similar key, or -1 where every key is excluded.

    Computed in blocks of ``block`` queries (never the whole (N, M) matrix). Exact ties (quantized codes often have
    identical entries; within :data:`TIE`) are broken at random (seeded) rather than towards the lowest index.

    Args:
        query: (N, ...) codes; keys: (M, ...).
        exclude: (N,) group ids of the queries and (M,) of the keys as one tensor when N == M: keys of a query's own
            group (e.g. its episode) are skipped.
        exclude_self: skip key i for query i (N == M).
    """
    q, k = _flat(query), _flat(keys)
    q = q / q.norm(dim=1, keepdim=True).clamp_min(1e-12)
    k = k / k.norm(dim=1, keepdim=True).clamp_min(1e-12)
    g = torch.Generator().manual_seed(seed)
    out = torch.empty(q.shape[0], dtype=torch.int64)
    for s in range(0, q.shape[0], block):
        sim = q[s : s + block] @ k.t()  # (b, M)
        if exclude is not None:
            sim.masked_fill_(exclude[s : s + block, None] == exclude[None, :], -float("inf"))
        if exclude_self:
            rows = torch.arange(sim.shape[0])
            sim[rows, rows + s] = -float("inf")
        best = sim.max(dim=1, keepdim=True).values
        # a random one of the keys within TIE of the best (float32 rounding makes equal codes differ by ~1e-7)
        tied = (sim >= best - TIE) & torch.isfinite(sim)
        j = (torch.rand(sim.shape, generator=g) * tied).argmax(dim=1)
        out[s : s + block] = torch.where(torch.isinf(best[:, 0]), -1, j)
    return out


def _nan() -> float:
    return float("nan")


@dataclass(frozen=True)
class RetrievalStats:
    """Nearest-neighbour agreement, as fractions of windows; NaN where a branch is missing."""

    motion_same_label: float  # nearest other motion code has the same (task, phase)
    vision_matches_motion: float  # the motion code's nearest vision code has the same (task, phase)
    chance: float  # mean fraction of candidate neighbours with the same (task, phase): random retrieval
    n: int
    motion_same_task: float = field(default_factory=_nan)  # nearest other motion code is of the same task
    vision_matches_motion_task: float = field(default_factory=_nan)  # ... nearest vision code, same task
    vision_same_label: float = field(default_factory=_nan)  # nearest other vision code, same (task, phase)
    vision_same_task: float = field(default_factory=_nan)
    task_chance: float = field(default_factory=_nan)  # the chance level of the same-task fractions
    motion_same_phase: float = field(default_factory=_nan)  # nearest other motion code has the same phase name,
    vision_matches_motion_phase: float = field(default_factory=_nan)  # whatever its task (a skill shared by tasks)
    vision_same_phase: float = field(default_factory=_nan)
    phase_chance: float = field(default_factory=_nan)  # the chance level of the same-phase fractions

    def lines(self) -> list[str]:
        return [
            f"windows: {self.n}",
            f"nearest motion code, same task/phase: {self.motion_same_label:.3f} (chance {self.chance:.3f})",
            f"nearest vision code to the motion code, same task/phase: {self.vision_matches_motion:.3f}",
        ]

    def to_dict(self) -> dict[str, float | int | None]:
        """JSON-ready (NaN -> None)."""
        return {k: (None if isinstance(v, float) and np.isnan(v) else v) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class NeighbourHits:
    """Per window (N,): whether each retrieval found a neighbour of the same label, and the chance of that.

    ``mm`` motion -> motion, ``vv`` vision -> vision, ``mv`` motion -> vision; each None where a branch is missing.
    ``valid`` False where a window had no candidate neighbour at all (e.g. a single episode).
    """

    label_id: np.ndarray  # (N,) int: (task, phase) combined
    task_id: np.ndarray  # (N,) int
    hits: dict[str, tuple[np.ndarray, ...] | None]  # kind -> (N,) bool: same (task, phase), same task, same phase
    chance: np.ndarray  # (N,) float: fraction of candidates with the same (task, phase)
    task_chance: np.ndarray  # (N,) float: ... of the same task
    phase_chance: np.ndarray  # (N,) float: ... of the same phase name
    valid: np.ndarray  # (N,) bool

    def summary(self, subset: np.ndarray | None = None) -> RetrievalStats:
        """Fractions over the windows in ``subset`` ((N,) bool; default all); neighbours came from all windows."""
        m = self.valid if subset is None else self.valid & subset

        def frac(kind: str, which: int) -> float:
            h = self.hits.get(kind)
            return float(h[which][m].mean()) if h is not None and m.any() else float("nan")

        def mean(x: np.ndarray) -> float:
            return float(x[m].mean()) if m.any() else 0.0

        chance = mean(self.chance)
        return RetrievalStats(
            motion_same_label=frac("mm", 0),
            vision_matches_motion=frac("mv", 0),
            chance=chance,
            n=int(m.sum()),
            motion_same_task=frac("mm", 1),
            vision_matches_motion_task=frac("mv", 1),
            vision_same_label=frac("vv", 0),
            vision_same_task=frac("vv", 1),
            task_chance=mean(self.task_chance),
            motion_same_phase=frac("mm", 2),
            vision_matches_motion_phase=frac("mv", 2),
            vision_same_phase=frac("vv", 2),
            phase_chance=mean(self.phase_chance),
        )


def _chance(ids: np.ndarray, episode: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(N,) fraction of each window's candidates (other episodes, or other windows) sharing its id, and (N,) the
    number of candidates."""
    n = ids.shape[0]
    same = np.bincount(ids)[ids].astype(np.float64)
    if episode is None:
        return (same - 1) / max(n - 1, 1), np.full(n, n - 1)
    _, ep = np.unique(episode, return_inverse=True)
    ep = ep.reshape(-1)
    own = np.bincount(ep)[ep]  # windows of the own episode
    pair = ep.astype(np.int64) * (ids.max() + 1) + ids
    _, pair_id = np.unique(pair, return_inverse=True)
    same_own = np.bincount(pair_id.reshape(-1))[pair_id.reshape(-1)]
    candidates = n - own
    return (same - same_own) / np.maximum(candidates, 1), candidates


def neighbour_hits(
    motion: torch.Tensor | np.ndarray | None,
    vision: torch.Tensor | np.ndarray | None,
    task: np.ndarray | list,
    phase: np.ndarray | list,
    episode: np.ndarray | list[int] | None = None,
) -> NeighbourHits:
    """Nearest-neighbour retrieval of motion codes (N, n, C) and vision codes (N, n, C) (one camera) by cosine.

    Args:
        task, phase: (N,) labels of each window (strings or ints).
        episode: (N,) episode ids; when given, every retrieval skips the window's own episode (neighbouring
            windows of one episode are trivially similar). Without it, motion -> motion and vision -> vision skip
            only the window itself, and motion -> vision may find the window's own vision code.
    """
    task_id = _ids(task)
    phase_id = _ids(phase)
    label_id = task_id * (phase_id.max() + 1) + phase_id
    ep = torch.as_tensor(_ids(episode)) if episode is not None else None
    ep_np = None if episode is None else np.asarray(episode)
    chance, candidates = _chance(label_id, ep_np)
    task_chance, _ = _chance(task_id, ep_np)
    phase_chance, _ = _chance(phase_id, ep_np)

    def hit(j: torch.Tensor) -> tuple[np.ndarray, ...]:
        jj = j.clamp_min(0).numpy()
        ok = j.numpy() >= 0
        return tuple((ids[jj] == ids) & ok for ids in (label_id, task_id, phase_id))

    hits: dict[str, tuple[np.ndarray, ...] | None] = {"mm": None, "vv": None, "mv": None}
    if motion is not None:
        hits["mm"] = hit(nearest_neighbours(motion, motion, ep, exclude_self=True))
    if vision is not None:
        hits["vv"] = hit(nearest_neighbours(vision, vision, ep, exclude_self=True))
    if motion is not None and vision is not None:
        hits["mv"] = hit(nearest_neighbours(motion, vision, ep))
    return NeighbourHits(label_id, task_id, hits, chance, task_chance, phase_chance, candidates > 0)


def retrieval_stats(
    motion: torch.Tensor | np.ndarray | None,
    vision: torch.Tensor | np.ndarray | None,
    task: np.ndarray | list,
    phase: np.ndarray | list,
    episode: np.ndarray | list[int] | None = None,
) -> RetrievalStats:
    """Aggregate :func:`neighbour_hits` over all windows (see there for the arguments)."""
    return neighbour_hits(motion, vision, task, phase, episode).summary()


def _mode_mean(s: torch.Tensor, bins: int) -> tuple[float, float]:
    hist = torch.histc(s, bins=bins, min=0.0, max=1.0)
    return (int(hist.argmax()) + 0.5) / bins, float(s.mean())


def nn_similarity(source_motion: torch.Tensor | np.ndarray, target_vision: torch.Tensor | np.ndarray) -> torch.Tensor:
    """(T_t,) s_j = (max_i cos(MC_i, VC_j) + 1) / 2: each target frame's nearest-neighbour similarity in [0, 1]."""
    return (cosine_matrix(source_motion, target_vision).max(dim=0).values + 1) / 2


def task_similarity(
    source_motion: torch.Tensor | np.ndarray, target_vision: torch.Tensor | np.ndarray, bins: int = 20
) -> tuple[float, float]:
    """(mode, mean) of :func:`nn_similarity` over target frames j (paper Table 12); the mode is the centre of the
    fullest of ``bins`` equal bins on [0, 1]."""
    return _mode_mean(nn_similarity(source_motion, target_vision), bins)


def task_pairs(
    motion: torch.Tensor | np.ndarray,
    vision: torch.Tensor | np.ndarray,
    task: np.ndarray | list,
    episode: np.ndarray | list[int],
    bins: int = 20,
    max_pairs: int = 100,
    seed: int = 0,
) -> dict[tuple[str, str], tuple[float, float]]:
    """Table 12, episode to episode, for every ordered task pair: (source task, target task) -> (mode, mean).

    As in the paper's appendix, a source *episode*'s motion codes are compared with a target episode's vision codes
    (:func:`nn_similarity`); the s_j of up to ``max_pairs`` random (source, target) episode pairs are pooled into one
    distribution per task pair. Source and target episodes always differ (the same-task entry, SE.ST., compares
    two episodes of the task); a task with a single episode compares it with itself.
    """
    task, episode = np.asarray(task), np.asarray(episode)
    rng = np.random.default_rng(seed)
    eps = {name: np.unique(episode[task == name]) for name in sorted(set(task.tolist()))}
    m, v = torch.as_tensor(np.asarray(motion)).float(), torch.as_tensor(np.asarray(vision)).float()
    rows = {int(e): torch.from_numpy(np.flatnonzero(episode == e)) for e in np.unique(episode)}
    out: dict[tuple[str, str], tuple[float, float]] = {}
    for a, src in eps.items():
        for b, tgt in eps.items():
            pairs = [(i, j) for i in src for j in tgt if i != j] or [(src[0], src[0])]
            pick = rng.permutation(len(pairs))[:max_pairs]
            s = [nn_similarity(m[rows[int(pairs[k][0])]], v[rows[int(pairs[k][1])]]) for k in pick]
            out[(a, b)] = _mode_mean(torch.cat(s), bins)
    return out
