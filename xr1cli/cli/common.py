"""Helpers shared by the CLI modules."""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from dataclasses import MISSING
from typing import Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table
from rich.text import Text

from xr1cli.errors import NotAvailableError
from xr1cli.optionfields import option_fields


class MessageConsole(Console):
    """A rich console whose messages stay one line each in a log.

    On a terminal rich wraps text at the terminal's width. Written to a file, a pipe or a CI log it would wrap at
    80 columns (or ``$COLUMNS``), and one message would become several lines; there, text (``str`` and ``Text``) is
    printed soft-wrapped: as long as it is. Tables and other renderables keep their layout.
    """

    def print(self, *objects: Any, soft_wrap: bool | None = None, **options: Any) -> None:
        if soft_wrap is None and not self.is_terminal and all(isinstance(o, str | Text) for o in objects):
            soft_wrap = True
        super().print(*objects, soft_wrap=soft_wrap, **options)


console = MessageConsole()
err_console = MessageConsole(stderr=True)


def plain_table(*headers: str, **options: Any) -> Table:
    """A rich table whose headers are plain text: ``"reach [mm]"`` would otherwise lose its unit as markup."""
    return Table(*(escape(h) for h in headers), **options)


PRESET_DEFAULT = "the preset's"  # shown as typer's "[default: (the preset's)]"


def group(help_text: str) -> typer.Typer:
    """A sub-command group with the house settings."""
    from xr1cli.cli.helptext import HelpGroup

    return typer.Typer(
        help=help_text, no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False, cls=HelpGroup
    )


def not_available(command: str, issue: str) -> None:
    """Refuse a capability that is not built (yet): one line, exit 1."""
    raise NotAvailableError(f"`xr1 {command}` is not available yet ({issue}).")


def shared_options(
    arg: str, make: Callable[..., Any], options: dict[str, tuple[Any, Any]]
) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """A decorator that appends the same options to several commands, after each command's own.

    Args:
        arg: The command's parameter that receives them, as ``make(**values)``; not an option itself.
        make: Builds that argument from the options' values by keyword (e.g. a dataclass).
        options: Parameter name -> (type, ``typer.Option(...)``), in their order on the command line.

    Typer reads a command's options from its signature, so the decorated command shows the command's own
    parameters (less ``arg``) followed by ``options``.
    """

    def decorate(func: Callable[..., None]) -> Callable[..., None]:
        own = [p for p in inspect.signature(func, eval_str=True).parameters.values() if p.name != arg]
        shared = [
            inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=option, annotation=kind)
            for name, (kind, option) in options.items()
        ]

        @functools.wraps(func)
        def command(**kwargs: Any) -> None:
            value = make(**{name: kwargs.pop(name) for name in options})
            return func(**kwargs, **{arg: value})

        command.__signature__ = inspect.Signature([*own, *shared], return_annotation=None)  # type: ignore[attr-defined]
        command.__annotations__ = {p.name: p.annotation for p in own + shared}
        return command

    return decorate


def dataclass_options(cls: type) -> dict[str, tuple[Any, Any]]:
    """The :func:`shared_options` of the option fields of dataclass ``cls`` (``xr1cli.optionfields``).

    Each is ``--`` + the field's name with dashes, with the field's default (``...``: required where it has none)
    and its help, ``min`` and check; a ``from_preset`` field defaults to None, shown as ``[default: (the
    preset's)]``. Metavars and ranges come from the types, ``min`` and the check (``xr1cli.cli.helptext``).
    """
    from xr1cli.cli import checks

    options = {}
    for f in option_fields(cls):
        spec = f.spec
        default = None if spec.from_preset else (... if f.default is MISSING else f.default)
        option = typer.Option(
            default,
            "--" + f.name.replace("_", "-"),
            help=spec.help,
            show_default=PRESET_DEFAULT if spec.from_preset else True,
            min=spec.min,
            callback=getattr(checks, spec.check) if spec.check else None,
        )
        options[f.name] = (f.kind, option)
    return options
