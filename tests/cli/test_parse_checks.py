"""Bad option values are one-line usage errors raised while the command line is parsed.

"Before anything heavy starts" is checked by making the heavy steps fail the test: opening a checkpoint, building
a robot or starting a recording raises if it is reached.
"""

import pytest

from tests.cli.helpers import run_cli
from xr1cli.cli import checks


@pytest.fixture
def nothing_heavy(monkeypatch, tmp_path):
    """A checkpoint folder that must never be opened, and robots/recordings that must never start."""

    def reached(*args, **kwargs):
        raise AssertionError("a heavy step ran before the bad option was reported")

    from xr1cli import policy
    from xr1cli.robots import backends
    from xr1cli.teleop import recorder

    monkeypatch.setattr(policy.Policy, "from_checkpoint", staticmethod(reached))
    monkeypatch.setattr(backends, "make_robot", reached)
    monkeypatch.setattr(recorder, "record", reached)
    checkpoint = tmp_path / "ckpt"
    checkpoint.mkdir()
    (checkpoint / "config.json").write_text("{}")
    return checkpoint


def _one_line_usage_error(r, option):
    assert r.code == 2, r
    assert r.err.count("\n") == 1 and "Traceback" not in r.err
    assert r.err.startswith(f"error: Invalid value for '{option}'"), r.err


@pytest.mark.parametrize(
    ("value", "needle"),
    [
        ("replan:abc", "K must be a whole number"),
        ("replan:0", "K must be at least 1"),
        ("ensemble:x", "DECAY must be a number"),
        ("ensemble:-1", "DECAY must be a finite number >= 0"),
        ("async:", "give a value after ':'"),
        ("sometimes", "unknown chunk execution strategy 'sometimes'"),
    ],
)
def test_bad_chunking_fails_before_the_checkpoint_is_opened(nothing_heavy, value, needle):
    r = run_cli("deploy", "--checkpoint", str(nothing_heavy), "--task", "pick_place", "--chunking", value)
    _one_line_usage_error(r, "--chunking")
    assert needle in r.err


@pytest.mark.parametrize(
    ("args", "option", "needle"),
    [
        (["--robot", "ur5"], "--robot", "Did you mean 'ur5e'?"),
        (["--task", "juggle"], "--task", "unknown task 'juggle'"),
        (["--backend", "ros"], "--backend", "unknown backend 'ros'"),
        (["--perturb", "lighting,lightning"], "--perturb", "Did you mean 'lighting'?"),
        (["--backend", "can", "--interface", "vcan"], "--interface", "unknown python-can interface 'vcan'"),
        (["--backend", "can", "--emulator-control", "7000"], "--emulator-control", "not HOST:PORT"),
        (["--backend", "can", "--judge", "maybe"], "--judge", "Valid: manual, none"),
        (["--seed", "-1"], "--seed", ""),
        (["--episodes", "0"], "--episodes", ""),
    ],
)
def test_bad_deploy_options_fail_before_anything_loads(nothing_heavy, args, option, needle):
    base = {"--checkpoint": str(nothing_heavy), "--task": "pick_place", "--robot": "ur5e"}
    for name, value in zip(args[::2], args[1::2], strict=True):
        base[name] = value
    r = run_cli("deploy", *[x for kv in base.items() for x in kv])
    _one_line_usage_error(r, option)
    assert needle in r.err


def test_a_missing_checkpoint_is_a_usage_error(nothing_heavy, tmp_path):
    r = run_cli("deploy", "--checkpoint", str(tmp_path / "nowhere"), "--task", "pick_place")
    _one_line_usage_error(r, "--checkpoint")
    assert "checkpoint folder not found" in r.err
    r = run_cli("deploy", "--checkpoint", str(tmp_path), "--task", "pick_place")
    _one_line_usage_error(r, "--checkpoint")
    assert "no config.json" in r.err


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--teleop", "joystick"], "--teleop"),
        (["--perturb", "fog"], "--perturb"),
        (["--robot", "nope"], "--robot"),
    ],
)
def test_bad_record_options_fail_before_recording(nothing_heavy, args, option):
    base = {"--robot": "ur5e", "--task": "pick_place"}
    for name, value in zip(args[::2], args[1::2], strict=True):
        base[name] = value
    r = run_cli("record", *[x for kv in base.items() for x in kv])
    _one_line_usage_error(r, option)


def test_good_values_pass_unchanged(tmp_path):
    assert checks.chunking("ensemble") == "ensemble"
    assert checks.chunking("async:3") == "async:3"
    assert checks.device("cuda:1") == "cuda:1"
    assert checks.host_port("127.0.0.1:7000") == "127.0.0.1:7000"
    assert checks.weights([0.0, 2.5]) == [0.0, 2.5]
    assert checks.robot(None) is None
    assert checks.stage1_preset("tiny") == "tiny"


@pytest.mark.parametrize(
    ("check", "value"),
    [
        (checks.device, "gpu"),
        (checks.weights, [1.0, -1.0]),
        (checks.weights, [float("nan")]),
        (checks.positive, 0.0),
        (checks.existing_folders, ["/no/such/folder"]),
        (checks.stage1_preset, "huge"),
        (checks.uvmc, "none"),  # stage 1 always learns some codes
        (checks.policy_uvmc, "half"),
    ],
)
def test_training_checks_refuse(check, value):
    from pathlib import Path

    import typer

    if check is checks.existing_folders:
        value = [Path(v) for v in value]
    with pytest.raises(typer.BadParameter):
        check(value)
