"""`xr1 record`: real episodes on disk, seeds, fixed timestamps, keep-failed, one-line errors, Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.cli.helpers import run_cli
from xr1cli import experts
from xr1cli.data.episode import read_episode
from xr1cli.experts.base import Expert, PlanContext, Segment
from xr1cli.robots.description import load_robot

XR1 = [sys.executable, "-m", "xr1cli.cli.main"]


def test_scripted_record_writes_successful_episodes(tmp_path: Path) -> None:
    r = run_cli(
        "record", "--robot", "ur5e", "--task", "press_button", "--teleop", "scripted", "--episodes", "2",
        "--seed", "5", "--out", str(tmp_path), "--camera-size", "32",
    )  # fmt: skip
    assert r.code == 0, r.err
    assert "kept 2 episode(s) (2 successful) of 2 trial(s)" in r.out
    files = sorted(tmp_path.glob("*.mcap"))
    assert len(files) == 2 and not list(tmp_path.glob("*.part"))
    d = load_robot("ur5e")
    episodes = [read_episode(f) for f in files]
    assert sorted(e.meta.seed for e in episodes) == [5, 6]
    for e in episodes:
        assert e.meta.source == "scripted" and e.meta.success is True
        assert e.meta.fps == d.control_hz and e.meta.task == "press_button" and e.meta.instruction
        np.testing.assert_allclose(e.timestamps, np.arange(e.n_frames) / d.control_hz, atol=1e-9)
        assert e.actions.shape == (e.n_frames, d.action_dim) and e.states.shape == e.actions.shape
        assert set(e.meta.cameras) == set(d.camera_names)
        assert e.frames(d.camera_names[0]).shape == (e.n_frames, 32, 32, 3)
        # the recorded motion went down to the button and came back up
        z = e.ee_poses["arm"][:, 2]
        assert z.min() < z[0] - 0.1 and z[-1] > z.min() + 0.05


class IdleExpert(Expert):
    """Does nothing: every trial fails."""

    task = "pick_place"

    def plan(self, ctx: PlanContext) -> list[Segment]:
        return [Segment("wait", settle=5)]


@pytest.mark.parametrize("keep_failed", [False, True])
def test_failed_scripted_episodes_are_dropped_unless_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, keep_failed: bool
) -> None:
    monkeypatch.setattr(experts, "make_expert", lambda task: IdleExpert())
    args = ["record", "--robot", "ur5e", "--task", "pick_place", "--episodes", "2", "--out", str(tmp_path)]
    r = run_cli(*args, "--camera-size", "16", *(["--keep-failed"] if keep_failed else []))
    assert r.code == 0, r.err
    files = list(tmp_path.glob("*.mcap"))
    assert not list(tmp_path.glob("*.part"))
    if keep_failed:
        assert len(files) == 2 and all(read_episode(f, images=False).meta.success is False for f in files)
    else:
        assert files == [] and "kept 0 episode(s) (0 successful) of 2 trial(s)" in r.out


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--robot", "ur5", "--task", "pick_place"], "unknown robot 'ur5'. Did you mean 'ur5e'?"),
        (["--robot", "ur5e", "--task", "handover"], "task 'handover' needs 2 arms"),
        (["--robot", "ur5e", "--task", "juggle"], "unknown task 'juggle'"),
        (["--robot", "ur5e", "--task", "pick_place", "--teleop", "joystick"], "Valid: keyboard, leader, scripted"),
        (["--robot", "ur5e", "--task", "pick_place", "--episodes", "0"], "--episodes must be at least 1"),
        (["--robot", "ur5e", "--task", "pick_place", "--camera-size", "4"], "--camera-size must be within"),
        (["--robot", "ur5e", "--task", "pick_place", "--seed", "-1"], "--seed must be non-negative"),
        (["--robot", "ur5e", "--task", "pick_place", "--perturb", "fog"], "unknown perturbation 'fog'"),
        (["--robot", "ur5e", "--task", "pick_place", "--episodes", "two"], "Invalid value for '--episodes'"),
    ],
)
def test_user_errors_are_one_line_exit_2(tmp_path: Path, args: list[str], needle: str) -> None:
    r = run_cli("record", *args, "--out", str(tmp_path / "out"))
    assert r.code == 2
    assert needle in r.err and len(r.err.strip().splitlines()) == 1, r.err
    assert not (tmp_path / "out").exists()


def test_ctrl_c_keeps_completed_episodes_and_the_one_in_progress(tmp_path: Path) -> None:
    """SIGINT without a TTY: completed episodes stay, the interrupted one is finished (note 'interrupted')."""
    cmd = [*XR1, "record", "--robot", "ur5e", "--task", "pick_place", "--episodes", "50", "--out", str(tmp_path)]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.Popen(
        [*cmd, "--camera-size", "16"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        # a test run started in the background (`cmd &`) inherits SIGINT ignored, and Python then never raises
        # KeyboardInterrupt: give the child the default disposition a user's terminal gives it
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        if list(tmp_path.glob("*.mcap")) and list(tmp_path.glob("*.part")):
            break
        time.sleep(0.05)
    else:
        proc.kill()
        pytest.fail("no episode was completed in time")
    time.sleep(0.3)  # well inside the next trial
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    assert "interrupted" in out.decode()
    assert not list(tmp_path.glob("*.part"))
    episodes = [read_episode(f, images=False) for f in sorted(tmp_path.glob("*.mcap"))]
    assert len(episodes) >= 2
    interrupted = [e for e in episodes if e.meta.note == "interrupted"]
    assert len(interrupted) == 1 and interrupted[0].n_frames > 0
    assert all(e.meta.success for e in episodes if e.meta.note != "interrupted")
