"""The silence rule against loss patterns: a bus that loses replies is not a broken motor; a silent one still trips.

Property tests on the simulated bus (tests/hardware/simbus.py: the real MotorBus matching and the servo's silence
rule on a simulated clock, so a pattern reproduces exactly and minutes of cycles take a second). The emulator
tests (test_faults.py, test_lost_reply.py) cover the same rule with threads and a real virtual bus.
"""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st

from tests.hardware.simbus import SERVO_HZ, SimMotor, motors, run

BOUND = 0.1  # [s] a silent motor reaches the safe state within this (docs/hardware.md)


def _pattern(segments: list[tuple[int, int]]) -> set[int]:
    """(delivered, lost) segments -> the indices of the lost replies."""
    lost, k = set(), 1  # reply 0 is bring-up's refresh
    for delivered, n_lost in segments:
        k += delivered
        lost.update(range(k, k + n_lost))
        k += n_lost
    return lost


def _motor_with(lost: set[int], i: int = 1) -> list[SimMotor]:
    sim = [SimMotor(m) for m in motors(3)]
    sim[i].lost = lost.__contains__
    return sim


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 12), st.integers(1, 2)), min_size=1, max_size=40))
def test_up_to_two_lost_replies_in_a_row_never_trip_nor_skip_a_cycle(segments) -> None:
    lost = _pattern(segments)
    bus, trip = run(_motor_with(lost), max(lost) + 20)
    assert trip is None, trip
    assert bus.stats.resyncs == 0 and bus.stats.assumed_lost == len(lost)
    assert bus.status[1].silent_cycles == 0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(3, 15), st.integers(1, 4)), min_size=1, max_size=30))
def test_bursts_of_up_to_four_lost_replies_never_trip(segments) -> None:
    lost = _pattern(segments)
    _, trip = run(_motor_with(lost), max(lost) + 40)
    assert trip is None, trip


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.integers(1, 12), st.integers(1, 2)), max_size=10),
    st.integers(5, 200),
)
def test_a_motor_that_goes_silent_trips_within_100_ms(segments, mute_at) -> None:
    sim = _motor_with(_pattern(segments))
    sim[1].muted_from = mute_at
    _, trip = run(sim, mute_at + 100)
    assert trip is not None and trip.motor == 1, trip
    muted_cycle = mute_at - 1  # reply k answers the frame of cycle k - 1 (reply 0: bring-up)
    assert trip.cycle - muted_cycle <= round(BOUND * SERVO_HZ), trip
    assert trip.time - muted_cycle / SERVO_HZ <= BOUND + 1e-9, trip


@settings(max_examples=40, deadline=None)
@given(st.floats(0.03, 0.2), st.integers(5, 200))
def test_replies_later_than_the_reply_age_trip_within_100_ms(delay, start) -> None:
    sim = _motor_with(set())
    sim[1].delay, sim[1].delay_from = delay, start
    _, trip = run(sim, start + 100)
    assert trip is not None and trip.motor == 1, trip
    assert trip.cycle - (start - 1) <= round(BOUND * SERVO_HZ), trip


def test_five_percent_random_loss_on_seven_motors_for_a_simulated_minute() -> None:
    sim = [SimMotor(m, lost=lambda k, r=random.Random(i): r.random() < 0.05) for i, m in enumerate(motors(7))]
    bus, trip = run(sim, int(60 * SERVO_HZ))
    assert trip is None, trip
    assert bus.stats.assumed_lost > 1500  # ~5 % of 42 000 replies were lost, and matched around
