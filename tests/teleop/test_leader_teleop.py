"""`xr1 record --teleop leader --emulate` on the Cobot Magic (robots/agilex_dual): emulated leader arms on
python-can virtual buses replay the scripted expert, the simulated followers track them, real MCAP episodes.

The tracking bounds pinned here are the ones docs/piper.md states (measured on the loaded 2-core host over 9 episodes of
press_button, pick_place and handover: lag-1 error <= 0.024 rad, same-frame error <= 0.11 rad, every action within
0.002 rad of the replayed trajectory)."""

from __future__ import annotations

import functools
import re
import threading
from pathlib import Path

import numpy as np
import pytest

from tests.cli.helpers import run_cli
from xr1cli.data.episode import read_episode
from xr1cli.experts import ExpertPolicy, make_expert
from xr1cli.hardware.config import load_hardware
from xr1cli.robots.description import load_robot
from xr1cli.robots.interface import action_space
from xr1cli.sim.backend import SimRobot
from xr1cli.teleop import leader as leader_teleop

MAGIC = Path(__file__).parents[2] / "robots" / "agilex_dual"
SETTLE = 0.5  # [s] the bounds hold after this (the first frames start from the reset pose)
LAG1_BOUND = 0.05  # [rad] |follower joints at frame i+1 - leader at frame i|: one control period to get there
SAME_FRAME_BOUND = 0.15  # [rad] |follower joints at frame i - leader at frame i|: includes a period of leader motion
# [rad] every recorded action lies this close to the replayed trajectory: 0.002 measured on the 2-core host, 0.046
# with two trainings beside the test (a stalled loop sees the leader several samples on, and the rate limit makes the
# follower catch up over a few steps); a swapped arm, joint or gripper mapping is 0.1-1 rad off it
ON_TRAJECTORY = 0.06
# CAN followers (emulated Piper arms), measured on the loaded 2-core host: 0.044 rad two frames later, 0.14 rad at
# the same frame
CAN_LAG2_BOUND = 0.1  # [rad] |follower joints at frame i+2 - leader at frame i|
CAN_SAME_FRAME_BOUND = 0.25  # [rad]


def _hardware(tmp_path: Path, timeout: float) -> Path:
    """The shipped hardware.toml with every leader's timeout set to ``timeout`` [s], and the CAN followers'
    feedback and command-stream timeouts to 1 s (a loaded test host can stall a thread for more than the shipped
    0.05-0.1 s; the stale test sets its own; the followers' own timeouts have their suite, tests/hardware)."""
    text = re.sub(r"(?m)^timeout = 0\.1\b", f"timeout = {timeout}", (MAGIC / "hardware.toml").read_text())
    text = re.sub(r"(?m)^(feedback_timeout|stream_timeout) = [0-9.]+", r"\1 = 1.0", text)
    path = tmp_path / "hardware.toml"
    path.write_text(text)
    assert [x.timeout for x in load_hardware(load_robot("agilex_dual"), path).leaders] == [timeout, timeout]
    return path


def _record(tmp_path: Path, *extra: str, timeout: float = 1.0, task: str = "press_button"):
    return run_cli(
        "record", "--robot", "agilex_dual", "--task", task, "--teleop", "leader", "--emulate",
        "--hardware", str(_hardware(tmp_path, timeout)), "--out", str(tmp_path / "out"), "--camera-size", "16", *extra,
    )  # fmt: skip


def _expert(task: str, seed: int) -> np.ndarray:
    """The scripted expert's actions (N, D) for ``seed``, computed here the way a scripted trial does."""
    d = load_robot("agilex_dual")
    with SimRobot(d, task=task, camera_size=(16, 16)) as sim:
        obs = sim.reset(seed)
        policy = ExpertPolicy(d, make_expert(task))
        policy.reset(obs, sim.keypoints(), seed)
        return np.array([policy.act() for _ in range(policy.n_steps)])


def _distance_to(reference: np.ndarray, hz: float, rows: np.ndarray) -> np.ndarray:
    """Per row of ``rows`` (M, D), the max-abs distance to the nearest point of ``reference`` (N, D) sampled at
    ``hz`` and interpolated linearly (the emulated leader's replay), at 1 ms resolution."""
    t = np.arange(len(reference)) / hz
    dense_t = np.arange(0.0, t[-1] + 1e-9, 0.001)
    dense = np.stack([np.interp(dense_t, t, reference[:, j]) for j in range(reference.shape[1])], 1)
    return np.array([np.abs(dense - r).max(1).min() for r in rows])


@pytest.mark.parametrize(
    ("backend", "lag", "lag_bound", "same_bound"),
    [("sim", 1, LAG1_BOUND, SAME_FRAME_BOUND), ("can", 2, CAN_LAG2_BOUND, CAN_SAME_FRAME_BOUND)],
)
def test_leader_recording_tracks_the_replayed_expert(
    tmp_path: Path, backend: str, lag: int, lag_bound: float, same_bound: float
) -> None:
    """The followers: simulated, or (`--backend can --emulate`) the Cobot Magic's two Piper arms emulated on their
    own virtual buses in front of the task scene and commanded frame by frame as real ones are. Either way the
    episode is the same kind, and the followers track the leaders within the bounds docs/piper.md states."""
    r = _record(tmp_path, "--episodes", "1", "--seed", "3", "--backend", backend)
    assert r.code == 0, r.err
    assert "kept 1 episode(s) (1 successful) of 1 trial(s)" in r.out
    (path,) = (tmp_path / "out").glob("*.mcap")
    e = read_episode(path)
    d = load_robot("agilex_dual")
    assert e.meta.source == "teleop" and e.meta.success is True and e.meta.seed == 3 and e.meta.note == ""
    assert e.meta.action_names == d.action_names and e.actions.shape == (e.n_frames, d.action_dim)
    np.testing.assert_allclose(e.timestamps, np.arange(e.n_frames) / d.control_hz, atol=1e-9)
    assert e.meta.cameras == d.camera_names and e.frames(d.camera_names[0]).shape == (e.n_frames, 16, 16, 3)
    assert e.frames(d.camera_names[0]).std() > 1  # rendered (on can: by the emulated scene), not blank

    # what the follower was told is what the leaders replayed: the expert's trajectory, both arms in robot.toml's
    # order (a swapped arm, joint or gripper mapping is ~0.1-1 rad off it)
    reference = _expert("press_button", 3)
    assert np.ptp(reference[:, : d.arms[0].dof], axis=0).max() > 0.2  # the replay does move
    on = _distance_to(reference, d.control_hz, e.actions)
    assert on.max() <= ON_TRAJECTORY, on.max()

    # the followers track the leaders `lag` frames later (sim: one period; a CAN arm's setpoint is ramped over the
    # period after act() and its joints follow on the arm's own servo, so two)
    joints = [i for i, name in enumerate(d.action_names) if not name.endswith("gripper")]
    k = int(SETTLE * d.control_hz)
    states, actions = e.states[:, joints], e.actions[:, joints]
    lagged = np.abs(states[k + lag :] - actions[k:-lag]).max()
    same = np.abs(states[k:] - actions[k:]).max()
    assert lagged <= lag_bound and same <= same_bound, (lagged, same)
    assert np.ptp(states, axis=0).max() > 0.2  # and they moved


def test_a_follower_fault_ends_the_recording_in_one_line_and_keeps_the_episode(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A collision on the left follower 1 s into the first trial: the robot disables both arms; the recording stops
    with the fault's line and keeps what it had."""
    from xr1cli.hardware.emulation import robots as emulator

    stations = []
    real_scene, real_play = emulator.emulate_scene, leader_teleop.EmulatedLeaders.play

    def keep(*args, **kwargs):
        stations.append(real_scene(*args, **kwargs))
        return stations[-1]

    def colliding(self, robot, episode):
        started = real_play(self, robot, episode)
        timer = threading.Timer(1.0, lambda: setattr(stations[0].arms["left"].faults, "collision_joint", 2))
        timer.daemon = True
        timer.start()
        return started

    monkeypatch.setattr(leader_teleop.EmulatedLeaders, "play", colliding)
    monkeypatch.setattr(emulator, "emulate_scene", keep)
    r = _record(tmp_path, "--episodes", "2", "--backend", "can")
    assert r.code == 1, r.err
    last = r.err.strip().splitlines()[-1]
    assert "Traceback" not in r.err
    assert last.startswith("error: follower: ") and "arm 'left' reports COLLISION on joint 2" in last, last
    assert "kept 1 episode(s) (0 successful) of 1 trial(s)" in r.out
    (path,) = (tmp_path / "out").glob("*.mcap")
    e = read_episode(path, images=False)
    assert e.meta.note == last.removeprefix("error: ")
    assert 10 <= e.n_frames <= 2.0 * 20, e.n_frames  # up to the fault: ~1 s at 20 Hz


def test_a_stale_leader_ends_the_session_in_one_line_and_keeps_the_episode(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(
        leader_teleop, "EmulatedLeaders", functools.partial(leader_teleop.EmulatedLeaders, silent_after=1.0)
    )
    r = _record(tmp_path, "--episodes", "3", timeout=0.3)
    assert r.code == 1, r.err
    last = r.err.strip().splitlines()[-1]
    assert re.fullmatch(
        r"error: leader '(left|right)_leader' \(follows '(left|right)', virtual:xr1-leader-\S+\) is stale: no complete"
        r" set for \d+ ms of joint 0x155-0x157 \+ gripper 0x159 frames \(timeout 300 ms\)",
        last,
    ), last
    assert "Traceback" not in r.err
    assert "kept 1 episode(s) (0 successful) of 1 trial(s)" in r.out  # the session stopped at the fault
    (path,) = (tmp_path / "out").glob("*.mcap")
    assert not list((tmp_path / "out").glob("*.part"))
    e = read_episode(path, images=False)
    assert e.meta.note == last.removeprefix("error: ")
    # everything up to the fault is there: ~1 s of replay + up to the timeout, at 20 Hz
    assert 15 <= e.n_frames <= (1.0 + 0.3) * 20 + 10, e.n_frames


def test_a_leader_jump_is_a_ramp_for_the_follower(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The left leader's J1 jumps by 1.5 rad; the follower gets there at the velocity limit, never in one step."""
    d = load_robot("agilex_dual")
    jump_at, n = 10, 50  # the replay's sample of the jump

    def jumping(robot, episode) -> np.ndarray:
        home = robot.observe().state(d)
        actions = np.tile(home, (n, 1))
        actions[jump_at:, 0] += 1.5
        return actions

    monkeypatch.setattr(leader_teleop, "expert_actions", jumping)
    r = _record(tmp_path, "--episodes", "1")
    assert r.code == 0, r.err
    (path,) = (tmp_path / "out").glob("*.mcap")
    e = read_episode(path, images=False)
    step = np.abs(np.diff(e.actions, axis=0))
    cap = np.minimum(action_space(d).max_velocity / d.control_hz, load_hardware(d).max_step)
    assert (step <= cap + 1e-9).all()
    j1 = e.actions[:, 0]
    assert step[:, 0].max() == pytest.approx(cap[0])  # it did ramp at the cap ...
    target = e.actions[0, 0] + 1.5
    assert abs(j1[-1] - target) < 1e-3  # ... all the way to the leader
    start = int(np.argmax(step[:, 0] > 1e-6))  # the frame the recorder first saw the jump (its clock, not the replay's)
    ramp = int(np.argmax(np.abs(j1 - target) < 1e-3))
    assert ramp - start >= int(1.5 / cap[0]) - 1  # 1.5 rad at 0.157 rad per step: ~10 steps, not 1
    assert abs(e.states[-1, 0] - target) < 0.02  # the follower is there at the end


@pytest.mark.parametrize(
    ("args", "code", "needle"),
    [
        (
            ["--robot", "agilex_dual", "--teleop", "scripted", "--emulate"],
            2,
            "--emulate and --hardware are for --teleop leader",
        ),
        (
            ["--robot", "ur5e", "--teleop", "leader"],
            1,
            "robots/ur5e/hardware.toml describes no leader arms ([[leaders]], docs/piper.md); --teleop leader needs them",
        ),
        (
            ["--robot", "agilex_dual", "--teleop", "scripted", "--backend", "can"],
            1,
            "--teleop scripted on --backend can: scripted and keyboard demonstrations are recorded in simulation",
        ),
        (
            ["--robot", "agilex_dual", "--teleop", "leader", "--emulate", "--channel", "can5"],
            2,
            "--channel is a --backend can option",
        ),
        # this host has no SocketCAN: the shipped followers' can0 cannot be opened (before the leaders: the robot
        # connects first)
        (
            ["--robot", "agilex_dual", "--teleop", "leader", "--backend", "can"],
            1,
            "cannot open CAN bus socketcan:can0",
        ),
        # ... nor the shipped leaders' can2
        (
            ["--robot", "agilex_dual", "--teleop", "leader"],
            1,
            "leader 'left_leader' (follows 'left'): cannot open CAN bus socketcan:can2",
        ),
    ],
)
def test_leader_user_errors_are_one_line(tmp_path: Path, args: list[str], code: int, needle: str) -> None:
    r = run_cli("record", "--task", "press_button", *args, "--out", str(tmp_path / "out"))
    assert r.code == code, r.err
    assert needle in r.err and len(r.err.strip().splitlines()) == 1, r.err
    assert not list(tmp_path.glob("out/*.mcap"))
