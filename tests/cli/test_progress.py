"""Progress that reaches a log: plain lines at a steady interval when the output is not a terminal."""

import contextlib
import io
import re

import pytest
import torch

from xr1cli.progress import ENV_INTERVAL, LineWriter, TaskProgress, TrainProgress, duration, log_interval


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class TTY(io.StringIO):
    def isatty(self):
        return True


def test_a_tiny_training_run_prints_plain_lines_to_a_pipe(tmp_path, monkeypatch):
    from xr1cli.models.presets import get_preset
    from xr1cli.train.config import TrainConfig
    from xr1cli.train.loop import train
    from xr1cli.train.stage1 import build_stage
    from xr1cli.train.synthetic import SyntheticWindows, collate

    monkeypatch.setenv(ENV_INTERVAL, "0")  # a line per step instead of one per 30 s
    torch.manual_seed(0)
    stage = build_stage(get_preset("tiny"), SyntheticWindows(8, 32), collate, {"synthetic": True})
    cfg = TrainConfig(steps=3, batch_size=4, warmup_steps=0, save_every=100, log_every=1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        train(stage, cfg, tmp_path / "run", progress=True)
    lines = [ln for ln in out.getvalue().splitlines() if " step " in ln]
    assert [re.search(r"step (\d+)/3", ln).group(1) for ln in lines] == ["1", "2", "3"]
    assert all("loss=" in ln for ln in lines)
    assert "ETA" in lines[0] and "took" in lines[-1]
    assert "\x1b[" not in out.getvalue()  # no terminal control codes in a log


def test_disabled_progress_prints_nothing():
    out = io.StringIO()
    with TrainProgress(False, 10, 0, "stage", stream=out, interval=0) as p:
        p.update(1, 0.5, {})
    assert out.getvalue() == ""


def test_lines_come_at_the_interval_and_at_the_end():
    clock, out = Clock(), io.StringIO()
    with TrainProgress(True, 100, 0, "learn-codes", batch_size=8, stream=out, interval=30, clock=clock) as p:
        for step in range(1, 101):
            clock.t = step * 1.0  # one step per second
            p.update(step, 1.0 / step, {"recon": 0.25})
    lines = out.getvalue().splitlines()
    steps = [int(re.search(r"step (\d+)/100", ln).group(1)) for ln in lines]
    assert steps == [1, 31, 61, 91, 100]  # the first, one per 30 s, the last
    assert lines[1] == "learn-codes step 31/100 (31%)  loss=0.03226 recon=0.25  1 steps/s  8 samples/s  ETA 1m09s"
    assert lines[-1].endswith("took 1m40s")


def test_a_resumed_run_counts_its_rate_from_where_it_started():
    clock, out = Clock(), io.StringIO()
    writer = LineWriter("s", 1000, unit="step", start=900, stream=out, interval=0, clock=clock)
    clock.t = 10.0
    writer.update(950)
    assert "5 steps/s" in out.getvalue() and "ETA 10s" in out.getvalue()


def test_a_terminal_gets_the_bar_not_lines():
    out = TTY()
    with TrainProgress(True, 10, 0, "stage", stream=out, interval=0) as p:
        p.update(5, 0.5, {})
    assert p.lines is None and p.bar is not None
    assert not re.search(r"step \d+/10", out.getvalue())


def test_task_progress_in_a_log_shows_its_counters():
    clock, out = Clock(), io.StringIO()
    with TaskProgress("scripted ur5e/pick_place", 4, unit="trial", stream=out, fields={"kept": 0}, clock=clock) as p:
        clock.t = 2.0
        p.update(1, kept=1)
        clock.t = 4.0
        p.update(2, kept=1)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("scripted ur5e/pick_place trial 1/4 (25%)  kept=1  0.5 trials/s  ETA 6s")
    assert lines[-1].startswith("scripted ur5e/pick_place trial 2/4")  # the end, though 30 s did not pass


def test_task_progress_without_a_bar_is_silent_on_a_terminal():
    out = TTY()
    with TaskProgress("deploy", 3, unit="episode", stream=out, bar=False) as p:
        p.update(1)
    assert out.getvalue() == ""


@pytest.mark.parametrize(("env", "expected"), [(None, 30.0), ("5", 5.0), ("-1", 0.0), ("soon", 30.0)])
def test_the_interval_comes_from_the_environment(monkeypatch, env, expected):
    if env is None:
        monkeypatch.delenv(ENV_INTERVAL, raising=False)
    else:
        monkeypatch.setenv(ENV_INTERVAL, env)
    assert log_interval() == expected
    assert log_interval(2.0) == 2.0


def test_durations_read_as_people_write_them():
    assert [duration(s) for s in (7.2, 65, 3725)] == ["7s", "1m05s", "1h02m05s"]
