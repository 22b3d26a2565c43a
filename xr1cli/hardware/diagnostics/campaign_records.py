"""What a fault campaign records, and the helpers it watches with: the injected fault, one cycle's record, the
run's result (its summary and worst timings per kind), a tee on stderr (every trip line with its time) and the loop
that keeps acting on the robot. The campaign itself is :mod:`xr1cli.hardware.diagnostics.campaign`.
"""

from __future__ import annotations

import contextlib
import io
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from xr1cli.errors import XR1Error
from xr1cli.hardware.robot.backend import CanRobot


@dataclass(frozen=True)
class Fault:
    """One fault to inject: on which arm / motor, how, what the trip line must name, how to clear it."""

    kind: str
    where: str  # the arm (Piper) or motor (Damiao) it is on
    inject: Callable[[], None]
    clear: Callable[[], None]
    expect: str  # a regular expression the trip reason must match
    persists: bool = True  # still there after the hardware's own fault clearing (a re-arm must refuse)


@dataclass
class CycleRecord:
    kind: str
    where: str
    tripped: bool = False
    reason: str = ""
    named: bool = False  # the trip line named what was injected
    trip_lines: int = 0
    to_trip: float = float("nan")  # [s] injection -> trip
    to_wire: float = float("nan")  # [s] injection -> first safe-state frame on the wire
    to_safe: float = float("nan")  # [s] injection -> every motor safe at the emulator
    rearms: list[str] = field(default_factory=list)  # "ran", "refused", "aborted" in order


@dataclass
class CampaignResult:
    robot: str
    seed: int
    cycles: list[CycleRecord] = field(default_factory=list)
    rearm_lines: list[str] = field(default_factory=list)  # the one line of each refused or aborted re-arm
    violations: list[str] = field(default_factory=list)  # broken invariants, one line each
    unplanned: list[str] = field(default_factory=list)  # trips no fault was injected for (a starved host)
    wire_frames: int = 0
    seconds: float = 0.0

    @property
    def trips(self) -> int:
        return sum(c.tripped for c in self.cycles)

    def count(self, outcome: str) -> int:
        return sum(c.rearms.count(outcome) for c in self.cycles)

    def summary(self) -> dict[str, Any]:
        def worst(attr: str) -> float:
            values = [getattr(c, attr) for c in self.cycles if np.isfinite(getattr(c, attr))]
            return max(values) if values else float("nan")

        return {
            "robot": self.robot,
            "seed": self.seed,
            "cycles": len(self.cycles),
            "trips": self.trips,
            "trip_lines": sum(c.trip_lines for c in self.cycles),
            "named": sum(c.named for c in self.cycles),
            "rearms_ran": self.count("ran"),
            "rearms_refused": self.count("refused"),
            "rearms_aborted": self.count("aborted"),
            "unplanned_trips": len(self.unplanned),
            "violations": len(self.violations),
            "wire_frames": self.wire_frames,
            "worst_to_trip_ms": round(worst("to_trip") * 1000, 1),
            "worst_to_wire_ms": round(worst("to_wire") * 1000, 1),
            "worst_to_safe_ms": round(worst("to_safe") * 1000, 1),
            "seconds": round(self.seconds, 1),
        }

    def by_kind(self) -> dict[str, dict[str, float | None]]:
        """Per fault kind: cycles, and the worst injection -> trip / wire / safe [ms] (None: never seen)."""
        out: dict[str, dict[str, float | None]] = {}
        for c in self.cycles:
            row = out.setdefault(c.kind, {"cycles": 0, "to_trip_ms": None, "to_wire_ms": None, "to_safe_ms": None})
            row["cycles"] += 1  # type: ignore[operator]
            for attr in ("to_trip", "to_wire", "to_safe"):
                if np.isfinite(v := getattr(c, attr)):
                    row[f"{attr}_ms"] = round(max(row[f"{attr}_ms"] or 0.0, v * 1000), 1)
        return out


class StderrTee(io.TextIOBase):
    """stderr, with every line also kept (with its time.monotonic())."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.lines, self._buf, self.lock = inner, [], "", threading.Lock()

    def write(self, s: str) -> int:
        with self.lock:
            self._buf += s
            while "\n" in self._buf:
                line, self._buf = self._buf.split("\n", 1)
                self.lines.append((time.monotonic(), line))
        with contextlib.suppress(Exception):
            self.inner.write(s)
        return len(s)

    def flush(self) -> None:
        with contextlib.suppress(Exception):
            self.inner.flush()

    def trip_lines(self, start: float, end: float = float("inf")) -> list[str]:
        with self.lock:
            return [ln for t, ln in self.lines if start <= t <= end and " tripped: " in ln]

    def times(self) -> list[float]:
        with self.lock:
            return [t for t, ln in self.lines if " tripped: " in ln]


@contextlib.contextmanager
def tee_stderr() -> Iterator[StderrTee]:
    tee = StderrTee(sys.stderr)
    saved, sys.stderr = sys.stderr, tee
    try:
        yield tee
    finally:
        sys.stderr = saved


class ActLoop:
    """Calls ``robot.act(target)`` every ``period`` [s] on a thread of its own while :attr:`on` (trips end it)."""

    def __init__(self, robot: CanRobot) -> None:
        self.robot, self.target, self.on = robot, None, False
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="campaign-act", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop:
            if self.on and self.target is not None:
                with contextlib.suppress(XR1Error):
                    self.robot.act(self.target)
            time.sleep(self.robot.control_period / 2)

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=1.0)
