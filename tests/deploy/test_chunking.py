"""Chunk execution strategies against a policy whose chunks encode when they were predicted."""

import time

import numpy as np
import pytest

from xr1cli.deploy.chunking import (
    AsyncReplan,
    ChunkSpec,
    ReplanEvery,
    TemporalEnsemble,
    overlap_weights,
)
from xr1cli.errors import UsageError

H = 10


class Counter:
    """Predicts chunk[i] = [call index, i]: every action says which prediction and which offset it came from."""

    def __init__(self, delay: float = 0.0) -> None:
        self.calls, self.delay = 0, delay

    def __call__(self, observation: object) -> np.ndarray:
        time.sleep(self.delay)
        chunk = np.stack([np.full(H, self.calls, float), np.arange(H, dtype=float)], axis=1)
        self.calls += 1
        return chunk


def test_replan_every_k_executes_k_actions_per_prediction():
    policy = Counter()
    strategy = ReplanEvery(policy, k=4)
    actions = [strategy.next_action(step, None) for step in range(12)]
    assert policy.calls == 3
    assert [a[1] for a in actions] == [0, 1, 2, 3] * 3
    assert [a[0] for a in actions] == [0] * 4 + [1] * 4 + [2] * 4


def test_guided_replan_hands_the_unexecuted_rest_of_each_chunk_to_the_next_prediction():
    guides = []
    counter = Counter()

    def policy(observation, guide):
        guides.append(guide)
        return counter(observation)

    strategy = ReplanEvery(policy, k=4, guided=True)
    actions = [strategy.next_action(step, None) for step in range(12)]
    assert [a[1] for a in actions] == [0, 1, 2, 3] * 3 and counter.calls == 3
    assert guides[0] is None  # an episode's first chunk has nothing to continue
    for call, guide in enumerate(guides[1:]):
        rest, weights = guide
        np.testing.assert_array_equal(rest, np.stack([np.full(H - 4, call), np.arange(4, H)], axis=1))
        np.testing.assert_array_equal(weights, overlap_weights(H - 4))
    strategy.reset()
    strategy.next_action(0, None)
    assert guides[-1] is None


def test_overlap_weights_fade_from_nearly_one_to_nearly_zero():
    w = overlap_weights(40)
    assert w.shape == (40,) and np.all(np.diff(w) < 0)
    assert 0.9 < w[0] < 1.0 and 0.0 < w[-1] < 0.02
    assert overlap_weights(0).shape == (0,)


def test_temporal_ensemble_weights_oldest_chunk_most():
    policy = Counter()
    strategy = TemporalEnsemble(policy, decay=0.5)
    strategy.next_action(0, None)
    a1 = strategy.next_action(1, None)
    # step 1 is covered by chunk 0 (offset 1) and chunk 1 (offset 0); weights 1 and exp(-0.5)
    w = np.array([1.0, np.exp(-0.5)])
    assert a1[0] == pytest.approx((w * [0, 1]).sum() / w.sum())
    assert a1[1] == pytest.approx((w * [1, 0]).sum() / w.sum())


def test_temporal_ensemble_forgets_chunks_that_ended():
    strategy = TemporalEnsemble(Counter(), decay=0.0)
    for step in range(3 * H):
        strategy.next_action(step, None)
    assert len(strategy._chunks) == H


def test_async_overlaps_prediction_and_keeps_alignment():
    policy = Counter(delay=0.01)
    strategy = AsyncReplan(policy, k=5, lead=2)
    actions = []
    for step in range(20):
        actions.append(strategy.next_action(step, None))
        time.sleep(0.02)  # the control period: longer than inference, so the next chunk is ready in time
    # The first chunk serves steps 0..4; each later chunk was started at offset k - lead = 3 and is aligned:
    # the action for step s comes from offset s - (step the chunk was started at).
    assert [a[1] for a in actions[:5]] == [0, 1, 2, 3, 4]
    assert actions[5][0] == 1 and actions[5][1] == 2
    assert policy.calls >= 4


def test_async_propagates_policy_errors():
    def broken(observation):
        raise RuntimeError("boom")

    strategy = AsyncReplan(broken, k=3)
    with pytest.raises(RuntimeError):
        strategy.next_action(0, None)


def test_chunk_spec_parses_and_rejects():
    assert ChunkSpec.parse("replan:8", 50) == ChunkSpec("replan", 8)
    assert ChunkSpec.parse("replan", 50).k == 50
    assert ChunkSpec.parse("guided:10", 50) == ChunkSpec("guided", 10)
    assert ChunkSpec.parse("ensemble:0.1", 50).decay == 0.1
    with pytest.raises(UsageError, match="Valid"):
        ChunkSpec.parse("sometimes", 50)


@pytest.mark.parametrize(
    "text", ["replan:abc", "replan:0", "guided:0", "replan:-2", "async:1.5", "ensemble:x", "ensemble:inf", "replan:"]
)
def test_chunk_spec_refuses_bad_values_with_a_usage_error(text):
    with pytest.raises(UsageError):
        ChunkSpec.check(text)
    with pytest.raises(UsageError):
        ChunkSpec.parse(text, 50)


def test_chunk_spec_check_needs_no_chunk_length():
    assert ChunkSpec.check("replan") == ("replan", None, 0.05)
    assert ChunkSpec.check("async:4") == ("async", 4, 0.05)
    assert ChunkSpec.check("ensemble:0.2") == ("ensemble", None, 0.2)
