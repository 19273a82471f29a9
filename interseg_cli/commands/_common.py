"""Helpers shared by the command modules: the one place that turns errors into ``error: ...``."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

import typer

from interseg_cli.errors import InterSegError

F = TypeVar("F", bound=Callable[..., Any])


def user_errors(fn: F) -> F:
    """Wrap a command so an InterSegError prints one ``error: ...`` line and exits 2."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except InterSegError as err:
            typer.echo(f"error: {err}", err=True)
            raise typer.Exit(2) from None

    return wrapper  # type: ignore[return-value]


def task_progress(label: str, total: int) -> Any:
    """A rich progress bar on stderr for ``total`` tasks: done/total, elapsed and the ETA rich
    derives from the completion rate so far (``bar.advance(task)`` once per finished task)."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(TextColumn(label), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                    TextColumn("eta"), TimeRemainingColumn(), TextColumn("{task.description}"),
                    console=Console(stderr=True), transient=False, disable=total == 0)


def make_executor(kind: str, jobs: int, ray_address: str | None) -> Any:
    """The :class:`~interseg_cli.executor.Executor` of ``--executor/--jobs/--ray-address``
    (ConfigError, a one-line user error, for a bad combination or Ray missing)."""
    from interseg_cli.errors import ConfigError
    from interseg_cli.executor import Executor, ray_available

    ex = Executor(kind, jobs, ray_address)
    if ex.kind == "ray" and not ray_available():
        raise ConfigError("--executor ray: Ray is not installed (pip install 'interseg[ray]')")
    return ex
