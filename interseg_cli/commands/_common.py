"""Helpers shared by the command modules: the one place that turns errors into ``error: ...``."""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import typer

from interseg_cli.errors import InterSegError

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

    from interseg_cli.io.reader import TruncationWarning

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
