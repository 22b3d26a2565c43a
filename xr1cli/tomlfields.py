"""Strict reads of parsed TOML files: every table against a schema, every problem named in one line.

A file xr1 reads (``robot.toml``, ``kinematics.toml``, ``hardware.toml``) is declared as a :class:`Schema` per
table: its keys, each a :class:`Key` with a type, a default (or none: required), and a range or a closed set of
values. :func:`check_table` reads a table against it and collects **every** problem before raising, so one run
names them all, one line each:

- an unknown key or table: ``FILE [TABLE]: unknown key 'unit' (did you mean 'units'? valid: ...)``;
- the missing keys of one table, together: ``FILE [TABLE]: missing fields 'names', 'units'``;
- a wrong type: ``FILE [TABLE]: field 'control_hz' has the wrong type (str; expected a number)``;
- a value out of its range or set: ``FILE [TABLE]: field 'control_hz' must be > 0, got -5``.

A misspelt key is never read as "absent, take the default": that is how a typo would reach a motor.
"""

from __future__ import annotations

import difflib
import tomllib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from xr1cli.errors import XR1Error

REQUIRED: Any = ...  # a Key's default that makes it required
KINDS = ("string", "number", "integer", "boolean", "strings", "numbers", "pairs", "rows", "table", "tables",
         "string or integer")  # fmt: skip


def read_toml(path: Path, error: type[XR1Error], missing: str) -> dict[str, Any]:
    """The parsed TOML file ``path``; ``error(missing)`` when there is no such file, ``error`` when it is not TOML."""
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise error(missing) from None
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: not valid TOML: {e}") from None


def closest(name: str, valid: Iterable[str]) -> str | None:
    """The valid name a typo most likely meant, or None."""
    found = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    return found[0] if found else None


class Problems:
    """The problems found in one file, one line each, raised together by :meth:`raise_any`."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def add(self, where: str, text: str) -> None:
        self.lines.append(f"{where}: {text}")

    def __bool__(self) -> bool:
        return bool(self.lines)

    def raise_any(self, error: type[XR1Error]) -> None:
        """Raise ``error`` with every problem (one per line), if there is one."""
        if self.lines:
            raise error("\n".join(self.lines))


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _kind_of(value: Any) -> str:
    return "table" if isinstance(value, dict) else "list" if isinstance(value, list) else type(value).__name__


def _convert(kind: str, value: Any, length: int | None, row: int = 2) -> tuple[Any, str | None]:
    """(the value as xr1 keeps it, None) or (None, what is wrong with its type or length).

    ``row``: the length of each list of a ``rows`` value (``pairs`` are rows of 2)."""
    if kind == "pairs":
        kind, row = "rows", 2
    if kind == "string" and isinstance(value, str):
        return value, None
    if kind == "number" and _is_number(value):
        return float(value), None
    if kind == "integer" and isinstance(value, int) and not isinstance(value, bool):
        return value, None
    if kind == "boolean" and isinstance(value, bool):
        return value, None
    if kind == "string or integer" and (isinstance(value, str) or _is_number(value) and isinstance(value, int)):
        return value, None
    if kind in ("strings", "numbers", "rows") and isinstance(value, list):
        item_ok = {
            "strings": lambda v: isinstance(v, str),
            "numbers": _is_number,
            "rows": lambda v: isinstance(v, list) and len(v) == row and all(_is_number(x) for x in v),
        }[kind]
        if bad := [i for i, v in enumerate(value) if not item_ok(v)]:
            what = {"strings": "a list of strings", "numbers": "a list of numbers",
                    "rows": "a list of [low, high]" if row == 2 else f"a list of rows of {row} numbers"}  # fmt: skip
            return None, f"must be {what[kind]} (entry {bad[0]} is not)"
        if length is not None and len(value) != length:
            return None, f"needs {length} {'numbers' if kind == 'numbers' else 'values'}, has {len(value)}"
        if kind == "numbers":
            return tuple(float(v) for v in value), None
        if kind == "rows":
            return tuple(tuple(float(x) for x in v) for v in value), None
        return tuple(value), None
    expected = {"tables": "an array of tables ([[...]])", "table": "a table", "numbers": "a list of numbers",
                "strings": "a list of strings", "rows": "a list of rows"}.get(kind, f"a {kind}")  # fmt: skip
    return None, f"has the wrong type ({_kind_of(value)}; expected {expected})"


@dataclass(frozen=True)
class Key:
    """One key of a table: its kind (one of :data:`KINDS`), default, and the values it may take.

    Args:
        kind: What TOML value it holds; ``table``/``tables`` read ``schema`` (a table, an array of tables).
        help: What it means, with its unit in brackets (shown in docs and in messages about it).
        default: :data:`REQUIRED` (the default) or the value taken when the key is absent.
        choices: The closed set of valid strings (a typo answers "did you mean").
        minimum, maximum: Inclusive bounds of a number (every number of a list).
        above: An exclusive lower bound of a number.
        length: The exact length of a list.
        row: The length of each row of a ``rows`` key (a ``pairs`` key's rows are [low, high]).
        nonempty: A list (or array of tables) needs at least one entry.
        unique: A list of strings holds no name twice.
        schema: The table's keys (``table``, ``tables``).
    """

    kind: str
    help: str
    default: Any = REQUIRED
    choices: tuple[str, ...] | None = None
    minimum: float | None = None
    maximum: float | None = None
    above: float | None = None
    length: int | None = None
    row: int = 2
    nonempty: bool = False
    unique: bool = False
    schema: Schema | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown key kind '{self.kind}'")
        if self.kind in ("table", "tables") and self.schema is None:
            raise ValueError("a table key needs its schema")

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def _range_problem(self, x: float) -> str | None:
        if self.above is not None and not x > self.above:
            return f"must be > {self.above:g}"
        if self.minimum is not None and x < self.minimum:
            return f"must be >= {self.minimum:g}"
        if self.maximum is not None and x > self.maximum:
            return f"must be <= {self.maximum:g}"
        return None

    def value_problem(self, value: Any) -> str | None:
        """What is wrong with a value of the right type, or None."""
        if self.choices is not None:
            outside = [v for v in ([value] if isinstance(value, str) else value) if v not in self.choices]
            if outside:
                hint = closest(outside[0], self.choices)
                did = f"did you mean '{hint}'? " if hint else ""
                verb = "is" if isinstance(value, str) else "holds"
                return f"{verb} '{outside[0]}' ({did}valid: {', '.join(self.choices)})"
        numbers = [value] if self.kind == "number" or self.kind == "integer" else []
        numbers += list(value) if self.kind == "numbers" else []
        for x in numbers:
            if (problem := self._range_problem(x)) is not None:
                return f"{problem}, got {x:g}"
        if self.nonempty and isinstance(value, tuple | list) and not value:
            return "must not be empty"
        if self.unique and isinstance(value, tuple) and len(set(value)) != len(value):
            twice = next(v for v in value if value.count(v) > 1)
            return f"names '{twice}' twice"
        return None


@dataclass(frozen=True)
class Schema:
    """The keys of one table, by name, in the order docs list them.

    ``check``: a cross-key rule run once every key is valid (e.g. one unit per name); it returns its problems.
    """

    keys: dict[str, Key]
    check: Callable[[dict[str, Any]], list[str]] | None = field(default=None, compare=False)

    @property
    def required(self) -> tuple[str, ...]:
        return tuple(k for k, v in self.keys.items() if v.required)


def check_table(raw: Any, schema: Schema, file: str, problems: Problems, table: str = "") -> dict[str, Any] | None:
    """``raw`` read against ``schema``: a dict of every key (defaults filled in, tables read), or None when
    something is wrong, each problem added to ``problems`` (nested tables' too).

    Args:
        raw: The parsed table.
        schema: Its keys.
        file: Names the file in messages, e.g. ``"robots/x/robot.toml"``.
        problems: Where the problems go.
        table: Which table of the file ``raw`` is (``"action"``, ``"arms[0].gripper"``); "" the top level.
    """
    where = f"{file} [{table}]" if table else file
    if not isinstance(raw, dict):
        problems.add(where, f"must be a table, got {_kind_of(raw)}")
        return None
    before = len(problems.lines)
    meant = set()  # required keys a misspelling stands for: its line names them, so they are not "missing" too
    for key in raw:
        if key not in schema.keys:
            hint = closest(key, [k for k in schema.keys if k not in raw])
            did = f"did you mean '{hint}'? " if hint else ""
            problems.add(where, f"unknown key '{key}' ({did}valid: {', '.join(schema.keys)})")
            meant.add(hint)
    missing = [k for k in schema.required if k not in raw and k not in meant]
    if missing:
        problems.add(where, f"missing field{'s' if len(missing) > 1 else ''} {', '.join(repr(k) for k in missing)}")
    out: dict[str, Any] = {}
    for name, key in schema.keys.items():
        if name not in raw:
            out[name] = None if key.required else key.default
            continue
        out[name] = _value(raw[name], name, key, file, table, problems)
    if len(problems.lines) == before and schema.check is not None:
        for text in schema.check(out):
            problems.add(where, text)
    return out if len(problems.lines) == before else None


def _value(value: Any, name: str, key: Key, file: str, table: str, problems: Problems) -> Any:
    where = f"{file} [{table}]" if table else file
    inner = f"{table}.{name}" if table else name
    if key.kind == "table":
        return check_table(value, key.schema, file, problems, inner)  # type: ignore[arg-type]
    if key.kind == "tables":
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            problems.add(where, f"field '{name}' has the wrong type ({_kind_of(value)}; expected an array of "
                                f"tables [[{name}]])")  # fmt: skip
            return None
        if key.nonempty and not value:
            problems.add(where, f"needs at least one [[{name}]] table")
        return [check_table(v, key.schema, file, problems, f"{inner}[{i}]") for i, v in enumerate(value)]  # type: ignore[arg-type]
    converted, problem = _convert(key.kind, value, key.length, key.row)
    if problem is None:
        problem = key.value_problem(converted)
    if problem is not None:
        problems.add(where, f"field '{name}' {problem}")
        return None
    return converted


def read_checked(raw: dict[str, Any], schema: Schema, file: str, error: type[XR1Error]) -> dict[str, Any]:
    """:func:`check_table` for a whole file: the checked dict, or ``error`` listing every problem."""
    problems = Problems()
    out = check_table(raw, schema, file, problems)
    problems.raise_any(error)
    assert out is not None
    return out


class Fields:
    """Reads one TOML table key by key, raising at the first problem (``hardware.toml`` reads it this way).

    Args:
        raw: The table.
        where: Names it in messages, e.g. ``"robots/x/hardware.toml [bus]"``.
        error: The error raised for a missing or ill-typed field.
    """

    def __init__(self, raw: dict[str, Any], where: str, error: type[XR1Error]) -> None:
        self.raw, self.where, self.error = raw, where, error

    def get(self, key: str, kind: type | tuple[type, ...], default: Any = ...) -> Any:
        """The field ``key`` of type ``kind`` (an int is taken for a float; a bool only for a bool).

        Without ``default`` the field is required.
        """
        if key not in self.raw:
            if default is ...:
                raise self.error(f"{self.where}: missing field '{key}'")
            return default
        value = self.raw[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, bool) and kind is not bool or not isinstance(value, kind):
            raise self.error(f"{self.where}: field '{key}' has the wrong type ({type(value).__name__})")
        return value

    def floats(self, key: str, n: int | None = None) -> tuple[float, ...]:
        """A list of numbers (``n`` of them, where given)."""
        value, problem = _convert("numbers", self.get(key, list), n)
        if problem is not None:
            raise self.error(f"{self.where}: field '{key}' {problem}")
        return value

    def strings(self, key: str) -> tuple[str, ...]:
        """A list of strings."""
        value, problem = _convert("strings", self.get(key, list), None)
        if problem is not None:
            raise self.error(f"{self.where}: field '{key}' {problem}")
        return value
