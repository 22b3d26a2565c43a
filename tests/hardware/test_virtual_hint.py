"""`xr1 hw scan|check --interface virtual` in a process of its own: one line saying why nothing answers and how to
reach emulated motors (python-can's virtual bus exists only inside one process)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.cli.helpers import run_cli

TINY = Path(__file__).parent / "robots" / "tiny_arm"
XR1 = [sys.executable, "-m", "xr1cli.cli.main"]


@pytest.mark.parametrize("command", ["scan", "check"])
def test_virtual_bus_from_a_cli_process_says_how_to_reach_emulated_motors(command: str) -> None:
    r = subprocess.run(
        [*XR1, "hw", command, "--robot", str(TINY), "--interface", "virtual", "--channel", "alone"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    line = lines[0]
    assert line.startswith("error: 3 of 3 motors did not answer on virtual:alone")
    assert "a virtual bus only reaches the same process" in line
    assert "xr1 hw emulate" in line and "socket://" in line and "--emulate" in line


def test_a_virtual_bus_with_an_emulator_in_this_process_still_scans(tiny, tiny_hw, emulator) -> None:
    r = run_cli("hw", "scan", "--robot", str(TINY), "--interface", "virtual", "--channel", tiny_hw.bus.channel)
    assert r.code == 0, r.err
    assert "shoulder" in r.out and "virtual" in r.out
