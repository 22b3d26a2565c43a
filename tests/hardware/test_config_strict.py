"""hardware.toml is parsed strictly: an unknown key or table is refused with one line naming the file, the table,
the key and the closest valid name; two motors on one id and two arms on one bus are refused naming them; and a
misspelt gain is refused before any bus is opened (no frame reaches the emulator)."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from xr1cli.errors import HardwareError
from xr1cli.hardware import config as hc
from xr1cli.hardware.config import parse_hardware
from xr1cli.hardware.diagnostics.sniffer import Sniffer
from xr1cli.hardware.robot.backend import CanRobot
from xr1cli.robots.description import load_robot

from .conftest import TINY

MAGIC = Path(__file__).resolve().parents[2] / "robots" / "agilex_dual"


def _tiny() -> dict:
    return tomllib.loads((TINY / "hardware.toml").read_text())


def _magic() -> dict:
    return tomllib.loads((MAGIC / "hardware.toml").read_text())


def _refused(raw: dict, robot: str, match: str) -> str:
    with pytest.raises(HardwareError, match=match) as e:
        parse_hardware(raw, load_robot(TINY if robot == "tiny" else "agilex_dual"), Path("hw.toml"))
    assert "\n" not in str(e.value)
    return str(e.value)


# every table, every key: a misspelling of each valid key is refused naming that key
TINY_TABLES = [
    ("bus", hc.BUS_KEYS, lambda r: r["bus"], "hw.toml"),
    ("control", hc.CONTROL_KEYS, lambda r: r["control"], "hw.toml [control]"),
    ("motors[1]", hc.MOTOR_KEYS, lambda r: r["motors"][1], "hw.toml motors[1] ('elbow')"),
]


@pytest.mark.parametrize(("table", "keys", "get", "where"), TINY_TABLES, ids=[t[0] for t in TINY_TABLES])
def test_every_misspelt_key_is_refused_with_the_closest_name(table: str, keys, get, where: str) -> None:
    for key in keys:
        raw = _tiny()
        t = get(raw)
        t[key + "x"] = t.get(key, 1)  # "kpx", "channelx", ...
        message = _refused(raw, "tiny", f"unknown key '{key}x' \\(did you mean '{key}'\\?")
        assert message.startswith(where.split(" ")[0]), message


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda r: r["motors"][0].update(kpp=200.0), r"hw.toml motors\[0\] \('shoulder'\): unknown key 'kpp' \(did "
                                                     r"you mean 'kp'\? valid: joint, can_id"),
        (lambda r: r["control"].update(servo_hzz=100.0), r"hw.toml \[control\]: unknown key 'servo_hzz' \(did you "
                                                         r"mean 'servo_hz'\?"),
        (lambda r: r.update(buss={"interface": "virtual"}), r"hw.toml: unknown key 'buss' \(did you mean 'bus'\?"),
        (lambda r: r["defaults"].update(kdd=1.0), r"hw.toml \[defaults\]: unknown key 'kdd' \(did you mean 'kd'\?"),
        (lambda r: r["defaults"].update(can_id=1), r"\[defaults\]: unknown key 'can_id'"),  # an id is per motor
        (lambda r: r["bus"].update(reply_timout=0.01), r"did you mean 'reply_timeout'\?"),
        (lambda r: r.update(cameras=[{"name": "wrist", "sorce": 0}]), r"cameras\[0\]: unknown key 'sorce' \(did "
                                                                      r"you mean 'source'\?"),
        (lambda r: r.update(zzz=1), r"unknown key 'zzz' \(valid: bus, control"),  # nothing close: the list
    ],
    ids=["motor-gain", "control", "table", "defaults", "defaults-id", "bus", "camera", "nothing-close"],
)  # fmt: skip
def test_unknown_keys_and_tables_are_refused(edit, match: str) -> None:
    raw = _tiny()
    edit(raw)
    _refused(raw, "tiny", match)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda r: r["arms"][0].update(speed_precent=50), r"arms\[0\]: unknown key 'speed_precent' \(did you mean "
                                                          r"'speed_percent'\?"),
        (lambda r: r["arms"][0]["bus"].update(chanel="can9"), r"arms\[0\] bus: unknown key 'chanel' \(did you mean "
                                                              r"'channel'\?"),
        (lambda r: r["leaders"][0].update(timout=0.1), r"leaders\[0\]: unknown key 'timout' \(did you mean "
                                                       r"'timeout'\?"),
        (lambda r: r["arms"][1]["bus"].update(channel="can0"), r"arms 'left' and 'right' are both on bus "
                                                               r"socketcan:can0; each Piper arm needs a bus of its own"),
    ],
    ids=["arm", "arm-bus", "leader", "two-arms-one-bus"],
)  # fmt: skip
def test_piper_tables_are_strict_and_arms_need_buses_of_their_own(edit, match: str) -> None:
    raw = _magic()
    edit(raw)
    _refused(raw, "magic", match)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda r: r["motors"][1].update(can_id=0x01), r"motors 'shoulder' and 'elbow' share id 0x01 \('elbow''s CAN "
                                                       r"id\)"),
        (lambda r: r["motors"][2].update(master_id=0x12), r"motors 'elbow' and 'arm_gripper' share id 0x12"),
        (lambda r: r["motors"][2].update(can_id=0x11), r"motors 'shoulder' and 'arm_gripper' share id 0x11"),
    ],
    ids=["can-id", "master-id", "can-id-is-a-master-id"],
)  # fmt: skip
def test_a_duplicate_id_names_both_motors(edit, match: str) -> None:
    raw = _tiny()
    edit(raw)
    _refused(raw, "tiny", match)


def test_a_misspelt_gain_is_refused_before_any_bus_opens(tiny, tiny_hw, emulator, tmp_path) -> None:
    text = (TINY / "hardware.toml").read_text().replace("kp = 15.0", "kpp = 15.0")
    text = text.replace('channel = "tiny-arm"', f'channel = "{tiny_hw.bus.channel}"')
    path = tmp_path / "hardware.toml"
    path.write_text(text)
    with Sniffer([tiny_hw.bus.channel]) as sniffer:
        with pytest.raises(HardwareError, match=r"motors\[1\] \('elbow'\): unknown key 'kpp' \(did you mean 'kp'\?"):
            CanRobot(tiny, path).connect()
        frames = copy.deepcopy(sniffer.snapshot())
    assert frames == {tiny_hw.bus.channel: []}  # not one frame reached the motors
    assert emulator.frames_in == 0
