"""The --help screens read as those of other click and typer tools: metavars, examples, wrapping, defaults."""

from __future__ import annotations

import io
import re
import shlex

import pytest
import typer
from rich.table import Table

from tests.cli.helpers import fixed_terminal, run_cli
from tests.cli.test_snapshots import command_paths
from xr1cli.cli import checks
from xr1cli.cli import main as cli_main
from xr1cli.cli.common import MessageConsole
from xr1cli.cli.helptext import EXAMPLES_TITLE, example_lines

PATHS = command_paths()
# The commands a user meets first: each has examples.
WITH_EXAMPLES = [
    ("record",),
    ("learn-codes",),
    ("pretrain",),
    ("finetune",),
    ("deploy",),
    ("demo",),
    ("data", "import"),
    ("data", "export"),
    ("hw", "emulate"),
]
PATH_CHECKS = (checks.checkpoint, checks.existing_folders)  # the examples' folders are not in the repository
# What typer shows by default instead of a metavar: a Python type in angle brackets.
PYTHON_TYPE = re.compile(r"<(bool|int|float|str|path|file|directory|list\[[^>]*\]|tuple\[[^>]*\]|[a-z]+ range)>")


def _help(path: tuple[str, ...], width: int = 100) -> str:
    with fixed_terminal(width):
        r = run_cli(*path, "--help")
    assert r.code == 0, r.err
    return r.out


def _click(path: tuple[str, ...]):
    cli_main._register()
    command = typer.main.get_command(cli_main.app)
    for name in path:
        command = command.commands[name]
    return command


@pytest.mark.parametrize("path", PATHS, ids=lambda p: " ".join(p) or "xr1")
def test_no_screen_shows_a_python_type_or_a_value_for_a_flag(path):
    text = _help(path)
    assert not PYTHON_TYPE.search(text), PYTHON_TYPE.search(text).group(0)
    assert "BOOLEAN" not in text
    for param in _click(path).params:
        if getattr(param, "is_flag", False):
            rows = [line for line in text.splitlines() if line.startswith("│")]
            row = next(line for line in rows if re.search(rf"│[ *]*{re.escape(param.opts[0])}(\s|$)", line))
            # a flag's row goes from its name(s) straight to its help: no metavar between
            names = [*param.opts, *param.secondary_opts]
            rest = row.split(names[-1], 1)[1].strip(" │*")
            assert rest.startswith((param.help or "").replace("\\[", "[")[:8]), row


def test_options_show_click_metavars_and_their_ranges():
    text = _help(("learn-codes",))
    assert re.search(r"--data +PATH +Episode folder", text)
    assert re.search(r"--weight +FLOAT \[x>=0\] ", text)  # checks.weights: the bound of a parse-time check
    assert re.search(r"--lr +FLOAT \[x>0\] ", text)  # checks.positive
    assert re.search(r"--steps +INTEGER \[x>=1\] ", text)  # typer's min
    assert re.search(r"--preset +TEXT ", text)
    deploy = _help(("deploy",))
    assert re.search(r"--task +NAME ", deploy) and re.search(r"--hardware +FILE ", deploy)
    assert re.search(r"--video-height +INTEGER \[120<=x<=2160\]", deploy)
    assert re.search(r"--emulator-control +HOST:PORT ", deploy)
    record = _help(("record",))
    assert re.search(r"--camera-size +INTEGER \[16<=x<=1024\]", record)
    info = _help(("data", "info"))
    assert re.search(r"Usage: xr1 data info \[OPTIONS\] \{FOLDER\}", info)
    assert re.search(r"\* +FOLDER +PATH +Dataset folder", info)


def test_the_displayed_bounds_are_the_checked_ones(tmp_path):
    for args, needle in [
        (("record", "--camera-size", "15"), "--camera-size must be within 16..1024"),
        (("record", "--episodes", "0"), "--episodes must be at least 1"),
        (("deploy", "--expert", "--video-height", "119"), "greater than or equal to 120"),
        (("learn-codes", "--weight", "-1"), "must be a finite number >= 0"),
    ]:
        command, *rest = args
        robot = ["--robot", "ur5e", "--task", "press_button"] if command in ("record", "deploy") else []
        r = run_cli(command, *robot, *rest, "--out", str(tmp_path / "out"))
        assert r.code == 2 and needle in r.err, r.err
        assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("path", WITH_EXAMPLES, ids=" ".join)
def test_the_commands_a_user_meets_first_have_examples(path):
    text = _help(path)
    assert f"╭─ {EXAMPLES_TITLE} " in text
    assert re.search(rf"│ xr1 {' '.join(path)} ", text)


def _examples() -> list[tuple[tuple[str, ...], str]]:
    return [(p, line) for p in PATHS for line in example_lines(_click(p).epilog)]


def test_examples_are_found_and_fit_a_terminal():
    commands = {p for p, _ in _examples()}
    assert set(WITH_EXAMPLES) | {()} <= commands
    assert len(_examples()) >= 30
    for path in commands:
        for line in (_click(path).epilog or "").splitlines():
            # inside the panel of a 100-column terminal: never wrapped where a shell would not join it again
            assert len(line) <= 94, f"{' '.join(path)}: {line}"


def test_on_a_narrow_terminal_a_long_comment_stays_a_comment():
    text = _help((), width=60)
    panel = text[text.index(f"╭─ {EXAMPLES_TITLE}") :].splitlines()[1:-1]
    inside = [line.strip("│").strip() for line in panel if line.startswith("│")]
    assert len(inside) > 6 and all(line == "" or line.startswith(("# ", "xr1 ")) for line in inside), inside


@pytest.mark.parametrize("path,line", _examples(), ids=lambda v: v if isinstance(v, str) else " ".join(v))
def test_every_example_is_a_command_line_of_its_command(path, line):
    """Each example names its own command, only options it has, values of their types, and every required one."""
    words = shlex.split(line)
    if ">" in words:
        words = words[: words.index(">")]  # a shell redirection of the output
    assert words[: len(path) + 1] == ["xr1", *path], line
    while len(words) > len(path) + 1 and words[len(path) + 1] in getattr(_click(path), "commands", {}):
        path = (*path, words[len(path) + 1])  # the examples of `xr1` itself name a command
    command = _click(path)
    ctx = command.make_context(" ".join(path), [], resilient_parsing=True)  # no words: nothing checked yet
    ctx.resilient_parsing = False  # an unknown option is an error
    values, rest, _ = command.make_parser(ctx).parse_args(args=words[len(path) + 1 :])
    params = {p.name: p for p in command.get_params(ctx)}
    arguments = [p for p in command.params if p.param_type_name == "argument"]
    assert not rest, f"unexpected words {rest}"
    for name, value in values.items():
        param = params[name]
        value = param.get_runtime_param().coerce(value, param=param, ctx=ctx)  # the type and range
        if param.is_eager:
            continue  # --help
        if param.callback is not None and param.type_descriptor.parameter_info.callback not in PATH_CHECKS:
            param.callback(ctx, param, value)  # robot and task names, choices (folders need not exist here)
    missing = [p.name for p in command.params if p.required and p.name not in values]
    assert not missing, f"{line}: required {missing}"
    assert all(a.name in values for a in arguments if a.required)


def test_help_text_wraps_to_the_terminal_not_to_the_source():
    """A paragraph of a docstring is one line on a wide terminal and fills a narrow one: no hard line breaks."""
    for path in [p for p in PATHS if p]:
        help_text = _click(path).help or ""
        wide = [" ".join(line.split()).strip(" │") for line in _help(path, width=600).splitlines()]
        for paragraph in help_text.replace("\\[", "[").split("\n\n"):
            assert "\n" not in paragraph, (path, paragraph)
            assert " ".join(paragraph.split()) in wide, (path, paragraph)
    narrow = _help(("learn-codes",), width=60).splitlines()
    assert max(len(line.rstrip()) for line in narrow) <= 60


DEFAULT_IN_TEXT = re.compile(r"(^|[(;,.] ?)default\b", re.IGNORECASE)


@pytest.mark.parametrize("path", [p for p in PATHS if p], ids=" ".join)
def test_a_default_is_stated_once_where_typer_shows_it(path):
    for param in _click(path).params:
        assert not DEFAULT_IN_TEXT.search(param.help or ""), f"{param.name}: {param.help}"


MEASURED = re.compile(
    r"~ ?\d|\d ?% vs|\bhere\)|per seed here|\bsessions? \d+|issue #\d+|" + "quiet" + " host|" + "loaded" + " host"
)


@pytest.mark.parametrize("path", PATHS, ids=lambda p: " ".join(p) or "xr1")
def test_no_measurement_of_one_machine_in_the_help(path):
    text = " ".join(_help(path, width=600).split())
    assert not MEASURED.search(text), MEASURED.search(text).group(0)


def test_the_shown_evaluation_seed_is_the_one_used():
    from xr1cli.cli.demo import DemoPlan
    from xr1cli.cli.deploy import EVAL_SEED
    from xr1cli.deploy.evaluate import DEFAULT_EVAL_SEED, REPORTING_EVAL_SEED

    assert EVAL_SEED == DEFAULT_EVAL_SEED
    assert DemoPlan.eval_seed == REPORTING_EVAL_SEED  # the demo reports on the block nothing was chosen on


LONG = "error: " + " ".join(f"word{i}" for i in range(60))  # one message of ~400 characters


def test_a_message_is_one_line_in_a_log():
    log = io.StringIO()
    MessageConsole(file=log, width=80).print(LONG)
    assert log.getvalue() == LONG + "\n"


def test_a_message_wraps_on_a_terminal_and_a_table_keeps_its_layout_in_a_log():
    screen = io.StringIO()
    MessageConsole(file=screen, width=80, force_terminal=True, color_system=None).print(LONG)
    assert len(screen.getvalue().splitlines()) > 1
    assert max(len(line) for line in screen.getvalue().splitlines()) <= 80
    log = io.StringIO()
    table = Table("a", "b")
    table.add_row(LONG, "x")
    MessageConsole(file=log, width=80).print(table)
    assert max(len(line) for line in log.getvalue().splitlines()) <= 80


def test_a_command_s_messages_reach_a_log_unwrapped(tmp_path):
    """`xr1 robots show` writes its long kinematics line as one line to a pipe."""
    with fixed_terminal(60):
        r = run_cli("robots", "show", "ur5e")
    assert r.code == 0
    line = next(line for line in r.out.splitlines() if "kinematics:" in line)
    assert line.rstrip().endswith("technical specifications")
