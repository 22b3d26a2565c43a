"""Where deploy's action chunks come from: a trained checkpoint, or a task's scripted expert.

Both implement :class:`ChunkSource`: ``start(robot, scene, episode, observation)`` at the beginning of an episode
(the :class:`~xr1cli.robots.scene.Episode` its scene's reset returned), then
``predict(observation) -> (H, D)`` chunks in robot units. A chunk strategy (``xr1cli.deploy.chunking``) decides
when to call ``predict``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from xr1cli.deploy.chunking import Guide
from xr1cli.errors import UsageError
from xr1cli.robots.interface import Observation, Robot
from xr1cli.robots.scene import Episode, Scene


class ChunkSource(Protocol):
    name: str
    chunk: int  # actions per predicted chunk

    def start(self, robot: Robot, scene: Scene, episode: Episode, observation: Observation) -> None: ...

    def predict(self, observation: Observation, guide: Guide | None = None) -> np.ndarray: ...


class PolicySource:
    """A trained policy (``xr1cli.policy.Policy``): the only way deploy runs a checkpoint."""

    def __init__(self, policy: object, embodiment: str, sampling: object | None = None) -> None:
        """``sampling``: an ``xr1cli.policy.Sampling`` (None: the paper's)."""
        self.policy = policy
        self.embodiment = embodiment
        self.sampling = {} if sampling is None else {"sampling": sampling}
        self.chunk = int(policy.chunk)  # type: ignore[attr-defined]
        self.name = "policy"
        self._instruction = ""
        self._seed = 0
        self._calls = 0
        self._warm = False
        prepare = getattr(policy, "prepare", None)
        if prepare is not None:  # an engine's graphs are built now, before a robot connects and runs its threads
            prepare(embodiment)

    def start(self, robot: Robot, scene: Scene, episode: Episode, observation: Observation) -> None:
        self._instruction = episode.instruction
        self._seed, self._calls = episode.seed or 0, 0
        if not self._warm:  # the first inference pays one-off costs; keep them out of the loop's cycle times
            self.policy.predict_chunk(observation, self._instruction, self.embodiment, seed=0)  # type: ignore[attr-defined]
            self._warm = True

    def predict(self, observation: Observation, guide: Guide | None = None) -> np.ndarray:
        # A fresh, reproducible noise seed per prediction: the same episode seed gives the same rollout.
        seed = self._seed * 100_003 + self._calls
        self._calls += 1
        return self.policy.predict_chunk(  # type: ignore[attr-defined]
            observation, self._instruction, self.embodiment, seed=seed, guide=guide, **self.sampling
        )


class ExpertSource:
    """The task's scripted expert as a chunk source (chunks of one action, computed from the live scene).

    Used to check the deploy loop itself: a scripted expert run through deploy must reach its recording success.
    """

    chunk = 1
    name = "scripted-expert"

    def __init__(self) -> None:
        self._expert = None

    def start(self, robot: Robot, scene: Scene, episode: Episode, observation: Observation) -> None:
        from xr1cli.experts import make_expert
        from xr1cli.experts.policy import ExpertPolicy

        model = scene.model
        if model is None or not episode.keypoints:
            raise UsageError("the scripted expert needs a scene it can read (sim, or an emulated scene)")
        self._expert = ExpertPolicy(robot.description, make_expert(episode.task), model)
        self._expert.reset(observation, episode.keypoints, episode.seed or 0)

    def predict(self, observation: Observation, guide: Guide | None = None) -> np.ndarray:
        """One action from the live scene (chunks of one action never overlap: ``guide`` is always None)."""
        assert self._expert is not None, "start() first"
        return self._expert.act()[None]
