"""`xr1 hw check --hardware FILE`: a hardware.toml validated without opening any bus, in one line either way."""

from __future__ import annotations

import shutil
from pathlib import Path

import can
import pytest

from tests.cli.helpers import run_cli

TINY = Path(__file__).resolve().parents[1] / "hardware" / "robots" / "tiny_arm"
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def no_bus(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any python-can bus opened during the command fails the test."""

    def refuse(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        raise AssertionError(f"a bus was opened: {args} {kwargs}")

    monkeypatch.setattr(can, "Bus", refuse)
    monkeypatch.setattr(can.interface, "Bus", refuse)


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    """A copy of the tiny_arm robot folder: its hardware.toml is the file under test."""
    folder = tmp_path / "tiny_arm"
    shutil.copytree(TINY, folder)
    return folder


def _edit(folder: Path, old: str, new: str) -> Path:
    path = folder / "hardware.toml"
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    ("robot", "summary"),
    [
        ("ur5e", "robot 'ur5e', 1 arm (arm: damiao), 7 Damiao motors, 1 bus (socketcan:can0)"),
        ("agilex_dual", "robot 'agilex_dual', 2 arms (left: piper, right: piper), 0 Damiao motors, 2 buses "
                        "(socketcan:can0, socketcan:can1), 2 leaders (left_leader -> left, right_leader -> right)"),
    ],
)  # fmt: skip
def test_a_shipped_file_is_ok_in_one_line(robot: str, summary: str, no_bus: None) -> None:
    path = ROOT / "robots" / robot / "hardware.toml"
    r = run_cli("hw", "check", "--hardware", str(path))
    assert r.code == 0, r.err
    assert r.out.strip() == f"{path} OK: {summary} (no bus opened)"
    assert r.err == ""


def test_a_copied_robot_folder_is_checked_against_its_own_robot(tiny: Path, no_bus: None) -> None:
    r = run_cli("hw", "check", "--hardware", str(tiny / "hardware.toml"))
    assert r.code == 0, r.err
    assert "robot 'tiny_arm', 1 arm (arm: damiao), 3 Damiao motors, 1 bus (virtual:tiny-arm)" in r.out


def test_offline_checks_a_robot_against_a_file_elsewhere(tiny: Path, tmp_path: Path, no_bus: None) -> None:
    elsewhere = tmp_path / "hw.toml"
    shutil.copy(tiny / "hardware.toml", elsewhere)
    r = run_cli("hw", "check", "--robot", str(tiny), "--hardware", str(elsewhere), "--offline")
    assert r.code == 0, r.err
    assert r.out.startswith(f"{elsewhere} OK: robot 'tiny_arm'")


def _one_line(r) -> str:  # noqa: ANN001 - a helpers.Result
    assert "Traceback" not in r.err
    lines = [ln for ln in r.err.splitlines() if ln.strip()]
    assert len(lines) == 1, r.err
    return lines[0]


def test_a_misspelt_key_is_one_line_with_the_closest_name(tiny: Path, no_bus: None) -> None:
    path = _edit(tiny, "kp = 20.0", "kpp = 20.0")
    r = run_cli("hw", "check", "--hardware", str(path))
    assert r.code == 1
    assert _one_line(r) == (
        f"error: {path} motors[0] ('shoulder'): unknown key 'kpp' (did you mean 'kp'? valid: joint, can_id, "
        "master_id, motor_type, direction, zero_offset, kp, kd, torque_limit, can_timeout, gripper_open, "
        "gripper_closed)"
    )


def test_a_duplicate_id_names_both_motors(tiny: Path, no_bus: None) -> None:
    path = _edit(tiny, "can_id = 0x02", "can_id = 0x01")
    r = run_cli("hw", "check", "--hardware", str(path))
    assert r.code == 1
    assert _one_line(r) == (
        f"error: {path}: motors 'shoulder' and 'elbow' share id 0x01 ('elbow''s CAN id); CAN ids and master ids "
        "must all be distinct"
    )


def test_a_missing_file_is_one_line(tmp_path: Path, no_bus: None) -> None:
    path = tmp_path / "hardware.toml"
    r = run_cli("hw", "check", "--hardware", str(path))
    assert r.code == 1
    assert _one_line(r) == f"error: {path}: no such file"


def test_a_file_outside_a_robot_folder_asks_for_the_robot(tiny: Path, tmp_path: Path, no_bus: None) -> None:
    elsewhere = tmp_path / "hw.toml"
    shutil.copy(tiny / "hardware.toml", elsewhere)
    r = run_cli("hw", "check", "--hardware", str(elsewhere))
    assert r.code == 2
    assert _one_line(r).startswith(f"error: {elsewhere}: no robot.toml beside it to check it against; name the robot")


def test_neither_robot_nor_file_is_a_usage_error() -> None:
    r = run_cli("hw", "check")
    assert r.code == 2
    assert "name the robot (--robot NAME) or the file to validate (--hardware FILE)" in _one_line(r)
