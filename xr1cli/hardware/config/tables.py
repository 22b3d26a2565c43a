"""Reading one TOML table of ``hardware.toml`` strictly: known keys only, typed values, a bus table.

Shared by the schema's own tables (:mod:`~xr1cli.hardware.config.parse`) and by each motor family's ``[[arms]]``
table (a family reads its fields with these, so every table refuses a misspelt key the same way).
"""

from __future__ import annotations

import difflib
from typing import Any

from xr1cli.errors import HardwareError
from xr1cli.hardware.config.schema import BUS_KEYS, INTERFACES, BusConfig
from xr1cli.tomlfields import Fields


def strict(table: Any, allowed: tuple[str, ...], where: str) -> None:
    """Refuse a key ``table`` may not hold: one line naming the file and table, the key, and the closest valid one.

    Raises:
        HardwareError: an unknown key (or ``table`` is not a table).
    """
    if not isinstance(table, dict):
        raise HardwareError(f"{where}: must be a table, got {type(table).__name__}")
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, allowed, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise HardwareError(f"{where}: unknown key '{key}' ({hint}valid: {', '.join(allowed)})")


def get(table: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str, default: Any = ...) -> Any:
    """``table[key]`` of type ``kind`` (``default`` when absent; required without one): one line naming ``where`` otherwise."""
    return Fields(table, where, HardwareError).get(key, kind, default)


def bus(b: dict[str, Any], where: str) -> BusConfig:
    """A bus table (``[bus]``, ``[arms.bus]``, ``[leaders.bus]``)."""
    strict(b, BUS_KEYS, where)
    interface = get(b, "interface", str, where)
    if interface not in INTERFACES:
        raise HardwareError(f"{where}: interface '{interface}' is not one of {', '.join(INTERFACES)}")
    return BusConfig(
        interface=interface,
        channel=get(b, "channel", str, where),
        bitrate=get(b, "bitrate", int, where, 1_000_000),
        send_timeout=get(b, "send_timeout", float, where, 0.005),
        reply_timeout=get(b, "reply_timeout", float, where, 0.008),
    )
