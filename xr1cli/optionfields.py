"""Dataclass fields that are also command-line options: the help, bounds and check of each written once, in the field.

A config dataclass marks a field as an option with :func:`option`; ``xr1cli.cli.dataclass_options`` turns the
marked fields into typer options named after them (``num_workers`` -> ``--num-workers``), so a renamed field is
a renamed option and the defaults on the command line are the dataclass's own. This module needs neither typer
nor torch: a config module can import it.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import MISSING, dataclass
from typing import Any

SPEC = "xr1.option"  # the field metadata key of an option's OptionSpec


@dataclass(frozen=True)
class OptionSpec:
    """How a field appears on the command line, beside its name, type and default."""

    help: str
    min: float | None = None  # smallest valid number (click checks it)
    check: str | None = None  # name of a parse-time check in xr1cli.cli.checks (e.g. "positive")
    from_preset: bool = False  # left out, the value is the model preset's field of the same name


def option(
    default: Any = MISSING,
    *,
    help: str,
    min: float | None = None,
    check: str | None = None,
    from_preset: bool = False,
) -> Any:
    """A dataclass field that is a command-line option (see :class:`OptionSpec`); no default: a required field."""
    spec = OptionSpec(help, min, check, from_preset)
    return dataclasses.field(default=default, metadata={SPEC: spec})


@dataclass(frozen=True)
class OptionField:
    name: str
    kind: type  # the value's type, without ``| None``
    default: Any  # MISSING where the field has none
    spec: OptionSpec


def option_fields(cls: type) -> list[OptionField]:
    """The fields of dataclass ``cls`` marked with :func:`option`, in declaration order."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        if SPEC in f.metadata:
            kind, args = hints[f.name], typing.get_args(hints[f.name])
            if type(None) in args:  # X | None: the option's type is X
                (kind,) = (a for a in args if a is not type(None))
            out.append(OptionField(f.name, kind, f.default, f.metadata[SPEC]))
    return out
