"""Failing disks for tests: a small tmpfs where this process may mount one, injected OSErrors everywhere else."""

from __future__ import annotations

import contextlib
import errno
import os
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest


def enospc(path: str | Path | None = None) -> OSError:
    """The OSError a full disk raises."""
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), None if path is None else str(path))


@contextlib.contextmanager
def small_tmpfs(folder: Path, size: str) -> Iterator[Path]:
    """Mount a tmpfs of ``size`` (e.g. "3m") on ``folder``; skip the test where mounting is not allowed (not root)."""
    folder.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root; the injected-OSError tests cover the same paths")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def fail_after(real: Callable, calls: int, error: Callable[[], OSError] = enospc) -> Callable:
    """A stand-in for ``real`` that works ``calls`` times, then raises ``error()`` every time."""
    count = [0]

    def fake(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        count[0] += 1
        if count[0] > calls:
            raise error()
        return real(*args, **kwargs)

    return fake


def error_lines(err: str) -> list[str]:
    """The ``error:`` lines of a CLI's stderr (progress bars write there too)."""
    return [ln for ln in err.splitlines() if ln.startswith("error:")]
