"""Ctrl-C in a training run: one line saying where it stopped and how to continue, exit 130, a usable folder.

KeyboardInterrupt is raised from a hook at a chosen step (what SIGINT does in the main thread); one test sends a
real SIGINT to a child process.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.cli.helpers import run_cli
from tests.train.episodes import write_dataset
from xr1cli.train import checkpoint, loop

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("episodes"), episodes=2, n=30)


def _learn(data: Path, out: Path, *extra: str):  # noqa: ANN202
    return run_cli(
        "learn-codes", "--data", str(data), "--out", str(out), "--preset", "tiny", "--no-progress",
        "--log-every", "1", "--save-every", "2", *extra,
    )  # fmt: skip


def interrupt_after_step(monkeypatch: pytest.MonkeyPatch, step: int) -> None:
    """Ctrl-C right after step ``step``'s metrics are written (before that step's snapshot)."""
    real = loop.ckpt.append_jsonl

    def append(path, obj):  # noqa: ANN001, ANN202
        real(path, obj)
        if obj.get("step") == step:
            raise KeyboardInterrupt

    monkeypatch.setattr(loop.ckpt, "append_jsonl", append)


def _one_line(r) -> str:  # noqa: ANN001
    assert r.code == 130, (r.out, r.err)
    assert "Traceback" not in r.err
    lines = [ln for ln in r.err.splitlines() if ln.strip()]
    assert len(lines) == 1, r.err
    return lines[0]


def test_interrupt_after_a_snapshot_names_it_and_the_resume_continues(data, tmp_path, monkeypatch) -> None:
    out = tmp_path / "run"
    interrupt_after_step(monkeypatch, 3)
    line = _one_line(_learn(data, out, "--steps", "6"))
    assert line == f"interrupted at step 3; last snapshot at step 2: `xr1 learn-codes --resume --out {out}`"
    monkeypatch.undo()
    r = run_cli("learn-codes", "--resume", "--out", str(out), "--no-progress")
    assert r.code == 0, r.err
    steps = [json.loads(x)["step"] for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert steps == [1, 2, 3, 4, 5, 6]


def test_interrupt_before_the_first_snapshot_removes_the_run_and_a_rerun_starts(data, tmp_path, monkeypatch) -> None:
    out = tmp_path / "run"
    interrupt_after_step(monkeypatch, 1)
    line = _one_line(_learn(data, out, "--steps", "4"))
    assert line == (
        "interrupted at step 1, before the first snapshot (every 2 steps); nothing was kept in "
        f"{out}: run the same `xr1 learn-codes` again to start over"
    )
    assert not out.exists()
    monkeypatch.undo()
    assert _learn(data, out, "--steps", "2").code == 0
    assert checkpoint.snapshot_step(out) == 2


def test_interrupt_before_the_first_snapshot_keeps_files_the_run_did_not_write(data, tmp_path, monkeypatch) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    interrupt_after_step(monkeypatch, 1)
    _one_line(_learn(data, out, "--steps", "4"))
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_interrupt_in_the_middle_of_a_snapshot_keeps_the_previous_one(data, tmp_path, monkeypatch) -> None:
    out = tmp_path / "run"
    real, count = checkpoint.save_file, [0]

    def save_file(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        count[0] += 1
        if count[0] == 2:  # the snapshot of step 4, half written
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(checkpoint, "save_file", save_file)
    line = _one_line(_learn(data, out, "--steps", "6"))
    assert line == f"interrupted at step 4; last snapshot at step 2: `xr1 learn-codes --resume --out {out}`"
    monkeypatch.undo()
    assert run_cli("learn-codes", "--resume", "--out", str(out), "--no-progress").code == 0
    assert checkpoint.snapshot_step(out) == 6


def test_a_run_killed_before_its_first_snapshot_is_taken_over_by_a_rerun(data, tmp_path) -> None:
    """kill -9 leaves config.json without a snapshot: --resume says what to do, a plain re-run starts over."""
    out = tmp_path / "run"
    assert _learn(data, out, "--steps", "2").code == 0
    shutil.rmtree(out / "training_state")  # as if killed before its first snapshot: config.json, stats, metrics
    (out / "model.safetensors").unlink()
    r = run_cli("learn-codes", "--resume", "--out", str(out), "--no-progress")
    assert r.code == 1 and "Traceback" not in r.err
    assert "nothing was saved yet): run the command again without --resume to start over" in r.err
    r = _learn(data, out, "--steps", "2")
    assert r.code == 0, r.err
    assert checkpoint.snapshot_step(out) == 2


def test_a_run_with_a_snapshot_is_still_refused_without_resume(data, tmp_path) -> None:
    out = tmp_path / "run"
    assert _learn(data, out, "--steps", "2").code == 0
    r = _learn(data, out, "--steps", "2")
    assert r.code == 2 and "already holds a training run; pass --resume" in r.err


def test_finetune_names_its_own_command(data, tmp_path, monkeypatch) -> None:
    pre = tmp_path / "pre"
    base = ("--data", str(data), "--preset", "tiny", "--no-progress", "--log-every", "1", "--save-every", "2")
    assert run_cli("pretrain", "--uvmc", "none", *base, "--out", str(pre), "--steps", "2").code == 0
    fine = tmp_path / "fine"
    interrupt_after_step(monkeypatch, 3)
    r = run_cli("finetune", "--from", str(pre), *base, "--out", str(fine), "--steps", "4")
    assert _one_line(r) == f"interrupted at step 3; last snapshot at step 2: `xr1 finetune --resume --out {fine}`"


SCRIPT = """
import sys
sys.path.insert(0, {root!r})
from xr1cli.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.slow
def test_a_real_sigint_prints_the_line_and_exits_130(data, tmp_path) -> None:
    out = tmp_path / "run"
    script = tmp_path / "xr1.py"
    script.write_text(SCRIPT.format(root=str(ROOT)))
    args = ["learn-codes", "--data", str(data), "--out", str(out), "--preset", "tiny", "--no-progress"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, str(script), *args, "--steps", "100000", "--save-every", "1"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # a suite started in the background inherits SIGINT ignored (Python then never raises KeyboardInterrupt)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    deadline = time.time() + 180
    while time.time() < deadline and checkpoint.snapshot_step(out) is None:
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()  # a child that ignored the signal must not train on after the test
    assert proc.returncode == 130, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("interrupted at step "), err
    assert f"`xr1 learn-codes --resume --out {out}`" in lines[0]
