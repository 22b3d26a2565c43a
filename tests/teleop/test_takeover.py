"""The scripted experts take over mid-task: from the states a drifting policy leaves, for every task with an expert.

The stand-in for a policy (``DriftingExpert``) is the expert planned on keypoints displaced 2-3 cm, with noise on
every joint target (its grasps land beside the cube, close on an edge or on nothing, lift it askew), or a random
walk of the joints and grippers; it drives for a random prefix, then the real expert takes over in the real scene.
The thresholds sit a little below the rates measured (docs/recording.md, "Corrections from the expert").
"""

from __future__ import annotations

import numpy as np
import pytest

from xr1cli.experts import EXPERTS, ExpertPolicy, make_expert
from xr1cli.experts.base import CLEAR_HEIGHT
from xr1cli.robots.description import load_robot
from xr1cli.sim.backend import SimRobot
from xr1cli.teleop.takeover import RECOVERY_PREFIX, DriftingExpert, drive, expert_from_here

# task -> the robot it is measured on (the one each task's results use) and the least expert success rate
TAKEOVER = {
    "press_button": ("ur5e", 0.9),
    "pick_place": ("ur5e", 0.85),
    "stack": ("ur5e", 0.85),
    "open_drawer": ("ur5e", 0.85),
    "handover": ("ur5e_dual", 0.8),
}
SEEDS = range(8)


def _takeovers(robot: str, task: str, kind: str, seeds: range) -> tuple[int, int, int]:
    """(expert successes, trials the prefix left unsolved, those that needed a recovery)."""
    d = load_robot(robot)
    ok = total = recovered = 0
    with SimRobot(d, task=task, render=False) as sim:
        stand_in = DriftingExpert(sim, ExpertPolicy(d, make_expert(task)), kind)
        expert = ExpertPolicy(d, make_expert(task))
        for seed in seeds:
            sim.reset(seed)
            plan = stand_in.reset(seed)
            rng = np.random.default_rng([seed, 1])
            k = int(rng.integers(1, plan)) if kind == "drift" else int(rng.integers(20, 120))
            solved, ran, _ = drive(sim, stand_in, k)
            if solved:
                continue
            assert ran == k
            phases: list[str] = []
            success, _ = expert_from_here(sim, expert, seed, sim.max_steps, lambda o, a, p, seen=phases: seen.append(p))
            total += 1
            ok += success
            recovered += phases[0].startswith(RECOVERY_PREFIX)
    return ok, total, recovered


def test_every_task_with_an_expert_is_measured() -> None:
    assert set(TAKEOVER) == set(EXPERTS)


@pytest.mark.parametrize("task", sorted(TAKEOVER))
def test_the_expert_succeeds_from_where_a_drifting_policy_left_the_task(task: str) -> None:
    robot, least = TAKEOVER[task]
    ok, total, recovered = 0, 0, 0
    for kind, seeds in (("drift", SEEDS), ("random", range(100, 104))):
        a, b, c = _takeovers(robot, task, kind, seeds)
        ok, total, recovered = ok + a, total + b, recovered + c
    assert total >= 8, f"{task}: the prefixes solved the task too often to measure the takeover ({total} left)"
    assert ok / total >= least, f"{task} on {robot}: the expert succeeded in {ok}/{total} takeovers"
    assert recovered >= 1, f"{task}: no takeover needed a recovery: the prefixes never left a mid-task state"


def test_at_reset_there_is_nothing_to_recover_from() -> None:
    """The recovery is empty at reset, so a plan from reset is the plan it always was."""
    for robot, task in (("ur5e", "pick_place"), ("ur5e", "press_button"), ("franka_dual", "handover")):
        d = load_robot(robot)
        expert = ExpertPolicy(d, make_expert(task))
        with SimRobot(d, task=task, render=False) as sim:
            obs = sim.reset(0)
            assert expert.recover(obs, sim.keypoints(), 0) == []
            assert expert.n_steps == 0


def test_a_hand_holding_the_cube_carries_on_and_one_closed_on_nothing_lets_go() -> None:
    d = load_robot("ur5e")
    table = d.workspace.table_center[2]
    with SimRobot(d, task="pick_place", render=False) as sim:
        for offset, holds in ((0.0, True), (0.07, False)):  # the grasp on the cube, or 7 cm beside it
            stand_in = DriftingExpert(sim, ExpertPolicy(d, make_expert("pick_place")), offset=(offset, offset))
            sim.reset(2)
            stand_in.reset(2)
            while stand_in.expert.segment_name != "lift":  # closed, just off the table
                sim.act(stand_in(sim.observe()))
            obs = sim.observe()
            expert = ExpertPolicy(d, make_expert("pick_place"))
            segments = expert.recover(obs, sim.keypoints(), 2)
            if holds:  # it keeps its grip where it is, and the plan places the cube instead of picking it again
                assert obs.gripper[0] < 0.9 and segments == []
                plan = expert.reset(obs, sim.keypoints(), 2)
                assert [s.name for s in plan] == ["close", "lift", "transport", "lower", "release", "retreat"]
                assert plan[2].max_speed is not None and plan[2].max_speed < expert.expert.max_speed
            else:  # it lets go, then lifts straight up
                assert obs.gripper[0] > 0.9 and [s.name for s in segments] == ["recover release", "recover lift"]
                assert segments[0].gripper == {"arm": 0.0}
                lift = segments[1].targets["arm"]
                assert lift[2] == pytest.approx(table + CLEAR_HEIGHT)
                np.testing.assert_allclose(lift[:2], obs.ee_poses["arm"][:2], atol=1e-3)
        press = ExpertPolicy(d, make_expert("press_button"))
        # the button is pressed with closed fingers: its expert only lifts
        assert [s.name for s in press.recover(obs, sim.keypoints(), 2)] == ["recover lift"]
