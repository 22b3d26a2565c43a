"""Chunk execution: how a policy's action chunks become one action per control step.

A policy predicts a chunk of H future actions from one observation. Strategies:

- :class:`ReplanEvery` — execute the first ``k`` actions of each chunk open loop, then predict again. ``k = H`` is
  the reference implementation's "all actions open loop"; ``k = 1`` is fully closed loop.
- ``ReplanEvery(guided=True)`` (``guided:K``, the default) — like ReplanEvery, but each new chunk is inpainted
  around the previous chunk's actions not yet executed (real-time chunking's soft mask, Black et al. 2025, without
  its delay): the new plan continues the old one where they overlap, with a weight that fades from ~1 to 0 over the
  overlap, so re-planning corrects the far end of a plan without restarting its near end (a grasp that every fresh
  chunk puts ~30 steps ahead).
- :class:`TemporalEnsemble` — ACT-style: predict every step and average, for the current step, every chunk that
  covers it with weights ``exp(-decay * i)`` where ``i = 0`` is the oldest chunk (ACT's convention).
- :class:`AsyncReplan` — like ReplanEvery, but the next chunk is predicted in a background thread while the
  current one executes, so inference time overlaps execution; the new chunk is aligned by the number of steps that
  passed while it was computed.

Every strategy implements ``reset()`` and ``next_action(step, observation) -> (D,) array``.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from xr1cli.errors import UsageError, unknown_choice

Predict = Callable[[object], np.ndarray]  # observation -> (H, D) chunk
Guide = tuple[np.ndarray, np.ndarray]  # actions (n, D) for a chunk's first n entries, weights (n,) in [0, 1]
GuidedPredict = Callable[[object, Guide | None], np.ndarray]  # (observation, guide) -> (H, D) chunk


class ReplanEvery:
    """Execute ``k`` actions of each chunk, then re-plan (``guided``: inpainted around the rest of the chunk)."""

    def __init__(self, predict: GuidedPredict, k: int, guided: bool = False) -> None:
        if k < 1:
            raise ValueError("k must be >= 1")
        self.predict, self.k, self.guided = predict, k, guided
        self.reset()

    def reset(self) -> None:
        self._chunk: np.ndarray | None = None
        self._used = 0

    def next_action(self, step: int, observation: object) -> np.ndarray:
        if self._chunk is None or self._used >= min(self.k, len(self._chunk)):
            if not self.guided:
                self._chunk = np.asarray(self.predict(observation))  # type: ignore[call-arg]
            else:
                rest = None if self._chunk is None else self._chunk[self._used :]
                guide = None if rest is None or not len(rest) else (rest, overlap_weights(len(rest)))
                self._chunk = np.asarray(self.predict(observation, guide))
            self._used = 0
        action = self._chunk[self._used]
        self._used += 1
        return action


def overlap_weights(n: int) -> np.ndarray:
    """(n,) guide weights over an overlap of ``n`` actions: real-time chunking's exponential soft mask with no
    inference delay, w_i = c_i (e^c_i - 1) / (e - 1) with c_i = (n - i) / (n + 1): ~1 first, -> 0 at the end."""
    c = (n - np.arange(n)) / (n + 1)
    return c * np.expm1(c) / math.expm1(1.0)


class TemporalEnsemble:
    """Predict at every step; blend all chunks that cover the current step (ACT)."""

    def __init__(self, predict: Predict, decay: float = 0.05) -> None:
        self.predict, self.decay = predict, decay
        self.reset()

    def reset(self) -> None:
        self._chunks: deque[tuple[int, np.ndarray]] = deque()  # (step the chunk was predicted at, chunk)

    def next_action(self, step: int, observation: object) -> np.ndarray:
        chunk = np.asarray(self.predict(observation))
        self._chunks.append((step, chunk))
        while self._chunks and step - self._chunks[0][0] >= len(self._chunks[0][1]):
            self._chunks.popleft()
        actions = np.stack([c[step - s] for s, c in self._chunks])  # oldest first
        weights = np.exp(-self.decay * np.arange(len(actions)))
        return (weights[:, None] * actions).sum(0) / weights.sum()


class AsyncReplan:
    """Overlap inference with execution: start predicting the next chunk ``lead`` steps before this one ends."""

    def __init__(self, predict: Predict, k: int, lead: int = 2) -> None:
        if k < 1 or lead < 0:
            raise ValueError("k must be >= 1 and lead >= 0")
        self.predict, self.k, self.lead = predict, k, min(lead, k - 1)
        self._thread: threading.Thread | None = None
        self.reset()

    def reset(self) -> None:
        self._join()
        self._chunk: np.ndarray | None = None
        self._chunk_step = 0  # step at which the current chunk's first action applies
        self._pending: tuple[int, np.ndarray] | None = None
        self._error: BaseException | None = None

    def _join(self) -> None:
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def _start(self, step: int, observation: object) -> None:
        def work() -> None:
            try:
                self._pending = (step, np.asarray(self.predict(observation)))
            except BaseException as e:  # re-raised in the control thread
                self._error = e

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()

    def next_action(self, step: int, observation: object) -> np.ndarray:
        if self._chunk is None:
            self._chunk, self._chunk_step = np.asarray(self.predict(observation)), step
        offset = step - self._chunk_step
        if self._thread is None and self._pending is None and offset >= self.k - self.lead:
            self._start(step, observation)
        # Switch to the new chunk when the current one is used up (k actions) or runs out entirely.
        if offset >= self.k or offset >= len(self._chunk):
            if offset >= len(self._chunk) or self._pending is None:
                self._join()  # the chunk ran out: wait for the prediction rather than run blind
            if self._error is not None:
                raise self._error
            if self._pending is not None:
                self._thread = None
                self._chunk_step, self._chunk = self._pending
                self._pending = None
                offset = step - self._chunk_step
        return self._chunk[min(offset, len(self._chunk) - 1)]


STRATEGIES = ("replan[:K]", "guided[:K]", "ensemble[:DECAY]", "async[:K]")
# The default everywhere a policy is deployed: over replan:10, +4 (press_button), +21 (held-out open_drawer) and
# +25 (pick_place) points on the same checkpoints and seeds (docs/deploy.md, "Chunk strategies").
DEFAULT_CHUNKING = "guided:10"


@dataclass(frozen=True)
class ChunkSpec:
    """A strategy by name, as the CLI gives it: ``replan:K``, ``guided:K``, ``ensemble[:DECAY]``, ``async:K``."""

    kind: str
    k: int = 0
    decay: float = 0.05

    @staticmethod
    def check(text: str) -> tuple[str, int | None, float]:
        """Parse ``text`` without knowing the chunk length: (kind, K or None for "the whole chunk", decay).

        Raises:
            UsageError: One line naming what is wrong and the valid forms. Needs no checkpoint, so the CLI runs it
                while parsing the command line, before anything is loaded.
        """
        name, colon, arg = text.partition(":")
        if name not in ("replan", "guided", "ensemble", "async"):
            raise unknown_choice("chunk execution strategy", name, STRATEGIES)
        if colon and not arg:
            raise UsageError(f"'{text}': give a value after ':' or leave out the ':' ({', '.join(STRATEGIES)})")
        if name == "ensemble":
            try:
                decay = float(arg) if arg else 0.05
            except ValueError:
                raise UsageError(f"'{text}': DECAY must be a number, e.g. ensemble:0.05") from None
            if not math.isfinite(decay) or decay < 0:
                raise UsageError(f"'{text}': DECAY must be a finite number >= 0, e.g. ensemble:0.05")
            return name, None, decay
        try:
            k = int(arg) if arg else None
        except ValueError:
            raise UsageError(f"'{text}': K must be a whole number of actions, e.g. {name}:10") from None
        if k is not None and k < 1:
            raise UsageError(f"'{text}': K must be at least 1 action, e.g. {name}:10")
        return name, k, 0.05

    @staticmethod
    def parse(text: str, chunk_len: int) -> ChunkSpec:
        """The strategy for a source whose chunks hold ``chunk_len`` actions (K defaults to all of them)."""
        kind, k, decay = ChunkSpec.check(text)
        if kind == "ensemble":
            return ChunkSpec(kind, decay=decay)
        return ChunkSpec(kind, chunk_len if k is None else k)

    def build(self, predict: GuidedPredict) -> ReplanEvery | TemporalEnsemble | AsyncReplan:
        """The strategy over a source's ``predict(observation, guide=None)``."""
        if self.kind == "replan":
            return ReplanEvery(predict, self.k)
        if self.kind == "guided":
            return ReplanEvery(predict, self.k, guided=True)
        if self.kind == "ensemble":
            return TemporalEnsemble(predict, self.decay)
        return AsyncReplan(predict, self.k)
