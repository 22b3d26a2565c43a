"""The Cobot Magic's two Piper arms over SLCAN from another process: `xr1 hw emulate --robot agilex_dual --task
handover` serves each arm on an emulated adapter of its own, and `xr1 deploy --backend can --expert` runs the
handover through them (the path a USB SLCAN adapter per arm takes)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.cli.helpers import run_cli
from xr1cli.robots.description import load_robot

pytestmark = pytest.mark.slow


@pytest.fixture
def emulated_magic() -> Iterator[tuple[dict[str, str], str]]:
    """`xr1 hw emulate` in a subprocess: ({arm: socket:// URL}, the emulator-control address)."""
    env = {**os.environ, "MUJOCO_GL": "egl", "COLUMNS": "400"}
    cmd = [sys.executable, "-m", "xr1cli.cli.main", "hw", "emulate", "--robot", "agilex_dual", "--task", "handover",
           "--seconds", "240"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        urls: dict[str, str] = {}
        control = None
        deadline = time.monotonic() + 60
        while control is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            if m := re.search(r"Piper arm '(\w+)'.* on (socket://127\.0\.0\.1:\d+)", line):
                urls[m[1]] = m[2]
            if m := re.search(r"--emulator-control (127\.0\.0\.1:\d+)", line):
                control = m[1]
        assert set(urls) == {"left", "right"} and control, "the emulator did not start"
        yield urls, control
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def _hardware_on(urls: dict[str, str], path: Path) -> Path:
    """The shipped hardware.toml with each follower on its emulated adapter. The silence timeouts are widened to
    1 s: a loaded 2-core test machine can leave either process unscheduled longer than the real arm's 50 ms."""
    text = (load_robot("agilex_dual").folder / "hardware.toml").read_text().split("[[leaders]]")[0]
    for arm, channel in (("left", "can0"), ("right", "can1")):
        text = text.replace(f'interface = "socketcan"\nchannel = "{channel}"',
                            f'interface = "slcan"\nchannel = "{urls[arm]}"')  # fmt: skip
    text = re.sub(r"(feedback_timeout|stream_timeout) = [0-9.]+", r"\1 = 1.0", text)
    assert text.count('interface = "slcan"') == 2
    path.write_text(text)
    return path


def test_handover_runs_on_two_piper_arms_over_slcan(emulated_magic, tmp_path: Path) -> None:
    urls, control = emulated_magic
    hw = _hardware_on(urls, tmp_path / "hardware.toml")
    out = tmp_path / "deploy"
    r = run_cli("deploy", "--backend", "can", "--robot", "agilex_dual", "--task", "handover", "--expert",
                "--hardware", str(hw), "--emulator-control", control, "--episodes", "1", "--seed", "100000",
                "--videos", "0", "--out", str(out))  # fmt: skip
    assert r.code == 0, r.err
    result = json.loads((out / "results.json").read_text())
    assert result["backend"] == "can" and result["aggregate"]["trips"] == 0
    assert result["aggregate"]["successes"] == 1, result["episodes"]
