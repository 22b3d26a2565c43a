"""Bad inputs and interruptions, each run through the CLI: one line, the right exit code, nothing stranded.

The table of docs/troubleshooting.md is what this test prints (paths relative to the folder the commands ran in):
a fix that is reverted changes a line and fails here. ``XR1_WRITE_TROUBLESHOOTING=1`` rewrites the page.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from safetensors import SafetensorError

from tests.cli.helpers import run_cli
from tests.data.test_lerobot_robots import renamed_gripper_dataset
from tests.robots.test_declared_values import EE_DELTA_ARM
from tests.robots.test_robot_toml_schema import BAD_ROBOT_TOML
from tests.train.episodes import write_square_episode
from tests.train.test_interrupt import interrupt_after_step
from xr1cli.train import checkpoint

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "troubleshooting.md"
HEADER = """# Troubleshooting: what xr1 says when something goes wrong

Each row is a case a new user meets, the exit code and the one line xr1 prints (on standard error; paths are
relative to the folder the commands ran in). Exit codes: 0 done, 1 a problem with the data, a file or the disk,
2 a usage error, 130 interrupted (Ctrl-C). The table is generated and checked by
`tests/cli/test_troubleshooting.py`.

After Ctrl-C a training run says where it stopped and how to continue; one stopped before its first snapshot is
removed, so the same command starts over (a folder a `kill -9` left before the first snapshot is taken over by
a plain re-run). An import completes or leaves `--out` as it was. `xr1 data recover` moves the damaged file aside
(`<name>.salvaged`), so validation stops reporting a recovery already done. No command writes into its input
folder: dataset statistics are cached in `$XR1_CACHE_DIR` (default `~/.cache/xr1`) and copied into each
checkpoint.

| case | exit | what xr1 prints |
|---|---|---|
"""


class Case:
    """Prepare files under ``where``; return the CLI arguments. ``patch`` may monkeypatch before the run."""

    def __init__(
        self, name: str, prepare: Callable[[Path], list[str]], patch: Callable | None = None, report: bool = False
    ) -> None:
        self.name, self.prepare, self.patch = name, prepare, patch
        self.report = report  # a report of several lines (validate: one per invalid file): its first is shown


def _data(where: Path, name: str = "data", episodes: int = 2) -> Path:
    folder = where / name
    if not folder.exists():
        for s in range(episodes):
            write_square_episode(folder, s, n=30)
    return folder


def _learn(where: Path, *extra: str) -> list[str]:
    return ["learn-codes", "--data", str(_data(where)), "--out", str(where / "run"), "--preset", "tiny",
            "--no-progress", "--log-every", "1", "--save-every", "2", *extra]  # fmt: skip


def _interrupt_at(step: int) -> Callable:
    return lambda mp: interrupt_after_step(mp, step)


def _disk_full(mp: pytest.MonkeyPatch) -> None:
    def save_file(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        raise SafetensorError("Error while serializing: I/O error: No space left on device (os error 28)")

    mp.setattr(checkpoint, "save_file", save_file)


def _killed_before_snapshot(where: Path) -> list[str]:
    """What kill -9 leaves before the first snapshot: a finished run's files without its snapshot and weights."""
    assert run_cli(*_learn(where, "--steps", "2")).code == 0
    run = where / "run"
    shutil.rmtree(run / "training_state")
    (run / "model.safetensors").unlink()
    return ["learn-codes", "--resume", "--out", str(run), "--no-progress"]


def _trained(where: Path) -> list[str]:
    assert run_cli(*_learn(where, "--steps", "2")).code == 0
    return _learn(where, "--steps", "2")


def _corrupt_only(where: Path) -> list[str]:
    path = write_square_episode(where / "data", 0, n=30)
    data = bytearray(path.read_bytes())
    for k in range(50):
        data[len(data) // 3 + k] ^= 0xFF
    path.write_bytes(bytes(data))
    return _learn(where, "--steps", "1")


def _part(where: Path) -> Path:
    import numpy as np

    from tests.data.synth import robot_meta, write_episode
    from xr1cli.data.episode import EpisodeWriter

    meta = robot_meta()
    write_episode(where / "data", meta, n=10, name="done")
    with pytest.raises(KeyboardInterrupt), EpisodeWriter(where / "data", meta, name="p") as w:
        for i in range(20):
            w.add_step({c: np.zeros((16, 16, 3), np.uint8) for c in meta.cameras}, np.zeros(7) + i, np.ones(7))
        raise KeyboardInterrupt
    return where / "data" / "p.mcap.part"


def _validate_unrecovered(where: Path) -> list[str]:
    _part(where)
    return ["data", "validate", str(where / "data"), "--no-robot-check"]


def _validate_recovered(where: Path) -> list[str]:
    assert run_cli("data", "recover", str(_part(where))).code == 0
    return ["data", "validate", str(where / "data"), "--no-robot-check"]


def _recover_twice(where: Path) -> list[str]:
    part = _part(where)
    assert run_cli("data", "recover", str(part)).code == 0
    return ["data", "recover", str(part)]


def _import(*extra: str, gripper: str = "gripper", **info: object) -> Callable[[Path], list[str]]:
    def prepare(where: Path) -> list[str]:
        src = renamed_gripper_dataset(where, gripper, **info)
        return ["data", "import", str(src), "--format", "lerobot", "--out", str(where / "out"), *extra]

    return prepare


def _import_into_non_empty(where: Path) -> list[str]:
    (where / "out").mkdir()
    (where / "out" / "notes.txt").write_text("")
    return _import()(where)


def _interrupt_import(mp: pytest.MonkeyPatch) -> None:
    from xr1cli.data.lerobot import importer

    real, calls = importer._write, [0]

    def write(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        calls[0] += 1
        if calls[0] == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    mp.setattr(importer, "_write", write)


def _interrupt_record(mp: pytest.MonkeyPatch) -> None:
    from xr1cli.teleop import recorder

    real, calls = recorder.scripted_trial, [0]

    def scripted_trial(sim, policy, writer, seed):  # noqa: ANN001, ANN202
        calls[0] += 1
        if calls[0] == 2:
            raise KeyboardInterrupt
        return real(sim, policy, writer, seed)

    mp.setattr(recorder, "scripted_trial", scripted_trial)


def _interrupt_deploy(mp: pytest.MonkeyPatch) -> None:
    def evaluate(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        raise KeyboardInterrupt

    mp.setattr("xr1cli.deploy.evaluate.evaluate", evaluate)


def _robot_toml(edit: Callable[[str], str]) -> Callable[[Path], list[str]]:
    """A data-only robot folder whose robot.toml is edited: `xr1 robots show` of it."""

    def prepare(where: Path) -> list[str]:
        (where / "ee_delta_arm").mkdir()
        (where / "ee_delta_arm" / "robot.toml").write_text(edit(EE_DELTA_ARM))
        return ["robots", "show", str(where / "ee_delta_arm")]

    return prepare


def _hardware(edit: tuple[str, str] | None = None) -> Callable[[Path], list[str]]:
    """``xr1 hw check --hardware`` on a copy of ur5e's hardware.toml, ``edit`` (old, new) applied once (None: the
    file is missing)."""

    def prepare(where: Path) -> list[str]:
        path = where / "hardware.toml"
        if edit is not None:
            text = (ROOT / "robots" / "ur5e" / "hardware.toml").read_text()
            assert edit[0] in text
            path.write_text(text.replace(*edit, 1))
        return ["hw", "check", "--robot", "ur5e", "--offline", "--hardware", str(path)]

    return prepare


CASES = [
    Case("Ctrl-C in training after a snapshot", lambda w: _learn(w, "--steps", "6"), _interrupt_at(3)),
    Case("Ctrl-C in training before its first snapshot", lambda w: _learn(w, "--steps", "6"), _interrupt_at(1)),
    Case("disk full at the first snapshot", lambda w: _learn(w, "--steps", "2"), _disk_full),
    Case("`--resume` on a run killed before its first snapshot", _killed_before_snapshot),
    Case("training into a folder that holds a run", _trained),
    Case("training on a folder whose only episode is corrupt", _corrupt_only),
    Case("validating a folder with an unfinished `.part`", _validate_unrecovered, report=True),
    Case("validating it after `xr1 data recover`", _validate_recovered),
    Case("recovering the same `.part` twice", _recover_twice),
    Case("LeRobot import: a gripper called `jaw`", _import(gripper="jaw")),
    Case("LeRobot import: `--gripper` names no action value", _import("--gripper", "claw")),
    Case("LeRobot import: values after the last `--gripper`", _import("--gripper", "x")),
    Case("LeRobot import into a non-empty `--out`", _import_into_non_empty),
    Case("LeRobot import: `total_frames` differs from the files", _import(total_frames=13)),
    Case("Ctrl-C during a LeRobot import", _import(), _interrupt_import),
    Case("Ctrl-C during scripted recording", lambda w: [
        "record", "--robot", "ur5e", "--task", "press_button", "--episodes", "4", "--out", str(w / "demos"),
        "--camera-size", "16"], _interrupt_record),
    *[Case(f"robot.toml: {name}", _robot_toml(edit)) for name, edit, _ in BAD_ROBOT_TOML],
    Case("Ctrl-C in deploy", lambda w: [
        "deploy", "--backend", "sim", "--expert", "--robot", "ur5e", "--task", "press_button", "--episodes", "1",
        "--out", str(w / "deployed")], _interrupt_deploy),
    Case("`xr1 hw check --hardware`: a hardware.toml that is fine", _hardware(("", ""))),
    Case("`xr1 hw check --hardware`: a misspelt key", _hardware(("kp = ", "kpp = "))),
    Case("`xr1 hw check --hardware`: two motors on one CAN id", _hardware(("can_id = 0x02", "can_id = 0x01"))),
    Case("`xr1 hw check --hardware`: no such file", _hardware()),
]  # fmt: skip


def _row(case: Case, where: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    where.mkdir()
    args = case.prepare(where)
    with monkeypatch.context() as mp:
        if case.patch is not None:
            case.patch(mp)
        r = run_cli(*args)
    assert "Traceback" not in r.err, r.err
    errors = [ln for ln in r.err.splitlines() if ln.strip() and "trial " not in ln]  # progress lines of a log
    line = (errors[0] if case.report else errors[-1]) if errors else r.out.strip().splitlines()[-1]
    assert case.report or len(errors) <= 1, r.err
    line = line.replace(f"{where}{os.sep}", "").replace(str(where), ".")
    text = line.replace("|", "\\|")
    return f"| {case.name} | {r.code} | {f'`` {text} ``' if '`' in text else f'`{text}`'} |"


def test_the_troubleshooting_table(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("XR1_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    rows = [_row(case, tmp_path / f"case{i}", monkeypatch) for i, case in enumerate(CASES)]
    page = HEADER + "\n".join(rows) + "\n"
    if os.environ.get("XR1_WRITE_TROUBLESHOOTING"):
        PAGE.write_text(page)
    assert PAGE.read_text() == page, "docs/troubleshooting.md differs: XR1_WRITE_TROUBLESHOOTING=1 rewrites it"
