"""A trip is loud and visible: one line on stderr naming the motor, the fault and the safe state; observe() marks its
data stale; deploy's results.json and deploy.log record it; only an explicit rearm() leaves the disabled state."""

from __future__ import annotations

import json
import re
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from xr1cli.deploy.evaluate import DeployConfig, evaluate
from xr1cli.deploy.targets import CanOptions, can_target
from xr1cli.errors import HardwareError, RobotTripped, SafetyError, UsageError
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.robot.backend import CanRobot, SafeState

from .conftest import physics_for
from .test_faults import wait_for

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def robot(tiny, tiny_hw, emulator):
    hw = replace(tiny_hw, motors=tuple(replace(m, can_timeout=20_000) for m in tiny_hw.motors))
    with CanRobot(tiny, hw, emulator=emulator) as r:
        yield r


def _drive(robot: CanRobot, seconds: float = 0.1) -> None:
    target = np.array([0.3, 0.2, 0.1])
    physics_for(robot.emulator, seconds, lambda: robot.act(target), period=robot.control_period / 2)


def test_a_trip_is_one_line_on_stderr_and_observations_turn_stale(robot, emulator, capfd) -> None:
    _drive(robot)
    assert robot.observe().stale is False
    capfd.readouterr()
    emulator.faults.silent.add(2)
    wait_for(lambda: robot.state is SafeState.DISABLED)
    time.sleep(0.05)  # nothing more may come
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert re.fullmatch(
        r"robot 'tiny_arm' tripped: no fresh feedback from motor 'elbow' for \d+ ms \(\d+ cycles; no reply at all\)"
        r" — motor 'elbow'; safe state: disabled \(every motor disabled\); re-arm with rearm\(\) or reconnect",
        lines[0],
    ), lines[0]
    assert robot.last_trip.motor == "elbow" and robot.last_trip.safe_state == "disabled"
    obs = robot.observe()
    assert obs.stale is True  # frozen positions, said so
    with pytest.raises(SafetyError, match="is stopped: no fresh feedback from motor 'elbow'"):
        robot.act(np.zeros(3))


def test_rearming_needs_an_explicit_call(robot, emulator) -> None:
    _drive(robot)
    emulator.faults.error[1] = dm.MotorState.COIL_OVER_TEMPERATURE
    wait_for(lambda: robot.state is SafeState.DISABLED)
    emulator.faults.error.clear()  # the fault is gone: nothing re-arms by itself
    physics_for(emulator, 0.2)
    assert robot.state is SafeState.DISABLED and not any(m.enabled for m in emulator.motors)
    emulator.faults.silent.add(2)
    with pytest.raises(HardwareError, match="elbow"):
        robot.rearm()  # a motor that does not answer: still disabled
    assert robot.state is SafeState.DISABLED
    emulator.faults.silent.clear()
    robot.rearm()
    assert robot.state is SafeState.HOLD and all(m.enabled for m in emulator.motors)
    _drive(robot, 0.2)
    assert robot.state is SafeState.RUNNING and robot.observe().stale is False
    assert robot.last_trip.motor == "shoulder"  # kept for the record


def test_rearm_refuses_while_the_estop_says_stop(tiny, tiny_hw, emulator) -> None:
    import threading

    stop = threading.Event()
    hw = replace(tiny_hw, motors=tuple(replace(m, can_timeout=20_000) for m in tiny_hw.motors))
    with CanRobot(tiny, hw, emulator=emulator, estop=stop) as robot:
        stop.set()
        wait_for(lambda: robot.state is SafeState.DISABLED)
        assert robot.last_trip.motor is None and robot.last_trip.reason == "e-stop"
        with pytest.raises(SafetyError, match="e-stop still says stop"):
            robot.rearm()
        stop.clear()
        robot.rearm()
        assert robot.state is SafeState.HOLD


def test_a_list_of_strings_is_a_usage_error_and_nothing_is_sent(robot) -> None:
    before = robot._to.copy()
    with pytest.raises(UsageError, match="takes a numeric action of shape \\(3,\\)"):
        robot.act(["a", "b", "c"])
    with pytest.raises(UsageError, match="numeric action"):
        robot.act([[1.0], [2.0, 3.0]])  # ragged
    assert np.array_equal(robot._to, before) and robot.state is SafeState.HOLD


class Holding:
    """Holds the start pose; at its ``after``-th prediction the emulated shoulder motor overheats."""

    chunk, name = 1, "holding"

    def __init__(self, after: int = 5) -> None:
        self.after = after

    def start(self, robot, scene, episode, observation):  # noqa: ANN001, ANN201
        self.robot, self.state, self.calls = robot, observation.state(robot.description), 0

    def predict(self, observation, guide=None):  # noqa: ANN001, ANN201
        self.calls += 1
        if self.calls == self.after:
            self.robot.emulator.faults.error[1] = dm.MotorState.COIL_OVER_TEMPERATURE
        return self.state[None]


def test_deploy_records_the_trip_in_results_and_the_deploy_log(tmp_path) -> None:
    text = (ROOT / "robots" / "ur5e" / "hardware.toml").read_text()
    text = re.sub(r"^feedback_timeout = [0-9.]+", "feedback_timeout = 1.0", text, flags=re.M)
    text = re.sub(r"^can_timeout = \d+", "can_timeout = 20000", text, flags=re.M)
    hw = tmp_path / "hardware.toml"
    hw.write_text(text)
    target = can_target("ur5e", "pick_place", CanOptions(hardware=hw, emulate=True), camera_size=(32, 32), cameras=())
    out = tmp_path / "out"
    config = DeployConfig(task="pick_place", episodes=3, seed=100_000, out=out, realtime=True, videos=0)
    with target as t, pytest.raises(RobotTripped, match="reports COIL_OVER_TEMPERATURE"):
        evaluate(t.robot, t.scene, Holding(), config, source_label="holding", backend="can")
    doc = json.loads((out / "results.json").read_text())
    assert len(doc["episodes"]) == 1 and doc["aggregate"]["trips"] == 1  # the evaluation stopped there
    episode = doc["episodes"][0]
    assert episode["trip"]["motor"] == "shoulder_pan" and episode["trip"]["safe_state"] == "disabled"
    assert episode["stopped_by"] == "trip: motor 'shoulder_pan' reports COIL_OVER_TEMPERATURE"
    log = (out / "deploy.log").read_text().splitlines()
    assert len(log) == 1 and "robot 'ur5e' tripped: motor 'shoulder_pan' reports COIL_OVER_TEMPERATURE" in log[0]
