"""ChunkedPolicy, the public step API: the actions deploy's strategy gives, one-line errors, the safety filter."""

from __future__ import annotations

import numpy as np
import pytest

import xr1cli
from xr1cli.deploy.chunking import ChunkSpec
from xr1cli.deploy.sources import PolicySource
from xr1cli.errors import SafetyError, UsageError
from xr1cli.robots.interface import Observation
from xr1cli.robots.scene import Episode

H, D = 8, 7


class FakePolicy:
    """Chunks that depend on the seed, the guide and the observation's timestamp."""

    chunk = H
    embodiment_names = ("ur5e",)

    def __init__(self, scale: float = 0.01) -> None:
        self.calls: list[tuple[int | None, bool]] = []
        self.scale = scale

    def predict_chunk(self, observation, instruction, embodiment, seed=None, guide=None, **kwargs):
        self.calls.append((seed, guide is not None))
        rng = np.random.default_rng([seed or 0, len(instruction)])
        chunk = observation.timestamp + self.scale * rng.standard_normal((H, D)).cumsum(0)
        if guide is not None:
            n = len(guide[0])
            chunk[:n] = guide[1][:, None] * guide[0] + (1 - guide[1][:, None]) * chunk[:n]
        return chunk


def obs(t: float) -> Observation:
    return Observation({"front": np.zeros((8, 8, 3), np.uint8)}, np.full(6, t), np.array([0.5]), t)


def test_it_hands_out_what_deploys_strategy_does_for_the_same_seed():
    actor = xr1cli.ChunkedPolicy(FakePolicy(), "guided:3")
    actor.reset("stack the cubes", seed=5)
    mine = [actor.act(obs(0.1 * t)) for t in range(10)]

    source = PolicySource(FakePolicy(), "ur5e")
    episode = Episode(seed=5, instruction="stack the cubes", task="stack", max_steps=10)
    source.start(None, None, episode, obs(0.0))  # type: ignore[arg-type]
    strategy = ChunkSpec.parse("guided:3", H).build(source.predict)
    deploys = [strategy.next_action(t, obs(0.1 * t)) for t in range(10)]
    np.testing.assert_array_equal(mine, deploys)


def test_a_chunk_is_predicted_when_the_strategy_says_and_reset_starts_over():
    policy = FakePolicy()
    actor = xr1cli.ChunkedPolicy(policy, "guided:4")
    actor.reset("x", seed=1)
    first = [actor.act(obs(0.0)) for _ in range(9)]
    assert [g for _, g in policy.calls] == [False, True, True]  # steps 0, 4, 8; later ones guided
    actor.reset("x", seed=1)
    np.testing.assert_array_equal([actor.act(obs(0.0)) for _ in range(9)], first)


def test_mistakes_are_one_line_usage_errors():
    with pytest.raises(UsageError, match="chunk execution strategy"):
        xr1cli.ChunkedPolicy(FakePolicy(), "guidde:10")
    with pytest.raises(UsageError, match="embodiment.*ur5e"):
        xr1cli.ChunkedPolicy(FakePolicy(), embodiment="panda")
    with pytest.raises(UsageError, match="reset"):
        xr1cli.ChunkedPolicy(FakePolicy()).act(obs(0.0))


def test_with_a_robot_every_action_passes_its_safety_filter():
    robot = xr1cli.load_robot("ur5e")
    actor = xr1cli.ChunkedPolicy(FakePolicy(scale=5.0), "replan:8", robot=robot)
    assert actor.embodiment == "ur5e"  # the robot's name
    actor.reset("x", seed=0)
    state = obs(0.0).state(robot)
    actions = [actor.act(obs(0.0)) for _ in range(8)]
    step = np.array(robot.arms[0].velocity_limits + (4.0,)) / robot.control_hz
    previous = state
    for a in actions:
        assert np.all(np.abs(a - previous) <= step + 1e-12)
        assert 0.0 <= a[6] <= 1.0
        previous = a
    unfiltered = xr1cli.ChunkedPolicy(FakePolicy(scale=5.0), "replan:8")
    unfiltered.reset("x", seed=0)
    assert np.abs(unfiltered.act(obs(0.0)) - state).max() > step.max()  # the filter changed something


def test_a_non_finite_action_stops_with_a_safety_error():
    class Broken(FakePolicy):
        def predict_chunk(self, *args, **kwargs):
            return np.full((H, D), np.nan)

    actor = xr1cli.ChunkedPolicy(Broken(), robot=xr1cli.load_robot("ur5e"))
    actor.reset("x")
    with pytest.raises(SafetyError):
        actor.act(obs(0.0))
