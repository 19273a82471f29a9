"""The ``interseg`` command: a thin typer app assembling one module per command.

Each module in :mod:`interseg_cli.commands` exposes ``register(app)``. Library errors
(:class:`~interseg_cli.errors.InterSegError`) become one ``error: ...`` line and exit code 2 here,
and nowhere else.
"""

from __future__ import annotations

import importlib
import sys

import typer

from interseg_cli import __version__
from interseg_cli.errors import InterSegError

COMMAND_MODULES: tuple[str, ...] = (
    "inspect",
    "segment",
    "drive_robot",
    "sim_node",
    "extract_features",
    "label",
    "train_maxent",
    "replay_online",
    "evaluate",
    "config",
)

app = typer.Typer(
    name="interseg",
    help="Interactive segmentation of cluttered piles: recordings -> features -> weights -> robot.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"interseg {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """interseg: segment a pile of unknown objects by interacting with it."""


def _register_all() -> None:
    for name in COMMAND_MODULES:
        importlib.import_module(f"interseg_cli.commands.{name}").register(app)


_register_all()


def main() -> None:
    """Console entry point: run the app, mapping InterSegError to ``error: ...`` and exit 2."""
    try:
        app(standalone_mode=True)
    except InterSegError as err:
        typer.echo(f"error: {err}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
