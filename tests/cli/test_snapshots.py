"""Snapshots of what a user sees: every command's --help, the listings, a deploy table, the one-line errors.

Rendered for a colourless terminal 100 columns wide (``tests.cli.helpers.fixed_terminal``), with what depends on
the machine (the repository's and temporary folders, timings) replaced before comparing. After an intended change
of the output, review and rewrite the snapshots with ``pytest tests/cli --snapshot-update``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.cli.helpers import fixed_terminal, run_cli
from xr1cli.cli import main as cli_main

REPO = Path(__file__).resolve().parents[2]
GOLDEN = REPO / "tests" / "data" / "golden"


def command_paths() -> list[tuple[str, ...]]:
    """Every visible command and group of the click tree behind `xr1`, depth first: a new command is covered."""
    import typer

    cli_main._register()
    paths: list[tuple[str, ...]] = [()]

    def walk(command, path: tuple[str, ...]) -> None:
        for name, sub in sorted(getattr(command, "commands", {}).items()):
            if not sub.hidden:
                paths.append((*path, name))
                walk(sub, (*path, name))

    walk(typer.main.get_command(cli_main.app), ())
    return paths


def screen(text: str, tmp: Path | None = None) -> str:
    """``text`` without what varies between machines: folders and trailing spaces."""
    text = text.replace(str(REPO), "<repo>")
    if tmp is not None:
        text = text.replace(str(tmp), "<tmp>")
    return "\n".join(line.rstrip() for line in text.splitlines()) + "\n"


@pytest.fixture
def cli(monkeypatch):
    """Run `xr1 ARGS` as a 100-column colourless terminal would show it; robots from this repository only."""
    monkeypatch.delenv("XR1_ROBOT_PATH", raising=False)

    def run(*args: str):
        with fixed_terminal():
            return run_cli(*args)

    return run


@pytest.mark.parametrize("path", command_paths(), ids=lambda p: " ".join(p) or "xr1")
def test_help(cli, snapshot, path):
    r = cli(*path, "--help")
    assert r.code == 0, r.err
    assert r.err == ""
    assert screen(r.out) == snapshot


def test_the_help_walk_finds_nested_commands():
    paths = command_paths()
    assert ("deploy",) in paths and ("data", "info") in paths and ("hw", "emulate") in paths
    assert all(len(p) <= 2 for p in paths)


@pytest.mark.parametrize("args", [("robots", "list"), ("robots", "show", "ur5e"), ("tasks", "list")], ids=" ".join)
def test_listings(cli, snapshot, args):
    r = cli(*args)
    assert r.code == 0, r.err
    assert screen(r.out) == snapshot


def test_data_info_of_the_golden_episode(cli, snapshot):
    r = cli("data", "info", str(GOLDEN))
    assert r.code == 0, r.err
    assert screen(r.out + "--- stderr ---\n" + r.err) == snapshot


def _mask_timings(text: str) -> str:
    """Cycle times and rates differ from run to run: ``#`` for their digits, the table's layout kept."""
    lines = []
    for line in text.splitlines():
        if line.startswith("│"):  # a table row: the last two cells are the cycle times
            cells = line.split("│")
            cells[-3:-1] = [" #".ljust(len(c)) for c in cells[-3:-1]]
            line = "│".join(cells)
        line = re.sub(r"[\d.e+-]+ episodes/s", "# episodes/s", line)
        line = re.sub(r"(ETA|took) \w+", r"\1 #", line)
        lines.append(line)
    return "\n".join(lines) + "\n"


def test_deploy_results_table_of_the_scripted_expert(cli, snapshot, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # --out relative: the printed paths are the same everywhere
    r = cli("deploy", "--expert", "--robot", "ur5e", "--task", "press_button", "--episodes", "2", "--videos", "0",
            "--out", "out")  # fmt: skip
    assert r.code == 0, r.err
    assert (tmp_path / "out" / "results.json").is_file()
    assert _mask_timings(screen(r.out, tmp_path)) == snapshot


@pytest.mark.parametrize(
    "args",
    [
        ("robots", "show", "ur5"),
        ("deploy", "--expert", "--robot", "ur5e", "--task", "juggle"),
        ("deploy", "--checkpoint", "no/such/checkpoint", "--task", "pick_place"),
        ("deploy", "--expert", "--robot", "ur5e", "--task", "pick_place", "--chunking", "replan:abc"),
        ("deploy", "--expert", "--robot", "ur5e", "--task", "pick_place", "--chunking", "replan:0"),
        ("deploy", "--expert", "--robot", "ur5e", "--task", "pick_place", "--chunking", "ensemble:x"),
        ("deploy", "--task", "pick_place"),
        ("record", "--robot", "ur5e", "--task", "pick_place", "--teleop", "joystick"),
        ("robots", "list", "--bogus"),
        ("demo", "--robot", "ur5e", "--task", "handover", "--out", "never_written"),
    ],
    ids=" ".join,
)
def test_one_line_errors(cli, snapshot, args):
    r = cli(*args)
    assert r.code in (1, 2)
    assert r.out == "" and r.err.count("\n") == 1 and "Traceback" not in r.err
    assert f"exit {r.code}: {r.err}" == snapshot
