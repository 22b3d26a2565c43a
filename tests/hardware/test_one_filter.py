"""One safety filter per run: a command beyond the step cap is limited once — by the loop's filter, the
same on the simulation and on CAN motors (python-can's virtual bus, emulated motors) — and neither backend caps the
step again."""

from __future__ import annotations

import numpy as np

from xr1cli.deploy.loop import StepRecord, run_episode
from xr1cli.hardware.robot.backend import CanRobot
from xr1cli.robots.interface import Robot
from xr1cli.robots.safety import ActionFilter
from xr1cli.sim.backend import SimRobot

REACH = 0.5  # [rad] (gripper: normalized) asked for at each step: several times the step cap of every dimension


def _two_wild_steps(robot: Robot) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Two loop steps, each asking ``REACH`` beyond the last command, back to back (not paced: on CAN the second
    command follows the first within milliseconds). Returns (start state, the filter's step, commands sent)."""
    first = robot.observe()
    start = first.state(robot.description)
    safety = ActionFilter.for_robot(robot)
    safety.reset(start)
    middle = (robot.action_space.low + robot.action_space.high) / 2
    direction = np.where(start <= middle, 1.0, -1.0)  # away from the nearer limit
    sent: list[np.ndarray] = []

    def wild(step: int, _observation: object) -> np.ndarray:
        return (sent[-1] if sent else start) + REACH * direction

    def keep(record: StepRecord) -> None:
        sent.append(record.action.copy())
        if isinstance(robot, CanRobot):
            # the backend's target after the previous act() is the previous command itself (no second cap)
            assert len(sent) == 1 or np.array_equal(robot._to, sent[-2])

    run_episode(robot, wild, 2, first_observation=first, safety=safety, on_step=keep)
    return start, safety.step * direction, sent


def test_a_command_beyond_the_step_cap_is_limited_once_to_the_same_value_on_sim_and_can(tiny, tolerant_hw) -> None:
    with SimRobot(tiny, render=False) as sim:
        sim.reset(0)
        sim_start, sim_step, sim_sent = _two_wild_steps(sim)
        arm = tiny.arms[0]
        ctrl = sim.data.ctrl[[sim.model.actuator(a).id for a in arm.actuators]]
        assert np.array_equal(ctrl, sim_sent[-1][: arm.dof])  # what the loop sent is what the actuators got
    with CanRobot(tiny, tolerant_hw, emulate=True) as can:
        can_start, can_step, can_sent = _two_wild_steps(can)
        assert np.array_equal(can._to, can_sent[-1])  # the last command is the motors' target, as sent
    assert np.array_equal(sim_step, can_step)  # one cap: min(velocity x period, hardware.toml's max_step)
    assert np.all(np.abs(sim_step) < REACH)  # the command was beyond it in every dimension
    for start, sent, step in ((sim_start, sim_sent, sim_step), (can_start, can_sent, can_step)):
        np.testing.assert_allclose(sent[0], start + step, atol=1e-12)  # limited once: to one step
        np.testing.assert_allclose(sent[1], start + 2 * step, atol=1e-12)
