"""Ctrl-C in the long commands that have no snapshot of their own: one line, exit 130, no traceback."""

from __future__ import annotations

import pytest

from tests.cli.helpers import run_cli


def _interrupt(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
    raise KeyboardInterrupt


@pytest.mark.parametrize(
    ("module", "name", "argv"),
    [
        ("xr1cli.deploy.evaluate", "evaluate",
         ["deploy", "--backend", "sim", "--expert", "--robot", "ur5e", "--task", "press_button", "--episodes", "1"]),
        ("xr1cli.benchsuite", "run_bench", ["bench", "--quick"]),
        ("xr1cli.data.lerobot.importer", "import_lerobot", ["data", "import", "{tmp}", "--format", "lerobot"]),
        ("xr1cli.data.lerobot.exporter", "export_lerobot", ["data", "export", "{tmp}", "--format", "lerobot"]),
        ("xr1cli.cli.demo", "run_steps", ["demo", "--quick"]),
    ],
)  # fmt: skip
def test_ctrl_c_is_one_line_and_exit_130(tmp_path, monkeypatch, module, name, argv) -> None:
    import importlib

    monkeypatch.setattr(importlib.import_module(module), name, _interrupt)
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    r = run_cli(*argv, "--out", str(tmp_path / "out"))
    assert r.code == 130, (r.out, r.err)
    assert r.err.strip() == "interrupted", r.err


def test_ctrl_c_inside_a_demo_step_names_the_step(tmp_path, monkeypatch) -> None:
    """A step that is interrupted (exit 130) stops the pipeline with exit 130 and says how to continue."""
    from xr1cli import pipeline

    monkeypatch.setattr("xr1cli.cli.main.main", lambda argv: 130)
    with pytest.raises(pipeline.Interrupted, match="interrupted in step 'record': rerun the same command"):
        pipeline.run_steps([pipeline.Step("record", ("record",))], log=lambda line: None)


def test_a_demo_step_stopped_before_its_first_snapshot_starts_over(tmp_path, monkeypatch) -> None:
    """kill -9 before the first snapshot leaves config.json only: the rerun repeats the command, not --resume."""
    from xr1cli import pipeline

    seen: list[list[str]] = []
    monkeypatch.setattr("xr1cli.cli.main.main", lambda argv: seen.append(argv) or 0)
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text("{}")
    argv = ("finetune", "--out", str(run), "--steps", "4")
    pipeline.run_steps([pipeline.Step("finetune", argv, resumable=run)], log=lambda line: None)
    assert seen == [list(argv)]
    (run / "training_state").mkdir()
    (run / "training_state" / "state.json").write_text('{"step": 2}')
    pipeline.run_steps([pipeline.Step("finetune", argv, resumable=run)], log=lambda line: None)
    assert seen[-1] == ["finetune", "--out", str(run), "--resume", "--no-progress"]
