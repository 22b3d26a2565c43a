"""`xr1 tasks list`, `xr1 sim snapshot`, `xr1 sim gallery`."""

from __future__ import annotations

import cv2
import pytest

from tests.cli.helpers import fixed_terminal, run_cli
from tests.sim.conftest import DUAL, SINGLE
from xr1cli.sim.perturb import perturbation_names
from xr1cli.sim.tasks import TASKS


def test_tasks_list_names_every_task_and_its_robots(monkeypatch):
    from xr1cli.cli import common

    monkeypatch.setenv("XR1_ROBOT_PATH", str(SINGLE.parent))
    monkeypatch.setattr(common.console, "width", 400)  # one line per row
    r = run_cli("tasks", "list")
    assert r.code == 0, r.err
    for name, task in TASKS.items():
        assert name in r.out and task.instructions[0] in r.out
    handover = next(line for line in r.out.splitlines() if "handover" in line)
    assert "tiny_dual" in handover and "tiny_arm" not in handover
    pick = next(line for line in r.out.splitlines() if "pick_place" in line)
    assert "tiny_dual" in pick and "tiny_arm" in pick


def test_snapshot_writes_a_png(tmp_path):
    out = tmp_path / "snap.png"
    r = run_cli(
        "sim", "snapshot", "--robot", str(DUAL), "--task", "handover", "--seed", "2", "--camera", "front",
        "--out", str(out), "--width", "80", "--height", "60", "--perturb", "lighting,distractors",
    )  # fmt: skip
    assert r.code == 0, r.err
    image = cv2.imread(str(out))
    assert image.shape == (60, 80, 3) and image.std() > 5


@pytest.mark.parametrize(
    ("args", "expect"),
    [
        (["--robot", "no_such_robot"], "unknown robot 'no_such_robot'"),
        (["--robot", str(SINGLE), "--task", "stak"], "unknown task 'stak'. Did you mean 'stack'?"),
        (["--robot", str(SINGLE), "--camera", "top"], "unknown camera of robot 'tiny_arm' 'top'"),
        (["--robot", str(SINGLE), "--task", "handover"], "task 'handover' needs 2 arms"),
        (["--robot", str(SINGLE), "--perturb", "fog"], "unknown perturbation 'fog'"),
    ],
)
def test_snapshot_usage_errors_are_one_line(tmp_path, args, expect):
    r = run_cli("sim", "snapshot", *args, "--out", str(tmp_path / "x.png"))
    assert r.code == 2
    assert r.err.count("\n") == 1 and expect in r.err
    assert "Valid:" in r.err or "Tasks for it:" in r.err
    assert "Traceback" not in r.err
    assert not (tmp_path / "x.png").exists()


def test_gallery_renders_every_robot(tmp_path, monkeypatch):
    monkeypatch.setenv("XR1_ROBOT_PATH", str(SINGLE.parent))
    with fixed_terminal(300):  # a long temporary path must not wrap the line checked below
        r = run_cli("sim", "gallery", "--out", str(tmp_path / "snapshots"))
    assert r.code == 0, r.err
    pngs = sorted((tmp_path / "snapshots").glob("*.png"))
    assert any(p.name == "tiny_dual_pick_place_front.png" for p in pngs)
    assert cv2.imread(str(pngs[0])).shape == (240, 320, 3)
    assert "snapshots" in r.out


def test_snapshot_help_names_every_perturbation(monkeypatch):
    from xr1cli.cli import common

    monkeypatch.setattr(common.console, "width", 400)
    r = run_cli("sim", "snapshot", "--help")
    assert r.code == 0
    for name in perturbation_names():
        assert name in r.out
