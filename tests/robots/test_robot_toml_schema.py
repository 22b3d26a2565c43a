"""robot.toml and kinematics.toml against their schema, over every key of every table: a misspelt key names the key
it meant, a wrong type and a value out of range name the field, and every missing field of a table is one line,
all of them reported in one run. Documents: every robot of the project, a data-only robot of each form."""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.cli.helpers import run_cli
from tests.robots.test_declared_values import EE_DELTA_ARM, POINT_PUSHER
from xr1cli.errors import RobotDescriptionError
from xr1cli.robots import description as desc_mod
from xr1cli.robots.description import PROJECT_ROBOTS
from xr1cli.robots.kinematics import KINEMATICS
from xr1cli.robots.robot_toml import DATA_ROBOT, SIM_ROBOT, parse_robot
from xr1cli.tomlfields import Key, Problems, Schema, check_table

LEGACY_EE_ARM = """
name = "legacy_arm"
control_hz = 10.0
[action]
space = "ee_deltas"
names = ["dx", "dy", "dz", "gripper"]
units = ["m", "m", "m", "1"]
grippers = ["gripper"]
[[cameras]]
name = "front"
role = "external"
"""
UR5E = PROJECT_ROBOTS / "ur5e"
DOCUMENTS = {
    "ur5e": (tomllib.loads((UR5E / "robot.toml").read_text()), SIM_ROBOT),
    "ee_delta_arm": (tomllib.loads(EE_DELTA_ARM), DATA_ROBOT),
    "pusher": (tomllib.loads(POINT_PUSHER), DATA_ROBOT),
    "legacy_arm": (tomllib.loads(LEGACY_EE_ARM), DATA_ROBOT),
}
WRONG_TYPE = {"string": 5, "number": "fast", "integer": 1.5, "boolean": "yes", "strings": "x", "numbers": ["a"],
              "pairs": [1.0], "rows": [1.0], "table": 3, "tables": 3, "string or integer": 1.5}  # fmt: skip


def _parse(raw: dict[str, Any]) -> list[str]:
    """The problems of a robot.toml (as parsed), one per line; [] when it is valid."""
    try:
        parse_robot(raw, UR5E, Path("robot.toml"))
    except RobotDescriptionError as e:
        return str(e).splitlines()
    return []


def _tables(raw: dict[str, Any], schema: Schema, path: tuple = ()) -> Iterator[tuple[tuple, dict, Schema]]:
    """(path to the table in the document, the table, its schema) for every table (an array's first one)."""
    yield path, raw, schema
    for name, key in schema.keys.items():
        if name in raw and key.kind == "table":
            yield from _tables(raw[name], key.schema, (*path, name))
        if name in raw and key.kind == "tables":
            yield from _tables(raw[name][0], key.schema, (*path, name, 0))


def _label(path: tuple) -> str:
    """How a message names the table at ``path``: ``robot.toml [arms[0].gripper]``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else f".{part}" if out else part
    return f"robot.toml [{out}]" if out else "robot.toml"


def _at(doc: dict, path: tuple) -> dict:
    for part in path:
        doc = doc[part]
    return doc


CASES = [
    (doc, path, key)
    for doc, (raw, schema) in DOCUMENTS.items()
    for path, table, tschema in _tables(raw, schema)
    for key in table
]


def _edited(doc: str, path: tuple, edit) -> dict:  # noqa: ANN001
    raw = copy.deepcopy(DOCUMENTS[doc][0])
    edit(_at(raw, path))
    return raw


def test_every_document_is_valid_as_written() -> None:
    for name, (raw, _) in DOCUMENTS.items():
        assert _parse(raw) == [], name


@pytest.mark.parametrize(("doc", "path", "key"), CASES, ids=[f"{d}:{_label(p)}:{k}" for d, p, k in CASES])
def test_a_misspelt_key_is_one_line_naming_the_key_it_meant(doc: str, path: tuple, key: str) -> None:
    typo = key[:-1] if len(key) > 3 else key + "s"  # the last letter lost (a short key: one too many)
    raw = _edited(doc, path, lambda t: t.__setitem__(typo, t.pop(key)))
    lines = _parse(raw)
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"{_label(path)}: unknown key '{typo}' (did you mean '{key}'? valid: "), lines


@pytest.mark.parametrize(("doc", "path", "key"), CASES, ids=[f"{d}:{_label(p)}:{k}" for d, p, k in CASES])
def test_a_wrong_type_is_one_line_naming_the_field(doc: str, path: tuple, key: str) -> None:
    schema = next(s for p, _, s in _tables(*DOCUMENTS[doc]) if p == path)
    raw = _edited(doc, path, lambda t: t.__setitem__(key, WRONG_TYPE[schema.keys[key].kind]))
    lines = _parse(raw)
    assert len(lines) == 1 and lines[0].startswith(_label(path) if schema.keys[key].kind != "table" else "robot"), lines
    assert f"'{key}'" in lines[0] or f"[{key}]" in lines[0] or f".{key}]" in lines[0], lines


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_every_missing_field_of_a_table_is_named_in_one_line(data: st.DataObject) -> None:
    doc = data.draw(st.sampled_from(sorted(DOCUMENTS)))
    path, table, schema = data.draw(st.sampled_from(list(_tables(*DOCUMENTS[doc]))))
    required = [k for k in schema.required if k in table]
    if not required:
        return
    gone = data.draw(st.lists(st.sampled_from(required), min_size=1, unique=True))
    raw = _edited(doc, path, lambda t: [t.pop(k) for k in gone])
    lines = _parse(raw)
    missing = [line for line in lines if "missing field" in line]
    assert len(missing) == 1, lines  # one line, whatever the number of fields
    assert missing[0].startswith(f"{_label(path)}: missing field")
    assert all(f"'{k}'" in missing[0] for k in gone), (gone, missing)


def test_problems_of_several_tables_are_all_reported_in_one_run() -> None:
    raw = copy.deepcopy(DOCUMENTS["ee_delta_arm"][0])
    raw["actoin"] = raw.pop("action")
    raw["control_hz"] = 0
    raw["state"]["unit"] = raw["state"].pop("units")
    raw["cameras"][0]["role"] = "extrenal"
    assert _parse(raw) == [
        "robot.toml: unknown key 'actoin' (did you mean 'action'? valid: name, title, control_hz, kinematics_source, "
        "state, action, cameras)",
        "robot.toml: field 'control_hz' must be > 0, got 0",
        "robot.toml [state]: unknown key 'unit' (did you mean 'units'? valid: names, units, grippers, frame)",
        "robot.toml [cameras[0]]: field 'role' is 'extrenal' (did you mean 'external'? valid: external, wrist)",
    ]


@pytest.mark.parametrize(
    ("doc", "edit", "line"),
    [
        ("ur5e", lambda r: r["arms"][0].update(velocity_limits=[-1.0] * 6), "field 'velocity_limits' must be > 0"),
        ("ur5e", lambda r: r["arms"][0].update(position_limits=[[1, 0]] * 6), "a limit with low >= high"),
        ("ur5e", lambda r: r["arms"][0].update(actuators=["a"]), "'actuators' needs one entry per joint (6), has 1"),
        ("ur5e", lambda r: r["arms"][0]["gripper"].update(open=0.0), "[arms[0].gripper]: open and closed must differ"),
        ("ur5e", lambda r: r["workspace"].update(table_size=[0.8]), "field 'table_size' needs 2 numbers, has 1"),
        ("ur5e", lambda r: r.update(action={"space": "ee_deltas"}), "field 'space' is 'ee_deltas' (valid: joint_pos"),
        ("ur5e", lambda r: r["arms"][0].update(wrist_camera="hand"), "wrist camera 'hand' is not in cameras"),
        ("ur5e", lambda r: r.update(mjcf="nothing.xml"), "mjcf file 'nothing.xml' does not exist"),
        ("ee_delta_arm", lambda r: r["action"].update(units=["m", "m", "m", "1"]), "unit 'm' should be 'm/step'"),
        ("ee_delta_arm", lambda r: r["action"].update(units=["mps"] * 4), "holds 'mps' (did you mean 'm/s'?"),
        ("ee_delta_arm", lambda r: r["state"].update(frame="bse"), "field 'frame' is 'bse' (did you mean 'base'?"),
        ("ee_delta_arm", lambda r: r["action"].update(limits=[[0, 1]]), "limits needs one [low, high] per value (4)"),
        ("ee_delta_arm", lambda r: r["state"].update(grippers=["claw"]), "grippers ['claw'] are not among the names"),
        ("ee_delta_arm", lambda r: r["state"].update(units=["m"] * 4), "gripper 'gripper' has unit 'm'"),
        ("ee_delta_arm", lambda r: r["state"].update(names=["x"] * 4), "field 'names' names 'x' twice"),
        ("pusher", lambda r: r["action"].update(frame="base"), "frame 'base' is for end-effector spaces"),
        ("pusher", lambda r: r.update(cameras=[]), "needs at least one [[cameras]] table"),
        ("pusher", lambda r: r["cameras"].append(dict(r["cameras"][0])), "camera 'front' is listed twice"),
    ],
)
def test_values_out_of_their_range_or_set(doc: str, edit, line: str) -> None:  # noqa: ANN001
    raw = copy.deepcopy(DOCUMENTS[doc][0])
    edit(raw)
    lines = _parse(raw)
    assert len(lines) == 1 and line in lines[0], lines


def test_kinematics_toml_reads_against_its_schema() -> None:
    raw = tomllib.loads((UR5E / "kinematics.toml").read_text())
    raw["arms"][0]["flange"] = raw["arms"][0].pop("flange_site")
    raw["arms"][0]["convention"] = "mhd"
    problems = Problems()
    check_table(raw, KINEMATICS, "kinematics.toml", problems)
    assert problems.lines == [
        "kinematics.toml [arms[0]]: unknown key 'flange' (did you mean 'flange_site'? valid: name, convention, rows, "
        "flange_site)",
        "kinematics.toml [arms[0]]: field 'convention' is 'mhd' (did you mean 'mdh'? valid: dh, mdh)",
    ]


def test_a_key_declares_only_what_it_can_check() -> None:
    with pytest.raises(ValueError, match="unknown key kind"):
        Key("float", "")
    with pytest.raises(ValueError, match="needs its schema"):
        Key("table", "")


BAD_ROBOT_TOML = [
    ("an unknown key", lambda t: t.replace("[[cameras]]", 'gripper_force = 3\n\n[[cameras]]', 1),
     "robot.toml [action]: unknown key 'gripper_force' (valid: "),
    ("a misspelt key", lambda t: t.replace("units = [\"m/step\"", "unit = [\"m/step\""),
     "robot.toml [action]: unknown key 'unit' (did you mean 'units'? valid: "),
    ("a wrong type", lambda t: t.replace("control_hz = 10.0", 'control_hz = "10 Hz"'),
     "robot.toml: field 'control_hz' has the wrong type (str; expected a number)"),
    ("two missing fields", lambda t: t.replace('space = "ee_deltas"\n', "").replace("names = [\"dx\"", "#"),
     "robot.toml [action]: missing fields 'space', 'names'"),
]  # fmt: skip


@pytest.mark.parametrize(("case", "edit", "line"), BAD_ROBOT_TOML, ids=[c for c, _, _ in BAD_ROBOT_TOML])
def test_the_cli_says_what_is_wrong_with_a_robot_toml_in_one_line(tmp_path, monkeypatch, case, edit, line) -> None:
    folder = tmp_path / "ee_delta_arm"
    folder.mkdir()
    (folder / "robot.toml").write_text(edit(EE_DELTA_ARM))
    monkeypatch.setenv("XR1_ROBOT_PATH", str(tmp_path))
    desc_mod._load_folder.cache_clear()
    try:
        r = run_cli("robots", "show", "ee_delta_arm")
    finally:
        desc_mod._load_folder.cache_clear()
    assert r.code == 1 and "Traceback" not in r.err
    lines = r.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {folder}/{line}"), r.err
