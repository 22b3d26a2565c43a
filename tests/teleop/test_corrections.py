"""`xr1 record --policy`: corrections from the expert (DAgger) with a real (tiny) checkpoint in the real scene.

The episodes start where the policy left the robot (not at reset), carry the takeover in their metadata, pass
`xr1 data validate`, and fine-tuning trains on them beside ordinary demonstrations. Bad input is one line.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.cli.helpers import run_cli
from xr1cli.data.episode import read_episode
from xr1cli.robots.description import load_robot

ROBOT = ("--robot", "ur5e", "--task", "pick_place", "--camera-size", "32")
TAKEOVER_STEP = 20  # --takeover-after 1 at ur5e's 20 Hz


@pytest.fixture(scope="module")
def demos(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("demos")
    r = run_cli("record", *ROBOT, "--episodes", "2", "--out", str(out))
    assert r.code == 0, r.err
    return out


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory, demos) -> Path:
    """A tiny policy (π0-style, no stage 1) trained 2 steps on the demonstrations: it drives, badly."""
    out = tmp_path_factory.mktemp("policy") / "run"
    threads = torch.get_num_threads()
    try:
        r = run_cli(
            "pretrain", "--uvmc", "none", "--data", str(demos), "--out", str(out), "--preset", "tiny",
            "--steps", "2", "--no-progress",
        )  # fmt: skip
    finally:
        torch.set_num_threads(threads)
    assert r.code == 0, r.err
    return out


@pytest.fixture(scope="module")
def corrections(tmp_path_factory, checkpoint) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("corrections")
    threads = torch.get_num_threads()
    try:
        r = run_cli(
            "record", *ROBOT, "--teleop", "scripted", "--policy", str(checkpoint), "--episodes", "2",
            "--seed", "3", "--takeover-after", "1", "--out", str(out),
        )  # fmt: skip
    finally:
        torch.set_num_threads(threads)
    assert r.code == 0, r.err
    return out, r.out


def test_corrections_start_at_the_takeover_and_say_so(corrections, checkpoint) -> None:
    from xr1cli.deploy.sources import ChunkedPolicy
    from xr1cli.policy import Policy
    from xr1cli.sim.backend import SimRobot

    out, summary = corrections
    assert re.search(r"kept 2 correction episode\(s\) \(2 successful\) of 2 trial\(s\): 0 solved by the policy "
                     r"before the takeover, 0 expert failure\(s\) \(discarded\)", summary), summary  # fmt: skip
    episodes = sorted((read_episode(f) for f in out.glob("*.mcap")), key=lambda e: e.meta.seed)
    assert [e.meta.seed for e in episodes] == [3, 4]
    d = load_robot("ur5e")
    policy = Policy.from_checkpoint(checkpoint)
    with SimRobot(d, task="pick_place", camera_size=(32, 32)) as sim:
        for e in episodes:
            meta = e.meta
            assert meta.source == "correction" and meta.success is True
            assert meta.extra["takeover_step"] == str(TAKEOVER_STEP) and meta.extra["takeover_s"] == "1"
            assert meta.extra["policy"] == str(checkpoint.resolve()) and meta.extra["chunking"] == "guided:10"
            assert f"took over at step {TAKEOVER_STEP}" in meta.note
            assert e.phases[0] in ("recover release", "recover lift", "pre-grasp") and "close" in e.phases
            # Frame 0 is the state the policy left, replayed here: not the reset state.
            obs = sim.reset(meta.seed)
            reset_state = obs.state(d)
            actor = ChunkedPolicy(policy, "guided:10", robot=d)
            actor.reset(meta.instruction, meta.seed, obs)
            for _ in range(TAKEOVER_STEP):
                sim.act(actor.act(obs))
                obs = sim.observe()
            assert np.abs(e.states[0] - reset_state).max() > 0.01  # the policy moved the arm before the takeover
            np.testing.assert_allclose(e.states[0], obs.state(d), atol=1e-4)


def test_corrections_validate_and_fine_tune_beside_demonstrations(corrections, demos, checkpoint, tmp_path) -> None:
    out, _ = corrections
    r = run_cli("data", "validate", str(out))
    assert r.code == 0 and "2 valid, 0 invalid" in r.out, r.out + r.err
    threads = torch.get_num_threads()
    try:
        r = run_cli(
            "finetune", "--from", str(checkpoint), "--data", str(demos), "--data", str(out), "--out",
            str(tmp_path / "s3"), "--preset", "tiny", "--steps", "2", "--no-progress",
        )  # fmt: skip
    finally:
        torch.set_num_threads(threads)
    assert r.code == 0, r.err
    assert (tmp_path / "s3" / "model.safetensors").is_file()


def test_a_trial_the_policy_solves_before_the_takeover_is_not_written(checkpoint, tmp_path, monkeypatch) -> None:
    from xr1cli.sim.backend import SimRobot

    monkeypatch.setattr(SimRobot, "success", lambda self: True)  # every task solved at once: by the policy
    r = run_cli("record", *ROBOT, "--policy", str(checkpoint), "--episodes", "2", "--takeover-after", "1",
                "--out", str(tmp_path))  # fmt: skip
    assert r.code == 0, r.err
    assert (
        "kept 0 correction episode(s) (0 successful) of 2 trial(s): 2 solved by the policy before the takeover" in r.out
    )
    assert not list(tmp_path.glob("*.mcap*"))


def _one_line(r, code: int, needle: str) -> None:  # noqa: ANN001 - tests.cli.helpers.Result
    assert r.code == code, (r.code, r.out, r.err)
    assert "Traceback" not in r.err and len(r.err.strip().splitlines()) == 1, r.err
    assert needle in r.err, r.err


@pytest.fixture
def fake_checkpoint(tmp_path) -> Path:
    """A folder that passes the option's presence check; nothing here reaches the point of loading it."""
    folder = tmp_path / "ckpt"
    folder.mkdir()
    (folder / "config.json").write_text("{}")
    return folder


def test_a_missing_policy_is_one_line(tmp_path) -> None:
    r = run_cli("record", *ROBOT, "--policy", str(tmp_path / "nowhere"), "--out", str(tmp_path / "out"))
    _one_line(r, 2, "checkpoint folder not found")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("teleop", ["keyboard", "leader"])
def test_a_person_taking_over_is_not_available_yet(fake_checkpoint, tmp_path, teleop) -> None:
    robot = ("--robot", "agilex_dual", "--task", "handover") if teleop == "leader" else ROBOT[:4]
    r = run_cli("record", *robot, "--teleop", teleop, "--policy", str(fake_checkpoint), "--out", str(tmp_path / "o"))
    _one_line(r, 1, "not available yet")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("value", "needle"),
    [("abc", "A:B seconds"), ("5:2", "A:B seconds"), ("1:2:3", "A:B seconds"), ("-1", "A:B seconds"),
     ("nan", "A:B seconds"), ("0:25", "past pick_place's time limit of 20 s")],
)  # fmt: skip
def test_a_malformed_takeover_is_one_line(fake_checkpoint, tmp_path, value, needle) -> None:
    r = run_cli("record", *ROBOT, "--policy", str(fake_checkpoint), "--takeover-after", value,
                "--out", str(tmp_path / "o"))  # fmt: skip
    _one_line(r, 2, needle)
    assert not (tmp_path / "o").exists()


def test_policy_options_without_a_policy_are_one_line(tmp_path) -> None:
    r = run_cli("record", *ROBOT, "--takeover-after", "1:2", "--out", str(tmp_path / "o"))
    _one_line(r, 2, "--takeover-after: for corrections, with --policy CKPT")
