"""Helpers shared by the command modules: the one place that turns errors into ``error: ...``,
the ``--config``/``--set`` options every command takes, and ``warning: ...`` lines."""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional, TypeVar

import typer

from interseg_cli.errors import InterSegError
from interseg_cli.jobs.pipeline import PipelineConfig, load_pipeline

if TYPE_CHECKING:
    from rich.console import Console
    from rich.progress import Progress

    from interseg_cli.executor import Executor

F = TypeVar("F", bound=Callable[..., Any])


def user_errors(fn: F) -> F:
    """Wrap a command so an InterSegError prints one ``error: ...`` line and exits 2."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            with warning_lines():
                return fn(*args, **kwargs)
        except InterSegError as err:
            typer.echo(f"error: {err}", err=True)
            raise typer.Exit(2) from None

    return wrapper  # type: ignore[return-value]


@contextmanager
def warning_lines() -> Iterator[None]:
    """Inside, a TruncationWarning prints as one ``warning: ...`` line on stderr (no source
    line); other warnings show as Python shows them."""
    import warnings

    from interseg_cli.io.truncation import TruncationWarning  # not the reader: rosbags costs ~50 ms

    shown = warnings.showwarning

    def show(message: Any, category: type[Warning], *args: Any, **kwargs: Any) -> None:
        if issubclass(category, TruncationWarning):
            typer.echo(f"warning: {message}", err=True)
        else:
            shown(message, category, *args, **kwargs)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = shown


ConfigOption = Annotated[
    Optional[Path], typer.Option("--config", help="Pipeline TOML (default: pipelines/default.toml).")
]
EpisodeJobsOption = Annotated[
    int,
    typer.Option("--jobs", help="Workers over episodes (process pool size, or CPUs of a local Ray runtime)."),
]
ExecutorOption = Annotated[
    str, typer.Option("--executor", help="Where the tasks run: process (a local pool) or ray.")
]
RayAddressOption = Annotated[
    Optional[str],
    typer.Option(
        "--ray-address", help="Ray cluster to join (auto, ray://HOST:10001); default: a local runtime."
    ),
]
SetOption = Annotated[
    Optional[list[str]],
    typer.Option(
        "--set", help="Override one config key, TABLE.KEY=VALUE (e.g. sim.friction=0.5); repeatable."
    ),
]

AllowMismatchOption = Annotated[
    bool,
    typer.Option(
        "--allow-config-mismatch",
        help="Apply weights trained under another perception/features config "
        "(a warning instead of an error).",
    ),
]


def pipeline_config(config: Path | None, overrides: list[str] | None) -> PipelineConfig:
    """The effective pipeline config of a command: ``--config`` (or the default) + ``--set``."""
    return load_pipeline(config, overrides or ())


def table_console() -> Console:
    """Console for result tables: the terminal's width on a terminal; when stdout is piped or
    redirected, wide enough that no table wraps (rows stay one line each for grep/awk)."""
    from rich.console import Console

    console = Console()
    if not console.is_terminal:
        console = Console(width=10_000, no_color=True)
    return console


def print_warnings(lines: list[str] | None) -> None:
    """Print each warning of a job as one ``warning: ...`` line on stderr."""
    for line in lines or ():
        typer.echo(f"warning: {line}", err=True)


def task_progress(label: str, total: int) -> Progress:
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

    console = Console(stderr=True)  # drawn on a terminal only: piped stderr keeps error lines alone
    return Progress(
        TextColumn(label),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        TextColumn("{task.description}"),
        console=console,
        transient=False,
        disable=total == 0 or not console.is_terminal,
    )


def make_executor(kind: str, jobs: int, ray_address: str | None) -> Executor:
    """The :class:`~interseg_cli.executor.Executor` of ``--executor/--jobs/--ray-address``
    (ConfigError, a one-line user error, for a bad combination or Ray missing)."""
    from interseg_cli.errors import ConfigError
    from interseg_cli.executor import Executor, ray_available

    ex = Executor(kind, jobs, ray_address)
    if ex.kind == "ray" and not ray_available():
        raise ConfigError("--executor ray: Ray is not installed (pip install 'interseg[ray]')")
    return ex
