"""The `--help` screens as users of click and typer tools expect them, for every command at once.

Typer renders an option's value as its Python type (``<int range>``, ``<list[Path]>``, ``<bool>`` for a flag that
takes none) and keeps the line breaks of a docstring's later paragraphs. :class:`HelpCommand` and
:class:`HelpGroup` (every command and group of ``xr1``, set by :func:`house_help`) show instead:

- click's metavars: ``INTEGER``, ``FLOAT``, ``TEXT``, ``PATH`` / ``FILE`` / ``DIRECTORY``, ``NAME`` for an option
  that names a robot, task, camera or embodiment; nothing for a flag; a repeatable option its element's. A
  metavar given where the option is defined wins.
- The range beside the type wherever a bound is checked: typer's ``min``/``max`` (``INTEGER [x>=1]``), and a
  parse-time check of ``xr1cli.cli.checks`` that declares ``shown_range`` (``FLOAT [x>0]``).
- Help text as plain text (``"[px]"`` is a unit, not rich markup), paragraphs reflowed to the terminal's width.
- An ``Examples`` panel from the command's ``epilog`` (written with :func:`examples`): real command lines, each
  under a ``#`` comment, so the block can be pasted into a shell as it is.
"""

from __future__ import annotations

import textwrap
from typing import Any, get_args

import typer
from rich.markup import escape
from rich.panel import Panel
from rich.text import Text
from typer import rich_utils
from typer.core import TyperArgument, TyperCommand, TyperGroup

TYPE_METAVARS = {int: "INTEGER", float: "FLOAT", str: "TEXT", bool: "BOOLEAN"}
NAMED = frozenset({"robot", "task", "camera", "embodiment", "name"})  # options whose value names a library entry
EXAMPLES_TITLE = "Examples"


def examples(*pairs: tuple[str, str | tuple[str, ...]]) -> str:
    """The ``epilog`` of a command: ``(what it does, the command line)`` pairs, shown as an Examples panel.

    A command line given as a tuple of parts is continued over several lines (`` \\`` at each end), so that a long
    one is never wrapped where a shell would not join it again.
    """
    lines = (line if isinstance(line, str) else CONTINUED.join(line) for _, line in pairs)
    return "\n\n".join(f"# {what}\n{line}" for (what, _), line in zip(pairs, lines, strict=True))


CONTINUED = " \\\n    "  # a shell's line continuation, the next part indented


def example_lines(epilog: str | None) -> list[str]:
    """The command lines of an :func:`examples` epilog, without their comments, continued lines joined."""
    text = (epilog or "").replace(CONTINUED, " ")
    return [line for line in text.splitlines() if line.strip() and not line.startswith("#")]


def reflow(text: str | None) -> str | None:
    """``text`` with the single line breaks inside each paragraph joined: rich wraps it to the terminal instead.

    A paragraph that starts with ``\\b`` (click's "keep my line breaks") is kept as it is.
    """
    if text is None:
        return None
    paragraphs = text.strip().split("\n\n")
    return "\n\n".join(
        p if p.startswith("\b") else " ".join(line.strip() for line in p.splitlines()) for p in paragraphs
    )


def metavar(param: Any) -> str:
    """The conventional metavar of a typer option or argument (see the module's docstring), with its range."""
    if getattr(param, "is_flag", False):
        return ""
    desc = param.type_descriptor
    kind = desc.annotation
    if desc.is_list:
        (kind,) = get_args(kind)
    if param.metavar is not None and not isinstance(param, TyperArgument):
        label = param.metavar
    elif desc.is_path:
        label = desc.path_type.upper()
    elif kind is str and param.name in NAMED and not isinstance(param, TyperArgument):  # an argument: NAME TEXT
        label = "NAME"
    else:
        label = TYPE_METAVARS.get(kind, getattr(kind, "__name__", str(kind)).upper())
    shown = getattr(desc.parameter_info.callback, "shown_range", None)
    return f"{label} [{shown}]" if shown else label


def _conventional(params: list[Any]) -> None:
    """Give ``params`` their house metavars and plain-text help, once (an object already done is left alone)."""
    for p in params:
        if getattr(p, "_house", False):
            continue
        p._house = True
        if isinstance(p, TyperArgument):
            label = metavar(p)
            if p.metavar is None:
                p.metavar = p.name.upper()  # the name column and the usage line: FOLDER, as click shows it
            p.display_type_rich = lambda ctx, label=label: label  # the type column: PATH, not <path>
        else:
            p.metavar = metavar(p)
        if isinstance(p.help, str):
            p.help = escape(p.help)


def _print_examples(epilog: str) -> None:
    console = rich_utils._get_rich_console()
    inside = max(20, console.width - 4)  # the panel's borders and padding
    lines: list[str] = []
    for line in epilog.splitlines():
        # a comment too long for the terminal is wrapped as comments: the block still pastes into a shell
        lines += (
            textwrap.wrap(line, inside, subsequent_indent="# ", break_on_hyphens=False)
            if line.startswith("#")
            else [line]
        )
    text = Text()
    for i, line in enumerate(lines):
        if i:
            text.append("\n")
        text.append(line, style="dim" if line.startswith("#") else "")
    console.print(
        Panel(text, title=EXAMPLES_TITLE, title_align="left", border_style=rich_utils.STYLE_OPTIONS_PANEL_BORDER)
    )


class _HouseHelp:
    """What :class:`HelpCommand` and :class:`HelpGroup` share: the help text and parameters, then the examples."""

    help: str | None
    epilog: str | None
    params: list[Any]

    def _house_init(self) -> None:
        text = reflow(self.help)
        self.help = None if text is None else escape(text)
        _conventional(self.params)

    def format_help(self, ctx: Any, formatter: Any) -> None:
        _conventional(self.get_params(ctx))  # type: ignore[attr-defined]  # the --help option is made late
        epilog, self.epilog = self.epilog, None  # typer would print it as plain text
        try:
            super().format_help(ctx, formatter)  # type: ignore[misc]
        finally:
            self.epilog = epilog
        if epilog:
            _print_examples(epilog)


class HelpCommand(_HouseHelp, TyperCommand):
    """A typer command with the house help screen (module docstring)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._house_init()


class HelpGroup(_HouseHelp, TyperGroup):
    """A typer group with the house help screen (module docstring)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._house_init()


def house_help(app: typer.Typer) -> None:
    """Make every command of ``app`` and its groups a :class:`HelpCommand`, after all commands are registered.

    Groups are made with ``cls=HelpGroup`` (``xr1cli.cli.common.group`` and the root app).
    """

    def walk(t: typer.Typer) -> None:
        for command in t.registered_commands:
            if command.cls in (None, TyperCommand):  # typer's default: a command that chose its own keeps it
                command.cls = HelpCommand
        for sub in t.registered_groups:
            if sub.typer_instance is not None:
                walk(sub.typer_instance)

    walk(app)
