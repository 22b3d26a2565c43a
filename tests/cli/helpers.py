"""Run the CLI in-process and capture what a user would see."""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Iterator
from dataclasses import dataclass

from xr1cli.cli.main import main

WIDTH = 100  # [columns] of the terminal the snapshots are rendered for


@dataclass
class Result:
    code: int
    out: str
    err: str


@contextlib.contextmanager
def fixed_terminal(width: int = WIDTH) -> Iterator[None]:
    """Render as a colourless terminal ``width`` columns wide, wherever the tests run.

    Typer's help and the CLI's own consoles are rich consoles, which size themselves from the terminal (or
    ``COLUMNS``) and add colour when they think they may (``FORCE_COLOR``, ``GITHUB_ACTIONS``): all pinned here.
    """
    import typer.rich_utils as ru

    from xr1cli.cli import common

    consoles = (common.console, common.err_console)
    saved = (
        (ru.MAX_WIDTH, ru.COLOR_SYSTEM, ru.FORCE_TERMINAL),
        [(c._width, c._color_system, c._force_terminal) for c in consoles],
        os.environ.get("COLUMNS"),
    )
    ru.MAX_WIDTH, ru.COLOR_SYSTEM, ru.FORCE_TERMINAL = width, None, False
    for c in consoles:
        c._width, c._color_system, c._force_terminal = width, None, False
    os.environ["COLUMNS"] = str(width)  # consoles made during the command
    try:
        yield
    finally:
        ru.MAX_WIDTH, ru.COLOR_SYSTEM, ru.FORCE_TERMINAL = saved[0]
        for c, (w, colour, force) in zip(consoles, saved[1], strict=True):
            c._width, c._color_system, c._force_terminal = w, colour, force
        if saved[2] is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = saved[2]


def run_cli(*args: str) -> Result:
    out, err = io.StringIO(), io.StringIO()
    from xr1cli.cli import common

    saved = common.console.file, common.err_console.file
    common.console.file, common.err_console.file = out, err
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(list(args))
    finally:
        common.console.file, common.err_console.file = saved
    return Result(code, out.getvalue(), err.getvalue())
