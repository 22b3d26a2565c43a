"""The project's error hierarchy.

The CLI catches :class:`XR1Error` and prints its message as one line; anything else keeps its traceback,
because it is a bug. Messages name the offending thing and, where there is a closed set, the valid choices.
"""

from __future__ import annotations

import contextlib
import difflib
import errno
import re
from collections.abc import Iterable, Iterator
from pathlib import Path


class XR1Error(Exception):
    """Base of every error a user can cause or meet at run time (exit code 1)."""

    exit_code = 1


class UsageError(XR1Error):
    """The command line asked for something that does not exist or makes no sense (exit code 2)."""

    exit_code = 2


class NotAvailableError(XR1Error):
    """A capability that is planned but not implemented yet. Says so instead of pretending."""


class RobotDescriptionError(XR1Error):
    """A robot folder whose description or MJCF is invalid."""


class DataError(XR1Error):
    """An episode or dataset that cannot be read: corrupt, truncated, wrong format, NaN in a stream."""


class CheckpointError(XR1Error):
    """A checkpoint folder that is missing, incomplete or incompatible."""


class HardwareError(XR1Error):
    """A bus, motor or camera problem."""


class SafetyError(XR1Error):
    """The safety layer refused or stopped a motion."""


class RobotTripped(SafetyError):
    """A command met a robot in its latched safe state (hardware: every motor disabled).

    Attributes:
        reason: What tripped it (a motor fault, the e-stop, a dead bus, ...).
        record: The trip as deploy results keep it: reason, motor, safe_state, cycle.
        log_line: The one line a log keeps of it.
    """

    def __init__(self, message: str, reason: str, record: dict[str, object], log_line: str) -> None:
        super().__init__(message)
        self.reason, self.record, self.log_line = reason, record, log_line


class Interrupted(XR1Error):
    """Ctrl-C stopped a long command; the message says what was kept and how to continue (exit code 130)."""

    exit_code = 130


class StorageError(XR1Error):
    """A file or folder could not be written: disk full, permission denied, read-only, a file in the way."""


# What a user can do something about; any other OSError while writing is still named, with its strerror.
_STORAGE_REASONS = {
    errno.ENOSPC: "no space left on the device (disk full)",
    errno.EDQUOT: "disk quota exceeded",
    errno.EFBIG: "file too large for the file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EROFS: "read-only file system",
    errno.ENOTDIR: "a file is in the way where a folder is needed",
    errno.EISDIR: "a folder is in the way where a file is needed",
    errno.EEXIST: "a file or folder of that name is in the way",
    errno.ENAMETOOLONG: "file name too long",
}
STORAGE_ERRNOS = frozenset(_STORAGE_REASONS)


def storage_error(e: OSError | Exception, operation: str, path: str | Path, kept: str = "") -> StorageError:
    """The one-line error for a failed write: ``<operation> <path>: <reason>[ (<file>)][; <kept>]``.

    Args:
        e: The OSError (or a library's error wrapping one, e.g. safetensors' SafetensorError).
        operation: What was being done, e.g. ``"saving the training state to"``.
        path: The file or folder the operation was about.
        kept: What is still there and usable (e.g. "the previous snapshot (step 20) is kept").
    """
    if isinstance(e, OSError):
        reason = _STORAGE_REASONS.get(e.errno, e.strerror or str(e))  # type: ignore[arg-type]
        culprit = e.filename
    else:  # a library error that only carries the message, e.g. "... (os error 28)" from safetensors
        code = re.search(r"\b(?:code:|os error) (\d+)", str(e))
        text = str(e).strip().splitlines()[-1] if str(e).strip() else type(e).__name__
        reason, culprit = _STORAGE_REASONS.get(int(code[1]), text) if code else text, None
    where = f" ({culprit})" if culprit is not None and Path(culprit) != Path(path) else ""
    return StorageError(f"{operation} {path}: {reason}{where}" + (f"; {kept}" if kept else ""))


@contextlib.contextmanager
def writing(operation: str, path: str | Path, kept: str = "") -> Iterator[None]:
    """Turn an OSError inside the block into the :class:`StorageError` of :func:`storage_error`."""
    try:
        yield
    except OSError as e:
        raise storage_error(e, operation, path, kept) from None


def unknown_choice(kind: str, name: str, choices: Iterable[str]) -> UsageError:
    """Build the one-line error for an unknown name, listing the valid ones and the closest match.

    Args:
        kind: What was looked up, e.g. ``"robot"``.
        name: What the user typed.
        choices: Every valid name.
    """
    choices = sorted(choices)
    close = difflib.get_close_matches(name, choices, n=1)
    hint = f" Did you mean '{close[0]}'?" if close else ""
    return UsageError(f"unknown {kind} '{name}'.{hint} Valid: {', '.join(choices) or '(none)'}")
