"""`xr1 deploy --backend can` on emulated Damiao motors: the same success as `--backend sim` on the same seeds,
in-process (virtual bus) and across processes (slcan over socket:// + the emulator's side channel); motors end
disabled on Ctrl-C and exceptions; non-finite actions never reach the bus."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.cli.helpers import run_cli
from xr1cli.deploy.evaluate import DeployConfig, evaluate
from xr1cli.deploy.operator import OperatorScene
from xr1cli.deploy.targets import CanOptions, can_target
from xr1cli.errors import SafetyError, UsageError
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.robot.backend import SafeState

ROOT = Path(__file__).resolve().parents[2]
SEEDS = ("--episodes", "2", "--seed", "100000")
ONE_SEED = ("--episodes", "1", "--seed", "100000")  # the fast default run (real time on CAN: ~8 s an episode)
EXPERT = ("--expert", "--robot", "ur5e", "--task", "pick_place", "--videos", "0")


@pytest.fixture(scope="module")
def tolerant(tmp_path_factory) -> Path:
    """ur5e's hardware.toml with timeouts for a loaded 2-core machine (the defaults are exercised in
    tests/hardware/test_faults.py); gains, ids and motor types unchanged."""
    text = (ROOT / "robots" / "ur5e" / "hardware.toml").read_text()
    for key, value in (("send_timeout", "0.02"), ("reply_timeout", "0.02"), ("feedback_timeout", "1.0")):
        text = re.sub(rf"^{key} = [0-9.]+", f"{key} = {value}", text, flags=re.M)
    text = re.sub(r"^can_timeout = \d+", "can_timeout = 20000", text, flags=re.M)  # motor watchdog 1 s
    path = tmp_path_factory.mktemp("hw") / "hardware.toml"
    path.write_text(text)
    return path


def _results(folder: Path) -> dict:
    return json.loads((folder / "results.json").read_text())


def _successes(folder: Path) -> list[bool]:
    return [e["success"] for e in _results(folder)["episodes"]]


def test_scripted_expert_on_emulated_can_motors_succeeds_as_in_sim(tmp_path, tolerant):
    sim = run_cli("deploy", "--backend", "sim", *EXPERT, *ONE_SEED, "--out", str(tmp_path / "sim"))
    assert sim.code == 0, sim.err
    can = run_cli(
        "deploy", "--backend", "can", "--emulate", "--hardware", str(tolerant), *EXPERT, *ONE_SEED,
        "--out", str(tmp_path / "can"),
    )  # fmt: skip
    assert can.code == 0, can.err
    assert _successes(tmp_path / "can") == _successes(tmp_path / "sim") == [True]  # 4 seeds: can_vs_sim.py
    doc = _results(tmp_path / "can")
    assert doc["backend"] == "can" and doc["aggregate"]["cycle_p50_ms"] > 0
    assert (tmp_path / "can" / doc["episodes"][0]["episode"]).is_file()  # rollouts from the emulator's cameras


def _emulated(tolerant: Path, **kw):
    return can_target("ur5e", "pick_place", CanOptions(hardware=tolerant, emulate=True), camera_size=(32, 32), **kw)


class Interrupting:
    """A chunk source that holds the start pose, then raises ``error`` at its ``after``-th prediction."""

    chunk = 1
    name = "interrupting"

    def __init__(self, error: type[BaseException], after: int = 5) -> None:
        self.error, self.after = error, after

    def start(self, robot, scene, episode, observation):
        self.state, self.calls = observation.state(robot.description), 0

    def predict(self, observation, guide=None):
        self.calls += 1
        if self.calls > self.after:
            raise self.error("stop")
        return self.state[None]


@pytest.mark.parametrize("error", [KeyboardInterrupt, RuntimeError])
def test_interrupted_deploy_leaves_every_motor_disabled(tmp_path, tolerant, error):
    config = DeployConfig(task="pick_place", episodes=1, seed=100_000, out=tmp_path, realtime=True, videos=0)
    with pytest.raises(error), _emulated(tolerant, cameras=()) as target:
        robot, emulator = target.robot, target.robot.emulator
        assert all(m.enabled for m in emulator.motors)
        evaluate(robot, target.scene, Interrupting(error), config, source_label="x", backend="can")
    assert robot.state is SafeState.DISABLED
    assert not any(m.enabled for m in emulator.motors)


class NaNPolicy(Interrupting):
    def predict(self, observation, guide=None):
        chunk = np.repeat(self.state[None], 5, axis=0)
        chunk[2:, 0] = np.nan
        return chunk


def test_nan_actions_on_the_can_path_never_reach_the_bus(tmp_path, tolerant):
    config = DeployConfig(task="pick_place", episodes=1, seed=100_000, out=tmp_path, chunking="replan:5", videos=0)
    with _emulated(tolerant, cameras=()) as target:
        robot = target.robot
        frames: list[dm.MitCommand] = []
        emulator = robot.emulator
        handle = emulator._handle

        def spy(msg):  # every MIT command the motors get
            if msg.arbitration_id == 0x01 and len(msg.data) == 8 and dm.parse_special(bytes(msg.data)) is None:
                frames.append(dm.unpack_mit(bytes(msg.data), emulator.motors[0].limits))
            handle(msg)

        emulator._handle = spy
        results = evaluate(robot, target.scene, NaNPolicy(ValueError), config, source_label="nan", backend="can")
        episode = results.episodes[0]
        assert episode.steps == 2 and not episode.success and episode.stopped_by.startswith("safety:")
        with pytest.raises(SafetyError, match="is nan: refused, nothing sent"):
            robot.act(np.full(robot.description.action_dim, np.nan))  # straight at the robot: its motor check
        assert robot.state is SafeState.HOLD
        hold = robot.hardware.motors[0].to_motor(robot._hold[0])
        n, deadline = len(frames), time.monotonic() + 5.0
        while len(frames) < n + 5 and time.monotonic() < deadline:  # five more commands (counted, not timed)
            time.sleep(0.01)
        after = frames[n:]
    assert frames and len(after) >= 5
    assert all(abs(f.q - hold) < 1e-3 for f in after[1:])  # the hold position, not a full-scale NaN clamp
    assert all(np.isfinite(f.q) and abs(f.q) < 2 * np.pi for f in frames)


def test_scene_side_channel_over_slcan_resets_scores_and_renders(tolerant):
    """The cross-process path (slcan adapter + side channel) with both ends in this process."""
    from xr1cli.hardware.config import load_hardware
    from xr1cli.hardware.emulation.damiao_emulator import Emulator
    from xr1cli.hardware.emulation.emulated_scene import EmulatedScene
    from xr1cli.hardware.emulation.plant import MujocoPlant
    from xr1cli.hardware.emulation.scene_control import SceneServer
    from xr1cli.robots.description import load_robot
    from xr1cli.sim.backend import SimRobot

    d = load_robot("ur5e")
    hw = load_hardware(d, tolerant)
    with SimRobot(d, task="pick_place", render=False) as world:
        world.reset(None)
        emulator = Emulator(d, hw, plant=MujocoPlant.from_sim(world, d, hw))
        with emulator:
            url = emulator.start_slcan(0)
            server = SceneServer(world, emulator)
            try:
                options = CanOptions(hardware=tolerant, interface="slcan", channel=url, emulator_control=server.address)
                with can_target("ur5e", "pick_place", options, camera_size=(24, 24), cameras=("front",)) as target:
                    robot, scene = target.robot, target.scene
                    one = scene.reset(100_000)
                    first = robot.observe()
                    scene.reset(100_001)
                    again = scene.reset(100_000)
                    assert again.instruction == one.instruction and again.max_steps == world.max_steps
                    for k in one.keypoints:
                        np.testing.assert_allclose(one.keypoints[k], again.keypoints[k], atol=1e-3)  # objects settle
                    assert scene.success() is False
                    assert first.images["front"].shape == (24, 24, 3) and first.images["front"].std() > 0
                    assert one.task == "pick_place" and scene.model.nbody > 0
                    with pytest.raises(UsageError, match="serves task 'pick_place', not 'press_button'"):
                        EmulatedScene(robot, scene.control, "press_button")
            finally:
                server.close()


def test_operator_judges_real_hardware_or_success_is_not_measured(tmp_path, tolerant):
    """Real hardware (here: an emulator without a scene) has no oracle: the operator judges, or success is null."""
    from xr1cli.hardware.config import load_hardware
    from xr1cli.hardware.emulation.damiao_emulator import Emulator
    from xr1cli.robots.description import load_robot

    d = load_robot("ur5e")
    for judge, answers in (("manual", ["", "maybe", "y"]), ("none", [""])):
        asked: list[str] = []
        replies = iter(answers)
        with Emulator(d, load_hardware(d, tolerant)) as emulator:
            channel = emulator.start_virtual(f"judge-{judge}")
            options = CanOptions(hardware=tolerant, interface="virtual", channel=channel, judge=judge)

            def ask(question: str, asked: list[str] = asked, replies=replies) -> str:  # noqa: ANN001
                asked.append(question)
                return next(replies)

            with can_target("ur5e", "pick_place", options, cameras=(), ask=ask) as target:
                assert isinstance(target.scene, OperatorScene) and target.scene.model is None
                target.scene.max_steps = 3
                config = DeployConfig(task="pick_place", episodes=1, seed=7, out=tmp_path / judge, save_rollouts=False)
                source = Interrupting(RuntimeError, 99)
                results = evaluate(target.robot, target.scene, source, config, source_label="x", backend="can")
        assert results.episodes[0].steps == 3 and "seed 7" in asked[0]
        doc = _results(tmp_path / judge)
        if judge == "manual":
            assert results.episodes[0].success and asked[1:] == ["did the episode succeed? [y/n]: "] * 2
            assert doc["aggregate"]["success_rate"] == 1.0 and "success_measured" not in doc
        else:
            assert len(asked) == 1 and results.episodes[0].success is None
            assert doc["episodes"][0]["success"] is None and doc["success_measured"] is False
            assert doc["aggregate"]["success_rate"] is None and doc["aggregate"]["ci95"] is None


def test_can_options_are_checked(tmp_path, tolerant):
    r = run_cli("deploy", "--backend", "sim", "--interface", "slcan", *EXPERT, "--out", str(tmp_path / "a"))
    assert r.code != 0 and "--interface is a --backend can option" in r.err
    r = run_cli("deploy", "--backend", "can", "--emulate", "--interface", "slcan", *EXPERT, "--out", str(tmp_path))
    assert r.code != 0 and "private virtual bus" in r.err
    r = run_cli("deploy", "--backend", "can", "--interface", "bogus", *EXPERT, "--out", str(tmp_path / "b"))
    assert r.code != 0 and "bogus" in r.err and "socketcan" in r.err
    r = run_cli("deploy", "--backend", "can", "--expert", "--robot", "ur5e", "--task", "pick_place",
                "--interface", "virtual", "--out", str(tmp_path / "c"))  # fmt: skip
    assert r.code != 0 and "--expert needs a scene" in r.err


@pytest.mark.slow
def test_cross_process_slcan_deploy_matches_sim(tmp_path, tolerant):
    emulate = subprocess.Popen(
        [str(Path(sys.executable).parent / "xr1"), "hw", "emulate", "--robot", "ur5e", "--task", "pick_place",
         "--hardware", str(tolerant), "--seconds", "150"],
        stdout=subprocess.PIPE, text=True, cwd=ROOT,
    )  # fmt: skip
    try:
        lines = [emulate.stdout.readline() for _ in range(3)]
        url = re.search(r"socket://127\.0\.0\.1:\d+", lines[1]).group(0)
        control = re.search(r"--emulator-control (\S+)", lines[2]).group(1)
        can = run_cli(
            "deploy", "--backend", "can", "--interface", "slcan", "--channel", url, "--emulator-control", control,
            "--hardware", str(tolerant), *EXPERT, *SEEDS, "--out", str(tmp_path / "can"),
        )  # fmt: skip
        assert can.code == 0, can.err
    finally:
        emulate.terminate()
        emulate.wait(10)
    sim = run_cli("deploy", "--backend", "sim", *EXPERT, *SEEDS, "--out", str(tmp_path / "sim"))
    assert sim.code == 0, sim.err
    assert _successes(tmp_path / "can") == _successes(tmp_path / "sim") == [True, True]


def test_the_expert_source_imports_its_ik_stack_before_a_robot_connects():
    """Importing the IK stack holds the interpreter for ~0.1 s; done in start() it ran with the motors enabled and
    the Damiao motors' own 100 ms watchdogs tripped (ur5e on emulated CAN at the shipped timeouts)."""
    code = (
        "import sys; from xr1cli.deploy.sources import ExpertSource; before = 'mink' in sys.modules; "
        "ExpertSource(); print(before, 'mink' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "True"]
