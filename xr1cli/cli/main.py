"""The `xr1` entry point: one typer app; every group and command registered here.

Errors: :class:`xr1cli.errors.XR1Error` prints one line (exit 1, usage errors exit 2); typer's own usage
errors are reduced to one line too. An OSError a user can act on (disk full, permission denied, read-only, a file
in the way: ``errors.STORAGE_ERRNOS``) that no write site named more precisely prints one line too (exit 1).
Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import os
import sys

import typer
from typer._click import exceptions as click_exc

from xr1cli import __version__
from xr1cli.cli.common import err_console
from xr1cli.cli.helptext import HelpGroup, examples
from xr1cli.errors import STORAGE_ERRNOS, Interrupted, XR1Error, storage_error

app = typer.Typer(
    name="xr1",
    help="xr1 — record demonstrations, learn Unified Vision-Motion Codes, train and deploy XR-1 policies.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    cls=HelpGroup,
    epilog=examples(
        ("The whole system on one task: demonstrations, fine-tuning, deployment in simulation", "xr1 demo"),
        ("The robots xr1 has, and its tasks", "xr1 robots list"),
        ("What one command does, with examples", "xr1 finetune --help"),
    ),
)


def _version(value: bool) -> None:
    if value:
        print(f"xr1 {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """xr1 — record demonstrations, learn Unified Vision-Motion Codes, train and deploy XR-1 policies."""


_registered = False


def _register() -> None:
    """Attach every command module, once. Imports are local so that `xr1 --help` stays fast."""
    global _registered
    if _registered:  # main() runs many times in one process (tests, pipelines): typer would list duplicates
        return
    from xr1cli.cli import registry
    from xr1cli.cli.helptext import house_help

    registry.register(app)
    house_help(app)
    _registered = True


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the process exit code instead of raising."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    _register()
    args = sys.argv[1:] if argv is None else argv
    try:
        # Without standalone mode, typer returns a command's exit code (typer.Exit(n), Ctrl-C) instead of exiting.
        rv = app(args=args, prog_name="xr1", standalone_mode=False)
    except click_exc.NoArgsIsHelpError:
        return 0  # the help text was printed already
    except click_exc.UsageError as e:
        command = e.ctx.command_path if e.ctx is not None else "xr1"
        err_console.print(f"error: {e.format_message()} (see `{command} --help`)", highlight=False, soft_wrap=True)
        return 2
    except typer.Abort:
        err_console.print("aborted", highlight=False)
        return 130
    except typer.Exit as e:
        return e.exit_code
    except XR1Error as e:
        prefix = "" if isinstance(e, Interrupted) else "error: "  # Ctrl-C is not an error: the line says what is kept
        err_console.print(f"{prefix}{e}", highlight=False, soft_wrap=True, markup=False)
        return e.exit_code
    except KeyboardInterrupt:
        err_console.print("interrupted", highlight=False)
        return 130
    except OSError as e:
        if e.errno not in STORAGE_ERRNOS:
            raise
        err = storage_error(e, "cannot write", e.filename or "a file")
        err_console.print(f"error: {err}", highlight=False, soft_wrap=True, markup=False)
        return err.exit_code
    if rv == 130:  # typer turns a KeyboardInterrupt inside a command into exit code 130, silently
        err_console.print("interrupted", highlight=False)
    return rv if isinstance(rv, int) else 0


if __name__ == "__main__":
    sys.exit(main())
