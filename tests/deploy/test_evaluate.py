"""Deploy's evaluation loop on the real simulation: the expert through deploy, a broken policy, results.json."""

import json

import numpy as np
import pytest

from xr1cli.deploy.evaluate import DeployConfig, evaluate
from xr1cli.deploy.results import SCHEMA, wilson_interval
from xr1cli.deploy.sources import ExpertSource
from xr1cli.experts import make_expert
from xr1cli.experts.policy import ExpertPolicy
from xr1cli.robots.backends import make_robot
from xr1cli.sim.task_scene import SimScene
from xr1cli.teleop.recorder import run_expert

SEEDS = (100_000, 100_001)


def test_scripted_expert_through_deploy_matches_its_recording_success(tmp_path):
    robot = make_robot("sim", "ur5e", task="press_button", camera_size=(48, 48), cameras=("front",))
    with robot:
        direct = []
        for seed in SEEDS:
            policy = ExpertPolicy(robot.description, make_expert("press_button"), robot.model)
            direct.append(run_expert(robot, policy, seed)[0])
        config = DeployConfig(
            task="press_button", episodes=len(SEEDS), seed=SEEDS[0], out=tmp_path, chunking="replan:1", videos=1
        )
        results = evaluate(
            robot, SimScene(robot), ExpertSource(), config, source_label="scripted-expert", backend="sim"
        )
    assert [e.success for e in results.episodes] == direct
    assert all(direct)
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["schema"] == SCHEMA
    assert doc["aggregate"]["success_rate"] == 1.0
    # the ee point sits ~10 mm above the fingertips that press the cap: within the cap's 20 mm radius
    assert all(e["reach_mm"] < 20.0 for e in doc["episodes"])
    assert doc["aggregate"]["median_reach_mm"] < 20.0
    assert (tmp_path / doc["episodes"][0]["video"]).stat().st_size > 0
    assert (tmp_path / doc["episodes"][1]["episode"]).is_file()


class NaNPolicy:
    chunk = 5
    name = "nan"

    def start(self, robot, scene, episode, observation):
        self.state = observation.state(robot.description)

    def predict(self, observation, guide=None):
        chunk = np.repeat(self.state[None], self.chunk, axis=0)
        chunk[2:, 0] = np.nan
        return chunk


class WildPolicy(NaNPolicy):
    def predict(self, observation, guide=None):
        return np.full((self.chunk, self.state.size), 1e6)


def test_nan_actions_stop_the_episode_before_reaching_the_robot(tmp_path):
    robot = make_robot("sim", "ur5e", task="pick_place", render=False)
    with robot:
        config = DeployConfig(
            task="pick_place", episodes=1, seed=SEEDS[0], out=tmp_path, chunking="replan:5", save_rollouts=False
        )
        results = evaluate(robot, SimScene(robot), NaNPolicy(), config, source_label="nan", backend="sim")
    episode = results.episodes[0]
    assert episode.steps == 2 and not episode.success
    assert episode.reach_mm > 100.0  # stopped at home: far from the cube
    assert episode.stopped_by.startswith("safety:")


def test_out_of_limit_actions_are_clamped_to_limits_and_speed(tmp_path):
    robot = make_robot("sim", "ur5e", task="pick_place", camera_size=(32, 32), cameras=("front",))
    with robot:
        start = robot.reset(SEEDS[0]).state(robot.description)
        config = DeployConfig(task="pick_place", episodes=1, seed=SEEDS[0], out=tmp_path, chunking="replan:5")
        evaluate(robot, SimScene(robot), WildPolicy(), config, source_label="wild", backend="sim")
        ctrl = robot.data.ctrl.copy()
    space = robot.action_space
    from xr1cli.data.reader import read_episode

    ep = read_episode(next((tmp_path / "rollouts").glob("*.mcap")))
    assert np.all(ep.actions <= space.high + 1e-9)
    steps = np.diff(np.vstack([start, ep.actions]), axis=0)
    assert np.all(np.abs(steps) <= space.max_velocity * robot.control_period + 1e-9)
    assert np.all(np.isfinite(ctrl))


def test_wilson_interval():
    lo, hi = wilson_interval(40, 50)
    assert 0.66 < lo < 0.70 and 0.88 < hi < 0.90
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == pytest.approx(1.0)
