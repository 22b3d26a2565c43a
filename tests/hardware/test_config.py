"""hardware.toml: validation, cross-checks against robot.toml, and every robot folder's file."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from xr1cli.errors import HardwareError
from xr1cli.hardware.config import hardware_template, load_hardware, parse_hardware
from xr1cli.robots.description import load_robot, robot_folders, robot_names

from .conftest import TINY


def _raw() -> dict:
    return tomllib.loads((TINY / "hardware.toml").read_text())


def test_fixture_loads_in_action_order(tiny) -> None:
    hw = load_hardware(tiny)
    assert [m.joint for m in hw.motors] == list(tiny.action_names)
    elbow = hw.motor("elbow")
    assert elbow.to_motor(0.1) == 0.0 and elbow.from_motor(elbow.to_motor(0.7)) == pytest.approx(0.7)
    grip = hw.motor("arm_gripper")
    assert grip.is_gripper and grip.to_motor(1.0) == 1.0 and grip.from_motor(0.5) == 0.5


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda r: r["motors"].pop(), "no motor for 'arm_gripper'"),
        (lambda r: r["motors"][0].update(joint="wrist"), "'wrist' is not a joint"),
        (lambda r: r["motors"][1].update(can_id=0x01), "must all be distinct"),
        (lambda r: r["motors"][1].update(master_id=0x01), "must all be distinct"),
        (lambda r: r["motors"][0].update(motor_type="DM9999"), "motor_type 'DM9999' is not one of"),
        (lambda r: r["motors"][0].update(kp=600.0), "kp must be in"),
        (lambda r: r["motors"][0].update(can_id=0x7FF), "outside 0x001..0x7FE"),
        (lambda r: r["motors"][0].update(zero_offset=12.0), "maps outside ±PMAX"),
        (lambda r: r["motors"][0].update(gripper_open=0.0, gripper_closed=1.0), "gripper motors only"),
        (lambda r: r["bus"].update(interface="carrier-pigeon"), "interface 'carrier-pigeon' is not one of"),
        (lambda r: r["bus"].pop("channel"), "missing field 'channel'"),
        (lambda r: r["motors"][0].update(direction=2), "direction must be 1 or -1"),
    ],
)
def test_invalid_descriptions_name_the_problem(tiny, edit, message: str) -> None:
    raw = _raw()
    edit(raw)
    with pytest.raises(HardwareError, match=message):
        parse_hardware(raw, tiny, Path("hardware.toml"))


def test_missing_file_is_one_line(tiny, tmp_path: Path) -> None:
    with pytest.raises(HardwareError, match="has no hardware description"):
        load_hardware(tiny, tmp_path / "nope.toml")


@pytest.mark.parametrize("name", [n for n in robot_names() if (robot_folders()[n] / "hardware.toml").is_file()])
def test_every_robot_hardware_toml_validates(name: str) -> None:
    description = load_robot(name)
    hw = load_hardware(description)
    piper = [j for p in hw.piper_arms for j in (*description.arm(p.arm).joints, f"{p.arm}_gripper")]
    assert sorted([m.joint for m in hw.motors] + piper) == sorted(description.action_names)  # each joint: one driver


@pytest.mark.parametrize("name", robot_names())
def test_template_is_valid_for_every_robot(name: str) -> None:
    description = load_robot(name)
    hw = parse_hardware(tomllib.loads(hardware_template(description)), description, Path("template.toml"))
    assert len(hw.motors) == description.action_dim
