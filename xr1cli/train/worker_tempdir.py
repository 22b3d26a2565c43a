"""A temporary folder short enough for DataLoader workers' sockets.

Worker processes hand their batches' tensors to the trainer over AF_UNIX sockets that multiprocessing creates in
its temporary folder (``$TMPDIR/pymp-XXXXXXXX/listener-XXXXXXXX``). A socket path holds at most 107 bytes: under a
longer TMPDIR every worker fails to bind and the trainer waits for batches that never come. Python 3.12 falls
back to a short system folder by itself; :func:`use_short_worker_tempdir` does the same on 3.11.
"""

from __future__ import annotations

import os
import tempfile
from multiprocessing import util

SOCKET_PATH_MAX = 107
_SOCKET_SUFFIX = len("/pymp-xxxxxxxx/listener-xxxxxxxx")
_SHORT_DIRS = ("/tmp", "/var/tmp", "/dev/shm")


def use_short_worker_tempdir() -> str:
    """Make multiprocessing's temporary folder one whose sockets fit (call before starting workers); returns it.

    Nothing changes where TMPDIR is short enough, or where multiprocessing has already made its folder."""
    if len(tempfile.gettempdir()) + _SOCKET_SUFFIX <= SOCKET_PATH_MAX:
        return util.get_temp_dir()
    short = next((d for d in _SHORT_DIRS if os.path.isdir(d) and os.access(d, os.W_OK | os.X_OK)), None)
    if short is None:
        return util.get_temp_dir()
    before, tempfile.tempdir = tempfile.tempdir, short
    try:
        return util.get_temp_dir()  # made once per process and removed at its exit; later calls return it
    finally:
        tempfile.tempdir = before
