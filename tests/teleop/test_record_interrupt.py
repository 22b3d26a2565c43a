"""Ctrl-C during `xr1 record --teleop scripted`: the question is not hidden by the bar, the counts add up."""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import pytest

from tests.cli.helpers import run_cli
from tests.teleop.test_keyboard import Pty
from xr1cli.data.episode import read_episode
from xr1cli.teleop import recorder

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def _interrupt_trial(monkeypatch: pytest.MonkeyPatch, trial: int, after_frames: int = 5) -> None:
    """The ``trial``-th scripted trial (1-based) is interrupted after ``after_frames`` frames."""
    real, calls = recorder.scripted_trial, [0]

    def scripted_trial(sim, policy, writer, seed):  # noqa: ANN001, ANN202
        calls[0] += 1
        if calls[0] == trial:
            add, frames = writer.add_step, [0]

            def add_step(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
                frames[0] += 1
                if frames[0] > after_frames:
                    raise KeyboardInterrupt
                return add(*args, **kwargs)

            writer.add_step = add_step
        return real(sim, policy, writer, seed)

    monkeypatch.setattr(recorder, "scripted_trial", scripted_trial)


def _record(out: Path, episodes: int = 5):  # noqa: ANN202
    return run_cli(
        "record", "--robot", "ur5e", "--task", "press_button", "--episodes", str(episodes), "--seed", "3",
        "--out", str(out), "--camera-size", "16",
    )  # fmt: skip


def test_the_interrupted_trial_is_counted_and_the_line_says_how_to_continue(tmp_path, monkeypatch) -> None:
    _interrupt_trial(monkeypatch, trial=3)
    r = _record(tmp_path)
    assert r.code == 130, r.err
    # two complete trials and the interrupted one, kept (no terminal to ask): 3 episodes of 3 trials
    assert "kept 3 episode(s) (2 successful) of 3 trial(s)" in r.out and "interrupted" in r.out
    assert r.err.strip().splitlines()[-1] == (  # after the progress lines a log gets
        f"interrupted: the episodes kept are complete in {tmp_path}; `--seed 6` records the trials not run"
    )
    episodes = [read_episode(f, images=False) for f in sorted(tmp_path.glob("*.mcap"))]
    assert sorted(e.meta.seed for e in episodes) == [3, 4, 5]
    assert [e.meta.note for e in episodes if e.meta.seed == 5] == ["interrupted"]


def test_discarding_the_interrupted_trial_still_counts_it(tmp_path, monkeypatch) -> None:
    from xr1cli.cli import record as record_cli

    monkeypatch.setattr(record_cli, "_ask_keep", lambda: False)
    _interrupt_trial(monkeypatch, trial=2)
    r = _record(tmp_path)
    assert r.code == 130
    assert "kept 1 episode(s) (1 successful) of 2 trial(s)" in r.out
    assert len(list(tmp_path.glob("*.mcap"))) == 1 and not list(tmp_path.glob("*.part"))


def test_the_live_bar_is_stopped_before_the_question(tmp_path, monkeypatch) -> None:
    """On a terminal the bar redraws itself from a thread; asking while it runs hides the question."""
    from xr1cli import progress
    from xr1cli.cli import record as record_cli

    monkeypatch.setattr(progress, "is_terminal", lambda stream: True)
    live: list[bool] = []

    def ask() -> bool:
        bars = [b for b in made if b.bar is not None]
        live.append(any(b.bar.live.is_started for b in bars))
        return True

    made: list[progress.TaskProgress] = []
    real = record_cli.TaskProgress

    def task_progress(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        made.append(real(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(record_cli, "TaskProgress", task_progress)
    monkeypatch.setattr(record_cli, "_ask_keep", ask)
    _interrupt_trial(monkeypatch, trial=1)
    assert _record(tmp_path, episodes=2).code == 130
    assert made and made[0].bar is not None  # a rich bar was shown
    assert live == [False]


@pytest.mark.slow
def test_in_a_terminal_the_question_is_the_last_thing_on_screen(tmp_path) -> None:
    term = Pty("record", "--robot", "ur5e", "--task", "press_button", "--episodes", "50", "--out", str(tmp_path),
               "--camera-size", "16")  # fmt: skip
    deadline = time.monotonic() + 180
    while not (list(tmp_path.glob("*.mcap")) and list(tmp_path.glob("*.part"))):
        if time.monotonic() > deadline or term.proc.poll() is not None:
            term.finish()
            pytest.fail("no episode was completed in time")
        term.pump(0.05)
    term.pump(0.3)
    os.kill(term.proc.pid, signal.SIGINT)
    term.wait_for("keep the episode in progress?")
    term.pump(1.5)  # a live bar would have redrawn several times by now
    shown = ANSI.sub("", term.screen.decode(errors="replace")).rstrip()
    assert shown.endswith("keep the episode in progress? [Y/n]"), shown[-400:]
    term.type("n\r")
    assert term.finish() == 130
    screen = term.screen.decode(errors="replace")
    (summary,) = [ln for ln in screen.splitlines() if ln.startswith("kept ")]
    kept, trials = int(summary.split()[1]), int(summary.split(" of ")[1].split()[0])
    assert kept == len(list(tmp_path.glob("*.mcap"))) and kept < trials  # the discarded one is a trial, not kept


def test_the_keyboard_quit_line_has_one_pair_of_parentheses(tmp_path) -> None:
    term = Pty("record", "--robot", "ur5e", "--task", "press_button", "--teleop", "keyboard", "--episodes", "2",
               "--out", str(tmp_path), "--camera-size", "16")  # fmt: skip
    term.wait_for("[arm]")
    term.type("q")
    assert term.finish() == 0
    shown = ANSI.sub("", term.screen.decode(errors="replace"))
    assert "episode quit, discarded (task not solved)" in shown, shown[-600:]
    assert "kept 0 episode(s) (0 successful) of 1 trial(s)" in shown
