"""Taking over from a policy mid-task: the policy drives a prefix, the scripted expert carries on from that state.

- :func:`drive` runs any actor (a trained policy behind ``ChunkedPolicy``, or a stand-in) for a number of
  control steps and stops early when the task is solved;
- :func:`expert_from_here` lets the expert take over from wherever the robot and the objects are: first its
  recovery (:meth:`~xr1cli.experts.base.Expert.recover`: let go, lift clear), then its plan from the keypoints as
  the recovery left them, both from the measured joints;
- :class:`DriftingExpert` is a stand-in for a policy that drifts: the expert planned on keypoints displaced by a
  few centimetres (its grasps land beside the cube, as a fine-tuned policy's do), with noise on every joint
  target; or, with ``kind="random"``, a random walk of the joints and grippers. Tests and
  ``benchmarks/expert_takeover.py`` measure the expert's success from the states these leave.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from xr1cli.errors import SafetyError
from xr1cli.experts import ExpertPolicy
from xr1cli.robots.interface import Observation
from xr1cli.sim.backend import SimRobot

RECOVERY_PREFIX = "recover"  # the phase names of the recovery segments start with it

# Called with every step the expert takes: (observation, action (D,), phase name).
OnStep = Callable[[Observation, np.ndarray, str], None]
# An actor: observation -> action (D,) in robot units.
Actor = Callable[[Observation], np.ndarray]


def drive(sim: SimRobot, actor: Actor, steps: int) -> tuple[bool, int, str]:
    """Step ``actor`` on ``sim`` for ``steps`` control steps from the current state.

    Returns (solved, steps run, why the actor stopped: "" or the safety error's text). The task counts as solved
    as soon as its predicate holds (a latching task: once it held), and driving stops there. A SafetyError from the
    actor (a non-finite action) stops the actor: the robot holds where it is for the remaining steps, as deploy's
    robot holds when its safety filter stops an episode, so the expert still takes over at ``steps``.
    """
    obs = sim.observe()
    stopped = ""
    hold: np.ndarray | None = None
    for step in range(steps):
        if hold is None:
            try:
                action = actor(obs)
            except SafetyError as e:
                stopped = f"safety: {e}"
                hold = obs.state(sim.description)
        sim.act(action if hold is None else hold)
        obs = sim.observe()
        if sim.success():
            return True, step + 1, stopped
    return False, steps, stopped


def expert_from_here(
    sim: SimRobot, expert: ExpertPolicy, seed: int, max_steps: int, on_step: OnStep | None = None
) -> tuple[bool, int]:
    """The expert takes over from the current state; returns (task solved at the end, control steps taken).

    The recovery runs to its end first; then the plan starts from the state it left, with the keypoints read again
    (an object that dropped has settled where it lies). ``max_steps`` bounds recovery and plan together; the plan
    ends as a scripted episode does, after its last segment.
    """
    steps = 0

    def step(obs: Observation) -> Observation:
        nonlocal steps
        action = expert.act()
        if on_step is not None:
            on_step(obs, action, expert.segment_name)
        sim.act(action)
        steps += 1
        return sim.observe()

    obs = sim.observe()
    expert.recover(obs, sim.keypoints(), seed)
    for _ in range(min(expert.n_steps, max_steps)):
        obs = step(obs)
    if steps < max_steps:
        expert.reset(obs, sim.keypoints(), seed)
        while steps < max_steps:
            obs = step(obs)
            if expert.done:
                break
    return bool(sim.success()), steps


class DriftingExpert:
    """A stand-in for a policy that drifts to states no demonstration visited (see the module docstring).

    Args:
        sim: The simulation (its keypoints are read at :meth:`reset`).
        expert: An ExpertPolicy of the task (its own instance: the one taking over must not share its plan).
        kind: ``"drift"``, the expert on displaced keypoints with joint noise; ``"random"``, a random walk.
        offset: [m] range of each keypoint's horizontal displacement (drift).
        noise: [rad] standard deviation of the noise on each joint target (drift: 0.01), or of a random-walk step
            (random: 0.03).
    """

    KINDS = ("drift", "random")
    FLIP_PER_STEP = 0.02  # random: the chance a gripper toggles each step (about once a second at 20 Hz)

    def __init__(
        self,
        sim: SimRobot,
        expert: ExpertPolicy,
        kind: str = "drift",
        offset: tuple[float, float] = (0.02, 0.03),
        noise: float | None = None,
    ) -> None:
        if kind not in self.KINDS:
            raise ValueError(f"kind is one of {self.KINDS}, got {kind!r}")
        self.sim, self.expert, self.kind, self.offset = sim, expert, kind, offset
        self.noise = noise if noise is not None else 0.01 if kind == "drift" else 0.03
        limits, grippers = [], []
        for arm in sim.description.arms:
            limits += [*arm.position_limits, (0.0, 1.0)]
            grippers.append(len(limits) - 1)
        self._low, self._high = np.array(limits, dtype=np.float64).T  # (D,) each, robot units
        self._grippers = np.array(grippers)
        self._joints = np.ones(len(limits), dtype=bool)
        self._joints[self._grippers] = False
        self._action = np.zeros(len(limits))

    def reset(self, seed: int) -> int:
        """Start from the current (reset) state; return how many steps the drifting plan takes."""
        self.rng = np.random.default_rng([seed, 0xD21F7])
        obs = self.sim.observe()
        keypoints = {}
        for name, pose in self.sim.keypoints().items():
            angle = self.rng.uniform(0, 2 * np.pi)
            shift = self.rng.uniform(*self.offset) * np.array([np.cos(angle), np.sin(angle), 0.0])
            keypoints[name] = np.concatenate([pose[:3] + shift, pose[3:]])
        self.expert.reset(obs, keypoints, seed)
        self._action = obs.state(self.sim.description).astype(np.float64)
        return self.expert.n_steps

    def __call__(self, obs: Observation) -> np.ndarray:
        base = self.expert.act() if self.kind == "drift" else self._action
        action = base.copy()
        action[self._joints] += self.rng.normal(0.0, self.noise, int(self._joints.sum()))
        if self.kind == "random":
            flip = self._grippers[self.rng.random(len(self._grippers)) < self.FLIP_PER_STEP]
            action[flip] = 1.0 - np.round(action[flip])
        action = np.clip(action, self._low, self._high)
        self._action = action
        return action


__all__ = ["RECOVERY_PREFIX", "DriftingExpert", "drive", "expert_from_here"]
