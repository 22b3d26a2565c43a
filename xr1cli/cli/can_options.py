"""The ``--backend can`` options that ``xr1 deploy`` and ``xr1 record`` share (one definition, one help text)."""

from __future__ import annotations

import typer

from xr1cli.cli import checks


def _interface(value: str | None) -> str | None:
    import can

    return checks.choice("python-can interface", sorted(can.VALID_INTERFACES))(value)


INTERFACE = typer.Option(
    None,
    "--interface",
    callback=_interface,
    metavar="NAME",
    help="--backend can: python-can interface (virtual, slcan, socketcan, pcan, serial, …).",
)
CHANNEL = typer.Option(
    None, "--channel", help="--backend can: bus channel (can0, /dev/ttyACM0, socket://127.0.0.1:PORT, …)."
)
EMULATOR_CONTROL = typer.Option(
    None,
    "--emulator-control",
    callback=checks.host_port,
    metavar="HOST:PORT",
    help="--backend can: 127.0.0.1:PORT of `xr1 hw emulate --task T --control-port P` (emulator only).",
)
