"""The ``fleetlight`` application: its commands registered on one typer app, and
:func:`main`, which turns a :class:`~fleetlight.cli.common.CliError`, a bad command line or
an OS error into one line on stderr and an exit code."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import NoReturn

import typer

import fleetlight
from fleetlight.cli.common import FAILURE_EXIT, INTERRUPT_EXIT, USAGE_EXIT, CliError
from fleetlight.cli.duckietown import duckietown
from fleetlight.cli.experiment import experiment, report, reproduce
from fleetlight.cli.run import run
from fleetlight.cli.service import serve, sim

__all__ = ["app", "main"]

app = typer.Typer(
    name="fleetlight",
    help="Virtual traffic lights for robot fleets: simulate the paper's study and report it.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain help: rich markup would take "[default: all cores]" for a tag and drop it.
    rich_markup_mode=None,
)


def _version(value: bool) -> None:
    if value:
        from fleetlight.experiments.provenance import git_revision, git_source

        rev, source = git_revision(), git_source()
        where = f" (git {rev[:12]}, {source})" if source else ""
        sys.stdout.write(f"fleetlight {fleetlight.__version__}{where}\n")
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(
        False,
        "--version",
        callback=_version,
        is_eager=True,
        help="Print the installed version (and the git revision, when known) and exit.",
    ),
) -> None:
    """Virtual traffic lights for robot fleets: simulate the paper's study and report it."""


for _command in (run, experiment, report, reproduce, serve, sim, duckietown):
    app.command(_command.__name__)(_command)

# -- entry point ----------------------------------------------------------------------------


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _error(where: str, message: str, code: int) -> NoReturn:
    # Plain stderr, not rich: rich wraps at the terminal width, and an error is one line.
    sys.stderr.write(f"{where}: error: {_one_line(message)}\n")
    sys.exit(code)


def _typer_errors() -> tuple[type[Exception], ...]:
    """The exception types typer raises for bad command lines (its own since it vendors click)."""
    base = getattr(typer, "TyperException", None)
    if isinstance(base, type) and issubclass(base, Exception):
        return (base,)
    import click  # older typer: click's exceptions

    return (click.ClickException,)


def main(argv: Sequence[str] | None = None) -> NoReturn:
    """Console-script entry point: run the command line and exit with its status."""
    args = list(sys.argv[1:] if argv is None else argv)
    where = f"fleetlight {args[0]}" if args and not args[0].startswith("-") else "fleetlight"
    command = typer.main.get_command(app)
    try:
        code = command.main(args=args, prog_name="fleetlight", standalone_mode=False)
    except _typer_errors() as e:
        # pydantic (behind typer) prefixes "Value error, ": noise on a command line
        message = e.format_message().replace("Value error, ", "")  # type: ignore[attr-defined]
        if type(e).__name__ == "NoArgsIsHelpError":  # bare `fleetlight`: its help, success
            sys.stdout.write(message + "\n")
            sys.exit(0)
        ctx = getattr(e, "ctx", None)
        path = getattr(ctx, "command_path", None) or where
        exit_code = int(getattr(e, "exit_code", USAGE_EXIT))
        hint = f" (see {path} --help)" if exit_code == USAGE_EXIT else ""
        _error(path, f"{message}{hint}", exit_code)
    except typer.Abort:
        sys.exit(INTERRUPT_EXIT)
    except CliError as e:
        _error(where, str(e), e.code)
    except OSError as e:  # the file system, not a bug: say what and where
        _error(where, str(e), FAILURE_EXIT)
    sys.exit(code if isinstance(code, int) else 0)
