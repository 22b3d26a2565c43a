"""`xr1 hw` on a robot with Piper arms: `check` reads each arm's status (nothing is sent), the Damiao-only
commands say so in one line."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from tests.cli.helpers import run_cli
from xr1cli.hardware.config import load_hardware
from xr1cli.hardware.emulation.robots import emulate_robot
from xr1cli.robots.description import load_robot

_n = itertools.count()


@pytest.fixture
def on_virtual(tmp_path: Path):
    """The shipped agilex_dual hardware.toml moved onto private virtual channels, emulated arms serving them."""
    magic = load_robot("agilex_dual")
    n = next(_n)
    text = (magic.folder / "hardware.toml").read_text().replace('interface = "socketcan"', 'interface = "virtual"')
    text = text.replace('channel = "can0"', f'channel = "cli-{n}-left"').replace(
        'channel = "can1"', f'channel = "cli-{n}-right"'
    )
    path = tmp_path / "hardware.toml"
    path.write_text(text)
    hw = load_hardware(magic, path)
    station = emulate_robot(magic, hw, {p.arm: p.bus.channel for p in hw.piper_arms})
    yield path, station
    station.stop()


def test_check_reads_every_arm_and_enables_nothing(on_virtual) -> None:
    path, station = on_virtual
    r = run_cli("hw", "check", "--robot", "agilex_dual", "--hardware", str(path))
    assert r.code == 0, r.err
    assert "all 2 Piper arms OK" in r.out
    assert not any(any(e.enabled) for e in station.arms.values())
    assert all(e.mode.ctrl_mode == 0 for e in station.arms.values())  # nothing was commanded


def test_check_names_an_arm_fault_in_one_line(on_virtual) -> None:
    path, station = on_virtual
    station.arms["right"].faults.collision_joint = 4
    r = run_cli("hw", "check", "--robot", "agilex_dual", "--hardware", str(path))
    assert r.code == 1
    line = r.err.strip()
    assert "\n" not in line and "arm 'right': reports COLLISION on joint 4 ('right_joint4')" in line


@pytest.mark.parametrize("command", ["scan", "zero"])
def test_damiao_only_commands_say_so(command: str) -> None:
    r = run_cli("hw", command, "--robot", "agilex_dual", *(["--all", "--yes"] if command == "zero" else []))
    assert r.code == 1
    assert f"`xr1 hw {command}` is for Damiao motors; robot 'agilex_dual' has Piper arms (left, right)" in r.err
