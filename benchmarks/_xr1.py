"""xr1 commands run from a benchmark script.

A benchmark runs each command in its own process, as a user would: its timings and its memory are the command's.
A ``--smoke`` run, the test suite's check that a script still works, runs them in the script's own process
(:func:`in_process`): every new process pays torch's and MuJoCo's imports, about 3 s, most of a smoke run's time.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

_IN_PROCESS = False


@contextlib.contextmanager
def in_process() -> Iterator[None]:
    """Within this block :func:`xr1` runs commands in this process."""
    global _IN_PROCESS
    before, _IN_PROCESS = _IN_PROCESS, True
    try:
        yield
    finally:
        _IN_PROCESS = before


def xr1(*argv: object, show: bool = False) -> None:
    """``xr1 ARGV``, its standard output hidden unless ``show``; CalledProcessError on a non-zero exit."""
    args = [str(a) for a in argv]
    if _IN_PROCESS:
        from xr1cli.cli.main import main

        with contextlib.nullcontext() if show else contextlib.redirect_stdout(io.StringIO()):
            code = main(args)
        if code:
            raise subprocess.CalledProcessError(code, ["xr1", *args])
        return
    env = {**os.environ, "MUJOCO_GL": "egl"}
    cmd = [sys.executable, "-m", "xr1cli.cli.main", *args]
    subprocess.run(cmd, env=env, stdout=None if show else subprocess.DEVNULL, check=True)


def deploy_outcomes(out: Path) -> list[float]:
    """Each episode's success (1.0 or 0.0) in the ``results.json`` of deploy folder ``out``, ordered by seed, so
    that two deploys on the same seeds pair episode by episode."""
    runs = json.loads((out / "results.json").read_text())["episodes"]
    return [float(e["success"]) for e in sorted(runs, key=lambda e: e["seed"])]
