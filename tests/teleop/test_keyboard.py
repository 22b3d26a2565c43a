"""Keyboard teleop driven through a real pseudo-terminal, as over SSH: keystrokes in, recorded motion out."""

from __future__ import annotations

import os
import pty
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from xr1cli.data.episode import read_episode
from xr1cli.teleop.keyboard import STEP
from xr1cli.teleop.terminal import parse_keys

SETTLE = 1.5  # [s] for the arm to catch up with its target after the last key


class Pty:
    """``xr1`` running on the slave side of a pty; we type on the master side and read the screen."""

    def __init__(self, *args: str) -> None:
        master, slave = pty.openpty()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "xr1cli.cli.main", *args],
            stdin=slave,
            stdout=slave,
            stderr=slave,
            close_fds=True,
            start_new_session=True,
            env={**os.environ, "COLUMNS": "200"},
            # a test run started in the background (`cmd &`) inherits SIGINT ignored, and Python then never raises
            # KeyboardInterrupt: give the child the default disposition a user's terminal gives it
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
        os.close(slave)
        self.master = master
        self.screen = b""

    def pump(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            ready, _, _ = select.select([self.master], [], [], left)
            if ready:
                try:
                    self.screen += os.read(self.master, 65536)
                except OSError:  # the child closed the terminal
                    return

    def wait_for(self, text: str, timeout: float = 180.0) -> None:
        # A hang guard, not a timing assertion: on a loaded 2-core host the child's start (torch, MuJoCo, the IK
        # model, the first render) has taken over 60 s before its first line.
        end = time.monotonic() + timeout
        while text.encode() not in self.screen:
            if time.monotonic() > end or self.proc.poll() is not None:
                self.pump(0.2)
                pytest.fail(f"never saw {text!r}; screen: {self.screen[-800:].decode(errors='replace')}")
            self.pump(0.1)

    def type(self, keys: str, gap: float = 0.1) -> None:
        for key in keys:
            os.write(self.master, key.encode())
            self.pump(gap)

    def finish(self, timeout: float = 60.0) -> int:
        end = time.monotonic() + timeout
        while self.proc.poll() is None and time.monotonic() < end:
            self.pump(0.1)
        if self.proc.poll() is None:
            self.proc.kill()
            pytest.fail("xr1 record did not exit")
        self.pump(0.1)
        os.close(self.master)
        return self.proc.returncode


def test_parse_keys() -> None:
    assert parse_keys("wa\x1b[A\x1b[D \t\r\x7fq\x1b") == [
        "w",
        "a",
        "up",
        "left",
        "space",
        "tab",
        "enter",
        "backspace",
        "q",
        "esc",
    ]
    assert parse_keys("\x1b[1;5Cx") == ["x"]  # an unknown sequence is skipped whole


def test_keys_move_the_end_effector_and_enter_saves(tmp_path: Path) -> None:
    term = Pty("record", "--robot", "ur5e", "--task", "pick_place", "--teleop", "keyboard", "--out", str(tmp_path),
               "--camera-size", "32")  # fmt: skip
    term.wait_for("xyz")
    term.type("wwwww")  # +x, 5 steps
    term.type("fff")  # -z, 3 steps
    term.type("a")  # +y, 1 step
    term.pump(SETTLE)
    term.type("\r")
    assert term.finish() == 0, term.screen.decode(errors="replace")[-800:]
    assert b"episode saved" in term.screen and b"grip open" in term.screen

    (path,) = tmp_path.glob("*.mcap")
    episode = read_episode(path, images=False)
    assert episode.meta.source == "teleop"
    moved = episode.ee_poses["arm"][-1, :3] - episode.ee_poses["arm"][0, :3]
    np.testing.assert_allclose(moved, [5 * STEP, STEP, -3 * STEP], atol=0.005)
    preview = cv2.imread(str(tmp_path / "preview.png"))
    assert preview is not None and preview.shape[0] >= 96


def test_two_arms_switch_grip_and_discard(tmp_path: Path) -> None:
    term = Pty("record", "--robot", "franka_dual", "--task", "handover", "--teleop", "keyboard", "--episodes", "2",
               "--out", str(tmp_path), "--camera-size", "16")  # fmt: skip
    term.wait_for("[left]")
    term.type("\t")  # to the right arm
    term.wait_for("[right]")
    term.type("rrrr ")  # up 4 steps, close its gripper
    term.wait_for("grip closed")  # the gripper command ramps in real time: on a busy machine it takes longer
    term.pump(SETTLE)
    term.type("\r")  # save episode 1
    term.wait_for("episode seed 1")
    term.type("ddd")
    term.type("x")  # discard episode 2
    assert term.finish() == 0, term.screen.decode(errors="replace")[-800:]
    assert b"episode discarded" in term.screen

    (path,) = tmp_path.glob("*.mcap")  # only the saved one
    episode = read_episode(path, images=False)
    assert episode.meta.seed == 0
    right = episode.ee_poses["right"][-1, :3] - episode.ee_poses["right"][0, :3]
    left = episode.ee_poses["left"][-1, :3] - episode.ee_poses["left"][0, :3]
    np.testing.assert_allclose(right, [0, 0, 4 * STEP], atol=0.005)
    assert np.linalg.norm(left) < 0.003
    final = episode.actions[-1]
    assert final[7] == 0.0 and final[15] > 0.5  # left gripper open, right closing (per arm: 7 joints, gripper)
