"""The safety filter on plain action vectors: NaN rejected before clamping, limits, per-step cap."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from xr1cli.errors import SafetyError
from xr1cli.robots.interface import ActionSpace
from xr1cli.robots.safety import ActionFilter

SPACE = ActionSpace(
    ("a", "b", "grip"), np.array([-1.0, -2.0, 0.0]), np.array([1.0, 2.0, 1.0]), np.array([2.0, 1.0, 4.0])
)


def test_nan_is_rejected_not_clamped() -> None:
    f = ActionFilter(SPACE, period=0.05)
    f.reset(np.zeros(3))
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(SafetyError, match=r"action\[1\] \(b\)"):
            f(np.array([0.0, bad, 0.0]))
    assert np.array_equal(f.previous, np.zeros(3))  # a refused action does not move the reference


def test_limits_and_step_cap() -> None:
    f = ActionFilter(SPACE, period=0.05, max_step=0.08)
    f.reset(np.array([0.0, 0.0, 0.0]))
    out = f(np.array([5.0, -5.0, 0.5]))
    # steps: min(2 * 0.05, 0.08) = 0.08; min(1 * 0.05, 0.08) = 0.05; min(4 * 0.05, 0.08) = 0.08
    assert np.allclose(out, [0.08, -0.05, 0.08])
    assert f.report.position_clamped.tolist() == [True, True, False]
    assert f.report.step_clamped.all()
    f.reset(None)
    assert np.allclose(f(np.array([5.0, -5.0, 0.5])), [1.0, -2.0, 0.5])


def test_reset_clamps_state_and_rejects_nan() -> None:
    f = ActionFilter(SPACE, period=0.05)
    f.reset(np.array([3.0, 0.0, 0.0]))
    assert f.previous[0] == 1.0
    with pytest.raises(SafetyError, match="state"):
        f.reset(np.array([np.nan, 0.0, 0.0]))


finite_or_not = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e6, 1e6))


@settings(max_examples=200, deadline=None)
@given(st.lists(arrays(np.float64, 3, elements=finite_or_not), min_size=1, max_size=20))
def test_any_policy_output_stays_inside(actions: list[np.ndarray]) -> None:
    f = ActionFilter(SPACE, period=0.05, max_step=0.1)
    f.reset(np.zeros(3))
    previous = np.zeros(3)
    for a in actions:
        try:
            out = f(a)
        except SafetyError:
            assert not np.isfinite(a).all()
            continue
        assert np.isfinite(a).all()
        assert np.all(out >= SPACE.low) and np.all(out <= SPACE.high)
        assert np.all(np.abs(out - previous) <= f.step + 1e-12)
        previous = out


def test_the_filter_for_a_robot_takes_the_tighter_of_its_and_the_callers_cap(tiny, tiny_hw) -> None:
    from xr1cli.hardware.robot.backend import CanRobot
    from xr1cli.sim.backend import SimRobot

    can, sim = CanRobot(tiny, tiny_hw), SimRobot(tiny, render=False)  # not connected: nothing runs
    velocity_step = sim.action_space.max_velocity * sim.control_period  # [0.1, 0.1, 0.2] at 20 Hz
    assert sim.step_cap is None and can.step_cap == tiny_hw.max_step == 0.2
    assert np.allclose(ActionFilter.for_robot(sim).step, velocity_step)
    assert np.allclose(ActionFilter.for_robot(can).step, np.minimum(velocity_step, 0.2))
    assert np.allclose(ActionFilter.for_robot(can, max_step=0.15).step, [0.1, 0.1, 0.15])
    assert np.allclose(ActionFilter.for_robot(sim, max_step=0.05).step, 0.05)
