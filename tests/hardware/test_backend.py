"""CanRobot end to end: through the in-process virtual bus, and through SLCAN over socket:// to an emulator
in another process (the path a real USB-CAN adapter takes). Plus the `xr1 hw` commands against it."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import replace

import numpy as np
import pytest

from tests.cli.helpers import run_cli
from xr1cli.cli import common
from xr1cli.hardware.config import load_hardware
from xr1cli.hardware.robot.backend import CanRobot, SafeState
from xr1cli.robots.backends import make_robot

from .conftest import TINY, physics_for


def _targets(q0: np.ndarray, n: int, period: float) -> list[np.ndarray]:
    """A 0.5 Hz sinusoid on both joints while the gripper closes."""
    out = []
    for k in range(n):
        s = np.sin(2 * np.pi * 0.5 * k * period)
        out.append(np.array([q0[0] + 0.4 * s, q0[1] - 0.3 * s, 1.0]))
    return out


def test_tracks_like_the_simulation(tiny, tolerant_hw) -> None:
    """The same targets through SimRobot (MuJoCo position actuators) and CanRobot (emulated motors)."""
    sim_backend = pytest.importorskip("xr1cli.sim.backend")
    n = 30
    with sim_backend.SimRobot(tiny, render=False) as sim:
        q0 = sim.reset(0).state(tiny)
        sim_q = []
        for target in _targets(q0, n, sim.control_period):
            sim.act(target)
            sim_q.append(sim.observe().state(tiny))
    with CanRobot(tiny, tolerant_hw, emulate=True) as robot:
        assert np.allclose(robot.observe().state(tiny)[:2], q0[:2], atol=0.01)  # same home
        can_q = []
        for target in _targets(q0, n, robot.control_period):
            robot.act(target)
            time.sleep(robot.control_period)
            can_q.append(robot.observe().state(tiny))
        assert robot.state is SafeState.RUNNING, robot.reason
    diff = np.array(can_q)[n // 3 :, :2] - np.array(sim_q)[n // 3 :, :2]
    assert np.sqrt(np.mean(diff**2)) < 0.1, np.abs(diff).max(axis=0)
    assert abs(can_q[-1][2] - sim_q[-1][2]) < 0.1  # both grippers closed


def _track(robot: CanRobot, seconds: float = 1.5) -> tuple[float, float]:
    """Follow a sinusoid on both joints (and open/close the gripper) at the control rate.

    Returns the RMS tracking error [rad] over the second half, and the final gripper error.
    """
    q0 = robot.observe().state(robot.description)
    errors = []
    n = int(seconds * robot.description.control_hz)
    target = q0
    for k in range(n):
        t = k * robot.control_period
        target = np.array([q0[0] + 0.4 * np.sin(2 * np.pi * 0.5 * t), q0[1] - 0.3 * np.sin(2 * np.pi * 0.5 * t), 1.0])
        robot.act(target)
        time.sleep(robot.control_period)
        obs = robot.observe()
        if k > n // 2:
            errors.append(obs.joint_positions - target[:2])
    final = robot.observe()
    return float(np.sqrt(np.mean(np.square(errors)))), float(abs(final.gripper[0] - 1.0))


def test_tracks_a_trajectory_on_the_virtual_bus(tiny, tolerant_hw) -> None:
    with make_robot("can", TINY, emulate=True, hardware=tolerant_hw) as robot:
        assert isinstance(robot, CanRobot) and robot.state is SafeState.HOLD
        obs = robot.observe()
        assert {k: v.shape for k, v in obs.images.items()} == {"front": (96, 96, 3), "wrist": (96, 96, 3)}
        assert obs.images["front"].std() > 0  # rendered, not blank
        assert obs.ee_poses["arm"].shape == (7,)
        rms, grip = _track(robot)
        assert robot.state is SafeState.RUNNING, robot.reason
        # the ramped PD follows a 0.5 Hz sinusoid with a lag of about one control period
        assert rms < 0.12 and grip < 0.1, (rms, grip)
        emulated = robot.emulator.joint_positions()
        assert np.allclose(robot.observe().state(tiny)[:2], emulated[:2], atol=0.02)  # feedback = the physics
    assert robot.emulator is None  # its own emulator stopped with it


@pytest.fixture(scope="module")
def emulator_process() -> Iterator[str]:
    """`xr1 hw emulate` in a subprocess; yields the socket:// URL of its SLCAN adapter."""
    env = {**os.environ, "MUJOCO_GL": "egl", "COLUMNS": "200"}
    cmd = [sys.executable, "-m", "xr1cli.cli.main", "hw", "emulate", "--robot", str(TINY), "--seconds", "60"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        url = None
        deadline = time.monotonic() + 30
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            if "--channel" in line:
                url = line.split("--channel")[1].strip()
        assert url and url.startswith("socket://127.0.0.1:"), "the emulator did not start"
        yield url
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_tracks_a_trajectory_over_slcan_from_another_process(tiny, tolerant_hw, emulator_process: str) -> None:
    with CanRobot(tiny, tolerant_hw, interface="slcan", channel=emulator_process) as robot:
        assert robot.bus_config.interface == "slcan"
        rms, grip = _track(robot)
        assert robot.state is SafeState.RUNNING, robot.reason
        assert rms < 0.12 and grip < 0.1, (rms, grip)
    assert robot.state is SafeState.DISABLED


@pytest.fixture
def wide_console(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(common.console, "width", 200)


def test_hw_scan_and_check_over_slcan(emulator_process: str, wide_console: None) -> None:
    args = ("--robot", str(TINY), "--interface", "slcan", "--channel", emulator_process)
    scan = run_cli("hw", "scan", *args)
    assert scan.code == 0, scan.err
    assert "shoulder" in scan.out and "arm_gripper" in scan.out and "12.5/8/28" in scan.out
    check = run_cli("hw", "check", *args)
    assert check.code == 0 and "all 3 motors OK" in check.out


def test_hw_zero_needs_confirmation_then_zeroes(emulator_process: str) -> None:
    args = ("--robot", str(TINY), "--interface", "slcan", "--channel", emulator_process)
    refused = run_cli("hw", "zero", *args, "--joint", "elbow")
    assert refused.code == 2 and "--yes" in refused.err and len(refused.err.strip().splitlines()) == 1
    done = run_cli("hw", "zero", *args, "--joint", "elbow", "--yes")
    assert done.code == 0 and "elbow: zeroed" in done.out
    assert abs(float(done.out.split("reads")[1].split("rad")[0])) < 1e-3  # one code of 25 rad / 65535
    bad = run_cli("hw", "zero", *args, "--joint", "knee", "--yes")
    assert bad.code == 2 and "unknown joint" in bad.err and "shoulder" in bad.err


def test_hw_errors_are_one_line() -> None:
    nobody = run_cli("hw", "scan", "--robot", str(TINY), "--channel", "nobody-listens-here")
    assert nobody.code == 1 and "3 of 3 motors did not answer" in nobody.err
    bad = run_cli("hw", "scan", "--robot", str(TINY), "--interface", "morse")
    assert bad.code == 2 and "unknown CAN interface 'morse'" in bad.err and "socketcan" in bad.err
    template = run_cli("hw", "template", "--robot", str(TINY))
    assert template.code == 0 and 'joint = "arm_gripper"' in template.out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["franka_dual", "ur5e_dual", "agilex_dual", "humanoid_upper", "ur5e"])
def test_every_robot_runs_on_emulated_motors(name: str) -> None:
    """Each robot's own hardware.toml behind CanRobot (Damiao motors or Piper arms): connect, move every joint a
    little, close."""
    from xr1cli.robots.description import load_robot, robot_names

    if name not in robot_names():
        pytest.skip(f"robot '{name}' is not in this checkout")
    description = load_robot(name)
    hw = load_hardware(description)
    motors = tuple(replace(m, can_timeout=20_000) for m in hw.motors)  # motor watchdogs 1 s: not the subject here
    bus = replace(hw.bus, reply_timeout=0.02, send_timeout=0.02) if hw.bus is not None else None
    hw = replace(hw, feedback_timeout=1.0, stream_timeout=1.0, motors=motors, bus=bus)  # Piper: host watchdog 1 s
    with CanRobot(description, hw, emulate=True) as robot:
        q0 = robot.observe().state(description)
        target = np.clip(q0 + 0.2, robot.action_space.low, robot.action_space.high)
        physics_for(robot.emulator, 30 * robot.control_period, lambda: robot.act(target), robot.control_period)
        assert robot.state is SafeState.RUNNING, robot.reason
        err = np.abs(robot.observe().state(description) - target)
        assert err.max() < 0.1, dict(zip(description.action_names, err.round(3), strict=True))
    assert robot.state is SafeState.DISABLED and robot.emulator is None  # closed: disabled, emulator stopped
