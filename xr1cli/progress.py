"""Progress of long commands, for a person at a terminal and for a log.

On a terminal a rich bar redraws itself in place. Written to a file, a pipe or a CI log, a redrawn bar shows
nothing until the end, so there the same progress is a plain line at a steady interval (and once at the start and
at the end)::

    learn-codes step 1200/5000 (24%)  loss=0.412 recon=0.25  3.1 steps/s  99 samples/s  ETA 20m26s

Which one is decided by the stream the progress is written to (``isatty``). The interval is ``interval`` where
given, else ``$XR1_PROGRESS_INTERVAL`` [s], else 30 s.

- :class:`TrainProgress` is the training loop's (``xr1cli.train.loop``): ``update(step, loss, terms)``.
- :class:`TaskProgress` counts items of any long command (trials of ``xr1 record``, episodes of ``xr1 deploy``).
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from typing import IO, Any, Self

DEFAULT_INTERVAL = 30.0  # [s] between two plain lines
ENV_INTERVAL = "XR1_PROGRESS_INTERVAL"


def log_interval(interval: float | None = None) -> float:
    """The plain-line interval [s]: ``interval``, else ``$XR1_PROGRESS_INTERVAL``, else 30 s."""
    if interval is not None:
        return interval
    try:
        return max(0.0, float(os.environ.get(ENV_INTERVAL, DEFAULT_INTERVAL)))
    except ValueError:
        return DEFAULT_INTERVAL  # a malformed variable must not stop a training run


def is_terminal(stream: IO[str]) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def duration(seconds: float) -> str:
    """``3725`` -> ``"1h02m05s"``; ``65`` -> ``"1m05s"``; ``7.2`` -> ``"7s"``."""
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    if h:
        return f"{h}h{m:02d}m{s:02d}s"
    return f"{m}m{s:02d}s" if m else f"{s}s"


class LineWriter:
    """Plain progress lines: the first update, then one per ``interval`` [s], and the last one on :meth:`close`.

    Rates and the ETA count from the first update after ``start`` (a resumed run's earlier steps took no time
    here).
    """

    def __init__(
        self,
        label: str,
        total: int,
        *,
        unit: str,
        start: int = 0,
        stream: IO[str] | None = None,
        interval: float | None = None,
        per_item: int | None = None,
        per_item_unit: str = "samples",
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.label, self.total, self.unit, self.start = label, total, unit, start
        self.stream = stream if stream is not None else sys.stdout
        self.interval = log_interval(interval)
        self.per_item, self.per_item_unit = per_item, per_item_unit
        self.clock = clock
        self.t0 = clock()
        self.last_print: float | None = None
        self.done, self.fields = start, ""
        self.printed_done: int | None = None

    def update(self, done: int, fields: str = "") -> None:
        """Record progress; print a line if the interval has passed since the last one."""
        self.done, self.fields = done, fields
        now = self.clock()
        if self.last_print is None or now - self.last_print >= self.interval:
            self._print(now)

    def close(self) -> None:
        """The final line, unless the last update was printed already."""
        if self.printed_done != self.done:
            self._print(self.clock())

    def line(self, now: float) -> str:
        pct = f" ({100 * self.done / self.total:.0f}%)" if self.total else ""
        parts = [f"{self.label} {self.unit} {self.done}/{self.total}{pct}"]
        if self.fields:
            parts.append(self.fields)
        elapsed, count = now - self.t0, self.done - self.start
        if count > 0 and elapsed > 0:
            rate = count / elapsed
            parts.append(f"{rate:.3g} {self.unit}s/s")
            if self.per_item:
                parts.append(f"{rate * self.per_item:.3g} {self.per_item_unit}/s")
            left = self.total - self.done
            parts.append(f"ETA {duration(left / rate)}" if left > 0 else f"took {duration(elapsed)}")
        return "  ".join(parts)

    def _print(self, now: float) -> None:
        print(self.line(now), file=self.stream, flush=True)
        self.last_print, self.printed_done = now, self.done


def loss_fields(loss: float, terms: dict[str, float], most: int = 6) -> str:
    """``loss=0.412 recon=0.25 …``: the loss and the stage's first ``most`` terms."""
    shown = " ".join(f"{k}={v:.3g}" for k, v in list(terms.items())[:most])
    return f"loss={loss:.4g} {shown}".rstrip()


class _Reporter:
    """A rich bar (``bar``) on a terminal or a plain line writer (``lines``) for logs, as a context manager."""

    bar: Any = None
    lines: LineWriter | None = None

    def __enter__(self) -> Self:
        if self.bar is not None:
            self.bar.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.__exit__(*exc)
        if self.lines is not None:
            self.lines.close()


class TrainProgress(_Reporter):
    """The training loop's progress: a rich bar on a terminal, plain lines in a log, nothing when disabled.

    Args:
        enabled: False prints nothing (``--no-progress``, and every rank but the first).
        total: The run's last step.
        start: The step it starts from (> 0 on ``--resume``).
        name: The stage, shown first.
        batch_size: The global batch; with it the log lines also give samples/s.
        stream: Where the progress goes (default: standard output at construction).
        interval: [s] between plain lines (default: :func:`log_interval`).
    """

    def __init__(
        self,
        enabled: bool,
        total: int,
        start: int,
        name: str,
        *,
        batch_size: int | None = None,
        stream: IO[str] | None = None,
        interval: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.enabled = enabled
        self.bar: Any = None
        self.lines: LineWriter | None = None
        if not enabled:
            return
        stream = stream if stream is not None else sys.stdout
        if is_terminal(stream):
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(
                TextColumn(f"[bold]{name}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeRemainingColumn(),
                TextColumn("{task.fields[losses]}"),
                console=Console(file=stream),
            )
            self.task = self.bar.add_task(name, total=total, completed=start, losses="")
        else:
            self.lines = LineWriter(
                name, total, unit="step", start=start, stream=stream, interval=interval, per_item=batch_size,
                clock=clock,
            )  # fmt: skip

    def update(self, step: int, loss: float, terms: dict[str, float]) -> None:
        if self.bar is not None:
            self.bar.update(self.task, completed=step, losses=loss_fields(loss, terms))
        elif self.lines is not None:
            self.lines.update(step, loss_fields(loss, terms))


class TaskProgress(_Reporter):
    """Items of a long command (trials, episodes): a rich bar on a terminal (when asked), plain lines in a log.

    Args:
        label: What runs, shown first (e.g. ``"scripted ur5e/pick_place"``).
        total: Items asked for.
        unit: One item, singular (``"trial"``, ``"episode"``).
        stream: Where the progress goes (default: standard error at construction).
        bar: Show a rich bar on a terminal; False shows nothing there (the command prints its own lines).
        fields: Extra counters shown with the count, with their initial values (e.g. ``{"kept": 0}``).
        interval: [s] between plain lines (default: :func:`log_interval`).
    """

    def __init__(
        self,
        label: str,
        total: int,
        *,
        unit: str,
        stream: IO[str] | None = None,
        bar: bool = True,
        fields: dict[str, object] | None = None,
        interval: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        stream = stream if stream is not None else sys.stderr
        self.fields = dict(fields or {})
        self.bar: Any = None
        self.lines: LineWriter | None = None
        if not is_terminal(stream):
            self.lines = LineWriter(label, total, unit=unit, stream=stream, interval=interval, clock=clock)
        elif bar:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            shown = " ".join(f"{k} {{task.fields[{k}]}}" for k in self.fields)
            self.bar = Progress(
                TextColumn(label), BarColumn(), MofNCompleteColumn(), TextColumn(shown), TimeElapsedColumn(),
                console=Console(file=stream),
            )  # fmt: skip
            self.task = self.bar.add_task(label, total=total, **self.fields)

    def update(self, done: int, **fields: object) -> None:
        self.fields.update(fields)
        if self.bar is not None:
            self.bar.update(self.task, completed=done, **fields)
        elif self.lines is not None:
            self.lines.update(done, " ".join(f"{k}={v}" for k, v in self.fields.items()))


__all__ = ["DEFAULT_INTERVAL", "ENV_INTERVAL", "LineWriter", "TaskProgress", "TrainProgress", "log_interval"]
