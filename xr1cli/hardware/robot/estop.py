"""Emergency stops: anything that says "stop now" — a threading.Event, a callable, or a key on the terminal."""

from __future__ import annotations

import os
import select
import sys
import threading
from collections.abc import Callable

EStop = threading.Event | Callable[[], bool]


def triggered(estop: EStop | None) -> bool:
    """Whether ``estop`` asks to stop. A callable that raises counts as a stop (fail safe)."""
    if estop is None:
        return False
    if isinstance(estop, threading.Event):
        return estop.is_set()
    try:
        return bool(estop())
    except Exception:  # noqa: BLE001 - a broken e-stop must stop the robot, not be ignored
        return True


class KeyEstop:
    """Sets :attr:`event` when ``key`` (default: space) is pressed on the controlling terminal.

    Reads stdin in cbreak mode on a daemon thread; needs a TTY (no X11). Use as a context manager.
    """

    def __init__(self, key: str = " ") -> None:
        self.key = key
        self.event = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._saved: list | None = None

    def __enter__(self) -> threading.Event:
        if sys.stdin.isatty():
            import termios
            import tty

            fd = sys.stdin.fileno()
            self._saved = termios.tcgetattr(fd)
            tty.setcbreak(fd)
            self._thread = threading.Thread(target=self._watch, args=(fd,), name="estop-key", daemon=True)
            self._thread.start()
        return self.event

    def _watch(self, fd: int) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([fd], [], [], 0.05)
            if ready and os.read(fd, 1).decode(errors="ignore") == self.key:
                self.event.set()

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._saved is not None:
            import termios

            termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, self._saved)
