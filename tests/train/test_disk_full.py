"""A disk that fills while training or encoding: one line, exit 1, no temporary folder, the last snapshot resumable."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from safetensors import SafetensorError

from tests.cli.helpers import run_cli
from tests.data.disk import enospc, error_lines, small_tmpfs
from tests.train.episodes import write_dataset
from xr1cli.train import checkpoint

# what safetensors' Rust writer raises on a full disk (seen on a 300 KB tmpfs)
FULL = "Error while serializing: I/O error: No space left on device (os error 28)"


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("episodes"), n=30, size=32)


def _learn(data: Path, out: Path, *extra: str):  # noqa: ANN202
    return run_cli(
        "learn-codes", "--data", str(data), "--out", str(out), "--preset", "tiny", "--no-progress", *extra
    )  # fmt: skip


def _one_error(r) -> str:  # noqa: ANN001
    assert r.code == 1, (r.out, r.err)
    assert "Traceback" not in r.err
    lines = error_lines(r.err)
    assert len(lines) == 1 and r.err.strip() == lines[0], r.err
    return lines[0]


def _leftovers(run: Path) -> list[str]:
    return sorted(
        p.name for p in run.iterdir() if p.name.startswith(".") and p.name.endswith((".tmp", ".old", ".link"))
    )


def _saves_then_full(monkeypatch: pytest.MonkeyPatch, ok: int) -> None:
    """safetensors writes ``ok`` files, then the disk is full."""
    real, count = checkpoint.save_file, [0]

    def save_file(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        count[0] += 1
        if count[0] > ok:
            raise SafetensorError(FULL)
        return real(*args, **kwargs)

    monkeypatch.setattr(checkpoint, "save_file", save_file)


def test_disk_full_at_a_snapshot_keeps_the_previous_one_resumable(data, tmp_path, monkeypatch) -> None:
    out = tmp_path / "run"
    _saves_then_full(monkeypatch, ok=1)  # the snapshot of step 2 is written; step 4's is not
    line = _one_error(_learn(data, out, "--steps", "6", "--save-every", "2", "--log-every", "1"))
    monkeypatch.undo()
    assert line == (
        f"error: saving the training state (step 4) to {out}: no space left on the device (disk full); "
        "the previous snapshot (step 2) is kept: --resume continues from it"
    )
    assert _leftovers(out) == [] and not list((out / "training_state").glob(".*"))
    assert json.loads((out / "training_state" / "state.json").read_text())["step"] == 2
    r = run_cli("learn-codes", "--resume", "--out", str(out), "--steps", "6", "--no-progress")
    assert r.code == 0, r.err
    steps = [json.loads(x)["step"] for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert steps == [1, 2, 3, 4, 5, 6]


def test_disk_full_at_the_first_snapshot_says_there_is_none(data, tmp_path, monkeypatch) -> None:
    out = tmp_path / "run"
    _saves_then_full(monkeypatch, ok=0)
    line = _one_error(_learn(data, out, "--steps", "2", "--save-every", "2"))
    assert "saving the training state (step 2)" in line and "no earlier snapshot to resume from" in line
    assert line.endswith(f"the unsaved run was removed from {out}: run the command again")
    assert not out.exists()  # nothing to resume: the same command starts over
    monkeypatch.undo()
    assert _learn(data, out, "--steps", "2", "--save-every", "2").code == 0


def test_metrics_that_cannot_be_appended(data, tmp_path, monkeypatch) -> None:
    out = tmp_path / "run"

    def full_open(path, mode="r", *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        if mode == "a":
            raise enospc(path)
        return open(path, mode, *args, **kwargs)

    monkeypatch.setattr(checkpoint, "open", full_open, raising=False)
    line = _one_error(_learn(data, out, "--steps", "2"))
    assert line.startswith(f"error: appending to {out / 'metrics.jsonl'}: no space left on the device (disk full)")


def test_codes_encode_on_a_full_disk(data, tmp_path, monkeypatch) -> None:
    out = tmp_path / "run"
    assert _learn(data, out, "--steps", "1").code == 0
    _saves_then_full(monkeypatch, ok=0)
    codes = tmp_path / "codes.safetensors"
    line = _one_error(run_cli("codes", "encode", "--checkpoint", str(out), "--data", str(data), "--out", str(codes)))
    assert line == f"error: writing {codes}: no space left on the device (disk full)"
    assert not codes.exists() and not list(tmp_path.glob(".codes*"))


def test_training_under_a_file(data, tmp_path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    line = _one_error(_learn(data, blocker / "run", "--steps", "1"))
    assert str(blocker) in line and "in the way" in line


def test_a_real_small_disk_fills_while_training(data, tmp_path) -> None:
    with small_tmpfs(tmp_path / "disk", "300k") as disk:
        out = disk / "run"
        line = _one_error(_learn(data, out, "--steps", "4", "--save-every", "1"))
        assert "no space left on the device (disk full)" in line
        assert not out.exists() or _leftovers(out) == []  # full before the first snapshot: the run is removed


def test_disk_full_while_pretraining_and_finetuning(data, tmp_path, monkeypatch) -> None:
    """The policy stages share the training loop's save: the same line, the same kept snapshot."""
    run = tmp_path / "pre"
    base = ("--data", str(data), "--out", str(run), "--preset", "tiny", "--no-progress")
    _saves_then_full(monkeypatch, ok=1)
    r = run_cli("pretrain", "--uvmc", "none", *base, "--steps", "4", "--save-every", "2")
    line = _one_error(r)
    assert "saving the training state (step 4)" in line and "the previous snapshot (step 2) is kept" in line
    assert _leftovers(run) == []
    monkeypatch.undo()
    assert run_cli("pretrain", "--resume", "--out", str(run), "--steps", "4", "--no-progress").code == 0
    _saves_then_full(monkeypatch, ok=0)
    fine = tmp_path / "fine"
    r = run_cli(
        "finetune", "--from", str(run), "--data", str(data), "--out", str(fine), "--steps", "1", "--no-progress"
    )
    assert "saving the training state (step 1)" in _one_error(r) and not fine.exists()  # no snapshot: removed


def test_deploy_rollouts_on_a_full_disk(tmp_path, monkeypatch) -> None:
    import os

    from tests.data.disk import fail_after
    from xr1cli.data import writer as writer_module

    monkeypatch.setattr(writer_module.os, "fsync", fail_after(os.fsync, 2))  # the rollout's header and one chunk
    out = tmp_path / "deploy"
    r = run_cli(
        "deploy", "--backend", "sim", "--expert", "--robot", "ur5e", "--task", "press_button", "--episodes", "1",
        "--videos", "0", "--out", str(out),
    )  # fmt: skip
    line = _one_error(r)
    assert "writing episode" in line and "rollouts" in line and "no space left on the device" in line
