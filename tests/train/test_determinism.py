"""The same training commands, run twice in separate processes into separate folders, give the same bits.

Before: stage 1 drew its initial weights from torch's unseeded global RNG, so one `xr1 demo` differed from the next
from the first logged step (issue: one draw 16 %, another 82 %). The seed is now the only source of randomness.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.train.episodes import write_dataset

XR1 = [sys.executable, "-m", "xr1cli.cli.main"]
TIMING = {"samples_per_s"}


def _run(*args: str) -> None:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONHASHSEED": "random"}
    subprocess.run([*XR1, *args, "--no-progress"], check=True, env=env, capture_output=True, timeout=300)


def _metrics(run: Path) -> list[dict]:
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def _three_stages(data: Path, out: Path, seed: int = 0) -> list[Path]:
    codes, pre, fine = out / "codes", out / "pre", out / "fine"
    s = ["--seed", str(seed)]
    _run("learn-codes", "--data", str(data), "--out", str(codes), "--preset", "tiny", "--steps", "8", *s)
    _run(
        "pretrain",
        "--codes",
        str(codes),
        "--data",
        str(data),
        "--out",
        str(pre),
        "--preset",
        "tiny",
        "--steps",
        "4",
        *s,
    )
    _run("finetune", "--from", str(pre), "--data", str(data), "--out", str(fine), "--steps", "4", *s)
    return [codes, pre, fine]


@pytest.mark.slow
def test_two_runs_in_separate_processes_are_bit_identical(tmp_path: Path) -> None:
    data = write_dataset(tmp_path / "data", episodes=2)
    first, second = _three_stages(data, tmp_path / "a"), _three_stages(data, tmp_path / "b")
    for a, b in zip(first, second, strict=True):
        assert (a / "model.safetensors").read_bytes() == (b / "model.safetensors").read_bytes(), a.name
        assert _metrics(a) == _metrics(b), a.name


def test_the_training_seed_changes_stage_one(tmp_path: Path) -> None:
    data = write_dataset(tmp_path / "data", episodes=2)
    runs = []
    for seed in (0, 0, 1):
        out = tmp_path / f"codes-{len(runs)}"
        _run(
            "learn-codes",
            "--data",
            str(data),
            "--out",
            str(out),
            "--preset",
            "tiny",
            "--steps",
            "3",
            "--seed",
            str(seed),
        )
        runs.append((out / "model.safetensors").read_bytes())
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]
