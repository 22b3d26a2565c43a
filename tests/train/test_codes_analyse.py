"""`xr1 codes analyse` on a tiny trained checkpoint and real phase-labelled MCAP episodes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.cli.helpers import run_cli
from xr1cli.data.episode import EpisodeMeta, EpisodeWriter
from xr1cli.train.codes import default_codes_path

NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3", "arm_gripper")
TASKS = {"pick_place": (1.0, 0.0), "stack": (0.0, 1.0)}  # direction of the square's motion per task


def _episode(out: Path, task: str, seed: int, labelled: bool = True, n: int = 24, size: int = 32) -> None:
    """A square that moves along the task's direction in phase "go", then back in phase "back"."""
    meta = EpisodeMeta("ur5e", task, "move the square", seed, 20.0, "scripted", ("front", "wrist"), NAMES, NAMES)
    direction = np.array(TASKS[task])
    half = n // 2
    s = np.concatenate([np.linspace(0, 1, half), np.linspace(1, 0, n - half + 1)])  # (n + 1,)
    pos = 0.3 + 0.4 * s[:, None] * direction + 0.02 * seed
    traj = np.concatenate([pos, np.sin(pos), np.cos(pos), s[:, None]], axis=1)[:, :7]
    with EpisodeWriter(out, meta, name=f"{task}-{seed:03d}") as w:
        for i in range(n):
            img = np.zeros((size, size, 3), np.uint8)
            cx, cy = (pos[i] * size).astype(int)
            img[max(cy - 3, 0) : cy + 3, max(cx - 3, 0) : cx + 3] = (230, 60, 40)
            phase = ("go" if i < half else "back") if labelled else None
            w.add_step({"front": img, "wrist": img[::-1].copy()}, traj[i], traj[i + 1], phase=phase)
        w.finish(success=True)


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, Path, Path]:
    """(labelled data, unlabelled data, tiny checkpoint trained 3 steps on both)."""
    root = tmp_path_factory.mktemp("analyse")
    labelled, unlabelled = root / "labelled", root / "old"
    for task in TASKS:
        for seed in range(3):
            _episode(labelled, task, seed)
    _episode(unlabelled, "pick_place", 9, labelled=False)
    ck = root / "codes"
    args = ["--preset", "tiny", "--steps", "3", "--no-progress", "--out", str(ck)]
    r = run_cli("learn-codes", "--data", str(labelled), "--data", str(unlabelled), *args)
    assert r.code == 0, r.err
    return labelled, unlabelled, ck


def test_analyse_writes_a_sane_report_and_reuses_cached_codes(trained, tmp_path: Path) -> None:
    labelled, unlabelled, ck = trained
    out = tmp_path / "nn.json"
    r = run_cli("codes", "analyse", "--checkpoint", str(ck), "--data", str(labelled), "--data", str(unlabelled),
                "--out", str(out))  # fmt: skip
    assert r.code == 0, r.err
    assert "overall" in r.out and "MC->VC" in r.out and "Table 12" in r.out and "perplexity" in r.out
    rep = json.loads(out.read_text())
    assert rep["windows"] == 6 * 24 and rep["episodes"] == 6 and rep["unlabelled_episodes"] == 1
    assert rep["uvmc"] == "both" and rep["cameras"] == {"ur5e": "front"} and not rep["codes_cached"]
    assert rep["phases"] == {"pick_place": ["back", "go"], "stack": ["back", "go"]}
    overall = rep["retrieval"]["overall"]
    # 4 other episodes of 5 share the task; half their windows share the phase
    assert overall["chance"] == pytest.approx(2 * 12 / (5 * 24)) and overall["task_chance"] == pytest.approx(2 / 5)
    for row in [overall, *rep["retrieval"]["per_task"].values()]:
        for key in ("motion_same_label", "vision_matches_motion", "vision_same_label", "motion_same_task"):
            assert 0.0 <= row[key] <= 1.0
    assert sum(r["n"] for r in rep["retrieval"]["per_task"].values()) == overall["n"] == rep["windows"]
    raw = rep["raw_actions"]["overall"]
    assert raw["n"] == overall["n"] and raw["chance"] == overall["chance"] and raw["vision_same_label"] is None
    assert raw["motion_same_phase"] > raw["phase_chance"]  # "go" and "back" chunks differ in sign
    pairs = rep["table12"]["pairs"]
    assert len(pairs) == 4 and all(0.0 <= p["mode"] <= 1.0 and 0.0 <= p["mean"] <= 1.0 for p in pairs)
    assert set(rep["table12"]["per_task"]["stack"]) == {"se_st_mode", "se_st_mean", "se_dt_mode", "se_dt_mean"}
    for branch in ("motion", "vision"):
        assert 1.0 <= rep["codes"][branch]["perplexity"] <= rep["codebook_entries"]
    assert default_codes_path(ck, labelled).is_file()

    again = tmp_path / "again.json"
    r = run_cli("codes", "analyse", "--checkpoint", str(ck), "--data", str(labelled), "--out", str(again))
    assert r.code == 0, r.err
    rep2 = json.loads(again.read_text())
    assert rep2["codes_cached"] and rep2["retrieval"] == rep["retrieval"] and rep2["unlabelled_episodes"] == 0


def test_single_branch_checkpoints_report_what_they_can(trained, tmp_path: Path) -> None:
    labelled, _, _ = trained
    ck = tmp_path / "vision_only"
    r = run_cli("learn-codes", "--data", str(labelled), "--preset", "tiny", "--steps", "2", "--uvmc", "vision-only",
                "--no-progress", "--out", str(ck))  # fmt: skip
    assert r.code == 0, r.err
    out = tmp_path / "v.json"
    r = run_cli("codes", "analyse", "--checkpoint", str(ck), "--data", str(labelled), "--out", str(out))
    assert r.code == 0, r.err
    rep = json.loads(out.read_text())
    assert rep["table12"] is None and "no motion codes" in rep["notes"][0] and "note: a vision-only" in r.out
    row = rep["retrieval"]["overall"]
    assert row["motion_same_label"] is None and row["vision_matches_motion"] is None
    assert 0.0 <= row["vision_same_label"] <= 1.0 and list(rep["codes"]) == ["vision"]


@pytest.mark.parametrize(
    ("extra", "code", "needle"),
    [
        (["--data", "{old}"], 1, "no phase-labelled episodes"),
        (["--data", "/no/such/dir"], 1, "data folder not found: /no/such/dir"),
        (["--data", "{lab}", "--camera-slot", "7"], 2, "--camera-slot 7 is outside 0..2"),
    ],
)
def test_user_errors_are_one_line(trained, extra: list[str], code: int, needle: str) -> None:
    labelled, unlabelled, ck = trained
    args = [a.format(old=unlabelled, lab=labelled) for a in extra]
    r = run_cli("codes", "analyse", "--checkpoint", str(ck), *args)
    assert r.code == code, r.err
    assert needle in r.err and r.err.count("\n") == 1 and "Traceback" not in r.err
