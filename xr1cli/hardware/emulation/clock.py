"""An emulator thread's own clock: when it must next act, and when it fell behind that schedule.

An in-process emulator is a thread of the host's process: when the host is loaded (a policy on both cores, the
GIL held elsewhere) it can run late, and hardware that answers late looks silent to the robot. Real hardware keeps
its own clock, so a robot that trips on such a silence should say that the emulator, not the hardware it plays,
fell behind. Each serving thread tells its :class:`EmulatorClock` when it next must act (:meth:`due`) and when it
ran (:meth:`ran`); the clock keeps the recent stretches it ran later than :attr:`tolerance`, and
:meth:`behind` answers how far behind it fell in a window — the stretch in progress included, so a thread that is
stalled right now is seen before it runs again.
"""

from __future__ import annotations

import threading
import time
from collections import deque

TOLERANCE = 0.01  # [s] running later than this is falling behind (a feedback period of jitter is not)
KEPT = 64  # stretches remembered


class EmulatorClock:
    """The schedule of one emulator thread (thread-safe: its thread writes, the robot's threads read)."""

    def __init__(self, tolerance: float = TOLERANCE) -> None:
        self.tolerance = tolerance
        self._lock = threading.Lock()
        self._due: float | None = None  # [s] time.monotonic() by which the thread must next act
        self._late: deque[tuple[float, float]] = deque(maxlen=KEPT)  # (due, ran) [s] of each stretch behind

    def due(self, t: float) -> None:
        """The thread must next act by ``t`` (time.monotonic())."""
        with self._lock:
            self._due = t

    def ran(self, now: float | None = None) -> None:
        """The thread runs now: a stretch behind its schedule, if it is late, is kept."""
        now = time.monotonic() if now is None else now
        with self._lock:
            if self._due is not None and now - self._due > self.tolerance:
                self._late.append((self._due, now))
            self._due = None

    def behind(self, since: float, now: float | None = None) -> float:
        """[s] the longest stretch behind schedule that overlaps ``since`` .. ``now`` (0: it kept its clock)."""
        now = time.monotonic() if now is None else now
        with self._lock:
            stretches = list(self._late)
            if self._due is not None and now - self._due > self.tolerance:
                stretches.append((self._due, now))  # late right now: stalled, not yet run again
        return max((end - start for start, end in stretches if end >= since and start <= now), default=0.0)
