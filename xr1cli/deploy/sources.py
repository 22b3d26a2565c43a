"""Where deploy's action chunks come from: a trained checkpoint, or a task's scripted expert; and
:class:`ChunkedPolicy`, a checkpoint behind a chunk strategy for a loop of your own.

Both implement :class:`ChunkSource`: ``start(robot, scene, episode, observation)`` at the beginning of an episode
(the :class:`~xr1cli.robots.scene.Episode` its scene's reset returned), then
``predict(observation) -> (H, D)`` chunks in robot units. A chunk strategy (``xr1cli.deploy.chunking``) decides
when to call ``predict``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from xr1cli.deploy.chunking import (
    DEFAULT_CHUNKING,
    AsyncReplan,
    ChunkSpec,
    Guide,
    ReplanEvery,
    TemporalEnsemble,
)
from xr1cli.errors import UsageError, unknown_choice
from xr1cli.robots.description import RobotDescription
from xr1cli.robots.interface import Observation, Robot, action_space
from xr1cli.robots.safety import ActionFilter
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
        self.begin(episode.instruction, episode.seed or 0, observation)

    def begin(self, instruction: str, seed: int, observation: Observation | None = None) -> None:
        """Start an episode of ``instruction`` whose predictions draw their noise from ``seed``.

        ``observation``: the first one, to pay the first inference's one-off costs now rather than in the loop's
        first cycle (the chunks are the same either way: every prediction's noise seed is explicit)."""
        self._instruction = instruction
        self._seed, self._calls = seed, 0
        if not self._warm and observation is not None:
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
        # Imported now, before a robot connects: importing the IK stack (mink) holds the interpreter for ~120 ms,
        # and in start() it ran with the motors enabled, starving the servo thread until the Damiao motors' own
        # 100 ms watchdogs tripped (ur5e on emulated CAN, at the shipped timeouts).
        from xr1cli.experts import make_expert
        from xr1cli.experts.policy import ExpertPolicy

        self._make_expert, self._policy_class = make_expert, ExpertPolicy
        self._expert = None

    def start(self, robot: Robot, scene: Scene, episode: Episode, observation: Observation) -> None:
        model = scene.model
        if model is None or not episode.keypoints:
            raise UsageError("the scripted expert needs a scene it can read (sim, or an emulated scene)")
        self._expert = self._policy_class(robot.description, self._make_expert(episode.task), model)
        self._expert.reset(observation, episode.keypoints, episode.seed or 0)

    def predict(self, observation: Observation, guide: Guide | None = None) -> np.ndarray:
        """One action from the live scene (chunks of one action never overlap: ``guide`` is always None)."""
        assert self._expert is not None, "start() first"
        return self._expert.act()[None]


class ChunkedPolicy:
    """A policy behind a chunk execution strategy: one action per control step, for a loop of your own.

    What ``xr1 deploy`` does per step, without its robot, scene or recorder (docs/python-api.md)::

        policy = xr1cli.Policy.from_checkpoint("checkpoints/finetune")
        actor = xr1cli.ChunkedPolicy(policy, "guided:10", embodiment="ur5e")
        actor.reset("put the red cube on the green pad", seed=0)
        for step in range(300):
            action = actor.act(observation)  # (D,) float64 in robot units
            observation = my_env_step(action)

    The same checkpoint, strategy, instruction and seed give the same policy actions as ``xr1 deploy`` on the same
    observations. With ``robot`` every action also passes the robot's safety filter (the one deploy puts in front
    of every robot: finite, inside the joint limits, at most one velocity limit's step per control period, starting
    from the first observation's state); without it the actions are the policy's own, unfiltered.
    """

    def __init__(
        self,
        policy: object,
        chunking: str = DEFAULT_CHUNKING,
        *,
        embodiment: str | None = None,
        robot: RobotDescription | None = None,
        sampling: object | None = None,
    ) -> None:
        """
        Args:
            policy: An ``xr1cli.Policy`` (anything with its ``predict_chunk``, ``chunk`` and ``embodiment_names``).
            chunking: A strategy as ``xr1 deploy --chunking`` takes it: ``guided:K`` (default ``guided:10``),
                ``replan:K``, ``ensemble[:DECAY]``, ``async:K``.
            embodiment: Which of the policy's embodiments acts; default: the robot's name, or the policy's only
                embodiment.
            robot: The robot description (``xr1cli.load_robot``) whose safety filter the actions pass.
            sampling: An ``xr1cli.policy.Sampling`` (None: the paper's).

        Raises:
            UsageError: an unknown strategy or embodiment (one line naming the valid ones).
        """
        ChunkSpec.check(chunking)  # a typo answers before the policy is asked anything
        names = tuple(policy.embodiment_names)  # type: ignore[attr-defined]
        if embodiment is None:
            embodiment = robot.name if robot is not None else names[0] if len(names) == 1 else None
        if embodiment is None or embodiment not in names:
            raise unknown_choice("embodiment for this policy", str(embodiment), names)
        self.embodiment = embodiment
        self.source = PolicySource(policy, embodiment, sampling)
        self.spec = ChunkSpec.parse(chunking, self.source.chunk)
        self.robot = robot
        self.safety = None if robot is None else ActionFilter(action_space(robot), 1.0 / robot.control_hz)
        self._strategy: ReplanEvery | TemporalEnsemble | AsyncReplan | None = None
        self.step = 0  # actions handed out since reset()

    def reset(self, instruction: str, seed: int = 0, observation: Observation | None = None) -> None:
        """Start an episode: the strategy forgets its chunks; predictions draw their noise from ``seed``.

        ``observation``: the first one, to pay the first inference's one-off costs now (optional)."""
        if self._strategy is not None:
            self._strategy.reset()  # an async strategy's prediction in flight is waited for
        self.source.begin(instruction, seed, observation)
        self._strategy = self.spec.build(self.source.predict)
        self.step = 0

    def act(self, observation: Observation) -> np.ndarray:
        """The action (D,) [robot units] for this step, predicting a chunk when the strategy says one is due.

        Raises:
            UsageError: ``reset`` was not called. SafetyError: with ``robot``, a non-finite action.
        """
        if self._strategy is None:
            raise UsageError("call reset(instruction, seed) before act(observation)")
        action = np.asarray(self._strategy.next_action(self.step, observation), dtype=np.float64)
        if self.safety is not None:
            assert self.robot is not None
            if self.step == 0:  # the first step is capped from the measured state where it measures the action
                measures = self.robot.state_names == self.robot.action_names
                self.safety.reset(observation.state(self.robot) if measures else None)
            action = self.safety(action)
        self.step += 1
        return action
